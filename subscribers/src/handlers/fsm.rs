//! The fsm process: predictions in; a status every step and the robot's commands out.

use reachcast_motion::model::Model;
use reachcast_motion::online::{DECISION_TIMEOUT, DecisionStage};
use reachcast_motion::predictor::FramePrediction;
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotCommand};
use reachcast_shared_types::process::Throttle;
use reachcast_shared_types::seam::FrameOrigin;
use reachcast_shared_types::serve::{Flow, Handler, Ports, Publish, Receive, Serve, Source};
use reachcast_shared_types::transport::{Topic, TransportError};

/// The fsm process's serve loop: its predictions, and [`DECISION_TIMEOUT`] of silence unless the
/// sensor replays in lock-step (then a pause is the chain's own, not the stream's).
pub fn fsm_loop<'a, H: Receive<Prediction>>(
    predictions: &'a dyn Source<Prediction>,
    lock_step: bool,
) -> Serve<'a, H> {
    super::stage_loop(predictions, DECISION_TIMEOUT, lock_step)
}

/// The [`DecisionStage`] of a model: per prediction, the robot's command if the step gives one,
/// then the step's status (which is also the FSM's heartbeat). A prediction that cannot be read or
/// belongs to another model is logged and dropped, and the stage goes Home: no status for it, so
/// the robot driver holds if nothing readable follows.
#[derive(Debug)]
pub struct FsmHandler<Statuses, Commands> {
    stage: DecisionStage,
    refused: Throttle,
    status: Statuses,
    commands: Commands,
}

impl<Statuses: Publish<FsmStatus>, Commands: Publish<RobotCommand>> FsmHandler<Statuses, Commands> {
    /// The decision stage of `model`, at Home.
    pub fn new(model: &Model, status: Statuses, commands: Commands) -> Self {
        Self {
            stage: DecisionStage::new(model),
            refused: Throttle::default(),
            status,
            commands,
        }
    }

    /// Where its statuses went.
    pub fn statuses(&self) -> &Statuses {
        &self.status
    }

    /// Where its commands went.
    pub fn commands(&self) -> &Commands {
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

impl<Statuses, Commands> Ports for FsmHandler<Statuses, Commands> {
    const PUBLISHES: &'static [&'static str] = &[FsmStatus::NAME, RobotCommand::NAME];
    const SUBSCRIBES: &'static [&'static str] = &[Prediction::NAME];
}

impl<Statuses: Publish<FsmStatus>, Commands: Publish<RobotCommand>> Handler
    for FsmHandler<Statuses, Commands>
{
    fn silence(&mut self, _now_ns: u64) -> Result<Flow, TransportError> {
        self.stage.lose_stream();
        Ok(Flow::Continue)
    }
}

impl<Statuses: Publish<FsmStatus>, Commands: Publish<RobotCommand>> Receive<Prediction>
    for FsmHandler<Statuses, Commands>
{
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
