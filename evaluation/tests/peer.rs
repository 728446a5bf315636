//! reachcast's accuracy-time front against the scikit-learn build of the same method on the same
//! folds, through the fixture `tools/reference/generate_front.sh` writes.

use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_evaluation::Subject;
use reachcast_evaluation::folds::Split;
use reachcast_evaluation::grid::{
    CELL_ALONE, CellStats, Grid, accuracy_at, evaluate, front, select,
};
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

fn fixture<T: serde::de::DeserializeOwned>(name: &str) -> T {
    let path = format!(
        "{}/../tools/reference/fixtures/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn peer(name: &str) -> PeerReport {
    fixture(name)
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
    let chosen = select(&cells, 0.95, None, CELL_ALONE);
    assert!(chosen.met());
    assert!(
        (chosen.cell.time_s - peer.selection.cell.time_s).abs() < 0.03,
        "{:?} vs scikit-learn {:?}",
        chosen.cell,
        peer.selection
    );
}

/// One selection of `tools/reference/plateau_peer.py`: a case and what it chose.
#[derive(serde::Deserialize)]
struct PlateauCase {
    steps: usize,
    confidence: f64,
    max_decision_s: Option<f64>,
    ratio_threshold: f64,
    sum_threshold: f64,
    accuracy: f64,
    plateau_accuracy: f64,
    choice: String,
}

#[test]
fn a_selection_on_the_plateau_matches_scipys_neighbourhood_mean_on_the_peers_own_grid() {
    #[derive(serde::Deserialize)]
    struct PeerGrid {
        cells: Vec<PeerCell>,
    }
    #[derive(serde::Deserialize)]
    struct Plateaus {
        selections: Vec<PlateauCase>,
    }
    let grid: PeerGrid = fixture("front-log-posteriors.json");
    // The peer lists its cells th_r by th_r, as `[ratio][sum]`.
    let first = grid.cells[0].ratio_threshold;
    let sums = grid
        .cells
        .iter()
        .take_while(|c| c.ratio_threshold == first)
        .count();
    let cells: Vec<Vec<CellStats>> = grid
        .cells
        .chunks(sums)
        .map(|row| {
            row.iter()
                .map(|c| CellStats {
                    ratio_threshold: c.ratio_threshold,
                    sum_threshold: c.sum_threshold,
                    accuracy: c.accuracy,
                    accuracy_std: 0.0,
                    time_s: c.time_s,
                    time_std_s: 0.0,
                    share_of_movement: 0.0,
                    undecided: 0.0,
                })
                .collect()
        })
        .collect();
    assert_eq!((cells.len(), sums), (20, 30));
    let plateaus: Plateaus = fixture("plateau.json");
    for case in &plateaus.selections {
        let ours = select(&cells, case.confidence, case.max_decision_s, case.steps);
        let what = format!(
            "{} steps, {} within {:?} s",
            case.steps, case.confidence, case.max_decision_s
        );
        // Means equal but for their last bit (summed in another order) tie: of cells as fast,
        // either may stand for them.
        let theirs = cells
            .iter()
            .flatten()
            .find(|c| {
                (c.ratio_threshold, c.sum_threshold) == (case.ratio_threshold, case.sum_threshold)
            })
            .unwrap();
        assert_eq!(
            (ours.cell.time_s, ours.cell.accuracy),
            (theirs.time_s, case.accuracy),
            "{what}: {:?} vs scipy's th_r {} th_s {}",
            ours.cell,
            case.ratio_threshold,
            case.sum_threshold
        );
        assert!(
            (ours.plateau_accuracy - case.plateau_accuracy).abs() < 1e-12,
            "{what}: {} vs scipy {}",
            ours.plateau_accuracy,
            case.plateau_accuracy
        );
        assert_eq!(
            serde_json::to_value(ours.choice).unwrap(),
            case.choice.as_str(),
            "{what}"
        );
    }
    // The cases take another pair than each cell alone would.
    let moved = plateaus.selections.iter().filter(|case| {
        let alone = select(&cells, case.confidence, case.max_decision_s, CELL_ALONE);
        alone.cell.sum_threshold != case.sum_threshold
            || alone.cell.ratio_threshold != case.ratio_threshold
    });
    assert!(moved.count() >= 5);
}
