//! Evidence accumulation and the dynamic stopping rule of motion direction.
//!
//! From the MOTION onset, per sample `t` and class `l`:
//! `α_{t,l} = Σ_{τ ≤ t} ρ̃_{τ,l}` (accumulated normalised posteriors), `α̃_t = α_t / Σ_l α_{t,l}`,
//! prediction `φ_t = argmax_l α̃_{t,l}`.
//!
//! Two criteria stop the accumulation:
//! - ratio `C_r = 1 − α̃₂/α̃₁`, the two largest normalised accumulations;
//! - sum `C_s = Σ_l α_{t,l}`. As the paper defines `α` from the normalised `ρ̃`, this is exactly the
//!   number of samples since onset, so `th_s` acts as a time limit ([`SumCriterion::SampleCount`], the
//!   default). The paper's prose speaks of "raw posterior probabilities"; summing the un-normalised
//!   class likelihoods instead is [`SumCriterion::LikelihoodMass`], a separate, named choice.
//!
//! Rule T: decide when `C_r > th_r ∨ C_s > th_s`.
//!
//! [`Accumulation::LogPosteriors`] sums log posteriors instead, each floored at
//! −[`LOG_POSTERIOR_FLOOR`]: `β_{t,l} = Σ_τ max(ln ρ̃_{τ,l}, −floor)`, `φ_t = argmax_l β_{t,l}`, and
//! `C_r = β₁ − β₂`, the log-likelihood ratio of the two leading classes in nats (Wald's sequential
//! test). Summed posteriors saturate: a sample at 0.99 for one class weighs hardly more than one at
//! 0.6, and once `α` leads it leads for good. Summed logs weigh each sample by how sure it is, and the
//! floor keeps any one sample, an outlier or a posterior that underflowed, from deciding alone.

use crate::gmm::{MAX_CLASSES, check_class_count};
use crate::limits::{MAX_LEVEL, within};

/// What the sum criterion adds up.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum SumCriterion {
    /// `Σ_l α_{t,l}` over normalised posteriors: the samples since onset.
    #[default]
    SampleCount,
    /// `Σ_{τ ≤ t} Σ_l ρ_{τ,l}` over the class likelihoods before normalisation.
    LikelihoodMass,
}

/// What the accumulation adds up per sample, and so what `C_r` and `th_r` mean.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Accumulation {
    /// The paper's: normalised posteriors, `C_r = 1 − α₂/α₁` in 0-1.
    #[default]
    Posteriors,
    /// Log posteriors floored at −[`LOG_POSTERIOR_FLOOR`], `C_r = β₁ − β₂` in nats.
    LogPosteriors,
}

impl Accumulation {
    /// Both, the paper's first.
    pub const ALL: [Accumulation; 2] = [Accumulation::Posteriors, Accumulation::LogPosteriors];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Accumulation::Posteriors => "posteriors",
            Accumulation::LogPosteriors => "log-posteriors",
        }
    }
}

/// An accumulation name that is none of [`Accumulation::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown evidence accumulation '{0}'; expected posteriors or log-posteriors")]
pub struct UnknownAccumulation(pub String);

impl core::str::FromStr for Accumulation {
    type Err = UnknownAccumulation;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| UnknownAccumulation(s.to_string()))
    }
}

/// The least a sample's log posterior adds, nats: a posterior below e⁻¹⁰ ≈ 4.5·10⁻⁵ counts as that.
/// On the real two-Myo files (blocked folds, the scikit-learn peer on standardised channels)
/// floors of 3, 5, 10, 30 and 100 nats gave 83.4, 84.8, 84.1, 83.4 and 82.8 % within 250 ms, and
/// none 82.8 %.
pub const LOG_POSTERIOR_FLOOR: f64 = 10.0;

/// Accumulated evidence of one movement. Fixed-size: pushing a sample never allocates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvidenceAccumulator {
    classes: usize,
    accumulation: Accumulation,
    /// `α`, or `β` for [`Accumulation::LogPosteriors`].
    alpha: [f64; MAX_CLASSES],
    samples: usize,
    log_mass: f64,
}

impl EvidenceAccumulator {
    /// An empty accumulator for `classes` classes, a count that [`check_class_count`] accepts (as
    /// that of every validated model does).
    ///
    /// # Panics
    /// On any other count: the evidence of at most [`MAX_CLASSES`] classes is held in place.
    pub fn new(classes: usize, accumulation: Accumulation) -> Self {
        if let Err(e) = check_class_count(classes) {
            panic!("{e}");
        }
        Self {
            classes,
            accumulation,
            alpha: [0.0; MAX_CLASSES],
            samples: 0,
            log_mass: f64::NEG_INFINITY,
        }
    }

    /// Forgets everything: a new movement starts.
    pub fn reset(&mut self) {
        *self = Self::new(self.classes, self.accumulation);
    }

    /// Adds one sample: its normalised posteriors `ρ̃` (length = classes) and `log Σ_l ρ_l`, the log of
    /// the un-normalised likelihood total (only [`SumCriterion::LikelihoodMass`] uses it).
    #[inline]
    pub fn push(&mut self, posteriors: &[f64], log_likelihood_total: f64) {
        let evidence = self.alpha.iter_mut().zip(&posteriors[..self.classes]);
        match self.accumulation {
            Accumulation::Posteriors => evidence.for_each(|(a, p)| *a += p),
            // ln 0 = −∞ takes the floor, as would a NaN (`max` returns the number).
            Accumulation::LogPosteriors => {
                evidence.for_each(|(a, p)| *a += p.ln().max(-LOG_POSTERIOR_FLOOR))
            }
        }
        self.samples += 1;
        let (hi, lo) = if self.log_mass > log_likelihood_total {
            (self.log_mass, log_likelihood_total)
        } else {
            (log_likelihood_total, self.log_mass)
        };
        if hi != f64::NEG_INFINITY {
            self.log_mass = hi + (lo - hi).exp().ln_1p();
        }
    }

    /// Number of classes.
    pub fn classes(&self) -> usize {
        self.classes
    }

    /// Samples accumulated since the last reset.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// `α_t` (or `β_t`), one entry per class.
    pub fn alpha(&self) -> &[f64] {
        &self.alpha[..self.classes]
    }

    /// `α̃_t` (or the posterior of the summed logs, `softmax(β_t)`) into `out[..classes]`; uniform
    /// before the first sample.
    pub fn normalised(&self, out: &mut [f64]) {
        let uniform = 1.0 / self.classes as f64;
        let out = &mut out[..self.classes];
        match self.accumulation {
            Accumulation::Posteriors => {
                let total: f64 = self.alpha().iter().sum();
                for (o, a) in out.iter_mut().zip(self.alpha()) {
                    *o = if total > 0.0 { a / total } else { uniform };
                }
            }
            Accumulation::LogPosteriors => {
                let top = self.alpha().iter().copied().fold(f64::MIN, f64::max);
                for (o, b) in out.iter_mut().zip(self.alpha()) {
                    *o = (b - top).exp();
                }
                let total: f64 = out.iter().sum();
                out.iter_mut().for_each(|o| *o /= total);
            }
        }
    }

    /// `φ_t`, the class of the largest accumulation (the lowest index on a tie), and `C_r`.
    ///
    /// `α̃₂/α̃₁ = α₂/α₁`: the ratio is taken on `α` itself, so it does not depend on the rounding of
    /// the total and a permutation of the classes gives bit-identical criteria.
    fn prediction_and_ratio(&self) -> (usize, f64) {
        let (mut best, mut k1, mut k2) = (0, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (l, &a) in self.alpha().iter().enumerate() {
            if a > k1 {
                (best, k1, k2) = (l, a, k1);
            } else if a > k2 {
                k2 = a;
            }
        }
        match self.accumulation {
            Accumulation::Posteriors if k1 > 0.0 => (best, 1.0 - k2 / k1),
            Accumulation::LogPosteriors if self.samples > 0 => (best, k1 - k2),
            _ => (0, 0.0),
        }
    }

    /// The prediction `φ_t`.
    pub fn prediction(&self) -> usize {
        self.prediction_and_ratio().0
    }

    /// `C_r`: `1 − α̃₂/α̃₁`, or `β₁ − β₂` nats; 0 before any evidence.
    pub fn ratio(&self) -> f64 {
        self.prediction_and_ratio().1
    }

    /// `C_s` under the chosen criterion.
    pub fn sum(&self, criterion: SumCriterion) -> f64 {
        match criterion {
            // Σ_l α_{t,l} = Σ_τ Σ_l ρ̃_{τ,l} = samples, exactly: counting avoids a rounding of the sum
            // deciding whether th_s is crossed.
            SumCriterion::SampleCount => self.samples as f64,
            SumCriterion::LikelihoodMass => self.log_mass.exp(),
        }
    }
}

/// Thresholds that rule T cannot work with.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RuleError {
    /// `th_r` is not a number in 0-1: `C_r` lies in 0-1, so the ratio criterion would always or
    /// never hold.
    #[error("ratio_threshold = {0:?}: the ratio threshold must lie in 0-1")]
    RatioThreshold(f64),
    /// `th_r` of [`Accumulation::LogPosteriors`] is not a margin in nats, 0 to [`MAX_LEVEL`].
    #[error(
        "ratio_threshold = {0:?}: with log-posteriors the ratio threshold is a margin in nats, 0 to {MAX_LEVEL:e}"
    )]
    MarginThreshold(f64),
    /// `th_s` is not a positive number (the sum criterion would hold from the first sample), or, as a
    /// sample count, more than [`MAX_LEVEL`] samples (hours: the criterion would never hold).
    #[error(
        "sum_threshold = {0:?}: the sum threshold must be positive and finite (at most {MAX_LEVEL:e} samples)"
    )]
    SumThreshold(f64),
    /// A lookback longer than the decision stage holds.
    #[error(
        "lookback = {0} samples: the evidence holds at most {MAX_LOOKBACK} samples from before the onset"
    )]
    Lookback(usize),
}

/// The least MOTION a movement must hold for [`AtEnd::LeadingClass`] to decide it, s: shorter
/// MOTION runs are the detector's blips more often than reaches.
pub const AT_END_MIN_S: f64 = 0.1;

/// What rule T does with a movement that ends before either criterion holds.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum AtEnd {
    /// Nothing: no decision, so no command (the paper's).
    #[default]
    Nothing,
    /// The class the evidence leads with as the movement ends, once it has held [`AT_END_MIN_S`]
    /// of MOTION: live in the step that would end the accumulation (its evidence has the REST
    /// samples that end it, the posture on arrival), offline on the segmented movement's last
    /// sample. On a continuous task a short reach that neither criterion decides is still
    /// a reach: on the real two-Myo files every movement the live stages missed was one whose
    /// MOTION run ended (after 200-250 ms) before th_s samples and below th_r.
    LeadingClass,
}

impl AtEnd {
    /// Both, the paper's first.
    pub const ALL: [AtEnd; 2] = [AtEnd::Nothing, AtEnd::LeadingClass];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            AtEnd::Nothing => "nothing",
            AtEnd::LeadingClass => "leading-class",
        }
    }

    /// The fewest MOTION samples a movement ending undecided needs at `rate_hz` to be decided;
    /// `None` when it never is.
    pub fn min_samples(self, rate_hz: f64) -> Option<usize> {
        match self {
            AtEnd::Nothing => None,
            AtEnd::LeadingClass => Some(((AT_END_MIN_S * rate_hz).ceil() as usize).max(1)),
        }
    }
}

/// A name that is none of [`AtEnd::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown decision at a movement's end '{0}'; expected nothing or leading-class")]
pub struct UnknownAtEnd(pub String);

impl core::str::FromStr for AtEnd {
    type Err = UnknownAtEnd;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| UnknownAtEnd(s.to_string()))
    }
}

/// The most samples from before the live onset a rule's evidence may start with: 0.64 s at
/// 100 Hz, past any onset delay measured here (the slowest, the paper's order-4 filter on the
/// simulator, 467 ms behind the segmented onset).
pub const MAX_LOOKBACK: usize = 64;

/// Rule T with its thresholds.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DecisionRule {
    /// `th_r`: 0-1, or nats for [`Accumulation::LogPosteriors`].
    pub ratio_threshold: f64,
    /// `th_s`: samples for [`SumCriterion::SampleCount`], likelihood mass otherwise.
    pub sum_threshold: f64,
    /// What `C_s` adds up.
    #[serde(default)]
    pub sum_criterion: SumCriterion,
    /// What the evidence adds up, and so what `C_r` is.
    #[serde(default)]
    pub accumulation: Accumulation,
    /// What a movement that ends undecided gets; model files without it, the paper's nothing.
    #[serde(default)]
    pub at_end: AtEnd,
    /// How many of the REST samples just before the live onset a movement's evidence starts
    /// with, at most [`MAX_LOOKBACK`]; model files without it, the paper's 0 (the evidence starts
    /// at the onset). The thresholds are chosen on evidence from the segmented onset, which the
    /// live detector sees only later (on the real two-Myo files 134-164 ms later): looking back
    /// by that delay gives the live rule the samples it was chosen on.
    #[serde(default)]
    pub lookback: usize,
}

impl DecisionRule {
    /// The rule `C_r > th_r ∨ C_s > th_s` with the paper's accumulation and sum criterion.
    pub fn new(ratio_threshold: f64, sum_threshold: f64) -> Self {
        Self::of(Accumulation::Posteriors, ratio_threshold, sum_threshold)
    }

    /// The rule on `accumulation`'s `C_r`, with the paper's sum criterion.
    pub fn of(accumulation: Accumulation, ratio_threshold: f64, sum_threshold: f64) -> Self {
        Self {
            ratio_threshold,
            sum_threshold,
            sum_criterion: SumCriterion::SampleCount,
            accumulation,
            at_end: AtEnd::Nothing,
            lookback: 0,
        }
    }

    /// An empty accumulator of the evidence this rule reads.
    pub fn accumulator(&self, classes: usize) -> EvidenceAccumulator {
        EvidenceAccumulator::new(classes, self.accumulation)
    }

    /// Checks the thresholds; used on models read from disk too.
    pub fn validate(&self) -> Result<(), RuleError> {
        let th_r = self.ratio_threshold;
        match self.accumulation {
            Accumulation::Posteriors if !(th_r.is_finite() && (0.0..=1.0).contains(&th_r)) => {
                return Err(RuleError::RatioThreshold(th_r));
            }
            Accumulation::LogPosteriors if !(within(th_r, MAX_LEVEL) && th_r >= 0.0) => {
                return Err(RuleError::MarginThreshold(th_r));
            }
            _ => {}
        }
        let plausible = match self.sum_criterion {
            SumCriterion::SampleCount => within(self.sum_threshold, MAX_LEVEL),
            SumCriterion::LikelihoodMass => self.sum_threshold.is_finite(),
        };
        if !(plausible && self.sum_threshold > 0.0) {
            return Err(RuleError::SumThreshold(self.sum_threshold));
        }
        if self.lookback > MAX_LOOKBACK {
            return Err(RuleError::Lookback(self.lookback));
        }
        Ok(())
    }

    /// The decided class, or `None` while neither criterion holds (and always before any sample).
    #[inline]
    pub fn decide(&self, evidence: &EvidenceAccumulator) -> Option<usize> {
        debug_assert_eq!(evidence.accumulation, self.accumulation);
        if evidence.samples() == 0 {
            return None;
        }
        let (class, ratio) = evidence.prediction_and_ratio();
        let sum_holds = match self.sum_criterion {
            SumCriterion::SampleCount => {
                evidence.sum(SumCriterion::SampleCount) > self.sum_threshold
            }
            SumCriterion::LikelihoodMass => evidence.log_mass > self.sum_threshold.ln(),
        };
        (ratio > self.ratio_threshold || sum_holds).then_some(class)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn accumulation_follows_the_definitions() {
        let mut sut = EvidenceAccumulator::new(3, Accumulation::Posteriors);
        sut.push(&[0.6, 0.3, 0.1], 0.0);
        sut.push(&[0.2, 0.7, 0.1], 0.0);
        sut.push(&[0.1, 0.8, 0.1], 0.0);
        for (a, want) in sut.alpha().iter().zip([0.9, 1.8, 0.3]) {
            assert!((a - want).abs() < 1e-12);
        }
        assert_eq!(sut.prediction(), 1);
        assert!((sut.ratio() - 0.5).abs() < 1e-12);
        assert!((sut.sum(SumCriterion::SampleCount) - 3.0).abs() < 1e-12);
        assert!((sut.sum(SumCriterion::LikelihoodMass) - 3.0).abs() < 1e-12);
        let mut norm = [0.0; 3];
        sut.normalised(&mut norm);
        assert!((norm[1] - 0.6).abs() < 1e-12);
    }

    #[test]
    fn a_movement_ending_undecided_is_decided_after_a_tenth_of_a_second_or_never() {
        assert_eq!(AtEnd::Nothing.min_samples(100.0), None);
        assert_eq!(AtEnd::LeadingClass.min_samples(100.0), Some(10));
        assert_eq!(AtEnd::LeadingClass.min_samples(50.0), Some(5));
        assert_eq!(AtEnd::LeadingClass.min_samples(1.0), Some(1));
        for at_end in AtEnd::ALL {
            assert_eq!(at_end.name().parse(), Ok(at_end));
        }
        let err = "soonest".parse::<AtEnd>().unwrap_err();
        assert!(
            err.to_string()
                .contains("expected nothing or leading-class")
        );
        // Files without the field have the paper's.
        let old: DecisionRule =
            serde_json::from_str(r#"{"ratio_threshold": 0.9, "sum_threshold": 40}"#).unwrap();
        assert_eq!(old.at_end, AtEnd::Nothing);
    }

    #[test]
    fn rule_fires_on_either_criterion() {
        let mut evidence = EvidenceAccumulator::new(2, Accumulation::Posteriors);
        let ratio = DecisionRule::new(0.7, 100.0);
        let count = DecisionRule::new(0.99, 2.5);
        assert_eq!(ratio.decide(&evidence), None);
        evidence.push(&[0.55, 0.45], 0.0);
        assert_eq!(ratio.decide(&evidence), None); // C_r = 0.18
        evidence.push(&[0.95, 0.05], 0.0);
        assert_eq!(ratio.decide(&evidence), None); // C_r = 1 − 0.5/1.5 = 0.667
        evidence.push(&[0.9, 0.1], 0.0);
        assert_eq!(ratio.decide(&evidence), Some(0)); // C_r = 1 − 0.6/2.4 = 0.75
        assert_eq!(count.decide(&evidence), Some(0)); // C_s = 3 > 2.5
        let mass = DecisionRule {
            sum_criterion: SumCriterion::LikelihoodMass,
            ..DecisionRule::new(0.99, 1e-3)
        };
        let mut faint = EvidenceAccumulator::new(2, Accumulation::Posteriors);
        faint.push(&[0.5, 0.5], (1e-4f64).ln());
        assert_eq!(mass.decide(&faint), None);
        for _ in 0..10 {
            faint.push(&[0.5, 0.5], (1e-4f64).ln());
        }
        assert_eq!(mass.decide(&faint), Some(0));
    }

    #[test]
    fn log_posteriors_sum_floored_logs_and_decide_on_the_margin() {
        let rule = DecisionRule::of(Accumulation::LogPosteriors, 9.0, 100.0);
        let mut sut = rule.accumulator(3);
        let rows = [[0.6, 0.3, 0.1], [0.2, 0.7, 0.1], [1.0, 0.0, 0.0]];
        sut.push(&rows[0], 0.0);
        sut.push(&rows[1], 0.0);
        // β = (ln 0.12, ln 0.21, ln 0.01): class 1 leads by ln(0.21/0.12) < 9 nats.
        assert_eq!(sut.prediction(), 1);
        assert!((sut.ratio() - (0.21f64 / 0.12).ln()).abs() < 1e-12);
        assert_eq!(rule.decide(&sut), None);
        // A zero posterior adds the floor, not −∞.
        sut.push(&rows[2], 0.0);
        let beta = [
            0.12f64.ln(),
            0.21f64.ln() - LOG_POSTERIOR_FLOOR,
            0.01f64.ln() - LOG_POSTERIOR_FLOOR,
        ];
        for (b, want) in sut.alpha().iter().zip(beta) {
            assert!((b - want).abs() < 1e-12, "{b} against {want}");
        }
        assert_eq!(sut.prediction(), 0);
        assert!((sut.ratio() - (beta[0] - beta[1])).abs() < 1e-12);
        assert_eq!(rule.decide(&sut), Some(0));
        // Normalised: the posterior of the summed logs.
        let mut norm = [0.0; 3];
        sut.normalised(&mut norm);
        let total: f64 = beta.iter().map(|b| b.exp()).sum();
        for (n, b) in norm.iter().zip(beta) {
            assert!((n - b.exp() / total).abs() < 1e-12);
        }
        // The margin is not bounded by 1, and a margin threshold is not a ratio.
        assert_eq!(rule.validate(), Ok(()));
        for th_r in [-1.0, f64::NAN, f64::INFINITY] {
            let bad = DecisionRule::of(Accumulation::LogPosteriors, th_r, 40.0);
            assert!(matches!(bad.validate(), Err(RuleError::MarginThreshold(_))));
        }
        assert_eq!(
            "log-posteriors".parse::<Accumulation>(),
            Ok(Accumulation::LogPosteriors)
        );
        let err = "logs".parse::<Accumulation>().unwrap_err();
        assert!(
            err.to_string().contains("posteriors or log-posteriors"),
            "{err}"
        );
    }

    #[test]
    fn a_ratio_threshold_outside_0_1_is_refused() {
        for th_r in [-0.1, 1.5, f64::NAN] {
            let err = DecisionRule::new(th_r, 40.0).validate().unwrap_err();
            assert!(
                matches!(err, RuleError::RatioThreshold(v) if v.to_bits() == th_r.to_bits()),
                "{err}"
            );
        }
        assert_eq!(DecisionRule::new(0.0, 40.0).validate(), Ok(()));
        assert_eq!(DecisionRule::new(1.0, 40.0).validate(), Ok(()));
    }

    #[test]
    fn a_sum_threshold_that_is_not_positive_is_refused() {
        for th_s in [0.0, -3.0, f64::INFINITY] {
            assert_eq!(
                DecisionRule::new(0.5, th_s).validate(),
                Err(RuleError::SumThreshold(th_s))
            );
        }
    }

    #[test]
    fn a_lookback_past_what_the_decision_stage_holds_is_refused() {
        let rule = |lookback| DecisionRule {
            lookback,
            ..DecisionRule::new(0.5, 40.0)
        };
        assert_eq!(rule(MAX_LOOKBACK).validate(), Ok(()));
        let err = rule(MAX_LOOKBACK + 1).validate().unwrap_err();
        assert_eq!(err, RuleError::Lookback(65));
        assert!(err.to_string().contains("at most 64 samples"), "{err}");
    }

    fn posterior_rows(classes: usize) -> impl Strategy<Value = Vec<Vec<f64>>> {
        prop::collection::vec(prop::collection::vec(0.001f64..1.0, classes), 1..40).prop_map(
            |rows| {
                rows.into_iter()
                    .map(|r| {
                        let s: f64 = r.iter().sum();
                        r.into_iter().map(|v| v / s).collect()
                    })
                    .collect()
            },
        )
    }

    proptest! {
        #[test]
        fn normalised_accumulation_sums_to_one(rows in posterior_rows(5)) {
            let mut sut = EvidenceAccumulator::new(5, Accumulation::Posteriors);
            for r in &rows {
                sut.push(r, 0.0);
                let mut norm = [0.0; 5];
                sut.normalised(&mut norm);
                prop_assert!((norm.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                prop_assert!((0.0..=1.0).contains(&sut.ratio()));
            }
            // The identity behind counting samples for C_s.
            prop_assert!((sut.alpha().iter().sum::<f64>() - rows.len() as f64).abs() < 1e-9);
            prop_assert_eq!(sut.sum(SumCriterion::SampleCount), rows.len() as f64);
        }

        #[test]
        fn accumulator_is_equivariant_under_class_permutation(
            rows in posterior_rows(4),
            perm in Just(vec![0usize, 1, 2, 3]).prop_shuffle(),
        ) {
            let mut sut = EvidenceAccumulator::new(4, Accumulation::Posteriors);
            let mut permuted = EvidenceAccumulator::new(4, Accumulation::Posteriors);
            let rule = DecisionRule::new(0.3, 20.0);
            for r in &rows {
                sut.push(r, -1.0);
                // permuted[perm[l]] = r[l]
                let mut p = [0.0; 4];
                for l in 0..4 {
                    p[perm[l]] = r[l];
                }
                permuted.push(&p, -1.0);
                prop_assert_eq!(sut.ratio(), permuted.ratio());
                prop_assert!(
                    (sut.sum(SumCriterion::SampleCount) - permuted.sum(SumCriterion::SampleCount)).abs() < 1e-12
                );
                let (a, b) = (sut.alpha(), permuted.alpha());
                for l in 0..4 {
                    prop_assert!((a[l] - b[perm[l]]).abs() < 1e-12);
                }
                // No exact tie among random floats: the argmax moves with the permutation.
                prop_assert_eq!(perm[sut.prediction()], permuted.prediction());
                prop_assert_eq!(rule.decide(&sut).map(|l| perm[l]), rule.decide(&permuted));
            }
        }
    }
}
