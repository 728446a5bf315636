//! A two-sided CUSUM change detector between the REST and MOTION Gaussians of the intention HMM.
//!
//! Page's cumulative sum of the log-likelihood ratio of two Gaussian hypotheses, run in turns: in
//! REST it watches for MOTION, in MOTION for REST,
//!
//! ```text
//! ℓ_t = ln N(x_t; μ₁, σ₁²) − ln N(x_t; μ₀, σ₀²)        (0 REST, 1 MOTION)
//! REST:   S_t = max(0, S_{t−1} + ℓ_t),  S_t ≥ h → MOTION, S_t = 0
//! MOTION: S_t = max(0, S_{t−1} − ℓ_t),  S_t ≥ h → REST,   S_t = 0
//! ```
//!
//! The HMM's forward filter weighs the same evidence but bounds it by the transition
//! probabilities, so after a long REST it must first climb back from the floor they set. The CUSUM
//! forgets everything that favours the present state (`max(0, ·)`), so a change is declared after
//! `h / E[ℓ]` samples of the other state's evidence, whatever came before: the least delay for a
//! given false-alarm rate (Lorden's optimality of the CUSUM). `h` in nats is the evidence a change
//! needs: a likelihood ratio of `e^h`.

/// The detector's configuration: the two Gaussians and the threshold. Immutable; the running
/// state is a [`CusumState`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cusum {
    means: [f64; 2],
    variances: [f64; 2],
    threshold: f64,
}

/// Why a [`Cusum`] cannot be made.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CusumError {
    /// A threshold that is not a positive number of nats.
    #[error("CUSUM threshold {0} must be a positive, finite number of nats")]
    Threshold(f64),
    /// A Gaussian with a mean that is not finite or a variance that is not positive.
    #[error(
        "CUSUM state {state}: mean {mean} and variance {variance} must be finite, the variance > 0"
    )]
    Gaussian {
        /// 0 REST, 1 MOTION.
        state: usize,
        /// Its mean.
        mean: f64,
        /// Its variance.
        variance: f64,
    },
}

/// Checks that `threshold` is a positive, finite number of nats.
pub fn check_threshold(threshold: f64) -> Result<(), CusumError> {
    if threshold.is_finite() && threshold > 0.0 {
        Ok(())
    } else {
        Err(CusumError::Threshold(threshold))
    }
}

/// Where a [`Cusum`] is: the state it holds and the evidence summed against it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CusumState {
    motion: bool,
    sum: f64,
}

impl CusumState {
    /// Back to REST with no evidence, as a session starts.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

impl Cusum {
    /// A detector between REST `N(means[0], variances[0])` and MOTION `N(means[1], variances[1])`
    /// that declares a change once the evidence for it reaches `threshold` nats.
    pub fn new(means: [f64; 2], variances: [f64; 2], threshold: f64) -> Result<Self, CusumError> {
        check_threshold(threshold)?;
        for state in 0..2 {
            let (mean, variance) = (means[state], variances[state]);
            if !(mean.is_finite() && variance.is_finite() && variance > 0.0) {
                return Err(CusumError::Gaussian {
                    state,
                    mean,
                    variance,
                });
            }
        }
        Ok(Self {
            means,
            variances,
            threshold,
        })
    }

    /// ℓ = ln N(x; μ₁, σ₁²) − ln N(x; μ₀, σ₀²): positive where MOTION explains `x` better.
    #[inline]
    pub fn log_ratio(&self, x: f64) -> f64 {
        let log_normal = |s: usize| {
            let d = x - self.means[s];
            -0.5 * (d * d / self.variances[s] + self.variances[s].ln())
        };
        log_normal(1) - log_normal(0)
    }

    /// Takes one sample; returns whether the detector holds MOTION after it.
    #[inline]
    pub fn step(&self, state: &mut CusumState, x: f64) -> bool {
        let towards = if state.motion {
            -self.log_ratio(x)
        } else {
            self.log_ratio(x)
        };
        state.sum = (state.sum + towards).max(0.0);
        if state.sum >= self.threshold {
            state.motion = !state.motion;
            state.sum = 0.0;
        }
        state.motion
    }

    /// P(MOTION) as the predictor reports it: a CUSUM has no posterior, so this is how far the
    /// evidence has come towards a change, mapped onto the side of 0.5 of the state it holds —
    /// `S / 2h` in REST (0 up to, not reaching, 0.5), `1 − S / 2h` in MOTION (1 down to, not
    /// reaching, 0.5): a change resets S before it reaches h.
    pub fn p_motion(&self, state: &CusumState) -> f64 {
        let progress = 0.5 * state.sum / self.threshold;
        if state.motion {
            1.0 - progress
        } else {
            progress
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sut() -> Cusum {
        // REST N(0, 1), MOTION N(2, 1): ℓ = 2x − 2.
        Cusum::new([0.0, 2.0], [1.0, 1.0], 3.0).unwrap()
    }

    #[test]
    fn the_log_ratio_of_equal_variance_gaussians_is_linear() {
        let cusum = sut();
        for x in [-1.0, 0.0, 1.0, 2.5] {
            assert!((cusum.log_ratio(x) - (2.0 * x - 2.0)).abs() < 1e-12, "{x}");
        }
        // Unequal variances: ℓ(μ₁) = ½ ln(σ₀²/σ₁²) + (μ₁ − μ₀)² / 2σ₀².
        let wide = Cusum::new([0.0, 2.0], [1.0, 4.0], 3.0).unwrap();
        assert!((wide.log_ratio(2.0) - (0.5 * (0.25f64).ln() + 2.0)).abs() < 1e-12);
    }

    #[test]
    fn a_change_is_declared_when_the_summed_evidence_passes_the_threshold() {
        let cusum = sut();
        let mut state = CusumState::default();
        // At x = 2 each sample adds 2 nats: 2, 4 > 3 → MOTION on the second.
        assert!(!cusum.step(&mut state, 2.0));
        assert!((cusum.p_motion(&state) - 2.0 / 6.0).abs() < 1e-12);
        assert!(cusum.step(&mut state, 2.0));
        assert_eq!(cusum.p_motion(&state), 1.0);
        // Back: at x = 0 each sample adds 2 nats towards REST.
        assert!(cusum.step(&mut state, 0.0));
        assert!((cusum.p_motion(&state) - (1.0 - 2.0 / 6.0)).abs() < 1e-12);
        assert!(!cusum.step(&mut state, 0.0));
    }

    #[test]
    fn evidence_for_the_present_state_is_forgotten() {
        let cusum = sut();
        let mut state = CusumState::default();
        // A long rest (ℓ = −2 each) leaves S at 0, not far below it: the change then takes the same
        // two samples as after a short rest.
        for _ in 0..1000 {
            assert!(!cusum.step(&mut state, 0.0));
        }
        assert!(!cusum.step(&mut state, 2.0));
        assert!(cusum.step(&mut state, 2.0));
        state.reset();
        assert_eq!(state, CusumState::default());
    }

    #[test]
    fn a_threshold_or_gaussian_that_is_not_a_number_is_refused() {
        for h in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                Cusum::new([0.0, 1.0], [1.0, 1.0], h),
                Err(CusumError::Threshold(_))
            ));
        }
        assert_eq!(
            Cusum::new([0.0, 1.0], [1.0, 0.0], 3.0),
            Err(CusumError::Gaussian {
                state: 1,
                mean: 1.0,
                variance: 0.0
            })
        );
    }
}
