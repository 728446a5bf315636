//! reachcast's accuracy-time front against the scikit-learn build of the same method on the same
//! folds, through the fixture `tools/reference/generate_front.sh` writes.

use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_evaluation::Subject;
use reachcast_evaluation::folds::Split;
use reachcast_evaluation::grid::{CellStats, Grid, accuracy_at, evaluate, front, select};
use reachcast_evaluation::inputs::SubjectInputs;
use reachcast_evaluation::peer::{PeerCell, PeerReport};
use reachcast_evaluation::train::{ALONG_PERCENTS, TrainOptions, cross_validate, movement_folds};
use reachcast_motion::evidence::Accumulation;
use reachcast_motion::reduce::{ReducerKind, ReducerParams};
use reachcast_motion::segmentation::SegmentationParams;

/// The fixture's subject: 4 classes, 2 sessions of 5 repetitions, seed 3 (as generate_front.sh).
fn subject() -> Subject {
    let params = SimParams {
        classes: 4,
        sessions: 2,
        repetitions: 5,
        seed: 3,
    };
    Subject::new(
        "s1".into(),
        simulate_subject(0, &params).unwrap(),
        &SegmentationParams::default(),
    )
    .unwrap()
}

fn peer(fixture: &str) -> PeerReport {
    let path = format!(
        "{}/../tools/reference/fixtures/{fixture}",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The best accuracy a front reaches within `ms` of mean decision time.
fn within(front: &[(f64, f64)], ms: f64) -> f64 {
    front
        .iter()
        .filter(|(t, _)| 1e3 * t <= ms)
        .map(|&(_, a)| a)
        .fold(0.0, f64::max)
}

#[test]
fn the_front_and_the_accuracy_along_the_movement_match_scikit_learns_on_the_same_folds() {
    matches_the_peer(Accumulation::Posteriors, &peer("front.json"));
}

#[test]
fn summed_log_posteriors_match_scikit_learns_on_the_same_folds() {
    matches_the_peer(
        Accumulation::LogPosteriors,
        &peer("front-log-posteriors.json"),
    );
}

fn matches_the_peer(accumulation: Accumulation, peer: &PeerReport) {
    let subject = subject();
    let mut options = TrainOptions::new(ReducerParams::new(ReducerKind::Fda));
    options.rule.grid = Grid::of(accumulation);
    let options = options.check().unwrap();
    // The peer read the movements in the folds reachcast tests them in.
    let fold_of = movement_folds(&subject, &options, Split::Stratified).unwrap();
    assert_eq!(peer.movement_folds, fold_of);

    let scored = cross_validate(
        &subject,
        &SubjectInputs::paper(&subject),
        &options,
        Split::Stratified,
        &|| {},
    )
    .unwrap();
    for p in ALONG_PERCENTS {
        let (ours, theirs) = (accuracy_at(&scored, p), peer.along(p).unwrap());
        // 40 movements: 2 of them apart at most.
        assert!(
            (ours - theirs).abs() <= 0.05 + 1e-9,
            "{p} %: {ours} vs scikit-learn {theirs}"
        );
    }
    let cells = evaluate(
        &Grid::of(accumulation),
        &scored,
        5,
        subject.sample_rate_hz(),
    );
    let ours: Vec<(f64, f64)> = front(&cells)
        .iter()
        .map(|c: &CellStats| (c.time_s, c.accuracy))
        .collect();
    let theirs: Vec<(f64, f64)> = peer
        .front
        .iter()
        .map(|c: &PeerCell| (c.time_s, c.accuracy))
        .collect();
    for ms in [150.0, 250.0, 350.0, 450.0, 550.0] {
        let (a, b) = (within(&ours, ms), within(&theirs, ms));
        assert!(
            (a - b).abs() <= 0.05 + 1e-9,
            "within {ms} ms: {a} vs scikit-learn {b}"
        );
    }
    // The paper's rule at the peer's confidence decides about as soon on both.
    let chosen = select(&cells, 0.95, None);
    assert!(chosen.met());
    assert!(
        (chosen.cell.time_s - peer.selection.cell.time_s).abs() < 0.03,
        "{:?} vs scikit-learn {:?}",
        chosen.cell,
        peer.selection
    );
}
