//! The online path as a stream: the predictor and the decision stage behind the stream's semantics.
//!
//! Every caller that runs a model on a stream of frames goes through these stages: the predictor
//! and fsm processes (one stage each, with the wire between them), the benchmark (the two stages
//! side by side), and [`OnlineChain`] (both in one process) for `test-model`'s live block and the
//! tests. So the pipeline and the offline evaluation cannot disagree about what a gap, a bad frame
//! or a silence does.
//!
//! The reactions, documented once here:
//! - A frame with a NaN or out-of-range value is rejected with its channel ([`FrameError`]): it gets
//!   no prediction, and the predictor's filters do not see it; it still counts as the stream's
//!   position, so the next frame continues the stream.
//! - The predictor restarts its intention filter and HMM when a frame does not continue the stream
//!   (another stream, or a `seq` that is not the next one), and forgets the stream after
//!   [`PREDICTOR_TIMEOUT`] without frames.
//! - The decision stage goes back to Home with no evidence on any gap in the predictions: another
//!   stream, another predictor epoch (a restarted predictor), a `seq` that is not the next one (a
//!   rejected or lost frame), a prediction for another class count than the model's, or
//!   [`DECISION_TIMEOUT`] of silence. So no command ever comes from stale or partial evidence.
//!
//! Timeouts are inputs ([`PredictionStage::lose_stream`], [`DecisionStage::lose_stream`]): whoever
//! drives a stage calls them when its input has been silent for the stage's timeout, so a stage
//! never reads a clock and runs the same under a test's made-up time as in a process.

use core::time::Duration;

use crate::Frame;
use crate::decision::{DecisionFsm, DecisionStep};
use crate::features::FrameError;
use crate::fsm::FsmState;
use crate::model::Model;
use crate::predictor::{FramePrediction, Predictor};

/// Without frames for this long the predictor forgets the stream.
pub const PREDICTOR_TIMEOUT: Duration = Duration::from_millis(500);

/// Without predictions for this long the decision stage returns to Home.
pub const DECISION_TIMEOUT: Duration = Duration::from_millis(200);

/// The predictor epoch of [`OnlineChain`]: one predictor for the chain's whole life.
pub const CHAIN_EPOCH: u64 = 0;

/// Where a sample sits in the stream of frames it derives from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Stamp {
    /// Identifies the stream: one run of the sensor (a new value starts a new stream).
    pub stream: u64,
    /// The frame's number within its stream, from 0.
    pub seq: u64,
}

impl Stamp {
    /// Whether this sample is the one right after `previous` in the same stream.
    pub fn follows(&self, previous: &Stamp) -> bool {
        self.stream == previous.stream && self.seq == previous.seq.wrapping_add(1)
    }
}

/// A prediction whose class count is not the model's: it came from a predictor running another
/// model, and its posteriors cannot be accumulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "prediction for {got} classes, the model has {expected}: run the predictor and the fsm with the same model file"
)]
pub struct ClassCountMismatch {
    /// The model's classes.
    pub expected: usize,
    /// The prediction's.
    pub got: usize,
}

/// The predictor with the stream semantics of its input: frames in, per-frame predictions out.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionStage {
    predictor: Predictor,
    last: Option<Stamp>,
}

impl PredictionStage {
    /// The stage of a (validated) model, before any frame.
    pub fn new(model: &Model) -> Self {
        Self {
            predictor: Predictor::new(model),
            last: None,
        }
    }

    /// One frame: restarts the filters if it does not continue the stream, then predicts. A rejected
    /// frame changes nothing but the stream position. Does not allocate.
    #[inline]
    pub fn step(&mut self, stamp: Stamp, frame: &Frame) -> Result<FramePrediction, FrameError> {
        if !self.last.is_some_and(|last| stamp.follows(&last)) {
            self.predictor.reset();
        }
        self.last = Some(stamp);
        self.predictor.step(frame)
    }

    /// The stream is lost — no frame for [`PREDICTOR_TIMEOUT`]: the next frame starts a new one.
    pub fn lose_stream(&mut self) {
        if self.last.take().is_some() {
            self.predictor.reset();
        }
    }
}

/// Evidence, rule T and the FSM with the stream semantics of their input: predictions in, FSM steps
/// (and the robot's commands) out.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionStage {
    decision: DecisionFsm,
    classes: usize,
    last: Option<(u64, Stamp)>,
}

impl DecisionStage {
    /// The stage of a (validated) model, at Home.
    pub fn new(model: &Model) -> Self {
        Self {
            decision: DecisionFsm::new(model),
            classes: model.classes.len(),
            last: None,
        }
    }

    /// The FSM's state.
    pub fn state(&self) -> FsmState {
        self.decision.state()
    }

    /// One prediction of frame `stamp` from the predictor instance `epoch`: back to Home with no
    /// evidence first if it does not continue the stream. A prediction for another class count is
    /// refused, and the stage goes Home. Does not allocate.
    #[inline]
    pub fn step(
        &mut self,
        epoch: u64,
        stamp: Stamp,
        prediction: &FramePrediction,
    ) -> Result<DecisionStep, ClassCountMismatch> {
        if prediction.classes != self.classes {
            self.decision.reset();
            self.last = None;
            return Err(ClassCountMismatch {
                expected: self.classes,
                got: prediction.classes,
            });
        }
        if !self
            .last
            .is_some_and(|(e, last)| e == epoch && stamp.follows(&last))
        {
            self.decision.reset();
        }
        self.last = Some((epoch, stamp));
        Ok(self.decision.step(prediction))
    }

    /// The stream is lost — no prediction for [`DECISION_TIMEOUT`], or one that cannot be read:
    /// back to Home with no evidence.
    pub fn lose_stream(&mut self) {
        if self.last.take().is_some() {
            self.decision.reset();
        }
    }
}

/// One frame through [`OnlineChain`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainStep {
    /// What the predictor said.
    pub prediction: FramePrediction,
    /// What the decision stage did with it.
    pub decision: DecisionStep,
}

/// Both stages in one process: what the predictor and fsm processes do over the wire, minus the
/// wire. A rejected frame reaches the decision stage as the gap it leaves in the processes.
#[derive(Debug, Clone, PartialEq)]
pub struct OnlineChain {
    prediction: PredictionStage,
    decision: DecisionStage,
}

impl OnlineChain {
    /// The chain of a (validated) model.
    pub fn new(model: &Model) -> Self {
        Self {
            prediction: PredictionStage::new(model),
            decision: DecisionStage::new(model),
        }
    }

    /// The FSM's state.
    pub fn state(&self) -> FsmState {
        self.decision.state()
    }

    /// One frame. Does not allocate.
    #[inline]
    pub fn step(&mut self, stamp: Stamp, frame: &Frame) -> Result<ChainStep, FrameError> {
        let prediction = self.prediction.step(stamp, frame)?;
        let decision = self
            .decision
            .step(CHAIN_EPOCH, stamp, &prediction)
            .expect("both stages come from one model");
        Ok(ChainStep {
            prediction,
            decision,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stamp_follows_only_the_previous_frame_of_its_stream() {
        let at = |stream, seq| Stamp { stream, seq };
        assert!(at(1, 5).follows(&at(1, 4)));
        assert!(!at(1, 6).follows(&at(1, 4)));
        assert!(!at(1, 4).follows(&at(1, 4)));
        assert!(!at(2, 5).follows(&at(1, 4)));
        assert!(at(1, 0).follows(&at(1, u64::MAX)));
    }
}
