//! Cascades of second-order sections: causal streaming and zero-phase offline filtering.

/// One biquad, `H(z) = (b₀ + b₁z⁻¹ + b₂z⁻²) / (1 + a₁z⁻¹ + a₂z⁻²)`, stored with `a₀ = 1`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Section {
    b: [f64; 3],
    a: [f64; 3],
}

impl Section {
    /// A section from numerator `b` and denominator `a`; both are divided by `a₀`.
    pub fn new(b: [f64; 3], a: [f64; 3]) -> Self {
        let a0 = a[0];
        Self {
            b: b.map(|v| v / a0),
            a: a.map(|v| v / a0),
        }
    }

    /// Numerator coefficients `b₀, b₁, b₂`.
    pub fn b(&self) -> [f64; 3] {
        self.b
    }

    /// Denominator coefficients `1, a₁, a₂`.
    pub fn a(&self) -> [f64; 3] {
        self.a
    }

    pub(super) fn scale_numerator(&mut self, k: f64) {
        self.b = self.b.map(|v| v * k);
    }

    /// The largest magnitude of the section's poles, the roots of `z² + a₁z + a₂`: `√a₂` for a
    /// complex pair (their product is `a₂`), `(|a₁| + √(a₁² − 4a₂)) / 2` for real ones. NaN when a
    /// coefficient is not finite.
    pub fn pole_magnitude(&self) -> f64 {
        let [_, a1, a2] = self.a;
        let discriminant = a1 * a1 - 4.0 * a2;
        if discriminant < 0.0 {
            a2.sqrt()
        } else {
            (a1.abs() + discriminant.sqrt()) / 2.0
        }
    }

    /// Gain at DC, `H(1)`.
    pub fn dc_gain(&self) -> f64 {
        self.b.iter().sum::<f64>() / self.a.iter().sum::<f64>()
    }

    /// The delay-line state that a constant unit input holds forever (scipy's `lfilter_zi` for one
    /// section): solves `(I − Aᵀ) z = b[1..] − a[1..]·b₀` for the transposed direct form II.
    fn unit_steady_state(&self) -> [f64; 2] {
        let [b0, b1, b2] = self.b;
        let [_, a1, a2] = self.a;
        let (r0, r1) = (b1 - a1 * b0, b2 - a2 * b0);
        // [[1 + a1, -1], [a2, 1]] · z = r
        let z0 = (r0 + r1) / (1.0 + a1 + a2);
        [z0, r1 - a2 * z0]
    }

    /// One step of the transposed direct form II:
    /// `y = b₀x + s₀; s₀ ← b₁x − a₁y + s₁; s₁ ← b₂x − a₂y`.
    #[inline]
    fn step(&self, state: &mut [f64; 2], x: f64) -> f64 {
        let y = self.b[0] * x + state[0];
        state[0] = self.b[1] * x - self.a[1] * y + state[1];
        state[1] = self.b[2] * x - self.a[2] * y;
        y
    }
}

/// Why a cascade could not filter a signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SosFilterError {
    /// The cascade has no section.
    #[error("the filter has no second-order section")]
    Empty,
    /// The zero-phase filter pads both ends by `padlen` samples and needs a longer signal.
    #[error("zero-phase filtering needs more than {padlen} samples, the signal has {len}")]
    TooShort {
        /// Samples in the signal.
        len: usize,
        /// Samples of odd padding on each side.
        padlen: usize,
    },
}

/// A section whose poles are not strictly inside the unit circle: its output grows without bound
/// (or, on the circle, never forgets a disturbance), whatever the input.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum UnstableSection {
    /// A pole on or outside the unit circle.
    #[error("sections[{section}]: pole magnitude {magnitude:?} ≥ 1, the filter is unstable")]
    Pole {
        /// Index of the section in the cascade.
        section: usize,
        /// Its largest pole magnitude.
        magnitude: f64,
    },
    /// A coefficient that is NaN or infinite.
    #[error("sections[{section}]: a coefficient is not finite")]
    NotFinite {
        /// Index of the section in the cascade.
        section: usize,
    },
}

/// Checks that every section of a cascade is stable: finite coefficients and every pole strictly
/// inside the unit circle. The one stability check, for designed filters and for filters read from
/// a file alike.
pub fn check_stable(sections: &[Section]) -> Result<(), UnstableSection> {
    for (section, s) in sections.iter().enumerate() {
        if !s.b.iter().chain(&s.a).all(|v| v.is_finite()) {
            return Err(UnstableSection::NotFinite { section });
        }
        let magnitude = s.pole_magnitude();
        if magnitude >= 1.0 {
            return Err(UnstableSection::Pole { section, magnitude });
        }
    }
    Ok(())
}

/// A cascade with its delay lines, filtering one sample per [`step`](Self::step) without allocating.
#[derive(Debug, Clone, PartialEq)]
pub struct SosFilter {
    sections: Vec<Section>,
    state: Vec<[f64; 2]>,
}

impl SosFilter {
    /// A filter at rest (zero state).
    pub fn new(sections: Vec<Section>) -> Result<Self, SosFilterError> {
        if sections.is_empty() {
            return Err(SosFilterError::Empty);
        }
        let state = vec![[0.0; 2]; sections.len()];
        Ok(Self { sections, state })
    }

    /// The sections this filter runs.
    pub fn sections(&self) -> &[Section] {
        &self.sections
    }

    /// Gain of the whole cascade at DC: 0 for high- and band-passes, 1 for low-passes.
    pub fn dc_gain(&self) -> f64 {
        self.sections.iter().map(Section::dc_gain).product()
    }

    /// Puts the delay lines in the steady state of a constant input `x0` (scipy's
    /// `sosfilt_zi(sos) * x0`), so a signal with a DC offset starts without a transient. With the
    /// 0.01 Hz edge of the intention band-pass, a zero start would ring for about a minute.
    pub fn reset_to(&mut self, x0: f64) {
        let mut scale = x0;
        for (section, state) in self.sections.iter().zip(&mut self.state) {
            *state = section.unit_steady_state().map(|v| v * scale);
            scale *= section.dc_gain();
        }
    }

    /// Filters one sample.
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        self.sections
            .iter()
            .zip(&mut self.state)
            .fold(x, |acc, (section, state)| section.step(state, acc))
    }
}

/// Causal filtering of a whole signal, from the steady state of `x[0]` when `steady_start` holds and
/// from rest otherwise.
pub fn sosfilt(
    sections: &[Section],
    x: &[f64],
    steady_start: bool,
) -> Result<Vec<f64>, SosFilterError> {
    let mut filter = SosFilter::new(sections.to_vec())?;
    if steady_start && let Some(&x0) = x.first() {
        filter.reset_to(x0);
    }
    Ok(x.iter().map(|&v| filter.step(v)).collect())
}

/// Zero-phase filtering as scipy's `sosfiltfilt(sos, x)` with its defaults: odd extension by
/// `3·(2·sections + 1 − trivial)` samples at both ends, forward pass from the steady state of the first
/// padded sample, backward pass from the steady state of the last output, padding removed.
///
/// The magnitude response is squared (an order-4 band-pass acts as order 8) and the phase is zero.
pub fn sosfiltfilt(sections: &[Section], x: &[f64]) -> Result<Vec<f64>, SosFilterError> {
    if sections.is_empty() {
        return Err(SosFilterError::Empty);
    }
    let trivial_b = sections.iter().filter(|s| s.b[2] == 0.0).count();
    let trivial_a = sections.iter().filter(|s| s.a[2] == 0.0).count();
    let padlen = 3 * (2 * sections.len() + 1 - trivial_b.min(trivial_a));
    let n = x.len();
    if n <= padlen {
        return Err(SosFilterError::TooShort { len: n, padlen });
    }
    let mut ext = Vec::with_capacity(n + 2 * padlen);
    ext.extend((1..=padlen).rev().map(|i| 2.0 * x[0] - x[i]));
    ext.extend_from_slice(x);
    ext.extend((1..=padlen).map(|i| 2.0 * x[n - 1] - x[n - 1 - i]));

    let mut filter = SosFilter::new(sections.to_vec())?;
    filter.reset_to(ext[0]);
    let mut y: Vec<f64> = ext.iter().map(|&v| filter.step(v)).collect();
    filter.reset_to(y[y.len() - 1]);
    for v in y.iter_mut().rev() {
        *v = filter.step(*v);
    }
    y.truncate(padlen + n);
    y.drain(..padlen);
    Ok(y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsp::{FilterBand, butterworth};
    use std::f64::consts::PI;

    #[test]
    fn steady_start_removes_the_dc_transient() {
        let sos = butterworth(2, FilterBand::LowPass { cutoff: 5.0 }, 100.0).unwrap();
        let x = vec![3.5; 200];
        let y = sosfilt(&sos, &x, true).unwrap();
        assert!(y.iter().all(|v| (v - 3.5).abs() < 1e-12));
        let cold = sosfilt(&sos, &x, false).unwrap();
        assert!((cold[0] - 3.5).abs() > 1.0);
    }

    #[test]
    fn zero_phase_keeps_a_passband_sine_in_place() {
        let sos = butterworth(4, FilterBand::LowPass { cutoff: 10.0 }, 100.0).unwrap();
        let x: Vec<f64> = (0..1000)
            .map(|i| (2.0 * std::f64::consts::PI * 1.0 * i as f64 / 100.0).sin())
            .collect();
        let y = sosfiltfilt(&sos, &x).unwrap();
        let worst = x[100..900]
            .iter()
            .zip(&y[100..900])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-3, "{worst}");
    }

    #[test]
    fn pole_magnitudes_are_those_of_the_denominator_roots() {
        // Complex pair 0.9·e^{±iπ/4}: z² − 2·0.9·cos(π/4)·z + 0.81.
        let pair = Section::new([1.0, 0.0, 0.0], [1.0, -1.8 * (PI / 4.0).cos(), 0.81]);
        assert!((pair.pole_magnitude() - 0.9).abs() < 1e-12);
        // Real poles 0.5 and −1.25: z² + 0.75z − 0.625.
        let real = Section::new([1.0, 0.0, 0.0], [1.0, 0.75, -0.625]);
        assert!((real.pole_magnitude() - 1.25).abs() < 1e-12);
        // First order, pole 0.3.
        let first = Section::new([1.0, 0.0, 0.0], [1.0, -0.3, 0.0]);
        assert!((first.pole_magnitude() - 0.3).abs() < 1e-12);
    }

    #[test]
    fn a_cascade_with_a_pole_on_or_outside_the_unit_circle_is_unstable() {
        let stable = butterworth(4, FilterBand::LowPass { cutoff: 5.0 }, 100.0).unwrap();
        assert_eq!(check_stable(&stable), Ok(()));
        let mut sections = stable.clone();
        sections[1] = Section::new([1.0, 0.0, 0.0], [1.0, 0.75, -0.625]);
        assert_eq!(
            check_stable(&sections),
            Err(UnstableSection::Pole {
                section: 1,
                magnitude: sections[1].pole_magnitude()
            })
        );
        // An integrator: a pole exactly on the circle.
        sections[1] = Section::new([1.0, 0.0, 0.0], [1.0, -1.0, 0.0]);
        assert!(matches!(
            check_stable(&sections),
            Err(UnstableSection::Pole { section: 1, magnitude }) if magnitude == 1.0
        ));
        sections[1] = Section::new([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0]);
        assert_eq!(
            check_stable(&sections),
            Err(UnstableSection::NotFinite { section: 1 })
        );
    }

    #[test]
    fn short_or_empty_input_fails() {
        let sos = butterworth(
            4,
            FilterBand::BandPass {
                low: 0.01,
                high: 3.0,
            },
            100.0,
        )
        .unwrap();
        assert_eq!(
            sosfiltfilt(&sos, &[1.0; 27]),
            Err(SosFilterError::TooShort {
                len: 27,
                padlen: 27
            })
        );
        assert!(sosfiltfilt(&sos, &[1.0; 28]).is_ok());
        assert_eq!(sosfiltfilt(&[], &[1.0; 100]), Err(SosFilterError::Empty));
        assert_eq!(SosFilter::new(Vec::new()), Err(SosFilterError::Empty));
    }
}
