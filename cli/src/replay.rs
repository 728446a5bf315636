//! Replaying sessions through the four processes, and turning what they said into the live record
//! and the run's faults.

use std::net::IpAddr;
use std::path::Path;
use std::time::Duration;

use clap::Args;
use reachcast_datasets::Session;
use reachcast_datasets::format::write_session;
use reachcast_evaluation::test::LiveRecord;
use reachcast_shared_types::isolation::Isolation;
use reachcast_subscribers::pipeline::{
    Faults, Observation, PipelineError, Seen, Sent, Until, run, session_launch,
};

/// One session through the processes.
#[derive(Debug)]
pub struct Replayed {
    /// What the processes published.
    pub observed: Observation,
    /// What went wrong on the way.
    pub faults: Faults,
}

/// A process that is not restarted (the sensor) died mid-session: the session cannot be scored.
#[derive(Debug, thiserror::Error)]
#[error(
    "{subject} session {session}: {name} died ({status}) before the session ended; frames 0..{sent} of {frames} were sent"
)]
pub struct DiedMidSession {
    subject: String,
    session: u32,
    name: String,
    status: String,
    sent: u64,
    frames: usize,
}

/// A UR controller for the robot-driver to drive, instead of the stand-in: its address, and a
/// file with the cell's `[robot]` table.
#[derive(Debug, Clone, Copy)]
pub struct DriveUr<'a> {
    /// The controller's address.
    pub host: IpAddr,
    /// The cell's file.
    pub cell: &'a Path,
}

/// Writes `session` into `dir` and replays it through the processes of the pipeline's launch with
/// `model`, driving the stand-in or the UR of `ur`.
pub fn replay(
    session: &Session,
    model: &Path,
    dir: &Path,
    paced: bool,
    ur: Option<DriveUr<'_>>,
    seen: impl FnMut(Seen<'_>),
) -> Result<Replayed, Box<dyn std::error::Error>> {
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
    let mut config = session_launch(model, source, !paced, &Isolation::private("replay"))?;
    if let Some(ur) = ur {
        config.drive_ur(ur.host, ur.cell)?;
    }
    // Paced, a session takes its own duration; as fast as possible, a few seconds.
    let timeout =
        Duration::from_secs_f64(session.duration_s() * if paced { 1.5 } else { 0.5 } + 60.0);
    match run(&config, Until::Finished { timeout }, seen) {
        Ok(observed) => {
            let faults = Faults::of(&observed, Sent::Session(session.frames.len() as u64));
            Ok(Replayed { observed, faults })
        }
        Err(PipelineError::Died {
            name,
            status,
            frames_seen,
        }) => Err(DiedMidSession {
            subject: session.subject.clone(),
            session: session.session,
            name,
            status,
            sent: frames_seen,
            frames: session.frames.len(),
        }
        .into()),
        Err(e) => Err(e.into()),
    }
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

/// Whether a run that was not clean is scored, or fails.
#[derive(Debug, Args)]
pub struct FaultArgs {
    /// Score a run during which a process restarted or frames were lost, and exit 0 (its faults
    /// are reported, with `clean: false`); without it such a run exits non-zero. The death of the
    /// sensor always ends the run with an error: the rest of the session was never sent.
    #[arg(long)]
    tolerate_faults: bool,
}

/// A run that was not clean, and not tolerated.
#[derive(Debug, thiserror::Error)]
#[error("the run was not clean — {faults}; pass --tolerate-faults to score it anyway")]
pub struct NotClean {
    faults: Faults,
}

impl FaultArgs {
    /// Refuses `faults` unless they are clean or tolerated.
    pub fn check(&self, faults: &Faults) -> Result<(), NotClean> {
        if faults.clean || self.tolerate_faults {
            Ok(())
        } else {
            Err(NotClean {
                faults: faults.clone(),
            })
        }
    }
}
