//! Definitions every reachcast crate agrees on.
//!
//! The 28 sensor channels of a frame are laid out once, here: the upper-arm armband first, then the
//! forearm armband, each as gyro xyz (rad/s), acceleration xyz (g) and 8 sEMG envelopes. The algorithms,
//! the recordings and the messages all index channels through these constants, so a reordering is a
//! compile-time change in one place rather than a silent mismatch between processes.
//!
//! [`messages`] are the fixed-size structs the processes exchange through iceoryx2 shared memory;
//! [`transport`] names their services, fixes the services' settings, and is the one way every
//! process opens them.

pub mod channels;
pub mod messages;
pub mod process;
pub mod transport;

pub use channels::{
    Armband, CHANNEL_NAMES, CHANNELS, CHANNELS_PER_ARMBAND, EMG_CHANNELS, Frame, IMU_CHANNELS,
};
