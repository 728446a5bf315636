//! The decision stage: evidence accumulation, rule T and the FSM, driven by predictions.

use crate::evidence::{DecisionRule, EvidenceAccumulator, MAX_LOOKBACK};
use crate::fsm::{Fsm, FsmParams, FsmState, FsmStep, Intention};
use crate::gmm::MAX_CLASSES;
use crate::model::Model;
use crate::predictor::FramePrediction;

/// One step of the decision stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecisionStep {
    /// The FSM's transition and action.
    pub fsm: FsmStep,
    /// Samples accumulated in the current (or just ended) evidence accumulation.
    pub samples: usize,
    /// `φ_t` of that accumulation.
    pub prediction: usize,
    /// `C_r` of that accumulation.
    pub ratio: f64,
}

/// Evidence accumulation lives exactly as long as the FSM's EvidenceAccumulation state: it restarts
/// on each entry, so no evidence carries over from one movement to the next. With a lookback
/// ([`DecisionRule::lookback`]) it restarts on the REST samples just before the entry, up to that
/// many: the pause before the movement, never a sample another accumulation held.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionFsm {
    fsm: Fsm,
    evidence: EvidenceAccumulator,
    rule: DecisionRule,
    /// The MOTION samples a movement ending undecided needs to be decided by
    /// [`DecisionRule::at_end`]; `None`: it is not.
    at_end_samples: Option<usize>,
    /// The newest REST samples since the last MOTION or accumulated one, up to the lookback.
    tail: RestTail,
}

/// The newest REST predictions outside an accumulation, in a ring of the lookback's length: what
/// a movement's evidence starts with ([`DecisionRule::lookback`]). Fixed-size, as the accumulator
/// is. [`DecisionFsm`] keeps one, and so does whoever follows its accumulation from the
/// predictions (the monitor).
#[derive(Debug, Clone, PartialEq)]
pub struct RestTail {
    capacity: usize,
    posteriors: [[f64; MAX_CLASSES]; MAX_LOOKBACK],
    log_totals: [f64; MAX_LOOKBACK],
    next: usize,
    len: usize,
}

impl RestTail {
    /// An empty tail of `lookback` samples, at most [`MAX_LOOKBACK`] (as a validated rule's is).
    pub fn new(lookback: usize) -> Self {
        Self {
            capacity: lookback.min(MAX_LOOKBACK),
            posteriors: [[0.0; MAX_CLASSES]; MAX_LOOKBACK],
            log_totals: [0.0; MAX_LOOKBACK],
            next: 0,
            len: 0,
        }
    }

    /// Follows a prediction that no accumulation took: a REST one is held (the oldest forgotten
    /// once full), a MOTION one ends the pause and forgets them all.
    pub fn observe(&mut self, prediction: &FramePrediction) {
        if prediction.intention == Intention::Motion {
            self.clear();
        } else if self.capacity > 0 {
            self.posteriors[self.next] = prediction.posteriors;
            self.log_totals[self.next] = prediction.log_likelihood_total;
            self.next = (self.next + 1) % self.capacity;
            self.len = (self.len + 1).min(self.capacity);
        }
    }

    /// Forgets the held samples.
    pub fn clear(&mut self) {
        self.next = 0;
        self.len = 0;
    }

    /// Pushes the held samples, oldest first, into `evidence`, and forgets them.
    pub fn drain_into(&mut self, evidence: &mut EvidenceAccumulator) {
        let classes = evidence.classes();
        for k in 0..self.len {
            let i = (self.next + self.capacity - self.len + k) % self.capacity;
            evidence.push(&self.posteriors[i][..classes], self.log_totals[i]);
        }
        self.clear();
    }
}

impl DecisionFsm {
    /// The decision stage of a (validated) model, at Home.
    pub fn new(model: &Model) -> Self {
        Self::of(
            model.fsm,
            model.rule,
            model.classes.len(),
            model.sample_rate_hz,
        )
    }

    /// The decision stage of an FSM and a rule over `classes` classes at `rate_hz`, at Home.
    fn of(fsm: FsmParams, rule: DecisionRule, classes: usize, rate_hz: f64) -> Self {
        Self {
            fsm: Fsm::new(fsm),
            evidence: rule.accumulator(classes),
            rule,
            at_end_samples: rule.at_end.min_samples(rate_hz),
            tail: RestTail::new(rule.lookback),
        }
    }

    /// The FSM's state.
    pub fn state(&self) -> FsmState {
        self.fsm.state()
    }

    /// One prediction in.
    #[inline]
    pub fn step(&mut self, prediction: &FramePrediction) -> DecisionStep {
        let mut decision = None;
        if self.fsm.accumulates(prediction.intention) {
            if self.fsm.state() != FsmState::EvidenceAccumulation {
                self.evidence.reset();
                self.tail.drain_into(&mut self.evidence);
            }
            self.evidence.push(
                &prediction.posteriors[..prediction.classes],
                prediction.log_likelihood_total,
            );
            decision = self
                .rule
                .decide(&self.evidence)
                .or_else(|| self.at_end(prediction.intention));
        } else {
            self.tail.observe(prediction);
        }
        DecisionStep {
            fsm: self.fsm.step(prediction.intention, decision),
            samples: self.evidence.samples(),
            prediction: self.evidence.prediction(),
            ratio: self.evidence.ratio(),
        }
    }

    /// The leading class, when this intention ends the accumulation undecided after enough MOTION
    /// and the rule decides such a movement on the evidence it has (the REST samples that end it
    /// included: the posture on arrival).
    fn at_end(&self, intention: Intention) -> Option<usize> {
        let min = self.at_end_samples?;
        (self.fsm.ends_accumulation(intention)? >= min).then(|| self.evidence.prediction())
    }

    /// Back to Home with no evidence: what a gap in the predictions or a predictor restart calls for.
    pub fn reset(&mut self) {
        self.fsm.reset();
        self.evidence.reset();
        self.tail.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evidence::{Accumulation, AtEnd};
    use crate::fsm::{Action, FsmMode};
    use crate::gmm::MAX_CLASSES;

    /// A frame's prediction: this intention, class 1 a little more likely than class 0.
    fn frame(intention: Intention) -> FramePrediction {
        let mut posteriors = [0.0; MAX_CLASSES];
        posteriors[..2].copy_from_slice(&[0.4, 0.6]);
        FramePrediction {
            p_motion: 0.0,
            intention,
            intention_feature: 0.0,
            classes: 2,
            posteriors,
            log_likelihood_total: 0.0,
        }
    }

    /// The commands of a continuous-task stage (X = 3, Y = 60, 100 Hz) under `rule` with
    /// `at_end`, over `frames` (`true`: MOTION) and then rest.
    fn commands(rule: DecisionRule, at_end: AtEnd, frames: &[bool]) -> Vec<(usize, Action)> {
        let fsm = FsmParams {
            mode: FsmMode::EveryMovement,
            ..FsmParams::new(3, 60)
        };
        let rule = DecisionRule { at_end, ..rule };
        let mut sut = DecisionFsm::of(fsm, rule, 2, 100.0);
        let intention = |&motion: &bool| {
            if motion {
                Intention::Motion
            } else {
                Intention::Rest
            }
        };
        let frames = frames.iter().chain(&[false; 20]).map(intention);
        frames
            .enumerate()
            .filter_map(|(i, intention)| sut.step(&frame(intention)).fsm.action.map(|a| (i, a)))
            .collect()
    }

    /// `n` MOTION frames.
    fn motion(n: usize) -> Vec<bool> {
        vec![true; n]
    }

    /// A 2-class prediction of `intention` with class 0's posterior `p0`.
    fn leaning(intention: Intention, p0: f64) -> FramePrediction {
        let mut prediction = frame(intention);
        prediction.posteriors[..2].copy_from_slice(&[p0, 1.0 - p0]);
        prediction
    }

    #[test]
    fn a_lookback_starts_the_evidence_on_the_rest_just_before_the_onset() {
        let never = DecisionRule::new(0.99, 1000.0);
        let stage = |rule: DecisionRule, lookback, mode| {
            let fsm = FsmParams {
                mode,
                ..FsmParams::new(3, 60)
            };
            DecisionFsm::of(fsm, DecisionRule { lookback, ..rule }, 2, 100.0)
        };
        // A stage with a lookback of `lookback`, after `rest` REST samples leaning to class 0:
        // the onset's step, on a MOTION sample leaning to class 1.
        let onset = |rule: DecisionRule, lookback, rest| {
            let mut sut = stage(rule, lookback, FsmMode::OutAndBack);
            for _ in 0..rest {
                sut.step(&leaning(Intention::Rest, 0.9));
            }
            (sut.step(&leaning(Intention::Motion, 0.4)), sut)
        };
        // The paper's: the onset's sample alone.
        let (step, _) = onset(never, 0, 10);
        assert_eq!((step.samples, step.prediction), (1, 1));
        // The last 5 of 10 REST samples, then the onset's: 5·0.9 + 0.4 against 5·0.1 + 0.6.
        let (step, _) = onset(never, 5, 10);
        assert_eq!((step.samples, step.prediction), (6, 0));
        // Only as many as there were.
        let (step, _) = onset(never, 5, 3);
        assert_eq!(step.samples, 4);
        // On them the onset's sample can already decide: C_s = 6 > 5.
        let (step, _) = onset(DecisionRule::new(0.99, 5.0), 5, 10);
        assert_eq!(step.fsm.action, Some(Action::GoTo { target: 0 }));
        assert_eq!(
            onset(DecisionRule::new(0.99, 5.0), 0, 10).0.fsm.action,
            None
        );

        // The newest are kept: with summed log posteriors C_r is the margin of exactly those.
        let logs = DecisionRule::of(Accumulation::LogPosteriors, 1e3, 1e3);
        let mut sut = stage(logs, 3, FsmMode::OutAndBack);
        let rest = [0.5, 0.6, 0.7, 0.8, 0.9];
        for p0 in rest {
            sut.step(&leaning(Intention::Rest, p0));
        }
        let step = sut.step(&leaning(Intention::Motion, 0.4));
        let margin: f64 = [0.7, 0.8, 0.9, 0.4]
            .iter()
            .map(|p: &f64| p.ln() - (1.0 - p).ln())
            .sum();
        assert_eq!((step.samples, step.prediction), (4, 0));
        assert!(
            (step.ratio - margin).abs() < 1e-12,
            "{} against {margin}",
            step.ratio
        );

        // A gap forgets them.
        let mut sut = stage(never, 5, FsmMode::OutAndBack);
        for _ in 0..10 {
            sut.step(&leaning(Intention::Rest, 0.9));
        }
        sut.reset();
        sut.step(&leaning(Intention::Rest, 0.9));
        assert_eq!(sut.step(&leaning(Intention::Motion, 0.4)).samples, 2);

        // So does MOTION outside an accumulation: the way back home after a command, whose REST
        // after it is the next movement's only lookback (3 samples ending Back Movement).
        let (_, mut sut) = onset(DecisionRule::new(0.99, 5.0), 5, 10);
        let back = [
            (Intention::Rest, 4),
            (Intention::Motion, 5),
            (Intention::Rest, 3),
        ];
        for (intention, n) in back {
            for _ in 0..n {
                sut.step(&leaning(intention, 0.9));
            }
        }
        assert_eq!(sut.state(), FsmState::Home);
        assert_eq!(sut.step(&leaning(Intention::Motion, 0.4)).samples, 4);

        // On a continuous task the pause on target is the next movement's lookback: the REST of
        // Send Command's step and of arriving, the newest 4 of them.
        let mut sut = stage(DecisionRule::new(0.99, 4.0), 4, FsmMode::EveryMovement);
        for _ in 0..10 {
            sut.step(&leaning(Intention::Rest, 0.9));
        }
        assert_eq!(
            sut.step(&leaning(Intention::Motion, 0.4)).fsm.to,
            FsmState::SendCommand
        );
        for _ in 0..5 {
            sut.step(&leaning(Intention::Rest, 0.9));
        }
        assert_eq!(sut.state(), FsmState::OnTarget);
        let step = sut.step(&leaning(Intention::Motion, 0.4));
        assert_eq!((step.fsm.from, step.samples), (FsmState::OnTarget, 5));
    }

    #[test]
    fn a_movement_ending_undecided_gets_its_leading_class_only_when_the_rule_says_so() {
        let never = DecisionRule::new(0.99, 1000.0);
        // 10 MOTION frames, a tenth of a second: decided in the step that would have ended the
        // accumulation (the third REST frame, X = 3), on class 1.
        let decided = vec![(12, Action::GoTo { target: 1 })];
        assert_eq!(commands(never, AtEnd::LeadingClass, &motion(10)), decided);
        // The paper's: no decision, no command.
        assert_eq!(commands(never, AtEnd::Nothing, &motion(10)), vec![]);
        // 9 MOTION frames are a blip, not a movement, whatever the REST after them.
        assert_eq!(commands(never, AtEnd::LeadingClass, &motion(9)), vec![]);
        // A pause shorter than X inside the movement does not end it, and its MOTION counts.
        let paused = [motion(5), vec![false; 2], motion(5)].concat();
        let decided = vec![(14, Action::GoTo { target: 1 })];
        assert_eq!(commands(never, AtEnd::LeadingClass, &paused), decided);
        // MOTION for Y = 60 frames without a decision: decided as b(1) would give up.
        let long = commands(never, AtEnd::LeadingClass, &motion(80));
        assert_eq!(long, vec![(59, Action::GoTo { target: 1 })]);
        assert_eq!(commands(never, AtEnd::Nothing, &motion(80)), vec![]);
        // A rule that holds decides as it always did: C_s = 6 > 5 on the sixth sample.
        let soon = DecisionRule::new(0.99, 5.0);
        let decided = vec![(5, Action::GoTo { target: 1 })];
        assert_eq!(commands(soon, AtEnd::LeadingClass, &motion(10)), decided);
        assert_eq!(commands(soon, AtEnd::Nothing, &motion(10)), decided);
    }
}
