//! Direction-tuned muscle activations and the sEMG that 8 electrodes around a segment pick up.
//!
//! Each muscle has a preferred direction of hand movement (cosine tuning, as recorded in reaching)
//! and a place around the segment's circumference. During a movement in direction `d` a muscle
//! whose preferred direction is close to `d` bursts with the acceleration phase and keeps a
//! velocity-shaped activity; one tuned to the opposite direction brakes in the deceleration phase;
//! all co-contract a little. EMG precedes the movement by an electromechanical delay.
//!
//! Raw sEMG is amplitude-modulated Gaussian noise (its variance grows with activation), plus
//! electrode noise, quantised to the armband's int8 counts. Each electrode sees the muscles under
//! and near it with a von Mises spatial weight, so rotating the armband mixes the channels.

use rand::RngExt;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::f64::consts::PI;

/// Electrodes per armband.
pub const ELECTRODES: usize = 8;

/// Raw counts at full activation of a muscle right under an electrode.
const FULL_SCALE_COUNTS: f64 = 70.0;

/// Electrode noise, counts (standard deviation).
const ELECTRODE_NOISE: f64 = 1.5;

/// Spatial concentration of a muscle's field around the circumference.
const SPATIAL_KAPPA: f64 = 2.5;

/// One muscle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Muscle {
    /// Preferred direction of hand movement, radians.
    pub preferred: f64,
    /// Place around the segment, radians.
    pub place: f64,
    /// Activation gain.
    pub gain: f64,
    /// Activation at rest.
    pub tonic: f64,
}

/// What drives the muscles at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// Direction of the current movement, radians (meaningless when `speed` is 0).
    pub direction: f64,
    /// Hand speed over peak speed, 0-1.
    pub speed: f64,
    /// Tangential acceleration over its peak, −1..1 (positive while speeding up).
    pub acceleration: f64,
    /// Isometric co-contraction level, 0-1 (a grip or a push without movement).
    pub isometric: f64,
    /// This movement's gain on each muscle of both bands (1 at rest).
    pub gains: [f64; 11],
}

impl Default for Drive {
    fn default() -> Self {
        Self {
            direction: 0.0,
            speed: 0.0,
            acceleration: 0.0,
            isometric: 0.0,
            gains: [1.0; 11],
        }
    }
}

/// Co-contraction share of a burst.
const CO_CONTRACTION: f64 = 0.15;

impl Muscle {
    /// Activation, 0-1-ish, for a drive and this movement's extra gain on the muscle.
    pub fn activation(&self, drive: &Drive, movement_gain: f64) -> f64 {
        let tuning = (drive.direction - self.preferred).cos();
        let agonist = tuning.max(0.0) * (0.5 * drive.speed + 0.5 * drive.acceleration.max(0.0));
        let antagonist = (-tuning).max(0.0) * 0.6 * (-drive.acceleration).max(0.0);
        self.tonic
            + self.gain * movement_gain * (CO_CONTRACTION * drive.speed + agonist + antagonist)
            + 0.4 * drive.isometric
    }
}

/// The muscles of one segment and the armband around it.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Muscles under the armband.
    pub muscles: Vec<Muscle>,
    /// Rotation of the armband around the segment, radians: electrode k sits at `2πk/8 + rotation`.
    pub rotation: f64,
    /// Per-electrode contact gain.
    pub contact: [f64; ELECTRODES],
}

impl Band {
    /// Raw int8-like samples of the 8 electrodes for muscle activations `activations`.
    pub fn raw(
        &self,
        activations: &[f64],
        rng: &mut Xoshiro256PlusPlus,
        out: &mut [f64; ELECTRODES],
    ) {
        let unit = Normal::new(0.0, 1.0).expect("unit normal");
        for (k, o) in out.iter_mut().enumerate() {
            let angle = 2.0 * PI * k as f64 / ELECTRODES as f64 + self.rotation;
            let power: f64 = self
                .muscles
                .iter()
                .zip(activations)
                .map(|(m, a)| {
                    let w = (SPATIAL_KAPPA * ((angle - m.place).cos() - 1.0)).exp();
                    (w * a).powi(2)
                })
                .sum();
            let amplitude = FULL_SCALE_COUNTS * self.contact[k] * power.sqrt();
            let v = amplitude * unit.sample(rng) + ELECTRODE_NOISE * unit.sample(rng);
            *o = v.round().clamp(-128.0, 127.0);
        }
    }

    /// A band of `n` muscles with preferred directions spread around the circle from `offset`,
    /// drawn with subject variability.
    pub fn draw(n: usize, offset: f64, rng: &mut Xoshiro256PlusPlus) -> Self {
        let jitter = Normal::new(0.0, 0.25).expect("σ > 0");
        let muscles = (0..n)
            .map(|i| {
                let base = offset + 2.0 * PI * i as f64 / n as f64;
                Muscle {
                    preferred: base + jitter.sample(rng),
                    place: 2.0 * PI * ((i * 3) % n) as f64 / n as f64 + 0.3 * jitter.sample(rng),
                    gain: rng.random_range(0.6..1.3),
                    tonic: rng.random_range(0.02..0.06),
                }
            })
            .collect();
        let mut contact = [1.0; ELECTRODES];
        contact
            .iter_mut()
            .for_each(|c| *c = rng.random_range(0.75..1.25));
        Self {
            muscles,
            rotation: rng.random_range(-0.4..0.4),
            contact,
        }
    }
}
