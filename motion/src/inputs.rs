//! What the direction classifier reads per frame: the frame's 28 channels, and, for a
//! [`FeatureSet`] beyond the paper's, features the predictor derives from the stream.
//!
//! [`FeatureSet::RotationSinceOnset`] is each armband's rotation since the movement began,
//! integrated from the angular velocity that frames already carry: where the arm has turned so far
//! says where it is going, which the instantaneous channels only say late. It remembers nothing
//! from before the onset (it is the identity while the intention is REST), so it cannot learn the
//! posture at rest, which on recordings of one direction each would name the recording rather than
//! the direction.
//!
//! [`FeatureSet::TimeSinceOnset`] is how long the movement has lasted, pauses shorter than
//! [`BRIDGED_PAUSE_S`] included: in a task of phases, what the arm does 2 s into a repetition says
//! more than what it does at all. It carries no posture, but on a stream that never rests that long
//! (a continuous task) it counts on without bound, past any movement that training saw.
//!
//! Training computes the inputs with the same [`InputStage`] behind the same causal intention
//! filter as the predictor ([`input_rows`]), so the classifier is fitted on what it will see live.

use nalgebra::{UnitQuaternion, Vector3};

use crate::fsm::Intention;
use crate::model::IntentionModel;
use crate::predictor::IntentionFilter;
use crate::{Armband, CHANNELS, Frame, features::gyro_speed};

/// Entries of one armband's rotation matrix among the inputs.
const ROTATION_ENTRIES: usize = 9;

/// The shortest REST that ends a movement for [`FeatureSet::TimeSinceOnset`], seconds: shorter
/// pauses, such as most holds at a grasp, belong to the movement, as the repetition segmentation of
/// task recordings bridges them (which also bridges longer holds, by their sEMG).
pub const BRIDGED_PAUSE_S: f64 = 1.5;

/// The widest input of any [`FeatureSet`]: what the per-frame stack buffers hold.
pub const MAX_INPUTS: usize = CHANNELS + ROTATION_ENTRIES * Armband::ALL.len();

/// Which features the direction classifier reads.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum FeatureSet {
    /// The paper's: the frame's 28 channels (IMU and sEMG envelopes).
    #[default]
    Paper,
    /// The paper's, then each armband's rotation since the intention turned to MOTION, as the 9
    /// entries of its matrix row by row (upper arm, then forearm): 46 inputs.
    RotationSinceOnset,
    /// The paper's, then the seconds since the intention turned to MOTION, counted on through
    /// REST shorter than [`BRIDGED_PAUSE_S`] and 0 once a REST has lasted that long: 29 inputs.
    /// The mixtures then model what a class's arm does when, so a phase of a task that is the same
    /// for every target (the reach to a common start) and one that is not (the carry after the
    /// grasp) stop pooling into one density.
    TimeSinceOnset,
}

impl FeatureSet {
    /// Every set, the paper's first.
    pub const ALL: [FeatureSet; 3] = [
        FeatureSet::Paper,
        FeatureSet::RotationSinceOnset,
        FeatureSet::TimeSinceOnset,
    ];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            FeatureSet::Paper => "paper",
            FeatureSet::RotationSinceOnset => "rotation-since-onset",
            FeatureSet::TimeSinceOnset => "time-since-onset",
        }
    }

    /// Inputs per frame.
    pub const fn width(self) -> usize {
        match self {
            FeatureSet::Paper => CHANNELS,
            FeatureSet::RotationSinceOnset => MAX_INPUTS,
            FeatureSet::TimeSinceOnset => CHANNELS + 1,
        }
    }
}

/// A feature set name that is none of [`FeatureSet::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown feature set '{0}'; expected paper, rotation-since-onset or time-since-onset")]
pub struct UnknownFeatureSet(pub String);

impl core::str::FromStr for FeatureSet {
    type Err = UnknownFeatureSet;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| UnknownFeatureSet(s.to_string()))
    }
}

/// The running part of a [`FeatureSet`]: frames and the intention in, the classifier's inputs out.
#[derive(Debug, Clone, PartialEq)]
pub struct InputStage {
    set: FeatureSet,
    dt: f64,
    /// Each armband's rotation since the onset, body frame at the onset to body frame now.
    rotation: [UnitQuaternion<f64>; 2],
    /// Frames since the onset, 0 after a REST of `bridged_frames`.
    since_onset: u32,
    /// Frames of the REST so far, 0 in MOTION.
    rest_frames: u32,
    /// [`BRIDGED_PAUSE_S`] in frames.
    bridged_frames: u32,
}

impl InputStage {
    /// The stage of `set` on frames `sample_rate_hz` apart, at rest.
    pub fn new(set: FeatureSet, sample_rate_hz: f64) -> Self {
        Self {
            set,
            dt: 1.0 / sample_rate_hz,
            rotation: [UnitQuaternion::identity(); 2],
            since_onset: 0,
            rest_frames: 0,
            bridged_frames: (BRIDGED_PAUSE_S * sample_rate_hz).round() as u32,
        }
    }

    /// One frame and the intention the predictor read from it: its inputs into
    /// `inputs[..set.width()]`, the frame's channels and then the set's derived features. Does not
    /// allocate.
    #[inline]
    pub fn step(&mut self, frame: &Frame, intention: Intention, inputs: &mut [f64]) {
        inputs[..CHANNELS].copy_from_slice(frame);
        match self.set {
            FeatureSet::Paper => {}
            FeatureSet::RotationSinceOnset => self.rotate(frame, intention, inputs),
            FeatureSet::TimeSinceOnset => {
                self.count(intention);
                inputs[CHANNELS] = f64::from(self.since_onset) * self.dt;
            }
        }
    }

    /// Advances the frames since the onset, counted from the first MOTION frame: on in MOTION and
    /// in a pause, 0 once a REST has lasted `bridged_frames` or before any MOTION.
    fn count(&mut self, intention: Intention) {
        match intention {
            Intention::Motion => {
                self.rest_frames = 0;
                self.since_onset = self.since_onset.saturating_add(1);
            }
            Intention::Rest => {
                self.rest_frames = self.rest_frames.saturating_add(1);
                self.since_onset =
                    if self.since_onset == 0 || self.rest_frames >= self.bridged_frames {
                        0
                    } else {
                        self.since_onset.saturating_add(1)
                    };
            }
        }
    }

    /// Each armband's rotation since the onset into `inputs[CHANNELS..MAX_INPUTS]`. While REST it
    /// is the identity; from the first MOTION frame on it integrates `R ← R·exp([ω dt]×)` with the
    /// frame's body-frame angular velocity, the exact exponential of a constant rate over the
    /// frame.
    fn rotate(&mut self, frame: &Frame, intention: Intention, inputs: &mut [f64]) {
        for band in Armband::ALL {
            let rotation = &mut self.rotation[band.index()];
            *rotation = match intention {
                Intention::Rest => UnitQuaternion::identity(),
                Intention::Motion => {
                    let g = &frame[band.gyro()];
                    let turn = Vector3::new(g[0], g[1], g[2]) * self.dt;
                    let mut turned = *rotation * UnitQuaternion::from_scaled_axis(turn);
                    turned.renormalize_fast();
                    turned
                }
            };
            let matrix = rotation.to_rotation_matrix();
            let at = CHANNELS + ROTATION_ENTRIES * band.index();
            for (r, row) in inputs[at..at + ROTATION_ENTRIES]
                .chunks_exact_mut(3)
                .enumerate()
            {
                for (c, entry) in row.iter_mut().enumerate() {
                    *entry = matrix[(r, c)];
                }
            }
        }
    }

    /// Forgets the stream: back to rest.
    pub fn reset(&mut self) {
        self.rotation = [UnitQuaternion::identity(); 2];
        self.since_onset = 0;
        self.rest_frames = 0;
    }
}

/// A recording's inputs for `set`, row by row (`frames.len() × set.width()`), computed as the
/// predictor computes them: the intention from `intention`'s causal filter and detector, started
/// at the recording's first frame. Frames must be checked ([`validate_frame`](crate::features::validate_frame)).
pub fn input_rows(
    intention: &IntentionModel,
    set: FeatureSet,
    sample_rate_hz: f64,
    frames: &[Frame],
) -> Vec<f64> {
    let width = set.width();
    let mut rows = vec![0.0; frames.len() * width];
    if set == FeatureSet::Paper {
        for (row, frame) in rows.chunks_exact_mut(width).zip(frames) {
            row.copy_from_slice(frame);
        }
        return rows;
    }
    let mut filter = IntentionFilter::new(intention);
    let mut stage = InputStage::new(set, sample_rate_hz);
    for (row, frame) in rows.chunks_exact_mut(width).zip(frames) {
        let (_, p_motion) = filter.step(gyro_speed(frame));
        stage.step(frame, Intention::of(p_motion), row);
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::FRAC_PI_2;

    fn rotation_of(inputs: &[f64], band: Armband) -> [f64; 9] {
        let at = CHANNELS + ROTATION_ENTRIES * band.index();
        inputs[at..at + 9].try_into().unwrap()
    }

    #[test]
    fn a_constant_rate_integrates_to_its_rotation_and_rest_resets_it() {
        let mut sut = InputStage::new(FeatureSet::RotationSinceOnset, 100.0);
        let mut frame = [0.0; CHANNELS];
        frame[2] = FRAC_PI_2; // the upper arm turns about its z axis at 90°/s
        frame[14] = -FRAC_PI_2; // the forearm about its x axis, the other way
        frame[20] = 7.0;
        let mut inputs = [f64::NAN; MAX_INPUTS];
        for _ in 0..100 {
            sut.step(&frame, Intention::Motion, &mut inputs);
        }
        assert_eq!(&inputs[..CHANNELS], &frame[..]);
        // After one second, 90° about z: x → y.
        let expected = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        for (got, want) in rotation_of(&inputs, Armband::UpperArm).iter().zip(expected) {
            assert!((got - want).abs() < 1e-12, "{got} against {want}");
        }
        // −90° about x: y → −z.
        let expected = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0];
        for (got, want) in rotation_of(&inputs, Armband::Forearm).iter().zip(expected) {
            assert!((got - want).abs() < 1e-12, "{got} against {want}");
        }
        sut.step(&frame, Intention::Rest, &mut inputs);
        let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        assert_eq!(rotation_of(&inputs, Armband::UpperArm), identity);
        assert_eq!(rotation_of(&inputs, Armband::Forearm), identity);
    }

    #[test]
    fn rotations_compose_in_the_body_frame() {
        // 90° about x, then 90° about the turned body's own z: R = Rx(90°)·Rz(90°).
        let mut sut = InputStage::new(FeatureSet::RotationSinceOnset, 10.0);
        let mut inputs = [0.0; MAX_INPUTS];
        let mut frame = [0.0; CHANNELS];
        frame[0] = FRAC_PI_2 * 10.0;
        sut.step(&frame, Intention::Motion, &mut inputs);
        frame[0] = 0.0;
        frame[2] = FRAC_PI_2 * 10.0;
        sut.step(&frame, Intention::Motion, &mut inputs);
        // Rx(90°) = [[1,0,0],[0,0,-1],[0,1,0]], Rz(90°) = [[0,-1,0],[1,0,0],[0,0,1]].
        let expected = [0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0];
        for (got, want) in rotation_of(&inputs, Armband::UpperArm).iter().zip(expected) {
            assert!((got - want).abs() < 1e-12, "{got} against {want}");
        }
    }

    /// The seconds since the onset after each of `intentions`, at 100 Hz.
    fn times_since_onset(intentions: &[(Intention, usize)]) -> Vec<f64> {
        let mut sut = InputStage::new(FeatureSet::TimeSinceOnset, 100.0);
        let frame: Frame = core::array::from_fn(|c| c as f64);
        let mut inputs = [f64::NAN; MAX_INPUTS];
        let mut times = Vec::new();
        for &(intention, frames) in intentions {
            for _ in 0..frames {
                sut.step(&frame, intention, &mut inputs);
                assert_eq!(&inputs[..CHANNELS], &frame[..]);
                assert!(inputs[CHANNELS + 1].is_nan(), "writes past its width");
            }
            times.push(inputs[CHANNELS]);
        }
        times
    }

    #[test]
    fn time_since_onset_counts_through_a_short_pause_and_restarts_after_a_long_one() {
        use Intention::{Motion, Rest};
        let times = times_since_onset(&[
            (Rest, 30),    // before any movement
            (Motion, 150), // 1.5 s in
            (Rest, 149),   // a hold at a grasp, one frame short of the bridged pause
            (Motion, 1),   // the carry: the same movement, 3 s in
            (Rest, 150),   // a rest as long as the bridged pause
            (Motion, 1),   // the next movement
        ]);
        let expected = [0.0, 1.5, 2.99, 3.0, 0.0, 0.01];
        for (got, want) in times.iter().zip(expected) {
            assert!((got - want).abs() < 1e-12, "{times:?} against {expected:?}");
        }
        assert_eq!(FeatureSet::TimeSinceOnset.width(), 29);
    }

    #[test]
    fn reset_forgets_the_movement_in_progress() {
        let mut sut = InputStage::new(FeatureSet::TimeSinceOnset, 100.0);
        let frame = [0.0; CHANNELS];
        let mut inputs = [0.0; MAX_INPUTS];
        for _ in 0..10 {
            sut.step(&frame, Intention::Motion, &mut inputs);
        }
        sut.reset();
        sut.step(&frame, Intention::Rest, &mut inputs);
        assert_eq!(inputs[CHANNELS], 0.0);
        sut.step(&frame, Intention::Motion, &mut inputs);
        assert!((inputs[CHANNELS] - 0.01).abs() < 1e-15);
    }

    #[test]
    fn the_papers_set_is_the_frame_and_names_parse_back() {
        let mut sut = InputStage::new(FeatureSet::Paper, 100.0);
        let frame: Frame = core::array::from_fn(|c| c as f64);
        let mut inputs = [f64::NAN; MAX_INPUTS];
        sut.step(&frame, Intention::Motion, &mut inputs);
        assert_eq!(&inputs[..FeatureSet::Paper.width()], &frame[..]);
        for set in FeatureSet::ALL {
            assert_eq!(set.name().parse::<FeatureSet>(), Ok(set));
        }
        let err = "orientation".parse::<FeatureSet>().unwrap_err();
        assert!(err.to_string().contains("time-since-onset"), "{err}");
        assert_eq!(FeatureSet::RotationSinceOnset.width(), 46);
    }
}
