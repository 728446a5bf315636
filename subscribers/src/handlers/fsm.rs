//! The fsm process: predictions and the robot's statuses in; a status every step and the robot's
//! commands out.

use reachcast_motion::model::Model;
use reachcast_motion::online::{DECISION_TIMEOUT, DecisionStage};
use reachcast_motion::predictor::FramePrediction;
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotCommand, RobotStatus};
use reachcast_shared_types::process::Throttle;
use reachcast_shared_types::seam::{FrameOrigin, RobotFault, RobotState};
use reachcast_shared_types::serve::{Flow, Handler, Ports, Publish, Receive, Serve, Source};
use reachcast_shared_types::transport::{Topic, TransportError};

/// The fsm process's serve loop: its predictions and the robot's statuses, and
/// [`DECISION_TIMEOUT`] of silence unless the sensor replays in lock-step (then a pause is the
/// chain's own, not the stream's). The robot speaks only when its state changes, a few times a
/// movement, so its statuses hardly ever stand in for a prediction's sign of life.
pub fn fsm_loop<'a, H: Receive<Prediction> + Receive<RobotStatus>>(
    predictions: &'a dyn Source<Prediction>,
    robot: &'a dyn Source<RobotStatus>,
    lock_step: bool,
) -> Serve<'a, H> {
    super::stage_loop(predictions, DECISION_TIMEOUT, lock_step).input(robot)
}

/// The [`DecisionStage`] of a model: per prediction, the robot's command if the step gives one,
/// then the step's status (which is also the FSM's heartbeat). A prediction that cannot be read or
/// belongs to another model is logged and dropped, and the stage goes Home: no status for it, so
/// the robot driver holds if nothing readable follows. While the robot says it is faulted, the
/// commands are withheld (the driver would refuse them) until a status of a driver that is back
/// says otherwise.
#[derive(Debug)]
pub struct FsmHandler<Statuses, Commands> {
    stage: DecisionStage,
    refused: Throttle,
    robot_fault: Option<RobotFault>,
    withheld: Throttle,
    status: Statuses,
    commands: Commands,
}

impl<Statuses: Publish<FsmStatus>, Commands: Publish<RobotCommand>> FsmHandler<Statuses, Commands> {
    /// The decision stage of `model`, at Home.
    pub fn new(model: &Model, status: Statuses, commands: Commands) -> Self {
        Self {
            stage: DecisionStage::new(model),
            refused: Throttle::default(),
            robot_fault: None,
            withheld: Throttle::default(),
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

    /// Commands withheld from a faulted robot so far.
    pub fn withheld(&self) -> u64 {
        self.withheld.occurrences()
    }

    /// The robot's fault, while it has one.
    pub fn robot_fault(&self) -> Option<RobotFault> {
        self.robot_fault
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
    const SUBSCRIBES: &'static [&'static str] = &[Prediction::NAME, RobotStatus::NAME];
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
                match (step.fsm.action, self.robot_fault) {
                    (Some(action), None) => {
                        self.commands.publish(RobotCommand::new(origin, action))?;
                    }
                    (Some(action), Some(fault)) => self.withheld.warn(|| {
                        format!(
                            "fsm: {action:?} of frame {} withheld: the robot is faulted ({fault:?})",
                            origin.stamp.seq
                        )
                    }),
                    (None, _) => {}
                }
                self.status.publish(FsmStatus::new(origin, now_ns, &step))?;
            }
            Err(e) => self.refuse(origin, &e),
        }
        Ok(Flow::Continue)
    }
}

impl<Statuses: Publish<FsmStatus>, Commands: Publish<RobotCommand>> Receive<RobotStatus>
    for FsmHandler<Statuses, Commands>
{
    fn receive(&mut self, status: &RobotStatus, _now_ns: u64) -> Result<Flow, TransportError> {
        let fault = match status.state() {
            // A fault the driver could not name is still a fault.
            Ok(RobotState::Faulted) => {
                Some(status.fault().ok().flatten().unwrap_or(RobotFault::Safety))
            }
            Ok(_) => None,
            Err(e) => {
                eprintln!("fsm: unreadable robot status: {e}");
                return Ok(Flow::Continue);
            }
        };
        match (self.robot_fault, fault) {
            (None, Some(f)) => {
                eprintln!("fsm: the robot is faulted ({f:?}): its commands are withheld")
            }
            (Some(_), None) => eprintln!("fsm: the robot is back: its commands go out again"),
            _ => {}
        }
        self.robot_fault = fault;
        Ok(Flow::Continue)
    }
}
