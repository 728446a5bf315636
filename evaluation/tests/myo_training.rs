//! Training on the shared real two-Myo recordings (skipped, with a message, when they are not
//! there).

use std::sync::atomic::{AtomicUsize, Ordering};

use reachcast_datasets::open;
use reachcast_evaluation::Subject;
use reachcast_evaluation::folds::Split;
use reachcast_evaluation::grid::Ranking;
use reachcast_evaluation::movements::segmentation_for;
use reachcast_evaluation::report::{EvaluateParams, StepTime, class_set, class_sets};
use reachcast_evaluation::train::{IntentionOrder, ReducerChoice, TrainOptions, train};
use reachcast_motion::gmm::DirectionParams;
use reachcast_motion::reduce::{ReducerKind, ReducerParams};

#[test]
fn the_reducer_of_recordings_without_a_protocol_is_chosen_on_blocked_folds() {
    let Some(dir) = reachcast_tests::shared_data("myo-reaching-5dir") else {
        return;
    };
    let opened = open(&dir).unwrap();
    let subject = Subject::group(opened.sessions, &segmentation_for(opened.format))
        .unwrap()
        .remove(0);
    let mut options = TrainOptions::new(ReducerParams::new(ReducerKind::Fda));
    options.reducer_choice = ReducerChoice::ByRecordings;
    options.rule.confidence = 0.9;
    // Given, so that the test runs the reducers' folds only.
    options.intention_order = IntentionOrder::Given(1);
    let folds = AtomicUsize::new(0);
    let trained = train(&subject, &options, &|| {
        folds.fetch_add(1, Ordering::Relaxed);
    })
    .unwrap();
    // Five reducers on blocked folds, then the chosen one on stratified folds, 5 folds each.
    assert_eq!(folds.into_inner(), 30);
    assert_eq!(trained.chosen.split, Split::Blocked);
    let kinds: Vec<ReducerKind> = trained.reducers.iter().map(|t| t.kind).collect();
    assert_eq!(kinds, ReducerKind::COMPARED);
    // No reducer reaches 90 % here, so the fronts were compared up to the slowest selection.
    let slowest = trained
        .reducers
        .iter()
        .map(|t| t.validation.selection.cell.time_s)
        .fold(0.0, f64::max);
    assert_eq!(trained.reducer_ranking, Some(Ranking::FrontUpTo(slowest)));
    let area = |kind| {
        trained
            .reducers
            .iter()
            .find(|t| t.kind == kind)
            .and_then(|t| t.front_area)
            .unwrap()
    };
    let kind = trained.model.reducer.kind();
    assert!(
        ReducerKind::COMPARED.iter().all(|&k| area(k) <= area(kind)),
        "{:?}",
        trained.reducers
    );
    // Measured: the standardised channels (front 69.4 %, 71.0 % after 130 ms) ahead of the paper's
    // FDA (65.6 %, 69.0 % after 247 ms) and of pca-nmf, the most accurate selection (57.0 %,
    // 75.9 % after 340 ms).
    assert_eq!(kind, ReducerKind::None);
    assert!(area(ReducerKind::None) > area(ReducerKind::Fda) + 0.02);
    let of_chosen = &trained.reducers.iter().find(|t| t.kind == kind).unwrap();
    assert_eq!(of_chosen.validation, trained.chosen);

    // `evaluate` names the same reducer, from the same rules.
    let set = class_sets(vec![subject]).unwrap().remove(0);
    assert_eq!(set.confidences.last(), Some(&0.9));
    let params = EvaluateParams {
        folds: 5,
        direction: DirectionParams::default(),
        split: None,
        max_decision_s: None,
    };
    let no_timing = |_: &_, _: &[&[_]]| StepTime {
        steps: 0,
        p50_us: 0.0,
        p99_us: 0.0,
    };
    let report = class_set(&set, &params, &|| {}, &no_timing).unwrap();
    let choice = &report.reducer_choices[0];
    assert_eq!(
        (choice.reducer, choice.ranking),
        (kind, Ranking::FrontUpTo(slowest))
    );
    for ((k, selection), t) in choice.rules.iter().zip(&trained.reducers) {
        assert_eq!((*k, selection), (t.kind, &t.validation.selection));
    }
}
