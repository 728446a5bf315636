//! reachcast's recordings.
//!
//! A [`Session`] is what every source produces: frames of the 28 channels at 100 Hz plus the
//! protocol (which target each trial went to, and when, where that is known). [`simulate`] makes
//! sessions of a planar two-link arm with two armbands, seeded and reproducible, so the whole project
//! runs and is tested with no armband attached. [`emg`] turns raw sEMG into the envelopes frames carry.
//! [`format`](mod@format) is the session file; [`myo`] reads the real two-Myo CSV recordings and
//! [`rosbag`] rosbag2 (MCAP) recordings of the same armbands, both through one assembler of frames;
//! [`open`] takes a folder of any of them, or one `.mcap` file.

pub mod emg;
pub mod folder;
pub mod format;
pub mod myo;
pub mod record;
pub mod rosbag;
pub mod session;
pub mod simulate;

pub use folder::{Dataset, OpenError, RecordingFormat, open, open_with};
pub use session::{
    ClassListMismatch, PartError, Session, SessionError, Trial, check_class_lists, class_names,
};
