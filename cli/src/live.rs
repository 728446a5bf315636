//! Running sessions through the four processes and turning what they said into the live record.

use std::path::{Path, PathBuf};
use std::time::Duration;

use reachcast_datasets::Session;
use reachcast_datasets::format::write_session;
use reachcast_evaluation::test::LiveRecord;
use reachcast_motion::decision::DecisionStep;
use reachcast_motion::predictor::FramePrediction;
use reachcast_shared_types::transport::Isolation;
use reachcast_subscribers::launch::LaunchConfig;
use reachcast_subscribers::pipeline::{Observation, Seen, run, session_launch};

/// A process binary the launch needs is not built.
#[derive(Debug, thiserror::Error)]
#[error(
    "{} has no `{name}` binary; build the processes first: cargo build --release --workspace (or ./launch.sh)",
    dir.display()
)]
pub struct MissingBinary {
    /// Where it was looked for.
    pub dir: PathBuf,
    /// The program.
    pub name: String,
}

/// Checks that every program of `config` is built, so a missing one is one clear error rather
/// than a restart loop.
pub fn check_binaries(config: &LaunchConfig) -> Result<(), MissingBinary> {
    for process in &config.process {
        let program = config.program(process);
        if !program.is_file() {
            return Err(MissingBinary {
                dir: program.parent().map_or_else(PathBuf::new, Path::to_path_buf),
                name: process.name.clone(),
            });
        }
    }
    Ok(())
}

/// Writes `session` into `dir` and replays it through the processes of the pipeline's launch with
/// `model`.
pub fn replay(
    session: &Session,
    model: &Path,
    dir: &Path,
    paced: bool,
    seen: impl FnMut(Seen<'_>),
) -> Result<Observation, Box<dyn std::error::Error>> {
    std::fs::create_dir_all(dir)?;
    let file = dir.join(format!(
        "{}-session{}.session.csv",
        session.subject, session.session
    ));
    write_session(session, &file)?;
    let mut sensor = vec![
        "--source".to_string(),
        "replay".into(),
        "--path".into(),
        file.display().to_string(),
    ];
    if !paced {
        sensor.push("--as-fast-as-possible".into());
    }
    let config = session_launch(model, sensor, &Isolation::private("replay"))?;
    check_binaries(&config)?;
    // Paced, a session takes its own duration; as fast as possible, a few seconds.
    let timeout =
        Duration::from_secs_f64(session.duration_s() * if paced { 1.5 } else { 0.5 } + 60.0);
    Ok(run(&config, timeout, seen)?)
}

/// The live record of a replay: what the pipeline's messages say, frame by frame, read through the
/// seam (a message that does not decode counts as not received).
pub fn record(observation: &Observation, frames: usize) -> LiveRecord {
    let mut record = LiveRecord::new(frames);
    for p in &observation.predictions {
        if let Ok(prediction) = FramePrediction::try_from(p) {
            record.record_prediction(p.seq as usize, &prediction);
        }
    }
    for s in &observation.statuses {
        if let Ok(step) = DecisionStep::try_from(s) {
            record.record_decision(s.seq as usize, &step);
        }
    }
    record
}
