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

/// The last REST samples' predictions, in a ring of the lookback's length: what a movement's
/// evidence starts with. Fixed-size, as the accumulator is.
#[derive(Debug, Clone, PartialEq)]
struct RestTail {
    capacity: usize,
    posteriors: [[f64; MAX_CLASSES]; MAX_LOOKBACK],
    log_totals: [f64; MAX_LOOKBACK],
    next: usize,
    len: usize,
}

impl RestTail {
    /// An empty tail of `capacity` samples, at most [`MAX_LOOKBACK`] (as a validated rule's is).
    fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.min(MAX_LOOKBACK),
            posteriors: [[0.0; MAX_CLASSES]; MAX_LOOKBACK],
            log_totals: [0.0; MAX_LOOKBACK],
            next: 0,
            len: 0,
        }
    }

    /// Forgets the held samples.
    fn clear(&mut self) {
        self.next = 0;
        self.len = 0;
    }

    /// Holds one sample, forgetting the oldest once full.
    fn push(&mut self, prediction: &FramePrediction) {
        if self.capacity == 0 {
            return;
        }
        self.posteriors[self.next] = prediction.posteriors;
        self.log_totals[self.next] = prediction.log_likelihood_total;
        self.next = (self.next + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Pushes the held samples, oldest first, into `evidence`, and forgets them.
    fn drain_into(&mut self, evidence: &mut EvidenceAccumulator) {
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
        } else if prediction.intention == Intention::Rest {
            self.tail.push(prediction);
        } else {
            self.tail.clear();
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
    use crate::evidence::AtEnd;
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
        // A stage with a lookback of `lookback`, after `rest` REST samples leaning to class 0:
        // the onset's step, on a MOTION sample leaning to class 1.
        let onset = |rule: DecisionRule, lookback, rest| {
            let rule = DecisionRule { lookback, ..rule };
            let mut sut = DecisionFsm::of(FsmParams::new(3, 60), rule, 2, 100.0);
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
        // A gap forgets them, and so does MOTION outside an accumulation: the way back home after
        // a command, whose REST after it is the next movement's only lookback.
        let (_, mut sut) = onset(DecisionRule::new(0.99, 5.0), 5, 10);
        sut.reset();
        sut.step(&leaning(Intention::Rest, 0.9));
        assert_eq!(sut.step(&leaning(Intention::Motion, 0.4)).samples, 2);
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
