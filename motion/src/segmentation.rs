//! Offline REST/MOTION segmentation: the ground truth that training and evaluation use.
//!
//! The paper's procedure is two cascaded stages, each a filter followed by a threshold, applied to the
//! summed gyro magnitudes of both armbands ([`gyro_speed`]):
//!
//! 1. zero-phase Butterworth band-pass (order 4, 0.01-3 Hz), then threshold 1 = mean + 6·std of the
//!    band-passed signal over a reference stretch known to be rest (the first and last second);
//! 2. a 1 s centred moving average of the stage-1 decision (0/1), then threshold 2 = 0.1.
//!
//! Stage 2 works on the 0/1 output of stage 1, so threshold 2 is a fraction of the window (at least
//! 10 % of the surrounding second above threshold 1) and needs no rescaling for signals in other units.
//! It removes isolated spikes and bridges short dips inside a movement; it also widens each movement by
//! up to `window·(½ − threshold 2)` on each side (0.4 s with the defaults), which offline onset times
//! inherit. Recordings without rest at their ends (the real two-Myo files) need
//! [`RestReference::Quietest`] and a shorter window: the same procedure, other parameters.
//! Tasks that pause inside a repetition (a grasp between reach and carry) can bridge those pauses
//! afterwards, by their length ([`SegmentationParams::merge_gap_s`]) or by the muscles holding
//! through them ([`SegmentationParams::hold_emg_ratio`]), so that a repetition is one movement.

use std::ops::Range;

use crate::{Armband, Frame};

use crate::dsp::{
    ButterworthError, FilterBand, SosFilterError, butterworth, moving_average, sosfiltfilt,
};
use crate::features::gyro_speed;

/// Where the rest level of threshold 1 is measured.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestReference {
    /// The first and the last `seconds` of the session, where the protocol has the subject at rest.
    SessionEnds {
        /// Length of each end, s.
        seconds: f64,
    },
    /// The samples of the band-passed signal at or below its `percentile` (0-100): for recordings
    /// with no rest at either end.
    Quietest {
        /// Percentile, 0 < p < 100.
        percentile: f64,
    },
}

/// Parameters of the segmentation; [`Default`] gives the paper's.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SegmentationParams {
    /// Sample rate of the frames, Hz.
    pub sample_rate_hz: f64,
    /// Butterworth prototype order of the band-pass (the filter has twice as many poles).
    pub order: usize,
    /// Lower band edge, Hz.
    pub low_hz: f64,
    /// Upper band edge, Hz.
    pub high_hz: f64,
    /// Where the rest level is measured.
    pub rest_reference: RestReference,
    /// Threshold 1 = rest mean + `rest_sigmas`·rest std.
    pub rest_sigmas: f64,
    /// Window of the stage-2 moving average, s.
    pub window_s: f64,
    /// Threshold 2, the fraction of the window above threshold 1 that makes a sample MOTION, 0-1.
    pub motion_fraction: f64,
    /// A REST run shorter than this between two MOTION runs becomes MOTION, s; 0, the paper's,
    /// bridges nothing. For tasks that pause inside a repetition (a grasp between a reach and a
    /// carry), so that the repetition is one movement, with the onset of its first part.
    #[serde(default)]
    pub merge_gap_s: f64,
    /// A pause between two MOTION runs during which the muscles hold — the mean summed sEMG
    /// envelope of both armbands over the pause above this many times the session's quiet level
    /// (its 10th percentile) — becomes MOTION, however long: a hand holding what it grasped is
    /// not at rest. 0, the paper's, bridges no pause for its sEMG. Only [`Self::segment`] sees
    /// the sEMG; [`Self::segment_speed`] bridges by [`Self::merge_gap_s`] alone.
    #[serde(default)]
    pub hold_emg_ratio: f64,
}

impl Default for SegmentationParams {
    fn default() -> Self {
        Self {
            sample_rate_hz: 100.0,
            order: 4,
            low_hz: 0.01,
            high_hz: 3.0,
            rest_reference: RestReference::SessionEnds { seconds: 1.0 },
            rest_sigmas: 6.0,
            window_s: 1.0,
            motion_fraction: 0.1,
            merge_gap_s: 0.0,
            hold_emg_ratio: 0.0,
        }
    }
}

/// Why a session could not be segmented.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SegmentationError {
    /// The band-pass could not be designed from the parameters.
    #[error("segmentation band-pass: {0}")]
    Filter(#[from] ButterworthError),
    /// The session is too short to filter.
    #[error("segmentation filter: {0}")]
    Signal(#[from] SosFilterError),
    /// A gyro value is NaN or infinite.
    #[error("frame {frame}: gyro value is not finite; repair or drop the recording")]
    NotFinite {
        /// Index of the frame.
        frame: usize,
    },
    /// A parameter is out of its range.
    #[error("segmentation parameter {name} = {value} is out of range ({range})")]
    BadParameter {
        /// Field name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range.
        range: &'static str,
    },
    /// The session is shorter than its two rest ends.
    #[error("session of {len} frames is shorter than its two rest references of {need} frames")]
    TooShortForRest {
        /// Frames in the session.
        len: usize,
        /// Frames both rest ends need.
        need: usize,
    },
}

/// The segmentation of one session.
#[derive(Debug, Clone, PartialEq)]
pub struct Segmentation {
    /// The band-passed gyro speed, rad/s.
    pub filtered: Vec<f64>,
    /// Threshold 1 in the units of `filtered`.
    pub threshold: f64,
    /// Stage-2 moving average of the stage-1 decision, 0-1.
    pub motion_share: Vec<f64>,
    /// The result: `true` for MOTION, where `motion_share` is above threshold 2 or a pause
    /// between two movements was bridged.
    pub motion: Vec<bool>,
}

impl Segmentation {
    /// The MOTION runs as frame ranges, in time order. In the paper's protocol they alternate forward
    /// (home → target) and backward (target → home), starting forward.
    pub fn movements(&self) -> Vec<Range<usize>> {
        runs(&self.motion, true)
    }
}

/// Turns into MOTION the pauses of `motion` between two movements that `bridged` picks; the rest
/// before the first movement and after the last stays.
fn bridge_pauses(motion: &mut [bool], bridged: impl Fn(&Range<usize>) -> bool) {
    for pause in runs(motion, false) {
        if pause.start > 0 && pause.end < motion.len() && bridged(&pause) {
            motion[pause].fill(true);
        }
    }
}

/// The maximal runs of `value` in `mask`, as index ranges.
pub fn runs(mask: &[bool], value: bool) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, &m) in mask.iter().enumerate() {
        match (m == value, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push(s..i);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(s..mask.len());
    }
    out
}

impl SegmentationParams {
    fn check(&self) -> Result<(), SegmentationError> {
        let bad = |name, value, range| Err(SegmentationError::BadParameter { name, value, range });
        if !(self.rest_sigmas.is_finite() && self.rest_sigmas >= 0.0) {
            return bad("rest_sigmas", self.rest_sigmas, "≥ 0");
        }
        if !(self.window_s.is_finite() && self.window_s >= 0.0) {
            return bad("window_s", self.window_s, "≥ 0 s");
        }
        if !(self.merge_gap_s.is_finite() && self.merge_gap_s >= 0.0) {
            return bad("merge_gap_s", self.merge_gap_s, "≥ 0 s");
        }
        if !(self.hold_emg_ratio.is_finite() && self.hold_emg_ratio >= 0.0) {
            return bad("hold_emg_ratio", self.hold_emg_ratio, "≥ 0");
        }
        if !(0.0..1.0).contains(&self.motion_fraction) {
            return bad("motion_fraction", self.motion_fraction, "0 ≤ f < 1");
        }
        match self.rest_reference {
            RestReference::SessionEnds { seconds } if !(seconds.is_finite() && seconds > 0.0) => {
                bad("rest_reference.seconds", seconds, "> 0 s")
            }
            RestReference::Quietest { percentile } if !(percentile > 0.0 && percentile < 100.0) => {
                bad("rest_reference.percentile", percentile, "0 < p < 100")
            }
            _ => Ok(()),
        }
    }

    /// Segments a session of frames into REST and MOTION.
    pub fn segment(&self, frames: &[Frame]) -> Result<Segmentation, SegmentationError> {
        let speed: Vec<f64> = frames.iter().map(gyro_speed).collect();
        let mut segmentation = self.segment_speed(&speed)?;
        if self.hold_emg_ratio > 0.0 {
            self.bridge_holds(frames, &mut segmentation.motion);
        }
        Ok(segmentation)
    }

    /// Turns the pauses of `motion` during which the muscles hold ([`Self::hold_emg_ratio`]) into
    /// MOTION. A session whose quiet sEMG level is 0 (no sEMG recorded) has no holds.
    fn bridge_holds(&self, frames: &[Frame], motion: &mut [bool]) {
        let emg: Vec<f64> = frames
            .iter()
            .map(|f| {
                Armband::ALL
                    .iter()
                    .map(|b| f[b.emg()].iter().sum::<f64>())
                    .sum()
            })
            .collect();
        let mut sorted = emg.clone();
        sorted.sort_by(f64::total_cmp);
        let quiet = sorted.get(sorted.len() / 10).copied().unwrap_or(0.0);
        if quiet.is_nan() || quiet <= 0.0 {
            return;
        }
        bridge_pauses(motion, |pause| {
            emg[pause.clone()].iter().sum::<f64>() / pause.len() as f64
                > self.hold_emg_ratio * quiet
        });
    }

    /// Segments a precomputed gyro-speed signal (rad/s, one value per frame).
    pub fn segment_speed(&self, speed: &[f64]) -> Result<Segmentation, SegmentationError> {
        self.check()?;
        if let Some(frame) = speed.iter().position(|v| !v.is_finite()) {
            return Err(SegmentationError::NotFinite { frame });
        }
        let band = FilterBand::BandPass {
            low: self.low_hz,
            high: self.high_hz,
        };
        let sos = butterworth(self.order, band, self.sample_rate_hz)?;
        let filtered = sosfiltfilt(&sos, speed)?;

        let rest = self.rest_samples(&filtered)?;
        let mean = rest.iter().sum::<f64>() / rest.len() as f64;
        let var = rest.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / rest.len() as f64;
        let threshold = mean + self.rest_sigmas * var.sqrt();

        let above: Vec<f64> = filtered
            .iter()
            .map(|&v| f64::from(u8::from(v > threshold)))
            .collect();
        let window = (self.window_s * self.sample_rate_hz).round() as usize;
        let motion_share = moving_average(&above, window);
        let mut motion: Vec<bool> = motion_share
            .iter()
            .map(|&s| s > self.motion_fraction)
            .collect();
        let gap = (self.merge_gap_s * self.sample_rate_hz).round() as usize;
        bridge_pauses(&mut motion, |pause| pause.len() < gap);
        Ok(Segmentation {
            filtered,
            threshold,
            motion_share,
            motion,
        })
    }

    fn rest_samples(&self, filtered: &[f64]) -> Result<Vec<f64>, SegmentationError> {
        match self.rest_reference {
            RestReference::SessionEnds { seconds } => {
                let n = ((seconds * self.sample_rate_hz).round() as usize).max(1);
                if 2 * n > filtered.len() {
                    return Err(SegmentationError::TooShortForRest {
                        len: filtered.len(),
                        need: 2 * n,
                    });
                }
                Ok([&filtered[..n], &filtered[filtered.len() - n..]].concat())
            }
            RestReference::Quietest { percentile } => {
                let mut sorted = filtered.to_vec();
                sorted.sort_by(f64::total_cmp);
                let keep = ((percentile / 100.0 * sorted.len() as f64).ceil() as usize).max(1);
                sorted.truncate(keep);
                Ok(sorted)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 30 s at 100 Hz: rest with a small tremor, three bell-shaped 1 s movements.
    fn session() -> (Vec<f64>, Vec<Range<usize>>) {
        let truth = vec![500..600, 1200..1300, 2000..2100];
        let speed = (0..3000)
            .map(|i| {
                let tremor = 0.02 * (i as f64 * 0.7).sin() + 0.01 * (i as f64 * 2.3).cos() + 0.05;
                let bell: f64 = truth
                    .iter()
                    .filter(|r| r.contains(&i))
                    .map(|r| {
                        2.0 * (std::f64::consts::PI * (i - r.start) as f64 / 100.0)
                            .sin()
                            .powi(2)
                    })
                    .sum();
                tremor + bell
            })
            .collect();
        (speed, truth)
    }

    #[test]
    fn finds_each_movement_around_its_true_span() {
        let (speed, truth) = session();
        let sut = SegmentationParams::default().segment_speed(&speed).unwrap();
        let found = sut.movements();
        assert_eq!(found.len(), truth.len(), "{found:?}");
        for (f, t) in found.iter().zip(&truth) {
            // Stage 2 widens by at most window·(½ − 0.1) = 40 samples a side.
            assert!(
                f.start <= t.start + 15 && f.start + 45 >= t.start,
                "{f:?} vs {t:?}"
            );
            assert!(f.end + 15 >= t.end && f.end <= t.end + 45, "{f:?} vs {t:?}");
        }
        assert!(sut.motion[..400].iter().all(|m| !m));
    }

    #[test]
    fn quietest_reference_works_without_rest_at_the_ends() {
        let (mut speed, _) = session();
        // Movement running into both ends: the paper's reference is contaminated.
        for (i, v) in speed.iter_mut().enumerate().take(100) {
            *v += 2.0 * (std::f64::consts::PI * i as f64 / 200.0).cos().powi(2);
        }
        let paper = SegmentationParams::default().segment_speed(&speed).unwrap();
        let quiet = SegmentationParams {
            rest_reference: RestReference::Quietest { percentile: 20.0 },
            ..Default::default()
        }
        .segment_speed(&speed)
        .unwrap();
        assert!(quiet.threshold < paper.threshold);
        assert_eq!(quiet.movements().len(), 4);
    }

    #[test]
    fn a_merge_gap_joins_the_parts_of_a_repetition_and_nothing_else() {
        let (mut speed, truth) = session();
        // A second part 1 s after the first movement, as a carry after a grasp.
        for (i, v) in speed.iter_mut().enumerate().skip(700).take(100) {
            *v += 2.0
                * (std::f64::consts::PI * (i - 700) as f64 / 100.0)
                    .sin()
                    .powi(2);
        }
        let apart = SegmentationParams::default().segment_speed(&speed).unwrap();
        assert_eq!(apart.movements().len(), 4);
        let joined = SegmentationParams {
            merge_gap_s: 2.0,
            ..Default::default()
        }
        .segment_speed(&speed)
        .unwrap();
        let found = joined.movements();
        assert_eq!(found.len(), 3, "{found:?}");
        // The onset is the first part's, the end the second's; the 4 s pause after stays REST.
        assert_eq!(found[0].start, apart.movements()[0].start);
        assert_eq!(found[0].end, apart.movements()[1].end);
        assert_eq!(found[1..], apart.movements()[2..]);
        assert!(found[0].start > 400 && found[2].end < truth[2].end + 100);
        let bad = SegmentationParams {
            merge_gap_s: -1.0,
            ..Default::default()
        };
        assert!(matches!(
            bad.segment_speed(&speed),
            Err(SegmentationError::BadParameter {
                name: "merge_gap_s",
                ..
            })
        ));
    }

    #[test]
    fn a_pause_while_the_muscles_hold_is_bridged_and_a_relaxed_one_is_not() {
        let (speed, _) = session();
        // Frames whose summed gyro speed is `speed` (all on the upper arm's x), sEMG at 1 but for
        // a hold at `hold` of 10 on every electrode.
        let frames = |hold: Range<usize>| -> Vec<Frame> {
            speed
                .iter()
                .enumerate()
                .map(|(i, &v)| {
                    let mut f = [0.0; crate::CHANNELS];
                    f[Armband::UpperArm.gyro().start] = v;
                    let level = if hold.contains(&i) { 10.0 } else { 1.0 };
                    for band in Armband::ALL {
                        f[band.emg()].fill(level);
                    }
                    f
                })
                .collect()
        };
        let params = SegmentationParams {
            hold_emg_ratio: 5.0,
            ..Default::default()
        };
        let apart = SegmentationParams::default()
            .segment(&frames(0..0))
            .unwrap()
            .movements();
        assert_eq!(apart.len(), 3);
        // Held through the pause between the first two movements: one movement of both.
        let held = params.segment(&frames(550..1250)).unwrap().movements();
        assert_eq!(held.len(), 2, "{held:?}");
        assert_eq!(held[0], apart[0].start..apart[1].end);
        // Relaxed, or held for only part of the pause (mean below 5x quiet): apart.
        assert_eq!(params.segment(&frames(0..0)).unwrap().movements(), apart);
        assert_eq!(
            params.segment(&frames(700..900)).unwrap().movements(),
            apart
        );
        // A hold in the rest before the first movement is rest.
        assert_eq!(params.segment(&frames(0..450)).unwrap().movements(), apart);
    }

    #[test]
    fn bad_input_fails() {
        let (mut speed, _) = session();
        let params = SegmentationParams::default();
        assert!(matches!(
            params.segment_speed(&speed[..20]),
            Err(SegmentationError::Signal(_))
        ));
        assert!(matches!(
            params.segment_speed(&speed[..150]),
            Err(SegmentationError::TooShortForRest {
                len: 150,
                need: 200
            })
        ));
        speed[42] = f64::NAN;
        assert_eq!(
            params.segment_speed(&speed),
            Err(SegmentationError::NotFinite { frame: 42 })
        );
        let bad = SegmentationParams {
            motion_fraction: 1.5,
            ..Default::default()
        };
        assert!(matches!(
            bad.segment_speed(&[0.0; 500]),
            Err(SegmentationError::BadParameter { .. })
        ));
    }

    #[test]
    fn runs_split_a_mask() {
        let mask = [true, true, false, true, false, false, true];
        assert_eq!(runs(&mask, true), vec![0..2, 3..4, 6..7]);
        assert_eq!(runs(&mask, false), vec![2..3, 4..6]);
    }
}
