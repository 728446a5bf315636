//! The online chain in one process on a held-out simulated session.

use reachcast_motion::Frame;
use reachcast_motion::features::FrameError;
use reachcast_motion::fsm::{Action, FsmMode, FsmState};
use reachcast_motion::model::{IntentionDetector, MODEL_VERSION, Model, ModelError};
use reachcast_motion::online::{OnlineChain, PredictionStage, Stamp};
use reachcast_motion::reduce::ReducerKind;
use reachcast_tests::trained_on_simulation;

fn at(seq: usize) -> Stamp {
    Stamp {
        stream: 1,
        seq: seq as u64,
    }
}

/// Every command with the frame it was sent at.
fn commands(model: &Model, frames: &[Frame]) -> Vec<(usize, Action, FsmState)> {
    let mut chain = OnlineChain::new(model);
    frames
        .iter()
        .enumerate()
        .filter_map(|(i, f)| {
            let step = chain
                .step(at(i), f)
                .expect("simulated frames are valid")
                .decision;
            step.fsm.action.map(|a| (i, a, step.fsm.from))
        })
        .collect()
}

#[test]
fn held_out_trials_get_the_right_command_early() {
    for (classes, reducer) in [
        (4, ReducerKind::Fda),
        (8, ReducerKind::Fda),
        (4, ReducerKind::Pca),
    ] {
        let (model, session) = trained_on_simulation(classes, reducer, 11);
        let sent = commands(&model, &session.frames);
        let mut correct = 0;
        let mut delays_ms = Vec::new();
        for trial in &session.trials {
            let forward = trial.forward.clone().expect("simulated trials are timed");
            // The command for a trial goes out during its forward movement.
            let command = sent
                .iter()
                .find(|(i, a, _)| forward.contains(i) && matches!(a, Action::GoTo { .. }));
            if let Some((i, Action::GoTo { target }, _)) = command {
                correct += usize::from(*target == trial.class);
                delays_ms.push((*i - forward.start) as f64 * 10.0);
            }
        }
        let accuracy = correct as f64 / session.trials.len() as f64;
        let mean_delay = delays_ms.iter().sum::<f64>() / delays_ms.len() as f64;
        let name = format!("{classes} classes, {reducer:?}");
        assert!(accuracy >= 0.8, "{name}: accuracy {accuracy}");
        assert!(
            mean_delay < 400.0,
            "{name}: mean decision time {mean_delay} ms"
        );
        // Every go-to leaves evidence accumulation and every go-home leaves On Target.
        for (_, action, from) in &sent {
            let expected = match action {
                Action::GoTo { .. } => [FsmState::EvidenceAccumulation, FsmState::Home],
                Action::GoHome => [FsmState::OnTarget, FsmState::OnTarget],
            };
            assert!(expected.contains(from), "{name}: {action:?} from {from:?}");
        }
        let go_home = sent.iter().filter(|(_, a, _)| *a == Action::GoHome).count();
        assert!(
            go_home + 2 >= session.trials.len(),
            "{name}: {go_home} go-home commands"
        );
    }
}

#[test]
fn model_file_round_trip_gives_identical_predictions() {
    let (model, session) = trained_on_simulation(4, ReducerKind::PcaNmf, 3);
    let dir = std::env::temp_dir().join(format!("reachcast-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.json");
    model.save(&path).unwrap();
    let loaded = Model::load(&path).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(
        loaded == model,
        "the loaded model differs from the saved one"
    );
    let (mut a, mut b) = (OnlineChain::new(&model), OnlineChain::new(&loaded));
    for (i, frame) in session.frames[..2000].iter().enumerate() {
        assert_eq!(a.step(at(i), frame).unwrap(), b.step(at(i), frame).unwrap());
    }
}

#[test]
fn a_model_that_does_not_fit_fails_with_what_is_wrong() {
    let (model, _) = trained_on_simulation(4, ReducerKind::Fda, 5);
    let json: serde_json::Value = serde_json::from_str(&model.to_json()).unwrap();
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = json.clone();
        f(&mut v);
        Model::from_json(&v.to_string())
    };
    // A version this build does not write is refused; the one before it still reads, with the
    // paper's detector and FSM for the fields it lacks.
    let next = u64::from(MODEL_VERSION) + 1;
    assert!(matches!(
        edit(&|v| v["version"] = next.into()),
        Err(ModelError::Version { found }) if found == next
    ));
    let first = edit(&|v| {
        v["version"] = 1.into();
        v["intention"].as_object_mut().unwrap().remove("detector");
        v["fsm"].as_object_mut().unwrap().remove("mode");
    })
    .unwrap();
    assert_eq!(
        (first.intention.detector, first.fsm.mode),
        (IntentionDetector::Hmm, FsmMode::OutAndBack)
    );
    assert!(matches!(
        edit(&|v| v["format"] = "other".into()),
        Err(ModelError::WrongFormat { .. })
    ));
    let err = edit(&|v| v["channels"] = 27.into()).unwrap_err();
    assert!(err.to_string().contains("27 channels"), "{err}");
    let err = edit(&|v| v["classes"].as_array_mut().unwrap().push("X".into())).unwrap_err();
    assert!(
        err.to_string().contains("5 class names but 4 class GMMs"),
        "{err}"
    );
    let err = edit(&|v| v["rule"]["ratio_threshold"] = 1.5.into()).unwrap_err();
    assert!(err.to_string().contains("ratio threshold"), "{err}");
    let err = edit(&|v| v["fsm"]["x"] = 0.into()).unwrap_err();
    assert!(err.to_string().contains("X = 0"), "{err}");
    assert!(matches!(
        Model::from_json("{ not json"),
        Err(ModelError::Parse(_))
    ));
    assert!(matches!(
        Model::load("/nonexistent/model.json"),
        Err(ModelError::Io { .. })
    ));
}

#[test]
fn a_bad_frame_is_skipped_by_the_predictor_and_sends_the_fsm_home() {
    let (model, session) = trained_on_simulation(4, ReducerKind::Fda, 7);
    // The predictor that never saw the bad frames: a stream of the others, numbered without gaps.
    let mut clean = PredictionStage::new(&model);
    let mut clean_seq = 0;
    let mut sut = OnlineChain::new(&model);
    let (mut bad, mut last_bad) = (Vec::new(), 0);
    for (i, frame) in session.frames.iter().enumerate() {
        // Corrupt a frame in the middle of each of the first trials (the FSM away from Home).
        let busy = sut.state();
        if busy != FsmState::Home && i > last_bad + 300 && bad.len() < 6 {
            let mut corrupt = *frame;
            let expected = if bad.len() % 2 == 0 {
                corrupt[3] = f64::NAN;
                FrameError::NotFinite { channel: 3 }
            } else {
                corrupt[9] = 500.0;
                FrameError::OutOfRange {
                    channel: 9,
                    value: 500.0,
                }
            };
            assert_eq!(sut.step(at(i), &corrupt), Err(expected));
            assert_eq!(sut.state(), busy, "a rejected frame changes no state");
            (last_bad, bad) = (i, [bad, vec![i]].concat());
            continue;
        }
        let step = sut.step(at(i), frame).unwrap();
        // The predictor carries on as if the bad frame had not arrived...
        assert_eq!(step.prediction, clean.step(at(clean_seq), frame).unwrap());
        clean_seq += 1;
        // ...while the decision stage starts again from Home, with no evidence, at the gap.
        if bad.last().is_some_and(|&b| b + 1 == i) {
            assert_eq!(step.decision.fsm.from, FsmState::Home, "frame {i}");
            assert!(step.decision.samples <= 1, "frame {i}");
        }
    }
    assert_eq!(bad.len(), 6, "bad frames at {bad:?}");
}
