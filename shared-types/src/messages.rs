//! The fixed-size messages of the pipeline, one per service.
//!
//! `#[repr(C)]`, `Copy`, no heap: they live in shared memory and are read in place by other
//! processes. Every message carries the `seq` and `t_sensor_ns` of the frame it derives from, so any
//! process can tell what a message is about and how old it is; `t_*_ns` are CLOCK_MONOTONIC
//! nanoseconds, comparable across processes of one machine.

use iceoryx2::prelude::ZeroCopySend;

use reachcast_motion::{CHANNELS, MAX_CLASSES};

/// One 10 ms sample of both armbands.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("reachcast::SensorFrame")]
pub struct SensorFrame {
    /// Frame number within the session, from 0.
    pub seq: u64,
    /// When the frame was sampled.
    pub t_sensor_ns: u64,
    /// When the sensor process sent it.
    pub t_sent_ns: u64,
    /// Identifies the sensor's session: a new value starts a new stream.
    pub session: u64,
    /// The 28 channels in `channels` order.
    pub values: [f64; CHANNELS],
}

/// Motion intention and per-frame class posteriors of one frame.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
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
    /// The frame's sensor session.
    pub session: u64,
    /// Identifies the predictor process instance: it changes when the predictor restarts, so the
    /// FSM knows to drop evidence it accumulated before.
    pub epoch: u64,
    /// Filtered posterior of MOTION.
    pub p_motion: f64,
    /// `log Σ_l ρ_l`.
    pub log_likelihood_total: f64,
    /// ρ̃, `posteriors[..classes]`.
    pub posteriors: [f64; MAX_CLASSES],
    /// Number of classes.
    pub classes: u32,
    /// 1 for MOTION, 0 for REST.
    pub motion: u32,
}

/// What the FSM did with one prediction; published every step (also the FSM's heartbeat).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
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
    /// The frame's sensor session.
    pub session: u64,
    /// State before the step (`FsmState` as `u8`, widened).
    pub from: u32,
    /// State after the step.
    pub to: u32,
    /// Samples of evidence accumulated.
    pub samples: u32,
    /// 1 if this step sent a [`RobotCommand`].
    pub commanded: u32,
}

/// What a [`RobotCommand`] asks.
pub mod command {
    /// Go to the taught pose of `target`.
    pub const GO_TO: u32 = 1;
    /// Go to the home pose.
    pub const GO_HOME: u32 = 2;
}

/// A command to the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("reachcast::RobotCommand")]
pub struct RobotCommand {
    /// The frame's `seq` that triggered it.
    pub seq: u64,
    /// The frame's `t_sensor_ns`: the driver refuses commands older than its deadline.
    pub t_sensor_ns: u64,
    /// When the FSM sent it.
    pub t_sent_ns: u64,
    /// The frame's sensor session.
    pub session: u64,
    /// [`command::GO_TO`] or [`command::GO_HOME`].
    pub kind: u32,
    /// Target class index for [`command::GO_TO`].
    pub target: u32,
}

/// What the robot is doing.
pub mod robot {
    /// Still at a pose.
    pub const AT_POSE: u32 = 0;
    /// Moving towards `pose`.
    pub const MOVING: u32 = 1;
    /// Stopped where it was: commands or FSM heartbeats are stale.
    pub const HOLDING: u32 = 2;
}

/// The robot driver's state, published on every change and with every command it takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("reachcast::RobotStatus")]
pub struct RobotStatus {
    /// `seq` of the last command taken (0 before any).
    pub command_seq: u64,
    /// That command's `t_sensor_ns`.
    pub t_sensor_ns: u64,
    /// When the driver received it.
    pub t_received_ns: u64,
    /// When the driver sent this status.
    pub t_sent_ns: u64,
    /// [`robot::AT_POSE`], [`robot::MOVING`] or [`robot::HOLDING`].
    pub state: u32,
    /// The pose reached or aimed at: a class index, or `u32::MAX` for home.
    pub pose: u32,
}

/// The home pose in [`RobotStatus::pose`].
pub const HOME_POSE: u32 = u32::MAX;

// Fixed sizes: a change here changes every process's shared memory layout.
const _: () = assert!(core::mem::size_of::<SensorFrame>() == 32 + 8 * CHANNELS);
const _: () = assert!(core::mem::size_of::<Prediction>() == 64 + 8 * MAX_CLASSES + 8);
const _: () = assert!(core::mem::size_of::<FsmStatus>() == 56);
const _: () = assert!(core::mem::size_of::<RobotCommand>() == 40);
const _: () = assert!(core::mem::size_of::<RobotStatus>() == 40);
