//! The poses a cell teaches the robot — home and one per motion direction, as joint vectors — and
//! the speed and acceleration it may move with. Only these can ever be commanded, so they are
//! checked once, when the launch file is read: six finite joints within the UR10's range, limits
//! positive and within what the arm can do.

use crate::kinematics::{Joints, Pose, forward};

/// The range of every UR10 joint, radians either way (±360°).
pub const JOINT_RANGE: f64 = 2.0 * core::f64::consts::PI;
/// The UR10's top joint speed for `movej`, whose speed applies to the leading joint: its base and
/// shoulder reach 120°/s (the wrists 180°/s), rad/s.
pub const MAX_SPEED: f64 = 120.0 * core::f64::consts::PI / 180.0;
/// The highest joint acceleration a taught motion may ask for, rad/s²: URScript's default for
/// `movej` is 1.4; beyond this a reaching cell has no use.
pub const MAX_ACCELERATION: f64 = 10.0;

/// Taught poses and limits, as a launch file gives them.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TaughtPoses {
    /// Where the robot waits.
    pub home: Joints,
    /// One pose per motion direction, in the model's class order.
    pub targets: Vec<Joints>,
    /// Joint speed of every motion, rad/s.
    pub speed: f64,
    /// Joint acceleration of every motion, rad/s².
    pub acceleration: f64,
}

/// Which taught pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    /// The home pose.
    Home,
    /// Target `k` (0-based).
    Target(usize),
}

impl core::fmt::Display for Which {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Home => f.write_str("home"),
            Self::Target(k) => write!(f, "target {k}"),
        }
    }
}

/// Why taught poses cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// A joint that is NaN or infinite.
    #[error("{pose}: joint {joint} is {value}, not a finite angle")]
    NotFinite {
        /// The pose.
        pose: Which,
        /// The joint (0 base … 5 wrist 3).
        joint: usize,
        /// Its value.
        value: f64,
    },
    /// A joint beyond the UR10's range.
    #[error("{pose}: joint {joint} is {value} rad, beyond the UR10's ±{JOINT_RANGE:.4} rad")]
    OutOfRange {
        /// The pose.
        pose: Which,
        /// The joint.
        joint: usize,
        /// Its value.
        value: f64,
    },
    /// No target to go to.
    #[error("no target poses: the robot could only stay home")]
    NoTargets,
    /// Not as many targets as the model has directions.
    #[error("{got} target poses for a model of {classes} directions")]
    TargetCount {
        /// Targets taught.
        got: usize,
        /// The model's directions.
        classes: usize,
    },
    /// A speed or acceleration that is not positive, not finite, or beyond the arm's.
    #[error("{what} {value} is not in (0, {max}]")]
    Limit {
        /// `speed` or `acceleration`.
        what: &'static str,
        /// Its value.
        value: f64,
        /// The most allowed.
        max: f64,
    },
}

impl TaughtPoses {
    /// Checks every pose and limit, and that there is one target per direction of a model of
    /// `classes` directions.
    pub fn validate(&self, classes: usize) -> Result<(), PoseError> {
        if self.targets.is_empty() {
            return Err(PoseError::NoTargets);
        }
        if self.targets.len() != classes {
            return Err(PoseError::TargetCount {
                got: self.targets.len(),
                classes,
            });
        }
        for (pose, joints) in self.each() {
            for (joint, &value) in joints.iter().enumerate() {
                if !value.is_finite() {
                    return Err(PoseError::NotFinite { pose, joint, value });
                }
                if value.abs() > JOINT_RANGE {
                    return Err(PoseError::OutOfRange { pose, joint, value });
                }
            }
        }
        for (what, value, max) in [
            ("speed", self.speed, MAX_SPEED),
            ("acceleration", self.acceleration, MAX_ACCELERATION),
        ] {
            // `!(value > 0.0)` also refuses NaN.
            if !(value > 0.0 && value <= max) {
                return Err(PoseError::Limit { what, value, max });
            }
        }
        Ok(())
    }

    /// Every pose with its name: home first, then the targets in order.
    pub fn each(&self) -> impl Iterator<Item = (Which, &Joints)> {
        core::iter::once((Which::Home, &self.home)).chain(
            self.targets
                .iter()
                .enumerate()
                .map(|(k, q)| (Which::Target(k), q)),
        )
    }

    /// The joints of `pose`, if it was taught.
    pub fn joints(&self, pose: Which) -> Option<&Joints> {
        match pose {
            Which::Home => Some(&self.home),
            Which::Target(k) => self.targets.get(k),
        }
    }

    /// A table of every pose's joints and flange pose, for an operator to check against the
    /// pendant before the robot moves.
    pub fn table(&self) -> String {
        let mut out = String::from(
            "pose        joints (rad)                                    flange x y z (m), rx ry rz (rad)\n",
        );
        for (pose, q) in self.each() {
            let Pose { position, rotation } = forward(q);
            let joints: Vec<String> = q.iter().map(|x| format!("{x:7.4}")).collect();
            out.push_str(&format!(
                "{:<11} [{}]  {:7.4} {:7.4} {:7.4}, {:7.4} {:7.4} {:7.4}\n",
                pose.to_string(),
                joints.join(" "),
                position.x,
                position.y,
                position.z,
                rotation.x,
                rotation.y,
                rotation.z
            ));
        }
        out
    }
}
