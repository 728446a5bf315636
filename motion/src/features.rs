//! Per-frame features shared by the offline and the online paths.

use crate::{Armband, CHANNELS, Frame};

/// Largest angular velocity a frame may carry, rad/s: the Myo gyro's ±2000 °/s range.
pub const GYRO_LIMIT_RAD_S: f64 = 2000.0 * std::f64::consts::PI / 180.0;

/// Largest specific force a frame may carry, g: the Myo accelerometer's ±16 g range.
pub const ACCEL_LIMIT_G: f64 = 16.0;

/// Largest sEMG envelope, in the armband's raw int8 units (|sample| ≤ 128).
pub const EMG_LIMIT: f64 = 128.0;

/// A frame value that no armband can produce.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// NaN or infinite.
    #[error("channel {channel} is not finite")]
    NotFinite {
        /// Channel index.
        channel: usize,
    },
    /// Outside the sensor's physical range (envelopes below 0 included).
    #[error("channel {channel} = {value} is outside the sensor's range")]
    OutOfRange {
        /// Channel index.
        channel: usize,
        /// The value.
        value: f64,
    },
}

/// The range of every channel, in frame order: what [`validate_frame`] checks.
const CHANNEL_RANGES: [(f64, f64); CHANNELS] = {
    let mut ranges = [(0.0, 0.0); CHANNELS];
    let mut b = 0;
    while b < Armband::ALL.len() {
        let band = Armband::ALL[b];
        let mut c = band.gyro().start;
        while c < band.gyro().end {
            ranges[c] = (-GYRO_LIMIT_RAD_S, GYRO_LIMIT_RAD_S);
            c += 1;
        }
        c = band.accel().start;
        while c < band.accel().end {
            ranges[c] = (-ACCEL_LIMIT_G, ACCEL_LIMIT_G);
            c += 1;
        }
        c = band.emg().start;
        while c < band.emg().end {
            ranges[c] = (0.0, EMG_LIMIT);
            c += 1;
        }
        b += 1;
    }
    ranges
};

/// Checks every channel against the sensors' ranges: a frame that fails is dropped by the predictor,
/// never filtered, so one corrupt sample cannot poison the filter and HMM state.
///
/// Every frame takes one pass without branches (NaN and infinities fail its comparisons too); only
/// a frame that fails it is searched, channel by channel, for the error to report.
pub fn validate_frame(frame: &Frame) -> Result<(), FrameError> {
    let fits = frame
        .iter()
        .zip(&CHANNEL_RANGES)
        .fold(true, |fits, (v, (lo, hi))| fits & (*v >= *lo) & (*v <= *hi));
    if fits {
        return Ok(());
    }
    for band in Armband::ALL {
        for (range, lo, hi) in [
            (band.gyro(), -GYRO_LIMIT_RAD_S, GYRO_LIMIT_RAD_S),
            (band.accel(), -ACCEL_LIMIT_G, ACCEL_LIMIT_G),
            (band.emg(), 0.0, EMG_LIMIT),
        ] {
            for channel in range {
                let value = frame[channel];
                if !value.is_finite() {
                    return Err(FrameError::NotFinite { channel });
                }
                if !(lo..=hi).contains(&value) {
                    return Err(FrameError::OutOfRange { channel, value });
                }
            }
        }
    }
    debug_assert_eq!(frame.len(), CHANNELS);
    Ok(())
}

/// The motion-intention observable before filtering: the sum of the angular-velocity magnitudes of
/// the two armbands, in rad/s. It grows with any whole-arm movement whatever its direction, and it
/// ignores sEMG on purpose: isometric contractions at rest would look like motion.
#[inline]
pub fn gyro_speed(frame: &Frame) -> f64 {
    Armband::ALL
        .iter()
        .map(|band| {
            let g = &frame[band.gyro()];
            (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gyro_speed_sums_both_magnitudes() {
        let mut frame = [7.0; 28];
        frame[0..3].copy_from_slice(&[3.0, 4.0, 0.0]);
        frame[14..17].copy_from_slice(&[0.0, 0.0, -2.0]);
        assert_eq!(gyro_speed(&frame), 7.0);
    }

    #[test]
    fn impossible_frames_fail() {
        let mut frame = [0.0; 28];
        assert_eq!(validate_frame(&frame), Ok(()));
        frame[20] = -1.0;
        assert_eq!(
            validate_frame(&frame),
            Err(FrameError::OutOfRange {
                channel: 20,
                value: -1.0
            })
        );
        frame[20] = 0.0;
        frame[4] = f64::NAN;
        assert_eq!(
            validate_frame(&frame),
            Err(FrameError::NotFinite { channel: 4 })
        );
        frame[4] = 40.0;
        assert!(validate_frame(&frame).is_err());
    }
}
