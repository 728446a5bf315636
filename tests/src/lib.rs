//! Shared set-up of reachcast's tests: a simulated subject, a model trained on its first sessions
//! and a held-out session to run through the stages; the shared real recordings; the process
//! binaries; a resting FSM step.

use std::path::{Path, PathBuf};

use reachcast_datasets::Session;
use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_evaluation::fit::{TrainingParams, fit_on_sessions};
use reachcast_motion::decision::DecisionStep;
use reachcast_motion::fsm::{FsmState, FsmStep};
use reachcast_motion::model::Model;
use reachcast_motion::reduce::{ReducerKind, ReducerParams};

/// A model trained on all but the last session of simulated subject 0, and that last session.
pub fn trained_on_simulation(classes: usize, reducer: ReducerKind, seed: u64) -> (Model, Session) {
    let params = SimParams {
        classes,
        sessions: 4,
        repetitions: 4,
        seed,
    };
    let mut sessions = simulate_subject(0, &params).expect("4 or 8 classes");
    let held_out = sessions.pop().expect("4 sessions");
    let training = TrainingParams::demo(ReducerParams::new(reducer));
    let model = fit_on_sessions(&sessions, &training).expect("simulated data trains");
    (model, held_out)
}

/// A sensor's simulated session, as its arguments: subject 0 of seed 3, 4 classes, one repetition
/// (2275 frames, 23 s at 100 Hz), the session's targets unseen by [`saved_model`]`(_, 4, 3)`.
pub const SIM_SESSION: [&str; 8] = [
    "--source",
    "sim",
    "--seed",
    "3",
    "--classes",
    "4",
    "--repetitions",
    "1",
];

/// The FDA model of [`trained_on_simulation`] saved as `dir/model.json` (the folder made if need
/// be), for tests that start processes: its path.
pub fn saved_model(dir: &Path, classes: usize, seed: u64) -> PathBuf {
    let (model, _) = trained_on_simulation(classes, ReducerKind::Fda, seed);
    std::fs::create_dir_all(dir).expect("the model's folder");
    let path = dir.join("model.json");
    model.save(&path).expect("the model is written");
    path
}

/// The shared real dataset `name` (`shared/data/<name>` beside the repository), or `None` with a
/// message that the test needing it is skipped: the recordings are read from there, never copied.
pub fn shared_data(name: &str) -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data")
        .join(name);
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipped: {} is not there", dir.display());
        None
    }
}

/// An FSM step at Home with nothing happening: no transition, no action, no evidence — what the
/// heartbeat of a resting subject carries.
pub fn resting_step() -> DecisionStep {
    DecisionStep {
        fsm: FsmStep {
            from: FsmState::Home,
            to: FsmState::Home,
            action: None,
        },
        samples: 0,
        prediction: 0,
        ratio: 0.0,
    }
}

/// The folder of the workspace's process binaries (`sensor`, `predictor`, `fsm`, `robot-driver`,
/// `supervisor`) for tests that start real processes, brought up to date once per test binary:
/// `cargo test` builds a package's binaries only for that package's own tests, so another
/// package's could be missing or older than the code under test. Built as `cargo test
/// --workspace` builds them — the test profile, every package's bins and tests, so the same
/// features — which then finds them fresh and builds nothing; a build of only the process
/// packages would resolve other features and rebuild the libraries under them, minutes on two
/// cores.
pub fn process_binaries() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            let exe = std::env::current_exe().expect("the test knows its path");
            let mut dir = exe.parent().expect("in a folder").to_path_buf();
            if dir.ends_with("deps") {
                dir.pop();
            }
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let status = std::process::Command::new(cargo)
                .args([
                    "build",
                    "--profile",
                    "test",
                    "--workspace",
                    "--bins",
                    "--tests",
                ])
                .status()
                .expect("cargo runs");
            assert!(status.success(), "building the process binaries failed");
            dir
        })
        .clone()
}
