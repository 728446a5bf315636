//! The decision stage: evidence accumulation, rule T and the FSM, driven by predictions.

use crate::evidence::{DecisionRule, EvidenceAccumulator};
use crate::fsm::{Fsm, FsmState, FsmStep};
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
/// on each entry, so no evidence carries over from one movement to the next.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionFsm {
    fsm: Fsm,
    evidence: EvidenceAccumulator,
    rule: DecisionRule,
}

impl DecisionFsm {
    /// The decision stage of a (validated) model, at Home.
    pub fn new(model: &Model) -> Self {
        Self {
            fsm: Fsm::new(model.fsm),
            evidence: model.rule.accumulator(model.classes.len()),
            rule: model.rule,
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
            }
            self.evidence.push(
                &prediction.posteriors[..prediction.classes],
                prediction.log_likelihood_total,
            );
            decision = self.rule.decide(&self.evidence);
        }
        DecisionStep {
            fsm: self.fsm.step(prediction.intention, decision),
            samples: self.evidence.samples(),
            prediction: self.evidence.prediction(),
            ratio: self.evidence.ratio(),
        }
    }

    /// Back to Home with no evidence: what a gap in the predictions or a predictor restart calls for.
    pub fn reset(&mut self) {
        self.fsm.reset();
        self.evidence.reset();
    }
}
