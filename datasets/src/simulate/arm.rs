//! Kinematics of a planar two-link arm in the horizontal plane of a work bench.
//!
//! The shoulder is the origin, `y` points away from the body, `x` to the right, `z` up. Joint angles
//! are measured counter-clockwise: `q1` of the upper arm from the `x` axis, `q2` of the forearm
//! relative to the upper arm (elbow flexion, > 0 for a right arm with the elbow out to the right).

use std::f64::consts::PI;

/// A 2-D point or vector in metres.
pub type Vec2 = [f64; 2];

/// Segment lengths, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    /// Shoulder to elbow.
    pub upper: f64,
    /// Elbow to hand.
    pub forearm: f64,
}

impl Arm {
    /// Joint angles `(q1, q2)` that put the hand at `p`; `None` if it is out of reach.
    pub fn inverse(&self, p: Vec2) -> Option<(f64, f64)> {
        let r2 = p[0] * p[0] + p[1] * p[1];
        let c2 = (r2 - self.upper * self.upper - self.forearm * self.forearm)
            / (2.0 * self.upper * self.forearm);
        if !(-1.0..=1.0).contains(&c2) {
            return None;
        }
        let q2 = c2.acos();
        let q1 = p[1].atan2(p[0])
            - (self.forearm * q2.sin()).atan2(self.upper + self.forearm * q2.cos());
        Some((q1, q2))
    }

    /// Elbow position for angles `(q1, q2)`.
    pub fn elbow(&self, q1: f64) -> Vec2 {
        [self.upper * q1.cos(), self.upper * q1.sin()]
    }

    /// Hand position for angles `(q1, q2)`.
    pub fn hand(&self, q1: f64, q2: f64) -> Vec2 {
        let e = self.elbow(q1);
        [
            e[0] + self.forearm * (q1 + q2).cos(),
            e[1] + self.forearm * (q1 + q2).sin(),
        ]
    }
}

/// The minimum-jerk profile `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`, 0 → 1 for τ in 0..1 (Flash and Hogan).
pub fn minimum_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

/// Unit vector at `angle` radians from `x`.
pub fn direction(angle: f64) -> Vec2 {
    [angle.cos(), angle.sin()]
}

/// Angle of the movement to class `class` of `classes`: class 0 is N (+y) and classes go clockwise,
/// evenly spaced.
pub fn class_angle(class: usize, classes: usize) -> f64 {
    PI / 2.0 - 2.0 * PI * class as f64 / classes as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_then_forward_kinematics_returns_the_point() {
        let sut = Arm {
            upper: 0.3,
            forearm: 0.35,
        };
        for p in [[0.05, 0.35], [0.2, 0.4], [-0.1, 0.2], [0.05, 0.5]] {
            let (q1, q2) = sut.inverse(p).unwrap();
            let h = sut.hand(q1, q2);
            assert!((h[0] - p[0]).abs() < 1e-12 && (h[1] - p[1]).abs() < 1e-12);
            assert!(q2 > 0.0);
        }
        assert!(sut.inverse([0.0, 0.7]).is_none());
    }

    #[test]
    fn minimum_jerk_is_symmetric_and_classes_run_clockwise_from_north() {
        assert_eq!(minimum_jerk(0.0), 0.0);
        assert_eq!(minimum_jerk(1.0), 1.0);
        assert!((minimum_jerk(0.5) - 0.5).abs() < 1e-15);
        assert!((class_angle(0, 4) - PI / 2.0).abs() < 1e-15); // N
        assert!(class_angle(1, 4).abs() < 1e-15); // E
        assert!((class_angle(1, 8) - PI / 4.0).abs() < 1e-15); // NE
    }
}
