//! Opening a folder of recordings, whatever produced it.

use std::path::Path;

use crate::format::{FormatError, SESSION_EXTENSION, read_session};
use crate::myo::one_class_session;
use crate::myo::{MyoError, find_tasks, load_task, task_class_name};
use crate::rosbag::export::read_export;
use crate::rosbag::{
    BagTopics, MCAP_EXTENSION, RosbagError, bag_classes, bag_frames, find_bags, is_bag, read_bag,
};
use crate::session::Session;

/// What a folder held: the format its recordings were read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordingFormat {
    /// Session files (`*.session.csv`): the simulator's output or converted recordings.
    Sessions,
    /// The real two-Myo CSV layout (`task_{k}-{RU,RL}_myo-{imu,emg}.csv`).
    MyoCsv,
    /// rosbag2 MCAP files (`*.mcap`) of two Myo armbands, one direction per file.
    Rosbag,
}

impl RecordingFormat {
    /// Its name, as an exported session's metadata records it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sessions => "sessions",
            Self::MyoCsv => "myo-csv",
            Self::Rosbag => "rosbag",
        }
    }
}

impl std::str::FromStr for RecordingFormat {
    type Err = String;

    /// A [`name`](RecordingFormat::name).
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        [Self::Sessions, Self::MyoCsv, Self::Rosbag]
            .into_iter()
            .find(|f| f.name() == text)
            .ok_or_else(|| format!("'{text}' is not a recording format"))
    }
}

/// Sessions read from one folder.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// What the folder held.
    pub format: RecordingFormat,
    /// The sessions, in file-name order (tasks in task order).
    pub sessions: Vec<Session>,
}

/// Why a folder could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The folder could not be listed.
    #[error("{path}: {source}")]
    Io {
        /// The folder.
        path: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// A session file is malformed.
    #[error(transparent)]
    Session(#[from] FormatError),
    /// A Myo recording is malformed.
    #[error(transparent)]
    Myo(#[from] MyoError),
    /// A rosbag is malformed.
    #[error(transparent)]
    Rosbag(#[from] RosbagError),
    /// A folder of rosbags some of which reachcast exported and some not, or exports of sessions
    /// read from different formats: their sessions would not be segmented alike.
    #[error(
        "{path}: its .mcap files mix {first} and {second}; put sessions that came from one format in a folder of their own"
    )]
    MixedBags {
        /// The folder.
        path: String,
        /// What the first file is.
        first: String,
        /// What a later one is.
        second: String,
    },
    /// Nothing recognisable.
    #[error(
        "{path}: no recordings found; expected session files (*{SESSION_EXTENSION}, e.g. from `reachcast simulate`), two-Myo CSV files (task_1-RU_myo-imu.csv, …) or rosbag2 files (*{MCAP_EXTENSION})"
    )]
    Empty {
        /// The folder.
        path: String,
    },
}

/// Opens a folder with the `ros_myo` driver's topic names for rosbags: see [`open_with`].
pub fn open(path: impl AsRef<Path>) -> Result<Dataset, OpenError> {
    open_with(path, &BagTopics::default())
}

/// Opens a folder: session files if there are any, else the two-Myo CSV layout, else rosbag2
/// files read from `topics`. A single `.mcap` file opens as a folder holding just it.
pub fn open_with(path: impl AsRef<Path>, topics: &BagTopics) -> Result<Dataset, OpenError> {
    let dir = path.as_ref();
    let name = dir.display().to_string();
    if is_bag(dir) {
        return open_bags(&[dir.to_path_buf()], dir.parent(), topics);
    }
    let entries = std::fs::read_dir(dir).map_err(|source| OpenError::Io {
        path: name.clone(),
        source,
    })?;
    let mut files: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_str().is_some_and(|s| s.ends_with(SESSION_EXTENSION)))
        .collect();
    files.sort();
    if !files.is_empty() {
        let sessions = files
            .iter()
            .map(read_session)
            .collect::<Result<Vec<_>, _>>()?;
        return Ok(Dataset {
            format: RecordingFormat::Sessions,
            sessions,
        });
    }
    let tasks = find_tasks(dir)?;
    if tasks.is_empty() {
        let bags = find_bags(dir)?;
        if bags.is_empty() {
            return Err(OpenError::Empty { path: name });
        }
        return open_bags(&bags, Some(dir), topics);
    }
    let classes: Vec<String> = tasks.iter().map(|t| task_class_name(t.task)).collect();
    let subject = subject_of(Some(dir));
    let sessions = tasks
        .iter()
        .enumerate()
        .map(|(class, task)| load_task(task, &subject, classes.clone(), class))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Dataset {
        format: RecordingFormat::MyoCsv,
        sessions,
    })
}

/// The subject of a folder's recordings: the folder's name.
fn subject_of(dir: Option<&Path>) -> String {
    dir.and_then(Path::file_name)
        .map_or_else(|| "myo".into(), |n| n.to_string_lossy().into_owned())
}

/// Sessions of rosbags: recordings numbered in file-name order, all of the subject named after
/// `dir`; or sessions reachcast exported, each as it was, in the format it was read from.
fn open_bags(
    bags: &[std::path::PathBuf],
    dir: Option<&Path>,
    topics: &BagTopics,
) -> Result<Dataset, OpenError> {
    // Each file read once: an export into its session, a recording into its frames.
    let mut files = Vec::with_capacity(bags.len());
    for bag in bags {
        let (bytes, name) = (read_bag(bag)?, bag.display().to_string());
        files.push(match read_export(&bytes, &name)? {
            Some(export) => Bag::Export(export),
            None => Bag::Recording(bag_frames(&bytes, &name, topics)),
        });
    }
    let what = |bag: &Bag| match bag {
        Bag::Export((_, format)) => format!("sessions exported from {}", format.name()),
        Bag::Recording(_) => "rosbag recordings".to_owned(),
    };
    if let Some(second) = files.iter().find(|f| what(f) != what(&files[0])) {
        return Err(OpenError::MixedBags {
            path: dir.map_or_else(String::new, |d| d.display().to_string()),
            first: what(&files[0]),
            second: what(second),
        });
    }
    if let Some(Bag::Export((_, format))) = files.first() {
        let format = *format;
        let sessions = files
            .into_iter()
            .filter_map(|f| match f {
                Bag::Export((session, _)) => Some(session),
                Bag::Recording(_) => None,
            })
            .collect();
        return Ok(Dataset { format, sessions });
    }
    let (classes, class_of) = bag_classes(bags)?;
    let subject = subject_of(dir);
    let sessions = files
        .into_iter()
        .zip(class_of)
        .enumerate()
        .filter_map(|(i, (file, class))| match file {
            Bag::Recording(frames) => Some(frames.map(|frames| {
                one_class_session(&subject, i as u32, classes.clone(), class, frames)
            })),
            Bag::Export(_) => None,
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Dataset {
        format: RecordingFormat::Rosbag,
        sessions,
    })
}

/// One rosbag of a folder, read.
enum Bag {
    /// A session reachcast exported, and the format it came from.
    Export((Session, RecordingFormat)),
    /// A recording's frames, or why it has none (reported after the file names' classes).
    Recording(Result<Vec<reachcast_motion::Frame>, RosbagError>),
}
