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

use std::ops::Range;

use crate::Frame;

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
    /// The result: `true` for MOTION.
    pub motion: Vec<bool>,
}

impl Segmentation {
    /// The MOTION runs as frame ranges, in time order. In the paper's protocol they alternate forward
    /// (home → target) and backward (target → home), starting forward.
    pub fn movements(&self) -> Vec<Range<usize>> {
        runs(&self.motion, true)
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
        self.segment_speed(&speed)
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
        let motion = motion_share
            .iter()
            .map(|&s| s > self.motion_fraction)
            .collect();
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
