//! The sensor process of reachcast: where frames come from, and how they are paced.
//!
//! A [`FrameSource`] yields the frames of one session; [`SensorHandler`] publishes them as
//! `SensorFrame`s either at the session's rate (one per tick of an absolute-time interval, so the
//! rate does not drift) or, for evaluation, as fast as the chain takes them: lock-step, the next
//! frame goes out once the FSM's status for the previous one has come back, so no frame is ever
//! overwritten unread. [`CuedSensorHandler`] publishes a simulated subject who follows the
//! recorder's cues; [`LiveSensorHandler`] the frames of live armbands ([`live`]), which the
//! `myo-ble` feature's Bluetooth link feeds.

pub mod cued;
pub mod live;
#[cfg(feature = "myo-ble")]
pub mod myo_ble;
pub mod sensor;
pub mod source;

pub use cued::CuedSensorHandler;
pub use live::{LiveSensorHandler, Sample};
pub use sensor::{ACK_TIMEOUT, CHAIN_TIMEOUT, Pacing, SensorHandler, sensor_loop, wait_for_chain};
pub use source::{FrameSource, SourceError};
