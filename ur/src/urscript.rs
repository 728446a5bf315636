//! The URScript programs the driver sends over the controller's secondary interface: one small
//! named program per command, which moves to a taught pose with `movej` and then writes the
//! command's id to an output integer register — so RTDE tells the driver which command arrived —
//! and one that stops the arm. A program can only be made for a taught pose, at the taught speed
//! and acceleration: nothing else can reach the robot.

use crate::dashboard::PROGRAM_PREFIX;
use crate::poses::{TaughtPoses, Which};

/// The secondary interface's port, where URScript is sent (30002 on CB3 and e-Series; the
/// e-Series also takes it on the primary, 30001).
pub const SECONDARY_PORT: u16 = 30002;

/// The output integer register a program writes its command's id to, when done: 24-47 are free
/// for users since software 3.4 and 5.0 (0-23 before).
pub const DEFAULT_REGISTER: u8 = 24;

/// Why a program cannot be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ScriptError {
    /// The pose was not taught.
    #[error("{0} was not taught")]
    Untaught(Which),
    /// A register the controller does not have.
    #[error("output integer register {0} is not 0-47")]
    Register(u8),
}

/// The program that takes the arm to taught pose `pose` and then writes `id` to output integer
/// register `register`. Its name carries the id, so a newer command's program replaces a running
/// one (the controller aborts a running program when a new `def` arrives).
pub fn goto(
    poses: &TaughtPoses,
    pose: Which,
    id: u32,
    register: u8,
) -> Result<String, ScriptError> {
    let q = poses.joints(pose).ok_or(ScriptError::Untaught(pose))?;
    if usize::from(register) >= crate::variables::REGISTERS {
        return Err(ScriptError::Register(register));
    }
    let joints: Vec<String> = q.iter().map(|&x| number(x)).collect();
    Ok(format!(
        "def {PROGRAM_PREFIX}goto_{id}():\n  movej([{}], a={}, v={})\n  write_output_integer_register({register}, {id})\nend\n",
        joints.join(", "),
        number(poses.acceleration),
        number(poses.speed),
    ))
}

/// The id of a program [`goto`] made, read from its name (`reachcast_goto_<id>`): how a new
/// driver tells which command a program a previous driver left running was.
pub fn goto_id(name: &str) -> Option<u32> {
    name.strip_prefix(PROGRAM_PREFIX)?
        .strip_prefix("goto_")?
        .parse()
        .ok()
}

/// The least deceleration of a stop, rad/s²: a stop brakes at least this hard whatever the
/// taught acceleration, so the arm comes to rest within v²/(2·4) — 0.55 rad at the UR10's top
/// speed, 0.125 rad at 1 rad/s — however gently the cell's motions start.
pub const STOP_ACCELERATION: f64 = 4.0;

/// The program that stops the arm (`stopj`), at the taught acceleration or
/// [`STOP_ACCELERATION`], whichever is harder, replacing any running motion: what the driver
/// sends when the FSM's heartbeat goes stale, the robot faults or the driver stops.
pub fn stop(poses: &TaughtPoses) -> String {
    format!(
        "def {PROGRAM_PREFIX}stop():\n  stopj({})\nend\n",
        number(poses.acceleration.max(STOP_ACCELERATION))
    )
}

/// `x` as a URScript float: every digit that makes it round-trip, never an exponent, always a
/// decimal point. Only finite values reach here: [`TaughtPoses::validate`] refuses the others.
fn number(x: f64) -> String {
    let text = x.to_string();
    if text.contains('.') {
        text
    } else {
        format!("{text}.0")
    }
}
