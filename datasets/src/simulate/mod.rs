//! The built-in simulator: two armbands on a planar two-link arm reaching on a bench.
//!
//! A subject reaches 15 cm from a home point to 4 or 8 targets with minimum-jerk hand paths
//! (subject-specific duration of 0.6-1.2 s, trial-to-trial variability, slight curvature), the
//! paper's protocol: home → target, ~2 s on target, → home, rest, in shuffled order. Joint angles come
//! from inverse kinematics; an IMU strapped to each segment reports body-frame angular velocity and
//! specific force (gravity included) with noise, bias and the Myo's quantisation; sEMG comes from
//! direction-tuned muscles ([`muscles`]), with isometric contractions during some rests, at 200 Hz,
//! turned into envelopes ([`crate::emg`]) and sampled with the frames at 100 Hz. Subjects differ in
//! segment lengths, speed, muscle tuning and gains, and armband rotation; each session re-straps the
//! armbands slightly differently. The same seed gives the same data, bit for bit.

pub mod arm;
pub mod cued;
pub mod muscles;

use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use reachcast_motion::{Armband, CHANNELS, Frame};
use std::f64::consts::PI;

use crate::emg::Envelope;
use crate::session::{Session, Trial, class_names};
use arm::{Arm, Vec2, class_angle, direction, minimum_jerk};
use muscles::{Band, Drive, ELECTRODES};

/// Frame rate of simulated sessions, Hz.
pub const FRAME_RATE_HZ: f64 = 100.0;

/// Raw sEMG rate, Hz (the Myo's).
pub const EMG_RATE_HZ: f64 = 200.0;

/// Distance from home to every target, m.
pub const REACH_M: f64 = 0.15;

/// Standard gravity, m/s².
const G: f64 = 9.80665;

/// Step of the central differences that turn the hand path into rates and accelerations, s (the
/// path is smooth, so the truncation error, O(h²), stays far below the sensor noise).
const DIFFERENCE_STEP_S: f64 = 1e-3;

/// EMG leads the movement it causes by this much, s.
const ELECTROMECHANICAL_DELAY_S: f64 = 0.05;

/// What to simulate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SimParams {
    /// Number of targets: 4 (N, E, S, W) or 8 (with the diagonals).
    pub classes: usize,
    /// Sessions per person.
    pub sessions: usize,
    /// Repetitions of each direction in each session.
    pub repetitions: usize,
    /// Seed: the same seed gives the same subjects.
    pub seed: u64,
}

impl Default for SimParams {
    /// The paper's protocol: 8 directions, 4 sessions of 5 repetitions each (20 per direction).
    fn default() -> Self {
        Self {
            classes: 8,
            sessions: 4,
            repetitions: 5,
            seed: 0,
        }
    }
}

/// Why a simulation was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SimulateError {
    /// Only the paper's target sets are laid out.
    #[error("the simulator lays out 4 or 8 targets, not {0}")]
    Classes(usize),
    /// Nothing to simulate.
    #[error("sessions and repetitions must be at least 1")]
    Empty,
}

/// One simulated person: body, habits and the way they wear the armbands.
#[derive(Debug, Clone, PartialEq)]
struct Person {
    arm: Arm,
    home: Vec2,
    duration_s: f64,
    curvature_m: f64,
    bands: [Band; 2],
    /// Where each armband sits along its segment, as a fraction of the segment length.
    strap: [f64; 2],
}

impl Person {
    /// Subject `subject` (0-based) of the population of `seed`, and the generator that goes on to
    /// draw their sessions.
    fn of(subject: usize, seed: u64) -> (Self, Xoshiro256PlusPlus) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(
            seed ^ (0x9E37_79B9_7F4A_7C15u64.wrapping_mul(subject as u64 + 1)),
        );
        (Self::draw(&mut rng), rng)
    }

    /// The same person with the armbands put on again, each rolled a little differently.
    fn restrapped(&self, rng: &mut Xoshiro256PlusPlus) -> Self {
        let mut strapped = self.clone();
        let restrap = Normal::new(0.0, 5f64.to_radians()).expect("σ > 0");
        for band in &mut strapped.bands {
            band.rotation += restrap.sample(rng);
        }
        strapped
    }

    fn draw(rng: &mut Xoshiro256PlusPlus) -> Self {
        Self {
            arm: Arm {
                upper: rng.random_range(0.28..0.33),
                forearm: rng.random_range(0.32..0.38),
            },
            home: [rng.random_range(0.02..0.08), rng.random_range(0.33..0.37)],
            duration_s: rng.random_range(0.6..1.2),
            curvature_m: rng.random_range(-0.012..0.012),
            bands: [
                Band::draw(UPPER_MUSCLES, 0.0, rng),
                Band::draw(MUSCLES - UPPER_MUSCLES, 0.6, rng),
            ],
            strap: [rng.random_range(0.45..0.65), rng.random_range(0.25..0.4)],
        }
    }
}

/// Muscles of both segments: 6 under the upper-arm armband, 5 under the forearm armband.
const MUSCLES: usize = 11;
const UPPER_MUSCLES: usize = 6;

/// What the hand does over a stretch of time.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Rest {
        at: Vec2,
        /// `(start, end, level)` of an isometric contraction, s.
        isometric: Option<(f64, f64, f64)>,
    },
    Move {
        from: Vec2,
        to: Vec2,
        curvature: f64,
        /// This movement's gain on each muscle (upper-arm muscles, then forearm muscles): effort and
        /// recruitment vary from one repetition to the next.
        gains: [f64; MUSCLES],
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Stretch {
    start: f64,
    end: f64,
    phase: Phase,
}

/// Hand kinematics and muscle drive of a stretch at time `t`.
impl Stretch {
    fn hand(&self, t: f64) -> Vec2 {
        match self.phase {
            Phase::Rest { at, .. } => at,
            Phase::Move {
                from,
                to,
                curvature,
                ..
            } => {
                let s = minimum_jerk((t - self.start) / (self.end - self.start));
                let d = [to[0] - from[0], to[1] - from[1]];
                let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
                let n = [-d[1] / len, d[0] / len];
                let bow = curvature * (PI * s).sin();
                [
                    from[0] + d[0] * s + n[0] * bow,
                    from[1] + d[1] * s + n[1] * bow,
                ]
            }
        }
    }

    fn drive(&self, t: f64) -> Drive {
        match self.phase {
            Phase::Rest { isometric, .. } => Drive {
                isometric: isometric.map_or(0.0, |(a, b, level)| {
                    if (a..b).contains(&t) {
                        level * (PI * (t - a) / (b - a)).sin().powi(2)
                    } else {
                        0.0
                    }
                }),
                ..Drive::default()
            },
            Phase::Move {
                from, to, gains, ..
            } => {
                let tau = ((t - self.start) / (self.end - self.start)).clamp(0.0, 1.0);
                // ds/dτ peaks at 1.875 (τ = ½), d²s/dτ² at 10/√3 (τ = ½ ∓ √3/6).
                let speed = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / 1.875;
                let acceleration =
                    60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (10.0 / 3f64.sqrt());
                Drive {
                    direction: (to[1] - from[1]).atan2(to[0] - from[0]),
                    speed,
                    acceleration,
                    isometric: 0.0,
                    gains,
                }
            }
        }
    }
}

/// A protocol being laid out in time.
#[derive(Debug, Clone)]
struct Timeline {
    t: f64,
    stretches: Vec<Stretch>,
}

impl Timeline {
    fn frame(t: f64) -> usize {
        (t * FRAME_RATE_HZ).round() as usize
    }

    /// Rest at `at` for `seconds`; a rest longer than 1.2 s holds an isometric contraction with
    /// probability 0.3.
    fn rest(&mut self, at: Vec2, seconds: f64, rng: &mut Xoshiro256PlusPlus) {
        let isometric = (rng.random::<f64>() < 0.3 && seconds > 1.2).then(|| {
            let len = rng.random_range(0.4..0.8);
            let start = self.t + rng.random_range(0.3..seconds - len - 0.2);
            (start, start + len, rng.random_range(0.2..0.5))
        });
        self.push(seconds, Phase::Rest { at, isometric });
    }

    /// A minimum-jerk movement; returns its frames.
    fn movement(
        &mut self,
        from: Vec2,
        to: Vec2,
        seconds: f64,
        curvature: f64,
        rng: &mut Xoshiro256PlusPlus,
    ) -> std::ops::Range<usize> {
        let effort: f64 = rng.random_range(0.8..1.25);
        let recruitment = Normal::new(0.0f64, 0.2).expect("σ > 0");
        let gains = [(); MUSCLES].map(|_| effort * recruitment.sample(rng).exp());
        let range = Self::frame(self.t)..Self::frame(self.t + seconds);
        self.push(
            seconds,
            Phase::Move {
                from,
                to,
                curvature,
                gains,
            },
        );
        range
    }

    fn push(&mut self, seconds: f64, phase: Phase) {
        self.stretches.push(Stretch {
            start: self.t,
            end: self.t + seconds,
            phase,
        });
        self.t += seconds;
    }
}

/// A target of class `class` of `classes`, [`REACH_M`] from `start` give or take 8 mm, in its
/// direction give or take 6°.
fn target_from(start: Vec2, class: usize, classes: usize, rng: &mut Xoshiro256PlusPlus) -> Vec2 {
    let angle_jitter = Normal::new(0.0, 6f64.to_radians()).expect("σ > 0");
    let reach_jitter = Normal::new(0.0, 0.008).expect("σ > 0");
    let d = direction(class_angle(class, classes) + angle_jitter.sample(rng));
    let reach = REACH_M + reach_jitter.sample(rng);
    [start[0] + reach * d[0], start[1] + reach * d[1]]
}

/// Where the hand comes back to: near home (1 cm), not exactly to it.
fn near_home(home: Vec2, rng: &mut Xoshiro256PlusPlus) -> Vec2 {
    let return_jitter = Normal::new(0.0, 0.01).expect("σ > 0");
    [
        home[0] + return_jitter.sample(rng),
        home[1] + return_jitter.sample(rng),
    ]
}

/// A movement's curvature: the person's habit, give or take 6 mm.
fn bow(habit_m: f64, rng: &mut Xoshiro256PlusPlus) -> f64 {
    habit_m + Normal::new(0.0, 0.006).expect("σ > 0").sample(rng)
}

/// A session's protocol laid out in time, with its trials: 2-2.5 s of rest, then per trial (in
/// shuffled order) home → target, 1.7-2.3 s on target, target → home, 1.5-2.5 s at home.
fn protocol(
    person: &Person,
    params: &SimParams,
    rng: &mut Xoshiro256PlusPlus,
) -> (Vec<Stretch>, Vec<Trial>) {
    let mut order: Vec<usize> = (0..params.classes)
        .flat_map(|c| std::iter::repeat_n(c, params.repetitions))
        .collect();
    order.shuffle(rng);
    let mut timeline = Timeline {
        t: 0.0,
        stretches: Vec::new(),
    };
    let mut trials = Vec::new();
    let mut start = person.home;
    timeline.rest(start, rng.random_range(2.0..2.5), rng);
    for class in order {
        let target = target_from(start, class, params.classes, rng);
        let back_home = near_home(person.home, rng);
        let mut duration = || person.duration_s * rng.random_range(0.9..1.1);
        let (out, back) = (duration(), duration());
        let curvature = bow(person.curvature_m, rng);
        let forward = timeline.movement(start, target, out, curvature, rng);
        timeline.rest(target, rng.random_range(1.7..2.3), rng);
        let curvature = bow(person.curvature_m, rng);
        let backward = timeline.movement(target, back_home, back, curvature, rng);
        timeline.rest(back_home, rng.random_range(1.5..2.5), rng);
        start = back_home;
        trials.push(Trial {
            class,
            forward: Some(forward),
            backward: Some(backward),
            cued: None,
        });
    }
    (timeline.stretches, trials)
}

/// Small involuntary hand motion: slow postural sway plus physiological tremor, m.
#[derive(Debug, Clone, PartialEq)]
struct Sway {
    /// `(amplitude m, frequency Hz, phase x, phase y)`.
    components: Vec<(f64, f64, f64, f64)>,
}

impl Sway {
    fn draw(rng: &mut Xoshiro256PlusPlus) -> Self {
        let mut components: Vec<(f64, f64, f64, f64)> = (0..3)
            .map(|_| {
                (
                    rng.random_range(2e-4..6e-4),
                    rng.random_range(0.2..1.2),
                    rng.random_range(0.0..2.0 * PI),
                    rng.random_range(0.0..2.0 * PI),
                )
            })
            .collect();
        components.push((
            rng.random_range(2e-5..5e-5),
            rng.random_range(8.0..11.0),
            rng.random_range(0.0..2.0 * PI),
            rng.random_range(0.0..2.0 * PI),
        ));
        Self { components }
    }

    fn at(&self, t: f64) -> Vec2 {
        self.components
            .iter()
            .fold([0.0, 0.0], |acc, &(a, f, px, py)| {
                let w = 2.0 * PI * f * t;
                [acc[0] + a * (w + px).sin(), acc[1] + a * (w + py).sin()]
            })
    }
}

/// Segment angles `(φ_upper, φ_forearm)` and the world positions of the two armbands at `t`.
fn pose(person: &Person, hand: Vec2) -> ([f64; 2], [Vec2; 2]) {
    let (q1, q2) = person
        .arm
        .inverse(hand)
        .expect("targets are laid out within reach");
    let elbow = person.arm.elbow(q1);
    let upper = [elbow[0] * person.strap[0], elbow[1] * person.strap[0]];
    let fa = person.arm.forearm * person.strap[1];
    let fore = [
        elbow[0] + fa * (q1 + q2).cos(),
        elbow[1] + fa * (q1 + q2).sin(),
    ];
    ([q1, q1 + q2], [upper, fore])
}

/// Per-session sensor imperfections.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Imu {
    gyro_bias: [[f64; 3]; 2],
    accel_bias: [[f64; 3]; 2],
}

const GYRO_NOISE_RAD_S: f64 = 0.012;
const ACCEL_NOISE_G: f64 = 0.008;
/// Myo quantisation: gyro in 1/16 °/s, accelerometer in 1/2048 g.
const GYRO_LSB_RAD_S: f64 = PI / 180.0 / 16.0;
const ACCEL_LSB_G: f64 = 1.0 / 2048.0;

fn quantise(v: f64, lsb: f64) -> f64 {
    (v / lsb).round() * lsb
}

/// The stretch of `stretches` that holds time `t`, searched onwards from `cursor` (time only moves
/// forwards, so each search starts where the last one ended).
fn stretch_at(stretches: &[Stretch], t: f64, cursor: &mut usize) -> Stretch {
    while *cursor + 1 < stretches.len() && t >= stretches[*cursor].end {
        *cursor += 1;
    }
    stretches[*cursor]
}

/// Two armbands on a person's arm: what they measure of a timeline, one frame after the other.
/// Frame `f` reads the timeline up to `f / FRAME_RATE_HZ` plus its last raw EMG sample's 5 ms and
/// the electromechanical delay (EMG leads the movement it causes), never later: a timeline may
/// grow while it is measured, as long as it grows only beyond that.
#[derive(Debug, Clone)]
struct Body {
    person: Person,
    sway: Sway,
    imu: Imu,
    gyro_noise: Normal<f64>,
    accel_noise: Normal<f64>,
    envelopes: [[Envelope; ELECTRODES]; 2],
    activations: Vec<f64>,
    raw: [f64; ELECTRODES],
    emg: [[f64; ELECTRODES]; 2],
    kinematics: usize,
    drive: usize,
}

impl Body {
    /// Straps the armbands on: draws this session's sway and IMU biases.
    fn new(person: Person, rng: &mut Xoshiro256PlusPlus) -> Self {
        let sway = Sway::draw(rng);
        let bias = Normal::new(0.0, 0.01).expect("σ > 0");
        let mut biases = || {
            [
                [(); 3].map(|_| bias.sample(rng)),
                [(); 3].map(|_| bias.sample(rng)),
            ]
        };
        let imu = Imu {
            gyro_bias: biases(),
            accel_bias: biases(),
        };
        Self {
            person,
            sway,
            imu,
            gyro_noise: Normal::new(0.0, GYRO_NOISE_RAD_S).expect("σ > 0"),
            accel_noise: Normal::new(0.0, ACCEL_NOISE_G).expect("σ > 0"),
            envelopes: std::array::from_fn(|_| std::array::from_fn(|_| Envelope::new(EMG_RATE_HZ))),
            activations: Vec::with_capacity(UPPER_MUSCLES),
            raw: [0.0; ELECTRODES],
            emg: [[0.0; ELECTRODES]; 2],
            kinematics: 0,
            drive: 0,
        }
    }

    fn hand(&self, stretches: &[Stretch], t: f64, cursor: &mut usize) -> Vec2 {
        let h = stretch_at(stretches, t, cursor).hand(t);
        let s = self.sway.at(t);
        [h[0] + s[0], h[1] + s[1]]
    }

    /// Frame `f` of `stretches`, which end at `duration` s (infinity for an open timeline).
    fn frame(
        &mut self,
        f: usize,
        stretches: &[Stretch],
        duration: f64,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Frame {
        let raw_per_frame = (EMG_RATE_HZ / FRAME_RATE_HZ) as usize;
        let person = &self.person;
        for r in 0..raw_per_frame {
            let t = (f * raw_per_frame + r) as f64 / EMG_RATE_HZ;
            let lead = t + ELECTROMECHANICAL_DELAY_S;
            let drive =
                stretch_at(stretches, lead.min(duration - 1e-9), &mut self.drive).drive(lead);
            for (b, band) in person.bands.iter().enumerate() {
                self.activations.clear();
                let offset = if b == 0 { 0 } else { UPPER_MUSCLES };
                self.activations.extend(
                    band.muscles
                        .iter()
                        .enumerate()
                        .map(|(i, m)| m.activation(&drive, drive.gains[offset + i])),
                );
                band.raw(&self.activations, rng, &mut self.raw);
                for (k, e) in self.envelopes[b].iter_mut().enumerate() {
                    self.emg[b][k] = e.step(self.raw[k]);
                }
            }
        }
        // Central differences of the analytic path: joint rates and strap-point accelerations.
        let h = DIFFERENCE_STEP_S;
        let t = f as f64 / FRAME_RATE_HZ;
        let mut c = self.kinematics;
        let (angles_prev, pos_prev) = pose(person, self.hand(stretches, (t - h).max(0.0), &mut c));
        let mut c = self.kinematics;
        let now = self.hand(stretches, t, &mut c);
        self.kinematics = c;
        let (angles, pos) = pose(person, now);
        let (angles_next, pos_next) = pose(person, self.hand(stretches, t + h, &mut c));
        let mut frame: Frame = [0.0; CHANNELS];
        for (b, band) in Armband::ALL.iter().enumerate() {
            let rate = (angles_next[b] - angles_prev[b]) / (2.0 * h);
            let accel =
                [0, 1].map(|i| (pos_next[b][i] - 2.0 * pos[b][i] + pos_prev[b][i]) / (h * h) / G);
            // World → segment (x along the segment) → armband (rolled by its rotation about x).
            let (s, c) = angles[b].sin_cos();
            let seg = [
                c * accel[0] + s * accel[1],
                -s * accel[0] + c * accel[1],
                1.0,
            ];
            let (sr, cr) = person.bands[b].rotation.sin_cos();
            let gyro = [0.0, sr * rate, cr * rate];
            let force = [
                seg[0],
                cr * seg[1] + sr * seg[2],
                -sr * seg[1] + cr * seg[2],
            ];
            for i in 0..3 {
                frame[band.gyro().start + i] = quantise(
                    gyro[i] + self.imu.gyro_bias[b][i] + self.gyro_noise.sample(rng),
                    GYRO_LSB_RAD_S,
                );
                frame[band.accel().start + i] = quantise(
                    force[i] + self.imu.accel_bias[b][i] + self.accel_noise.sample(rng),
                    ACCEL_LSB_G,
                );
            }
            frame[band.emg()].copy_from_slice(&self.emg[b]);
        }
        frame
    }
}

/// Simulates every session of subject `subject` (0-based) of a seeded population.
pub fn simulate_subject(subject: usize, params: &SimParams) -> Result<Vec<Session>, SimulateError> {
    if params.classes != 4 && params.classes != 8 {
        return Err(SimulateError::Classes(params.classes));
    }
    if params.sessions == 0 || params.repetitions == 0 {
        return Err(SimulateError::Empty);
    }
    let (person, mut rng) = Person::of(subject, params.seed);
    (0..params.sessions)
        .map(|session| {
            let strapped = person.restrapped(&mut rng);
            Ok(simulate_session(
                &strapped, subject, session, params, &mut rng,
            ))
        })
        .collect()
}

fn simulate_session(
    person: &Person,
    index: usize,
    session: usize,
    params: &SimParams,
    rng: &mut Xoshiro256PlusPlus,
) -> Session {
    let (stretches, trials) = protocol(person, params, rng);
    let duration = stretches.last().map_or(0.0, |s| s.end);
    let mut body = Body::new(person.clone(), rng);
    let frames = (0..(duration * FRAME_RATE_HZ) as usize)
        .map(|f| body.frame(f, &stretches, duration, rng))
        .collect();
    Session {
        subject: format!("s{}", index + 1),
        session: session as u32,
        sample_rate_hz: FRAME_RATE_HZ,
        classes: class_names(params.classes),
        movement_class: None,
        frames,
        trials,
    }
}
