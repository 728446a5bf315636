//! Where the frames of a session come from.

use std::path::{Path, PathBuf};

use reachcast_datasets::format::{FormatError, read_session};
use reachcast_datasets::rosbag::{BagTopics, DEFAULT_TOPICS, ImuUnits};
use reachcast_datasets::simulate::{SimParams, SimulateError, simulate_subject};
use reachcast_datasets::{Dataset, OpenError, Session, open, open_with};

/// The most sessions a simulated subject is simulated for: enough for any protocol, few enough
/// that an index typed by mistake does not simulate for hours.
pub const MAX_SIM_SESSIONS: usize = 100;

/// A session to publish.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameSource {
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
    /// A rosbag2 MCAP file, or one of a folder of them (0-based, in file-name order), read from
    /// these topics.
    Rosbag(PathBuf, usize, BagTopics),
}

/// How rosbag2 recordings are read, as the options of every command that reads them: which topics
/// are which armband's, and the units of the IMU.
#[derive(Debug, Clone, clap::Args)]
pub struct BagArgs {
    /// rosbag2 recordings: the upper arm's and the forearm's IMU topics, then their EMG topics.
    #[arg(
        long,
        value_name = "UPPER_IMU,FOREARM_IMU,UPPER_EMG,FOREARM_EMG",
        default_value = DEFAULT_TOPICS
    )]
    bag_topics: BagTopics,
    /// rosbag2 recordings: the units of the IMU messages, `myo` (deg/s and g, what the `ros_myo`
    /// driver publishes) or `si` (rad/s and m/s², the `sensor_msgs` convention).
    #[arg(long, default_value = "myo")]
    imu_units: ImuUnits,
}

impl BagArgs {
    /// The topics and units to read rosbags with.
    pub fn topics(&self) -> BagTopics {
        BagTopics {
            imu_units: self.imu_units,
            ..self.bag_topics.clone()
        }
    }
}

/// Why a source gave no session.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The simulator refused its parameters.
    #[error(transparent)]
    Sim(#[from] SimulateError),
    /// The session file is not readable.
    #[error(transparent)]
    Replay(#[from] FormatError),
    /// The recordings folder is not readable.
    #[error(transparent)]
    Folder(#[from] OpenError),
    /// A simulated subject has no such session.
    #[error(
        "simulated session index {0}: a simulated subject has at most {MAX_SIM_SESSIONS} sessions"
    )]
    NoSuchSession(usize),
    /// The folder has fewer recordings.
    #[error("{folder}: recording index {index}, there are {count} (indices are 0-based)")]
    NoSuchTask {
        /// The folder.
        folder: String,
        /// The index asked for.
        index: usize,
        /// Tasks it has.
        count: usize,
    },
}

impl FrameSource {
    /// Loads the session.
    pub fn load(&self) -> Result<Session, SourceError> {
        match self {
            FrameSource::Sim {
                seed,
                classes,
                repetitions,
                session,
            } => {
                if *session >= MAX_SIM_SESSIONS {
                    return Err(SourceError::NoSuchSession(*session));
                }
                let params = SimParams {
                    classes: *classes,
                    sessions: session + 1,
                    repetitions: *repetitions,
                    seed: *seed,
                };
                let mut sessions = simulate_subject(0, &params)?;
                Ok(sessions.swap_remove(*session))
            }
            FrameSource::Replay(path) => Ok(read_session(path)?),
            FrameSource::MyoCsv(dir, task) => nth(open(dir)?, dir, *task),
            FrameSource::Rosbag(path, index, topics) => nth(open_with(path, topics)?, path, *index),
        }
    }
}

/// The session `index` of a folder's `dataset`.
fn nth(dataset: Dataset, folder: &Path, index: usize) -> Result<Session, SourceError> {
    let count = dataset.sessions.len();
    dataset
        .sessions
        .into_iter()
        .nth(index)
        .ok_or_else(|| SourceError::NoSuchTask {
            folder: folder.display().to_string(),
            index,
            count,
        })
}
