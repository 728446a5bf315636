//! Record → train → run on the simulator: a subject who follows the recorder's cues is recorded,
//! a model trained on those recordings, and another recording of theirs replayed through the four
//! processes with it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn reachcast(args: &[&str]) -> Output {
    let run = Command::new(env!("CARGO_BIN_EXE_reachcast"))
        .args(args)
        .output()
        .expect("the binary runs");
    assert!(
        run.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    run
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reachcast-record-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// One session of the simulated subject of seed 1, 4 targets × 5, at 40 times real time.
fn record(dir: &Path, order_seed: &str) -> String {
    let run = reachcast(&[
        "record",
        "--classes",
        "4",
        "--repetitions",
        "5",
        "--speed",
        "40",
        "--order-seed",
        order_seed,
        "--quiet",
        "--out",
        dir.to_str().unwrap(),
    ]);
    String::from_utf8(run.stdout).unwrap()
}

#[test]
fn a_subject_recorded_following_cues_trains_a_model_that_commands_their_next_recording() {
    // record starts the sensor from the folder of the `reachcast` binary.
    reachcast_tests::process_binaries();
    let dir = scratch("loop");
    for seed in ["1", "2", "3"] {
        let said = record(&dir, seed);
        assert!(said.contains("20 trials"), "{said}");
    }
    let dataset = reachcast_datasets::open(&dir).unwrap();
    let names: Vec<(String, u32)> = dataset
        .sessions
        .iter()
        .map(|s| (s.subject.clone(), s.session))
        .collect();
    assert_eq!(
        names,
        [("me".into(), 0), ("me".into(), 1), ("me".into(), 2)]
    );
    for session in &dataset.sessions {
        assert_eq!(session.trials.len(), 20);
        let mut per_class = [0; 4];
        for trial in &session.trials {
            let cued = trial
                .cued
                .clone()
                .expect("a recorded trial has its cue window");
            assert_eq!(cued.len(), 300, "3 s from the go to the call back home");
            per_class[trial.class] += 1;
        }
        assert_eq!(per_class, [5; 4]);
    }

    let data = dir.to_str().unwrap();
    let model = dir.join("me.model.json");
    let model = model.to_str().unwrap();
    reachcast(&["train", "--data", data, "--sessions", "0,1", "--out", model]);
    let live = reachcast(&[
        "replay-eval",
        "--model",
        model,
        "--data",
        data,
        "--sessions",
        "2",
        "--json",
    ]);
    let live: serde_json::Value = serde_json::from_slice(&live.stdout).unwrap();
    let report = &live["live"];
    let decisions = report["decisions"].as_u64().unwrap();
    let missed = report["missed_movements"].as_u64().unwrap();
    let accuracy = report["accuracy"].as_f64().unwrap();
    assert!(
        decisions >= 18 && missed <= 2,
        "a command for nearly every one of the 20 movements: {report}"
    );
    assert!(accuracy >= 0.9, "{report}");
    assert!(live["faults"]["clean"].as_bool().unwrap(), "{live}");
    std::fs::remove_dir_all(&dir).unwrap();
}
