//! The fsm process: predictions and the robot's statuses in; a status every step and the robot's
//! commands out.

use reachcast_motion::fsm::{Action, FsmState};
use reachcast_motion::model::Model;
use reachcast_motion::online::Stamp;
use reachcast_motion::online::{DECISION_TIMEOUT, DecisionStage};
use reachcast_motion::predictor::FramePrediction;
use reachcast_shared_types::messages::{
    FsmStatus, OperatorCommand, Prediction, RobotCommand, RobotStatus,
};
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

/// The stream of an operator's commands (the bridge's `operator-command`) in the robot commands
/// they become: no sensor stream has it.
pub const OPERATOR_STREAM: u64 = u64::MAX;

/// Why an operator's command did not go out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum OperatorRefusal {
    /// It does not decode.
    #[error("it does not decode")]
    Unreadable,
    /// Its target is not one the model was taught.
    #[error("target {target} is not one of the model's {classes}")]
    NotTaught {
        /// The target asked for.
        target: usize,
        /// The model's classes.
        classes: usize,
    },
    /// It waited longer than the decision timeout on its way.
    #[error("it is {age_ms} ms old")]
    Stale {
        /// How old it was.
        age_ms: u64,
    },
    /// A target is refused while the FSM decides or brings the robot back: the robot would be
    /// told two things at once.
    #[error("the FSM is in {0:?}")]
    Busy(FsmState),
    /// A target is refused while the robot moves to a pose it was told before.
    #[error("the robot is moving")]
    Moving,
    /// The robot is faulted.
    #[error("the robot is faulted ({0:?})")]
    Faulted(RobotFault),
}

/// The [`DecisionStage`] of a model: per prediction, the robot's command if the step gives one,
/// then the step's status (which is also the FSM's heartbeat). A prediction that cannot be read or
/// belongs to another model is logged and dropped, and the stage goes Home: no status for it, so
/// the robot driver holds if nothing readable follows. While the robot says it is faulted, the
/// commands are withheld (the driver would refuse them) until a status of a driver that is back
/// says otherwise.
///
/// An operator's command ([`OperatorCommand`], when the process subscribes to them) goes out as
/// the robot's command of stream [`OPERATOR_STREAM`], stamped with its arrival, after the checks
/// of the FSM's own: a taught target, fresh (within [`DECISION_TIMEOUT`]), a robot that is not
/// faulted, and — for a target — a robot that is not moving and an FSM at Home or On Target, not
/// deciding or bringing the robot back (an FSM whose predictions stopped for the timeout is at
/// Home). The FSM's state is left as it is: its next movement is decided as before. The robot
/// driver takes it only while the FSM's statuses keep coming, as any command.
#[derive(Debug)]
pub struct FsmHandler<Statuses, Commands> {
    stage: DecisionStage,
    classes: usize,
    operator_refused: Throttle,
    last_prediction_ns: Option<u64>,
    robot_moving: bool,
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
            classes: model.classes.len(),
            operator_refused: Throttle::default(),
            last_prediction_ns: None,
            robot_moving: false,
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

    /// Operator commands refused so far.
    pub fn operator_refused(&self) -> u64 {
        self.operator_refused.occurrences()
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

    /// The robot's command for an operator's, or why there is none.
    fn operator(
        &mut self,
        asked: &OperatorCommand,
        now_ns: u64,
    ) -> Result<RobotCommand, OperatorRefusal> {
        // The silence deadline counts operators' commands too: a stage whose predictions stopped
        // is lost here, not left in the state it was.
        let timeout = DECISION_TIMEOUT.as_nanos() as u64;
        if self
            .last_prediction_ns
            .is_none_or(|t| now_ns.saturating_sub(t) > timeout)
        {
            self.stage.lose_stream();
        }
        let action = Action::try_from(asked).map_err(|_| OperatorRefusal::Unreadable)?;
        let age_ns = now_ns.saturating_sub(asked.t_received_ns);
        if age_ns > DECISION_TIMEOUT.as_nanos() as u64 {
            return Err(OperatorRefusal::Stale {
                age_ms: age_ns / 1_000_000,
            });
        }
        if let Action::GoTo { target } = action {
            if target >= self.classes {
                return Err(OperatorRefusal::NotTaught {
                    target,
                    classes: self.classes,
                });
            }
            let state = self.stage.state();
            if !matches!(state, FsmState::Home | FsmState::OnTarget) {
                return Err(OperatorRefusal::Busy(state));
            }
            if self.robot_moving {
                return Err(OperatorRefusal::Moving);
            }
        }
        if let Some(fault) = self.robot_fault {
            return Err(OperatorRefusal::Faulted(fault));
        }
        let origin = FrameOrigin {
            stamp: Stamp {
                stream: OPERATOR_STREAM,
                seq: asked.seq,
            },
            t_sensor_ns: asked.t_received_ns,
        };
        Ok(RobotCommand::new(origin, action))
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
        self.last_prediction_ns = Some(now_ns);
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
        self.robot_moving = status.state() == Ok(RobotState::Moving);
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

impl<Statuses: Publish<FsmStatus>, Commands: Publish<RobotCommand>> Receive<OperatorCommand>
    for FsmHandler<Statuses, Commands>
{
    fn receive(&mut self, asked: &OperatorCommand, now_ns: u64) -> Result<Flow, TransportError> {
        match self.operator(asked, now_ns) {
            Ok(command) => {
                eprintln!(
                    "fsm: operator command {} goes out: {:?}",
                    asked.seq,
                    Action::try_from(&command)
                );
                self.commands.publish(command)?;
            }
            Err(why) => self
                .operator_refused
                .warn(|| format!("fsm: operator command {} refused: {why}", asked.seq)),
        }
        Ok(Flow::Continue)
    }
}
