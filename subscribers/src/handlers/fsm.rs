//! The fsm process: predictions in; a status every step and the robot's commands out.

use reachcast_motion::model::Model;
use reachcast_motion::online::DecisionStage;
use reachcast_motion::predictor::FramePrediction;
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotCommand};
use reachcast_shared_types::process::Throttle;
use reachcast_shared_types::seam::FrameOrigin;
use reachcast_shared_types::serve::{Flow, Handler, Ports, Publish, Receive};
use reachcast_shared_types::transport::{Topic, TransportError};

/// The [`DecisionStage`] of a model: per prediction, the robot's command if the step gives one,
/// then the step's status (which is also the FSM's heartbeat). A prediction that cannot be read or
/// belongs to another model is logged and dropped, and the stage goes Home: no status for it, so
/// the robot driver holds if nothing readable follows.
#[derive(Debug)]
pub struct FsmHandler<S, C> {
    stage: DecisionStage,
    refused: Throttle,
    status: S,
    commands: C,
}

impl<S: Publish<FsmStatus>, C: Publish<RobotCommand>> FsmHandler<S, C> {
    /// The decision stage of `model`, at Home.
    pub fn new(model: &Model, status: S, commands: C) -> Self {
        Self {
            stage: DecisionStage::new(model),
            refused: Throttle::default(),
            status,
            commands,
        }
    }

    /// Where its statuses went.
    pub fn statuses(&self) -> &S {
        &self.status
    }

    /// Where its commands went.
    pub fn commands(&self) -> &C {
        &self.commands
    }

    /// Predictions refused so far.
    pub fn refused(&self) -> u64 {
        self.refused.occurrences()
    }

    fn refuse(&mut self, origin: FrameOrigin, why: &dyn core::fmt::Display) {
        self.stage.lose_stream();
        self.refused.warn(|| {
            format!(
                "fsm: prediction of frame {} refused: {why}",
                origin.stamp.seq
            )
        });
    }
}

impl<S, C> Ports for FsmHandler<S, C> {
    const PUBLISHES: &'static [&'static str] = &[FsmStatus::NAME, RobotCommand::NAME];
    const SUBSCRIBES: &'static [&'static str] = &[Prediction::NAME];
}

impl<S: Publish<FsmStatus>, C: Publish<RobotCommand>> Handler for FsmHandler<S, C> {
    fn silence(&mut self, _now_ns: u64) -> Result<Flow, TransportError> {
        self.stage.lose_stream();
        Ok(Flow::Continue)
    }
}

impl<S: Publish<FsmStatus>, C: Publish<RobotCommand>> Receive<Prediction> for FsmHandler<S, C> {
    fn receive(&mut self, message: &Prediction, now_ns: u64) -> Result<Flow, TransportError> {
        let origin = message.origin();
        let prediction = match FramePrediction::try_from(message) {
            Ok(p) => p,
            Err(e) => {
                self.refuse(origin, &e);
                return Ok(Flow::Continue);
            }
        };
        match self.stage.step(message.epoch, origin.stamp, &prediction) {
            Ok(step) => {
                if let Some(action) = step.fsm.action {
                    self.commands.publish(RobotCommand::new(origin, action))?;
                }
                self.status.publish(FsmStatus::new(origin, now_ns, &step))?;
            }
            Err(e) => self.refuse(origin, &e),
        }
        Ok(Flow::Continue)
    }
}
