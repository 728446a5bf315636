//! Replaying sessions through the four processes, and turning what they said into the live record.

use std::path::Path;
use std::time::Duration;

use reachcast_datasets::Session;
use reachcast_datasets::format::write_session;
use reachcast_evaluation::test::LiveRecord;
use reachcast_shared_types::isolation::Isolation;
use reachcast_subscribers::pipeline::{Observation, Seen, run, session_launch};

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
    let source = vec![
        "--source".to_string(),
        "replay".into(),
        "--path".into(),
        file.display().to_string(),
    ];
    let config = session_launch(model, source, !paced, &Isolation::private("replay"))?;
    // Paced, a session takes its own duration; as fast as possible, a few seconds.
    let timeout =
        Duration::from_secs_f64(session.duration_s() * if paced { 1.5 } else { 0.5 } + 60.0);
    Ok(run(&config, timeout, seen)?)
}

/// The live record of a replay: what the pipeline's messages say, frame by frame, read through the
/// seam (a message that does not decode counts as not received).
pub fn record(observation: &Observation, frames: usize) -> LiveRecord {
    LiveRecord::from_steps(
        frames,
        observation.decoded_predictions(),
        observation.decoded_steps(),
    )
}
