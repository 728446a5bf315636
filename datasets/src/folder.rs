//! Opening a folder of recordings, whatever produced it.

use std::path::Path;

use crate::format::{FormatError, SESSION_EXTENSION, read_session};
use crate::myo::{MyoError, find_tasks, load_task, task_class_name};
use crate::rosbag::export::read_export;
use crate::rosbag::{
    BagTopics, MCAP_EXTENSION, RosbagError, bag_classes, find_bags, is_bag, load_bag, read_bag,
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
    // Each file read once to tell an export (read whole now) from a recording (loaded below, one
    // file in memory at a time).
    let mut exports = Vec::with_capacity(bags.len());
    for bag in bags {
        exports.push(read_export(&read_bag(bag)?, &bag.display().to_string())?);
    }
    let what = |export: &Option<(Session, RecordingFormat)>| match export {
        Some((_, format)) => format!("sessions exported from {}", format.name()),
        None => "rosbag recordings".to_owned(),
    };
    if let Some(second) = exports.iter().find(|e| what(e) != what(&exports[0])) {
        return Err(OpenError::MixedBags {
            path: dir.map_or_else(String::new, |d| d.display().to_string()),
            first: what(&exports[0]),
            second: what(second),
        });
    }
    if let Some(Some((_, format))) = exports.first() {
        let format = *format;
        let sessions = exports.into_iter().flatten().map(|(s, _)| s).collect();
        return Ok(Dataset { format, sessions });
    }
    let (classes, class_of) = bag_classes(bags)?;
    let subject = subject_of(dir);
    let sessions = bags
        .iter()
        .zip(class_of)
        .enumerate()
        .map(|(i, (bag, class))| {
            let name = bag.display().to_string();
            let bytes = read_bag(bag)?;
            load_bag(
                &bytes,
                &name,
                topics,
                &subject,
                i as u32,
                classes.clone(),
                class,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Dataset {
        format: RecordingFormat::Rosbag,
        sessions,
    })
}
