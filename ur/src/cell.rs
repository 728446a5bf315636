//! A cell's robot, as its launch file's `[robot]` table describes it: the controller's ports, the
//! register the driver's programs report on, how closely and how fresh the driver watches the
//! arm, and the taught poses. Checked whole before anything connects.
//!
//! ```toml
//! [robot]
//! register = 24             # output integer register the programs write their id to
//! frequency_hz = 125        # RTDE's rate: 125 on a CB3, up to 500 on an e-Series
//! timeout_ms = 100          # no RTDE package for this long: the arm is stopped
//! joint_tolerance = 0.005   # rad: how close every joint is to its pose on arrival
//!
//! [robot.ports]             # optional, the controller's standard ports
//! rtde = 30004
//! secondary = 30002         # 30001 also takes URScript on an e-Series
//! dashboard = 29999
//!
//! [robot.poses]
//! speed = 0.5               # rad/s, every motion
//! acceleration = 1.0        # rad/s²
//! home = [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
//! targets = [[...], ...]    # one per direction, in the model's class order
//! ```

use crate::kinematics::Joints;
use crate::poses::{PoseError, TaughtPoses, Which};
use crate::variables::REGISTERS;

/// The controller's ports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ports {
    /// RTDE.
    pub rtde: u16,
    /// Where URScript goes.
    pub secondary: u16,
    /// The dashboard server.
    pub dashboard: u16,
}

impl Default for Ports {
    fn default() -> Self {
        Self {
            rtde: crate::rtde::PORT,
            secondary: crate::urscript::SECONDARY_PORT,
            dashboard: crate::dashboard::PORT,
        }
    }
}

/// The robot of a cell.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Cell {
    /// The controller's ports.
    #[serde(default)]
    pub ports: Ports,
    /// The output integer register the programs write their command's id to.
    #[serde(default = "Cell::default_register")]
    pub register: u8,
    /// RTDE's output rate, Hz.
    #[serde(default = "Cell::default_frequency")]
    pub frequency_hz: f64,
    /// The longest silence of RTDE before the driver stops the arm, ms.
    #[serde(default = "Cell::default_timeout")]
    pub timeout_ms: u64,
    /// How close every joint must be to its pose for the driver to call it reached, rad.
    #[serde(default = "Cell::default_tolerance")]
    pub joint_tolerance: f64,
    /// The taught poses and limits.
    pub poses: TaughtPoses,
}

/// Why a cell cannot be driven.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CellError {
    /// A pose or limit is wrong.
    #[error("[robot.poses] {0}")]
    Poses(#[from] PoseError),
    /// A register the controller does not have.
    #[error("[robot] register = {0}: output integer registers are 0-47 (24-47 are the user's)")]
    Register(u8),
    /// A rate RTDE does not serve.
    #[error("[robot] frequency_hz = {0}: RTDE serves 1-500 Hz (125 on a CB3)")]
    Frequency(f64),
    /// A timeout shorter than a few packages, or longer than a safe stop allows.
    #[error(
        "[robot] timeout_ms = {got}: use {min}-1000, at least 3 RTDE periods at {frequency_hz} Hz"
    )]
    Timeout {
        /// Given.
        got: u64,
        /// The least allowed.
        min: u64,
        /// The rate.
        frequency_hz: f64,
    },
    /// A tolerance that is not a small positive angle.
    #[error("[robot] joint_tolerance = {0}: use a positive angle up to 0.1 rad")]
    Tolerance(f64),
}

impl Cell {
    fn default_register() -> u8 {
        crate::urscript::DEFAULT_REGISTER
    }

    fn default_frequency() -> f64 {
        125.0
    }

    fn default_timeout() -> u64 {
        100
    }

    fn default_tolerance() -> f64 {
        0.005
    }

    /// Checks everything, and that the poses have a target per direction of a `classes`-way
    /// model.
    pub fn validate(&self, classes: usize) -> Result<(), CellError> {
        self.poses.validate(classes)?;
        if usize::from(self.register) >= REGISTERS {
            return Err(CellError::Register(self.register));
        }
        if !(1.0..=500.0).contains(&self.frequency_hz) {
            return Err(CellError::Frequency(self.frequency_hz));
        }
        let min = (3_000.0 / self.frequency_hz).ceil() as u64;
        if !(min..=1000).contains(&self.timeout_ms) {
            return Err(CellError::Timeout {
                got: self.timeout_ms,
                min,
                frequency_hz: self.frequency_hz,
            });
        }
        if !(self.joint_tolerance > 0.0 && self.joint_tolerance <= 0.1) {
            return Err(CellError::Tolerance(self.joint_tolerance));
        }
        Ok(())
    }

    /// Whether the arm at `q` is at taught pose `pose`: every joint within the tolerance.
    pub fn is_at(&self, pose: Which, q: &Joints) -> bool {
        self.poses.joints(pose).is_some_and(|goal| {
            goal.iter()
                .zip(q)
                .all(|(goal, at)| (goal - at).abs() <= self.joint_tolerance)
        })
    }

    /// The taught pose the arm at `q` is at, if any.
    pub fn pose_at(&self, q: &Joints) -> Option<Which> {
        self.poses
            .each()
            .map(|(pose, _)| pose)
            .find(|&pose| self.is_at(pose, q))
    }

    /// The RTDE silence after which the arm is stopped.
    pub fn timeout(&self) -> core::time::Duration {
        core::time::Duration::from_millis(self.timeout_ms)
    }
}
