//! The UR10's forward kinematics: where the tool flange is for a joint vector, from the
//! Denavit-Hartenberg parameters Universal Robots publishes for it. The driver commands joint
//! vectors (`movej`); the flange poses are what an operator checks against the pendant, which
//! shows them the same way: position in metres in the base frame, orientation as a rotation
//! vector (axis times angle, radians).

use glam::{DAffine3, DMat3, DQuat, DVec3};

/// A joint vector, radians: base, shoulder, elbow, wrist 1, wrist 2, wrist 3.
pub type Joints = [f64; 6];

/// One link's standard Denavit-Hartenberg parameters: `d` and `a` in metres, `alpha` in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// Offset along the previous z axis.
    pub d: f64,
    /// Length along the new x axis.
    pub a: f64,
    /// Twist about the new x axis.
    pub alpha: f64,
}

/// The UR10 (CB3 and e-Series share them to the millimetre that matters here).
pub const UR10: [Link; 6] = [
    Link {
        d: 0.1273,
        a: 0.0,
        alpha: core::f64::consts::FRAC_PI_2,
    },
    Link {
        d: 0.0,
        a: -0.612,
        alpha: 0.0,
    },
    Link {
        d: 0.0,
        a: -0.5723,
        alpha: 0.0,
    },
    Link {
        d: 0.163941,
        a: 0.0,
        alpha: core::f64::consts::FRAC_PI_2,
    },
    Link {
        d: 0.1157,
        a: 0.0,
        alpha: -core::f64::consts::FRAC_PI_2,
    },
    Link {
        d: 0.0922,
        a: 0.0,
        alpha: 0.0,
    },
];

/// A tool flange pose as the pendant shows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Metres, in the base frame.
    pub position: DVec3,
    /// Axis times angle (radians, at most π).
    pub rotation: DVec3,
}

impl Pose {
    /// `[x, y, z, rx, ry, rz]`, RTDE's `actual_TCP_pose` order.
    pub fn to_array(&self) -> [f64; 6] {
        let (p, r) = (self.position, self.rotation);
        [p.x, p.y, p.z, r.x, r.y, r.z]
    }
}

/// The transform of one link at joint angle `theta`: `Rz(theta) Tz(d) Tx(a) Rx(alpha)`.
fn link(l: &Link, theta: f64) -> DAffine3 {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = l.alpha.sin_cos();
    DAffine3 {
        matrix3: DMat3::from_cols(
            DVec3::new(ct, st, 0.0),
            DVec3::new(-st * ca, ct * ca, sa),
            DVec3::new(st * sa, -ct * sa, ca),
        ),
        translation: DVec3::new(l.a * ct, l.a * st, l.d),
    }
}

/// The flange's transform in the base frame for joint vector `q` of an arm with links `links`.
pub fn flange(links: &[Link; 6], q: &Joints) -> DAffine3 {
    links
        .iter()
        .zip(q)
        .fold(DAffine3::IDENTITY, |t, (l, &theta)| t * link(l, theta))
}

/// The flange's pose for joint vector `q` of a UR10.
pub fn forward(q: &Joints) -> Pose {
    let t = flange(&UR10, q);
    let (axis, angle) = DQuat::from_mat3(&t.matrix3).normalize().to_axis_angle();
    // A quaternion's angle runs to 2π; the pendant's rotation vector stays within π.
    let (axis, angle) = if angle > core::f64::consts::PI {
        (-axis, 2.0 * core::f64::consts::PI - angle)
    } else {
        (axis, angle)
    };
    Pose {
        position: t.translation,
        rotation: axis * angle,
    }
}
