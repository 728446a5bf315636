//! reachcast's algorithms, free of any transport so they can be tested and benchmarked directly.
//!
//! Offline, [`segmentation`] labels REST and MOTION; [`hmm`] learns motion intention from the
//! causally filtered gyro speed; [`inputs`] gives what the classifier reads per frame (the 28
//! channels, and for the feature sets beyond the paper's the rotation or the time since the
//! onset); [`reduce`] projects them to a few features; [`gmm`] models each direction's features.
//! Online, per 10 ms frame, [`predictor`] turns a frame into P(MOTION) and normalised class
//! posteriors ρ̃, and [`decision`] accumulates evidence ([`evidence`]) and drives the robot state
//! machine ([`fsm`]); [`online`] puts both behind the semantics of a stream (gaps, resets,
//! timeouts), the one way every caller runs them.
//! [`model`] is the file that carries every fitted part from training to the processes, and
//! [`training`] how they were fitted; `reachcast-evaluation` fits one from labelled frames.

pub mod channels;
pub mod cusum;
pub mod decision;
mod dimension;
pub mod dsp;
pub mod evidence;
pub mod features;
pub mod fsm;
pub mod gmm;
pub mod hmm;
pub mod inputs;
pub mod limits;
pub mod linalg;
pub mod model;
pub mod online;
pub mod predictor;
pub mod reduce;
pub mod segmentation;
pub mod training;

pub use channels::{
    Armband, CHANNEL_NAMES, CHANNELS, CHANNELS_PER_ARMBAND, EMG_CHANNELS, Frame, IMU_CHANNELS,
    STANDARD_GRAVITY,
};
pub use gmm::MAX_CLASSES;
