//! The robots the driver drives: the kinematic stand-in ([`SimRobot`]) and a Universal Robots
//! arm over its controller's interfaces ([`UrRobot`]), behind one [`Robot`] so the driver's rules
//! (deadlines, heartbeats, taught poses only) hold for both.

mod sim;
mod ur;

pub use sim::{SPEED_M_S, SimRobot};
pub use ur::UrRobot;

use reachcast_shared_types::seam::{Pose, RobotFault, WireError};

/// Why a command was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandError {
    /// The command does not decode.
    #[error("unreadable command: {0}")]
    Unreadable(#[from] WireError),
    /// The target is not one of the taught poses.
    #[error("target {target} is not a taught pose ({taught} are)")]
    UnknownTarget {
        /// Asked for.
        target: usize,
        /// Taught target poses.
        taught: usize,
    },
    /// The command says it was triggered later than now: a clock that cannot be this machine's.
    #[error("command is stamped {ahead_us} µs in the future")]
    FromTheFuture {
        /// How far ahead.
        ahead_us: u64,
    },
    /// No FSM heartbeat within the deadline: nothing supervises the command.
    #[error("no FSM heartbeat within the last {deadline_ms} ms")]
    Unsupervised {
        /// The deadline.
        deadline_ms: u64,
    },
    /// The robot is faulted: nothing moves it until a person has cleared the fault.
    #[error("the robot is faulted ({0}); clear it on the pendant and restart the driver")]
    Faulted(String),
    /// The command is older than the driver's deadline.
    #[error("command is {age_ms} ms old, beyond the {deadline_ms} ms deadline")]
    Stale {
        /// Its age.
        age_ms: u64,
        /// The deadline.
        deadline_ms: u64,
    },
}

/// What a robot did since its last tick.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// It reached the pose it was going to.
    Reached(Pose),
    /// It stopped on a fault, and will take no command.
    Fault {
        /// The kind.
        fault: RobotFault,
        /// What happened, for the log.
        why: String,
    },
}

/// A robot the driver can move to taught poses.
pub trait Robot {
    /// Starts towards `pose`, replacing any motion; refuses a pose that was not taught, and
    /// any pose while the robot is faulted.
    fn go(&mut self, pose: Pose) -> Result<(), CommandError>;
    /// Stops where it is until the next command.
    fn hold(&mut self);
    /// Where it is going; `None` when still.
    fn goal(&self) -> Option<Pose>;
    /// The taught pose it is still at, if it is at one.
    fn at(&self) -> Option<Pose>;
    /// Advances by `dt` seconds (the stand-in) or reads the arm's state (a real robot): what
    /// happened since the last tick.
    fn tick(&mut self, dt: f64) -> Option<Event>;
}
