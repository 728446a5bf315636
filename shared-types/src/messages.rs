//! The fixed-size messages of the pipeline, one per service.
//!
//! `#[repr(C)]`, `Copy`, no heap: they live in shared memory and are read in place by other
//! processes. Every message carries the `stream`, `seq` and `t_sensor_ns` of the frame it derives
//! from, so any process can tell what a message is about and how old it is; `t_*_ns` are
//! CLOCK_MONOTONIC nanoseconds, comparable across processes of one machine, and `t_sent_ns` is
//! stamped by the transport as the message goes out.
//!
//! The header fields are public. The payload — codes of states, commands and intention, class
//! counts — is written and read only through [`seam`](crate::seam), which turns it into the
//! domain types of `reachcast-motion` and back, so no process decodes a number by hand.
//!
//! They are also plain bytes (`bytemuck::Pod`: no padding, every bit pattern valid), so the Unix
//! socket transport ([`uds`](crate::uds)) sends the very same structs as they lie in memory.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use reachcast_motion::{CHANNELS, MAX_CLASSES};

/// One 10 ms sample of both armbands.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("reachcast::SensorFrame")]
pub struct SensorFrame {
    /// Frame number within the stream, from 0.
    pub seq: u64,
    /// When the frame was sampled.
    pub t_sensor_ns: u64,
    /// When the sensor process sent it.
    pub t_sent_ns: u64,
    /// Identifies the stream: one run of the sensor (a new value starts a new stream, and the
    /// stages downstream start over).
    pub stream: u64,
    /// The 28 channels in the frame order of `reachcast_motion::channels`.
    pub values: [f64; CHANNELS],
}

/// Motion intention and per-frame class posteriors of one frame.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("reachcast::Prediction")]
pub struct Prediction {
    /// The frame's `seq`.
    pub seq: u64,
    /// The frame's `t_sensor_ns`.
    pub t_sensor_ns: u64,
    /// When the predictor received the frame.
    pub t_received_ns: u64,
    /// When the predictor sent this prediction.
    pub t_sent_ns: u64,
    /// The frame's stream.
    pub stream: u64,
    /// Identifies the predictor process instance: it changes when the predictor restarts, so the
    /// FSM knows to drop evidence it accumulated before.
    pub epoch: u64,
    pub(crate) p_motion: f64,
    pub(crate) intention_feature: f64,
    pub(crate) log_likelihood_total: f64,
    pub(crate) posteriors: [f64; MAX_CLASSES],
    pub(crate) classes: u32,
    pub(crate) intention: u32,
}

/// What the FSM did with one prediction; published every step (also the FSM's heartbeat).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("reachcast::FsmStatus")]
pub struct FsmStatus {
    /// The frame's `seq`.
    pub seq: u64,
    /// The frame's `t_sensor_ns`.
    pub t_sensor_ns: u64,
    /// When the FSM received the prediction.
    pub t_received_ns: u64,
    /// When the FSM sent this status.
    pub t_sent_ns: u64,
    /// The frame's stream.
    pub stream: u64,
    pub(crate) ratio: f64,
    pub(crate) from: u32,
    pub(crate) to: u32,
    pub(crate) action: u32,
    pub(crate) target: u32,
    pub(crate) samples: u32,
    pub(crate) prediction: u32,
}

/// A command to the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("reachcast::RobotCommand")]
pub struct RobotCommand {
    /// The `seq` of the frame that triggered it.
    pub seq: u64,
    /// That frame's `t_sensor_ns`: the driver refuses commands older than its deadline.
    pub t_sensor_ns: u64,
    /// When the FSM sent it.
    pub t_sent_ns: u64,
    /// The frame's stream.
    pub stream: u64,
    pub(crate) kind: u32,
    pub(crate) target: u32,
}

/// The robot driver's state, published on every change and with every command it takes. The last
/// command it took (if any) is read with `last_command()`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("reachcast::RobotStatus")]
pub struct RobotStatus {
    /// When the driver sent this status.
    pub t_sent_ns: u64,
    pub(crate) command_seq: u64,
    pub(crate) command_t_sensor_ns: u64,
    pub(crate) command_t_received_ns: u64,
    pub(crate) commanded: u32,
    pub(crate) state: u32,
    pub(crate) pose: u32,
    /// Why the robot is faulted; 0 when it is not.
    pub(crate) fault: u32,
}

/// A cue of the recording protocol: what the operator is told, and where in the recording. The
/// recorder publishes it; a simulated subject follows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("reachcast::Cue")]
pub struct Cue {
    /// When the recorder sent it.
    pub t_sent_ns: u64,
    /// Frames recorded when it fell due: its place in the recording.
    pub frame: u64,
    pub(crate) trial: u32,
    pub(crate) prompt: u32,
    pub(crate) target: u32,
    pub(crate) seconds: u32,
}

/// A command another ROS 2 node asks for (through the bridge): the robot home or to a taught
/// target. The FSM decides whether it goes out, with the checks of its own commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("reachcast::OperatorCommand")]
pub struct OperatorCommand {
    /// Numbers the bridge's commands from 0.
    pub seq: u64,
    /// When the bridge received it: the FSM refuses one older than its decision timeout.
    pub t_received_ns: u64,
    /// When the bridge sent it.
    pub t_sent_ns: u64,
    pub(crate) kind: u32,
    pub(crate) target: u32,
}

// Fixed sizes: a change here changes every process's shared memory layout.
const _: () = assert!(core::mem::size_of::<SensorFrame>() == 32 + 8 * CHANNELS);
const _: () = assert!(core::mem::size_of::<Prediction>() == 72 + 8 * MAX_CLASSES + 8);
const _: () = assert!(core::mem::size_of::<FsmStatus>() == 72);
const _: () = assert!(core::mem::size_of::<RobotCommand>() == 40);
const _: () = assert!(core::mem::size_of::<RobotStatus>() == 48);
const _: () = assert!(core::mem::size_of::<Cue>() == 32);
const _: () = assert!(core::mem::size_of::<OperatorCommand>() == 32);
