//! Evidence accumulation along a movement, computed once and read at any threshold.

use reachcast_motion::evidence::{Accumulation, DecisionRule, EvidenceAccumulator, SumCriterion};
use reachcast_motion::gmm::MAX_CLASSES;
use reachcast_motion::predictor::DirectionClassifier;

/// `φ_t` and `C_r(t)` after each sample of one movement, from its onset.
///
/// With the paper's sum criterion `C_s(t) = t + 1`, so these two sequences decide the rule for any
/// `(th_r, th_s)`: the grid search scores all its cells from one pass over the posteriors.
#[derive(Debug, Clone, PartialEq)]
pub struct EvidenceCurve {
    /// The prediction after each sample.
    pub prediction: Vec<usize>,
    /// The ratio criterion after each sample.
    pub ratio: Vec<f64>,
}

impl EvidenceCurve {
    /// Runs the classifier over a movement's inputs, row by row of [`DirectionClassifier::inputs`],
    /// accumulating `accumulation`.
    pub fn of(
        classifier: &DirectionClassifier,
        inputs: &[f64],
        accumulation: Accumulation,
    ) -> Self {
        let mut evidence = EvidenceAccumulator::new(classifier.classes(), accumulation);
        let mut posteriors = [0.0; MAX_CLASSES];
        let rows = inputs.chunks_exact(classifier.inputs());
        let mut prediction = Vec::with_capacity(rows.len());
        let mut ratio = Vec::with_capacity(rows.len());
        for row in rows {
            let total = classifier.posteriors(row, &mut posteriors);
            evidence.push(&posteriors[..classifier.classes()], total);
            prediction.push(evidence.prediction());
            ratio.push(evidence.ratio());
        }
        Self { prediction, ratio }
    }

    /// Samples in the movement.
    pub fn len(&self) -> usize {
        self.prediction.len()
    }

    /// Whether the movement had no sample.
    pub fn is_empty(&self) -> bool {
        self.prediction.is_empty()
    }

    /// The first sample index at which rule T holds (`C_r > th_r` or `C_s > th_s`, the paper's
    /// sample-count `C_s`), and the class decided then; `None` if it never holds within the movement.
    pub fn decision(&self, ratio_threshold: f64, sum_threshold: f64) -> Option<(usize, usize)> {
        // C_s(t) = t + 1 > th_s from t = ⌊th_s⌋ on.
        let by_sum = (sum_threshold.max(0.0).floor() as usize).min(self.len());
        let by_ratio = self.ratio[..by_sum]
            .iter()
            .position(|&r| r > ratio_threshold);
        let t = by_ratio.unwrap_or(by_sum);
        (t < self.len()).then(|| (t, self.prediction[t]))
    }

    /// [`Self::decision`] and, for a movement of at least `at_end` samples (when given) that ends
    /// undecided, its last sample and the class leading there
    /// ([`AtEnd::LeadingClass`](reachcast_motion::evidence::AtEnd::LeadingClass)).
    pub fn decision_or_at_end(
        &self,
        ratio_threshold: f64,
        sum_threshold: f64,
        at_end: Option<usize>,
    ) -> Option<(usize, usize)> {
        self.decision(ratio_threshold, sum_threshold).or_else(|| {
            let last = self.len().checked_sub(1)?;
            (self.len() >= at_end?).then(|| (last, self.prediction[last]))
        })
    }

    /// The decision under a model's rule at `rate_hz`; `None` for a rule whose sum criterion is not
    /// the sample count, which a curve does not hold (check with [`reads`](Self::reads) first).
    pub fn decide(&self, rule: &DecisionRule, rate_hz: f64) -> Option<(usize, usize)> {
        Self::reads(rule)
            .then(|| {
                self.decision_or_at_end(
                    rule.ratio_threshold,
                    rule.sum_threshold,
                    rule.at_end.min_samples(rate_hz),
                )
            })
            .flatten()
    }

    /// Whether curves can decide under `rule`: they hold `C_r` and the sample count, not the
    /// likelihood mass (the curve's `C_r` must be of the rule's accumulation).
    pub fn reads(rule: &DecisionRule) -> bool {
        rule.sum_criterion == SumCriterion::SampleCount
    }

    /// The prediction after a fraction (0-1] of the movement's samples.
    pub fn prediction_at(&self, fraction: f64) -> usize {
        let n = ((fraction * self.len() as f64).ceil() as usize).clamp(1, self.len());
        self.prediction[n - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachcast_motion::evidence::AtEnd;

    #[test]
    fn the_decision_read_off_the_curve_is_the_rules_applied_sample_by_sample() {
        // Evidence that drifts from class 0 to class 1.
        let rows: Vec<[f64; 2]> = (0..60)
            .map(|t| {
                let p = (t as f64 / 60.0).clamp(0.05, 0.95);
                [1.0 - p, p]
            })
            .collect();
        let mut evidence = EvidenceAccumulator::new(2, Accumulation::Posteriors);
        let (mut prediction, mut ratio) = (Vec::new(), Vec::new());
        for r in &rows {
            evidence.push(r, 0.0);
            prediction.push(evidence.prediction());
            ratio.push(evidence.ratio());
        }
        let sut = EvidenceCurve { prediction, ratio };
        for th_r in [0.1, 0.3, 0.5, 0.9] {
            for th_s in [5.0, 20.0, 59.0, 100.0] {
                let rule = DecisionRule::new(th_r, th_s);
                let mut step = EvidenceAccumulator::new(2, Accumulation::Posteriors);
                let expected = rows.iter().enumerate().find_map(|(t, r)| {
                    step.push(r, 0.0);
                    rule.decide(&step).map(|c| (t, c))
                });
                assert_eq!(sut.decision(th_r, th_s), expected, "({th_r}, {th_s})");
            }
        }
        assert_eq!(sut.prediction_at(0.1), 0);
        assert_eq!(sut.prediction_at(1.0), sut.prediction[59]);

        // Undecided within its 60 samples: nothing, or at its end the class leading there when
        // it lasted long enough.
        assert_eq!(sut.decision(0.99, 100.0), None);
        assert_eq!(sut.decision_or_at_end(0.99, 100.0, None), None);
        assert_eq!(sut.decision_or_at_end(0.99, 100.0, Some(61)), None);
        assert_eq!(
            sut.decision_or_at_end(0.99, 100.0, Some(60)),
            Some((59, sut.prediction[59]))
        );
        // A decided movement is decided as before.
        assert_eq!(
            sut.decision_or_at_end(0.1, 100.0, Some(1)),
            sut.decision(0.1, 100.0)
        );
        let at_end = DecisionRule {
            at_end: AtEnd::LeadingClass,
            ..DecisionRule::new(0.99, 100.0)
        };
        // 0.1 s is 6 samples at 60 Hz, 61 at 610 Hz.
        assert_eq!(sut.decide(&at_end, 60.0), Some((59, sut.prediction[59])));
        assert_eq!(sut.decide(&at_end, 610.0), None);
        assert_eq!(sut.decide(&DecisionRule::new(0.99, 100.0), 60.0), None);
    }
}
