//! The training and evaluation procedure on simulated subjects, whose true movement times are known.

use reachcast_datasets::Session;
use reachcast_datasets::record::{Prompt, ProtocolParams, Recorder, Schedule, Timing};
use reachcast_datasets::simulate::cued::{CuedSubject, Goal, Move};
use reachcast_datasets::simulate::{FRAME_RATE_HZ, SimParams, simulate_subject};
use reachcast_evaluation::folds::Split;
use reachcast_evaluation::grid::Grid;
use reachcast_evaluation::intention::{ORDERS, choose_order};
use reachcast_evaluation::test::{live, segmented};
use reachcast_evaluation::timing::FsmTimingParams;
use reachcast_evaluation::train::{IntentionOrder, ReducerChoice, TrainOptions, train};
use reachcast_evaluation::{EvalError, Subject};
use reachcast_motion::reduce::{ReducerKind, ReducerParams};
use reachcast_motion::segmentation::SegmentationParams;

fn sessions(classes: usize, sessions: usize, repetitions: usize, seed: u64) -> Vec<Session> {
    simulate_subject(
        0,
        &SimParams {
            classes,
            sessions,
            repetitions,
            seed,
        },
    )
    .unwrap()
}

#[test]
fn simulated_movements_are_labelled_with_their_trials() {
    let all = sessions(8, 2, 3, 5);
    let trials: usize = all.iter().map(|s| s.trials.len()).sum();
    let sut = Subject::new("s1".into(), all, &SegmentationParams::default()).unwrap();
    assert_eq!(sut.movements.len(), trials);
    for m in &sut.movements {
        let session = &sut.sessions[m.session];
        let trial = session
            .trials
            .iter()
            .find(|t| {
                let r = t.forward.clone().unwrap();
                r.start < m.frames.end && m.frames.start < r.end
            })
            .unwrap();
        assert_eq!(trial.class, m.class);
        // The segmentation's span covers the true movement, widened by stage 2.
        let truth = trial.forward.clone().unwrap();
        assert!(
            m.frames.start <= truth.start + 5 && m.frames.end + 5 >= truth.end,
            "{:?} vs {truth:?}",
            m.frames
        );
    }
    let four = sut.restricted(&["N", "E", "S", "W"]).unwrap();
    assert_eq!(four.classes, ["N", "E", "S", "W"]);
    assert_eq!(four.movements.len(), trials / 2);
    assert!(four.movements.iter().all(|m| m.class < 4));
    assert!(sut.restricted(&["N", "X"]).is_none());
}

/// A session of the cued subject, recorded in one process: each cue goes straight to the subject.
fn recorded(seed: u64) -> (Session, Vec<Move>) {
    let params = ProtocolParams {
        classes: 4,
        repetitions: 3,
        seed,
        timing: Timing::default(),
    };
    let mut recorder = Recorder::new(
        Schedule::new(&params, FRAME_RATE_HZ).unwrap(),
        FRAME_RATE_HZ,
    );
    let mut subject = CuedSubject::new(2, 4).unwrap();
    while !recorder.is_done() {
        let goal = match recorder.push(subject.next_frame()).map(|c| c.prompt) {
            Some(Prompt::Go { target }) => Some(Goal::Target(target)),
            Some(Prompt::Home) => Some(Goal::Home),
            _ => None,
        };
        if let Some(goal) = goal {
            subject.cue(goal).unwrap();
        }
    }
    (recorder.session("me", 0), subject.moves().to_vec())
}

#[test]
fn recorded_movements_are_labelled_by_their_cue_windows() {
    let (session, moves) = recorded(6);
    let sut = Subject::new("me".into(), vec![session], &SegmentationParams::default()).unwrap();
    let out: Vec<&Move> = moves
        .iter()
        .filter(|m| matches!(m.goal, Goal::Target(_)))
        .collect();
    assert_eq!(sut.movements.len(), 12);
    for (found, truth) in sut.movements.iter().zip(out) {
        assert_eq!(Goal::Target(found.class), truth.goal);
        assert!(
            found.frames.start <= truth.frames.start + 5
                && found.frames.end + 5 >= truth.frames.end,
            "{:?} vs {:?}",
            found.frames,
            truth.frames
        );
    }
}

#[test]
fn trained_thresholds_hold_on_held_out_sessions() {
    let mut all = sessions(4, 6, 5, 8);
    let held_out = all.split_off(4);
    let params = SegmentationParams::default();
    let subject = Subject::new("s1".into(), all, &params).unwrap();
    let options = TrainOptions {
        reducer_choice: ReducerChoice::ByRecordings,
        ..TrainOptions::new(ReducerParams::new(ReducerKind::Fda))
    };
    let folds = std::sync::atomic::AtomicUsize::new(0);
    let trained = train(&subject, &options, &|| {
        folds.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    // 5 folds of the split that suits a protocol, then 5 of the other for the gap; a protocol
    // keeps the given reducer.
    assert_eq!(folds.into_inner(), 10);
    assert_eq!(trained.model.reducer.kind(), ReducerKind::Fda);
    assert!(trained.reducers.is_empty() && trained.reducer_ranking.is_none());
    assert_eq!(
        (trained.chosen.split, trained.other.split),
        (Split::Stratified, Split::Blocked)
    );
    assert_eq!(trained.other.accuracy_along.len(), 5);
    assert!(
        trained.chosen.selection.met(),
        "{:?}",
        trained.chosen.selection
    );
    assert!(trained.chosen.selection.cell.accuracy >= 0.95);
    let model = &trained.model;
    assert_eq!(
        model.rule.ratio_threshold,
        trained.chosen.selection.cell.ratio_threshold
    );
    assert_eq!(
        model.rule.sum_threshold,
        trained.chosen.selection.cell.sum_threshold
    );
    // The model records how it was trained and what its folds gave the rule it carries.
    let record = model.training.as_ref().expect("training records itself");
    let cell = trained.chosen.selection.cell;
    assert_eq!(
        (record.movements, record.folds, record.split.as_str()),
        (trained.movements, 5, "stratified")
    );
    assert_eq!((record.confidence, record.max_decision_ms), (0.95, None));
    assert_eq!(record.plateau, 0, "each cell alone, the paper's");
    assert_eq!(record.direction, options.direction);
    assert_eq!(
        (record.expected.accuracy, record.expected.decision_ms),
        (cell.accuracy, cell.time_s * 1e3)
    );
    assert!(record.expected.reached_confidence);
    let timing = FsmTimingParams::default().check().unwrap();
    assert_eq!(model.fsm, timing.fit(&subject));
    // X: a tenth of a ~2 s rest; Y: about one (segmented) movement.
    assert!(
        (10..=30).contains(&model.fsm.x) && (80..=200).contains(&model.fsm.y),
        "{:?}",
        model.fsm
    );

    let test = [Subject::new("s1".into(), held_out, &params).unwrap()];
    let offline = segmented(model, &test).unwrap();
    assert_eq!(offline.movements, 40);
    // Whole held-out movements are classified right…
    assert!(offline.accuracy_at_pct["100"] >= 0.95, "{offline:?}");
    assert!(offline.accuracy_at_pct["10"] < offline.accuracy_at_pct["50"]);
    // …but stopping from the segmentation's onset is worse on a new session than in
    // cross-validation: that onset leads the movement by ~0.14 s of rest, whose posteriors follow the
    // session's posture, and the selected thresholds can fire there (see the README).
    assert!(offline.accuracy >= 0.6, "{offline:?}");
    // In hindsight, the same selection on the held-out movements: a cell of the model's grid,
    // scored as the report scores the model's own rule, under the record's confidence.
    let hindsight = offline.hindsight;
    assert_eq!(
        (hindsight.confidence, hindsight.max_decision_s),
        (0.95, None)
    );
    let mut chosen_here = model.clone();
    chosen_here.rule.ratio_threshold = hindsight.cell.ratio_threshold;
    chosen_here.rule.sum_threshold = hindsight.cell.sum_threshold;
    let rescored = segmented(&chosen_here, &test).unwrap();
    assert_eq!(rescored.accuracy, hindsight.cell.accuracy);
    assert_eq!(rescored.rule, hindsight.cell);
    assert_eq!(rescored.hindsight, hindsight);
    // A model chosen on a plateau is looked back on with the same plateau: its hindsight holds
    // the mean accuracy of the cells around the pair it takes, each scored as the model's own
    // rule is.
    let mut on_plateau = model.clone();
    on_plateau.training.as_mut().unwrap().plateau = 1;
    let looked_back = segmented(&on_plateau, &test).unwrap().hindsight;
    assert_eq!(looked_back.plateau, 1);
    let grid = Grid::of(model.rule.accumulation);
    let index = |values: &[f64], v: f64| values.iter().position(|&x| x == v).unwrap();
    let (r, s) = (
        index(&grid.ratios, looked_back.cell.ratio_threshold),
        index(&grid.sums, looked_back.cell.sum_threshold),
    );
    let mut around = Vec::new();
    for &ratio in &grid.ratios[r.saturating_sub(1)..(r + 2).min(grid.ratios.len())] {
        for &sum in &grid.sums[s.saturating_sub(1)..(s + 2).min(grid.sums.len())] {
            let mut neighbour = model.clone();
            (neighbour.rule.ratio_threshold, neighbour.rule.sum_threshold) = (ratio, sum);
            around.push(segmented(&neighbour, &test).unwrap().rule.accuracy);
        }
    }
    let mean = around.iter().sum::<f64>() / around.len() as f64;
    assert!(
        (looked_back.plateau_accuracy - mean).abs() < 1e-12,
        "{looked_back:?}: the {} cells around it average {mean}",
        around.len()
    );
    // The model's own rule is one of the grid's cells, scored as they are: without a budget the
    // selection reaches the confidence or is the most accurate of all, and when the model's rule
    // reaches it too the selection is no slower.
    let own = offline.rule;
    assert_eq!(own.accuracy, offline.accuracy);
    assert!(
        hindsight.cell.accuracy >= own.accuracy.min(hindsight.confidence),
        "{hindsight:?} against {own:?}"
    );
    assert_eq!(hindsight.met(), hindsight.cell.accuracy >= 0.95);
    if own.accuracy >= hindsight.confidence {
        assert!(hindsight.met() && hindsight.cell.time_s <= own.time_s);
    }
    let online = live(model, &test).unwrap();
    assert!(online.accuracy >= 0.9, "{online:?}");
    assert!(
        online.decisions >= 36 && online.outside_movements <= 2,
        "{online:?}"
    );
    assert!(online.hmm_agreement > 0.75, "{online:?}");
    assert!(online.wrong_transitions < 0.05, "{online:?}");
}

#[test]
fn too_few_movements_or_unknown_classes_are_refused_naming_them() {
    let few = sessions(4, 1, 2, 1);
    let subject = Subject::new("s1".into(), few, &SegmentationParams::default()).unwrap();
    let err = train(
        &subject,
        &TrainOptions::new(ReducerParams::new(ReducerKind::Fda)),
        &|| {},
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            EvalError::TooFewMovements {
                movements: 2,
                folds: 5,
                ..
            }
        ),
        "{err}"
    );
    assert!(
        err.to_string()
            .contains("movements; 5-fold cross-validation needs at least 5"),
        "{err}"
    );

    let four = Subject::new(
        "s1".into(),
        sessions(4, 2, 3, 2),
        &SegmentationParams::default(),
    )
    .unwrap();
    let mut options = TrainOptions::new(ReducerParams::new(ReducerKind::Fda));
    options.rule.folds = 3;
    let model = train(&four, &options, &|| {}).unwrap().model;
    let eight = [Subject::new(
        "s1".into(),
        sessions(8, 1, 1, 3),
        &SegmentationParams::default(),
    )
    .unwrap()];
    let err = segmented(&model, &eight).unwrap_err();
    assert!(
        matches!(&err, EvalError::ClassNotInModel { class, known } if class == "NE" && known.len() == 4),
        "{err}"
    );
}

#[test]
fn a_recording_with_an_impossible_frame_is_refused_naming_it() {
    let mut all = sessions(4, 1, 1, 3);
    all[0].frames[123][20] = f64::NAN;
    let error = Subject::new("s1".into(), all, &SegmentationParams::default()).unwrap_err();
    assert!(
        error
            .to_string()
            .starts_with("s1 session 0, frame 123: channel 20 is not finite"),
        "{error}"
    );
}

#[test]
fn a_session_whose_protocol_or_rate_contradicts_the_others_is_refused_before_segmentation() {
    let mut all = sessions(4, 2, 1, 6);
    all[1].trials[2].class = 7;
    let err = Subject::new("s1".into(), all, &SegmentationParams::default()).unwrap_err();
    assert!(
        matches!(
            &err,
            EvalError::Protocol {
                session: 1,
                source: reachcast_datasets::SessionError::TrialClass {
                    trial: 2,
                    class: 7,
                    classes: 4
                },
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("trials[2].class"), "{err}");
    let mut all = sessions(4, 2, 1, 6);
    all[1].sample_rate_hz = 50.0;
    let err = Subject::new("s1".into(), all, &SegmentationParams::default()).unwrap_err();
    assert!(
        matches!(&err, EvalError::MixedRates { session: 1, rate_hz, first_rate_hz, .. } if *rate_hz == 50.0 && *first_rate_hz == 100.0),
        "{err}"
    );
}

#[test]
fn a_chosen_intention_order_is_the_one_its_held_out_scores_prefer() {
    let subject = Subject::new(
        "s1".into(),
        sessions(4, 3, 3, 21),
        &SegmentationParams::default(),
    )
    .unwrap();
    let options = TrainOptions {
        intention_order: IntentionOrder::Chosen,
        ..TrainOptions::new(ReducerParams::new(ReducerKind::Fda))
    };
    let trained = train(&subject, &options, &|| {}).unwrap();
    let tried: Vec<usize> = trained.intention.iter().map(|(order, _)| *order).collect();
    assert_eq!(tried, ORDERS);
    for (order, score) in &trained.intention {
        assert!(
            score.held_out && score.recordings == 3,
            "{order}: {score:?}"
        );
        assert!(score.detected > 0.9, "{order}: {score:?}");
    }
    // Lower orders see the onset sooner: the delays fall with the order.
    let delays: Vec<f64> = trained
        .intention
        .iter()
        .map(|(_, s)| s.onset_delay_ms.unwrap())
        .collect();
    assert!(delays[0] > delays[1] && delays[1] > delays[2], "{delays:?}");
    assert_eq!(
        trained.model.intention.order,
        choose_order(&trained.intention)
    );
    // Protocol recordings of 4 classes get the choice too, of 8 the paper's order unless asked.
    let by_recordings = TrainOptions {
        intention_order: IntentionOrder::ByRecordings,
        ..options
    };
    let four = train(&subject, &by_recordings, &|| {}).unwrap();
    assert_eq!(four.intention.len(), ORDERS.len());
    let eight = Subject::new(
        "s2".into(),
        sessions(8, 3, 2, 22),
        &SegmentationParams::default(),
    )
    .unwrap();
    let paper = train(&eight, &by_recordings, &|| {}).unwrap();
    assert!(paper.intention.is_empty());
    assert_eq!(paper.model.intention.order, 4);
}
