//! What a value in a model file may plausibly be.
//!
//! A model is fitted on frames of an armband, so every number in it has a scale that the sensor sets:
//! gyro speeds of a few rad/s (a Myo saturates at 2000 °/s ≈ 35 rad/s), accelerations of a few g,
//! sEMG envelopes of at most 128 counts, and reduced features of order 1-100 (standardised channels or
//! projections of them). A value far beyond that is not a fit of any recording but a corrupted or
//! hand-edited file; it would be used without complaint and silently score near 0 %, so loading
//! refuses it. The bounds are orders of magnitude wider than anything training writes.

/// Largest magnitude of a level in channel or feature units: a mean, an offset, an emission mean, a
/// gyro speed. 10⁶ is four orders above the largest raw channel value (128 sEMG counts) and above any
/// standardised feature.
pub const MAX_LEVEL: f64 = 1e6;

/// Largest variance (or covariance entry) in the same units: [`MAX_LEVEL`]².
pub const MAX_VARIANCE: f64 = MAX_LEVEL * MAX_LEVEL;

/// Largest magnitude of a weight of a linear map (standardisation, PCA, Fisher projection). Training
/// refuses a channel whose standard deviation is below 10⁻¹² of its scale, so no fitted weight is
/// larger than 10¹².
pub const MAX_WEIGHT: f64 = 1e12;

/// How far a probability vector (start distribution, transition row, mixture weights) may sum from 1.
/// Fitted vectors sum to 1 within 10⁻¹⁵; 10⁻⁶ leaves room for a hand-written file of short decimals.
pub const PROBABILITY_SUM_TOLERANCE: f64 = 1e-6;

/// Highest frame rate a model may be trained at: the armbands stream at 50-200 Hz, frames at 100 Hz.
pub const MAX_SAMPLE_RATE_HZ: f64 = 1e5;

/// Whether `value` is finite and of magnitude at most `bound`.
pub fn within(value: f64, bound: f64) -> bool {
    value.is_finite() && value.abs() <= bound
}

/// Whether `p` holds probabilities in [0, 1] that sum to 1 within [`PROBABILITY_SUM_TOLERANCE`].
pub fn is_probability_vector(p: &[f64]) -> bool {
    p.iter().all(|v| (0.0..=1.0).contains(v))
        && (p.iter().sum::<f64>() - 1.0).abs() <= PROBABILITY_SUM_TOLERANCE
}
