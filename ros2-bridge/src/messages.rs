//! The ROS 2 messages the bridge exchanges, as serde structs whose fields are in the order of their
//! `.msg` definitions: the CDR encoding DDS carries is that order, field by field. Standard types
//! mirror `builtin_interfaces`, `std_msgs`, `geometry_msgs` and `sensor_msgs`; reachcast's own are
//! defined in `ros2-bridge/reachcast_msgs/` (a ROS 2 package: `colcon build` in a workspace that
//! holds it generates them for every ROS 2 language).

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`: wall-clock time, as ROS 2 stamps it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds since the Unix epoch.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// Nanoseconds since the Unix epoch.
    pub fn as_nanos(&self) -> i128 {
        i128::from(self.sec) * 1_000_000_000 + i128::from(self.nanosec)
    }

    /// The stamp `ns` nanoseconds after the Unix epoch: the epoch for a time before it, and the
    /// largest stamp for one past 2038's `i32` seconds.
    pub fn from_nanos(ns: i128) -> Self {
        let ns = ns.max(0);
        Self {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Header {
    /// When the data was sampled.
    pub stamp: Time,
    /// The coordinate frame the data is in.
    pub frame_id: String,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `sensor_msgs/msg/Imu`, in SI units: rad/s and m/s².
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Imu {
    /// Stamp and frame.
    pub header: Header,
    /// Orientation; unknown here (see `orientation_covariance`).
    pub orientation: Quaternion,
    /// Element 0 is -1: no orientation estimate (REP 145).
    pub orientation_covariance: [f64; 9],
    /// Angular velocity, rad/s.
    pub angular_velocity: Vector3,
    /// All zero: covariance unknown.
    pub angular_velocity_covariance: [f64; 9],
    /// Linear acceleration (specific force, gravity included), m/s².
    pub linear_acceleration: Vector3,
    /// All zero: covariance unknown.
    pub linear_acceleration_covariance: [f64; 9],
}

/// `reachcast_msgs/msg/Emg`: both armbands' sEMG envelopes of one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Emg {
    /// Stamp; frame `reachcast_armbands`.
    pub header: Header,
    /// The frame's stream.
    pub stream: u64,
    /// The frame's number.
    pub seq: u64,
    /// The upper arm's 8 electrodes, then the forearm's 8: envelope counts.
    pub envelope: [f64; 16],
}

/// `reachcast_msgs/msg/Prediction`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Stamp of the frame; frame `reachcast_armbands`.
    pub header: Header,
    /// The frame's stream.
    pub stream: u64,
    /// The frame's number.
    pub seq: u64,
    /// P(MOTION), 0-1.
    pub p_motion: f64,
    /// MOTION is the more probable state.
    pub motion: bool,
    /// ρ̃, one per class.
    pub posteriors: Vec<f64>,
    /// The model's class names.
    pub classes: Vec<String>,
}

/// `reachcast_msgs/msg/FsmStatus`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FsmStatus {
    /// Stamp of the frame.
    pub header: Header,
    /// The frame's stream.
    pub stream: u64,
    /// The frame's number.
    pub seq: u64,
    /// The state before the step.
    pub from_state: String,
    /// The state after it.
    pub to_state: String,
    /// Samples of the accumulation.
    pub samples: u32,
    /// Its prediction, a class index.
    pub prediction: u32,
    /// Its `C_r`.
    pub ratio: f64,
}

/// `reachcast_msgs/msg/RobotCommand`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RobotCommand {
    /// Stamp of the frame that triggered it.
    pub header: Header,
    /// That frame's stream.
    pub stream: u64,
    /// That frame's number.
    pub seq: u64,
    /// `GO_TO` or `GO_HOME`.
    pub kind: String,
    /// With `GO_TO`, the target's class index.
    pub target: u32,
}

/// `reachcast_msgs/msg/Command`: what another node asks the robot to do.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Command {
    /// When it was sent.
    pub header: Header,
    /// `GO_TO` or `GO_HOME`.
    pub kind: String,
    /// With `GO_TO`, the target's class name.
    pub target: String,
}

/// `reachcast_msgs/msg/Trial`: one trial of a session's protocol, in an exported session.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Trial {
    /// Stamp of its first known frame.
    pub header: Header,
    /// The target's class index.
    pub target: u32,
    /// Its class name.
    pub target_name: String,
    /// The forward movement's frames, `[first, one past the last]`, or empty.
    pub forward: Vec<u64>,
    /// The backward movement's, or empty.
    pub backward: Vec<u64>,
    /// The cue window's, or empty.
    pub cued: Vec<u64>,
}
