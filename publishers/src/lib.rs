//! The sensor process of reachcast: where frames come from, and how they are paced.
//!
//! A [`Source`] yields the frames of one session; the `sensor` binary publishes them as
//! `SensorFrame`s either at the session's rate (absolute deadlines, so the rate does not drift) or,
//! for evaluation, as fast as the chain takes them: lock-step, the next frame goes out once the FSM's
//! status for the previous one has come back, so no frame is ever overwritten unread.

use std::path::PathBuf;

use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_datasets::{Session, format::read_session, open};
use reachcast_motion::Frame;

/// Where the frames come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A simulated session: subject 0 of `seed`, its session `session`.
    Sim {
        /// Population seed.
        seed: u64,
        /// 4 or 8.
        classes: usize,
        /// Repetitions of each direction.
        repetitions: usize,
        /// Which session of the subject.
        session: usize,
    },
    /// A session file.
    Replay(PathBuf),
    /// One task of a two-Myo recording folder (0-based, in task order).
    MyoCsv(PathBuf, usize),
}

impl Source {
    /// Loads the session.
    pub fn load(&self) -> Result<Session, String> {
        match self {
            Source::Sim {
                seed,
                classes,
                repetitions,
                session,
            } => {
                let params = SimParams {
                    classes: *classes,
                    sessions: session + 1,
                    repetitions: *repetitions,
                    seed: *seed,
                };
                let mut sessions = simulate_subject(0, &params).map_err(|e| e.to_string())?;
                Ok(sessions.swap_remove(*session))
            }
            Source::Replay(path) => read_session(path).map_err(|e| e.to_string()),
            Source::MyoCsv(dir, task) => {
                let dataset = open(dir).map_err(|e| e.to_string())?;
                let count = dataset.sessions.len();
                dataset.sessions.into_iter().nth(*task).ok_or_else(|| {
                    format!(
                        "{}: task index {task}, the folder has {count}",
                        dir.display()
                    )
                })
            }
        }
    }
}

/// The frames of a session, with the period between them.
pub fn frames_of(session: &Session) -> (&[Frame], std::time::Duration) {
    (
        &session.frames,
        std::time::Duration::from_secs_f64(1.0 / session.sample_rate_hz),
    )
}
