//! The one seam between the domain and the wire: building messages from the domain types of
//! `reachcast-motion` and reading them back.
//!
//! Every code a message carries (intention, FSM state, FSM action, command kind, robot state and
//! pose) is written and read here and nowhere else. Reading checks every code, count and
//! probability, so a message from a process of another build, or a corrupted one, is a
//! [`WireError`] rather than a wrong state, an out-of-bounds slice or NaN evidence; a receiver
//! drops such a message and treats the hole it leaves as any other gap.

use reachcast_motion::decision::DecisionStep;
use reachcast_motion::fsm::{Action, FsmState, FsmStep, Intention};
use reachcast_motion::online::Stamp;
use reachcast_motion::predictor::FramePrediction;
use reachcast_motion::{Frame, MAX_CLASSES};

use reachcast_datasets::record::{Prompt, Scheduled};

use crate::messages::{
    Cue, FsmStatus, OperatorCommand, Prediction, RobotCommand, RobotStatus, SensorFrame,
};

/// A message field that does not decode.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum WireError {
    /// A code this build does not know.
    #[error(
        "{message}.{field} = {code} is not a code of this build; are all processes built from the same source?"
    )]
    UnknownCode {
        /// The message type.
        message: &'static str,
        /// The field.
        field: &'static str,
        /// The value found.
        code: u32,
    },
    /// A class count a model cannot have.
    #[error("a prediction for {classes} classes; models have 2 to {MAX_CLASSES}")]
    ClassCount {
        /// The count found.
        classes: u32,
    },
    /// A value that no stage computes: NaN, infinite, or a probability outside 0-1.
    #[error("{message}.{field} = {value} is not a value the stage that sent it computes")]
    Value {
        /// The message type.
        message: &'static str,
        /// The field.
        field: &'static str,
        /// The value found.
        value: f64,
    },
}

/// Checks that `value` is finite and, for a probability, within 0-1.
fn checked(field: &'static str, value: f64, probability: bool) -> Result<f64, WireError> {
    let fits = value.is_finite() && (!probability || (0.0..=1.0).contains(&value));
    if fits {
        Ok(value)
    } else {
        Err(WireError::Value {
            message: "Prediction",
            field,
            value,
        })
    }
}

/// What every message says about the frame it derives from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameOrigin {
    /// Its place in the stream.
    pub stamp: Stamp,
    /// When it was sampled (CLOCK_MONOTONIC, ns).
    pub t_sensor_ns: u64,
}

/// Where a robot is or goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Pose {
    /// The home pose.
    Home,
    /// The taught pose of a target (class index).
    Target(usize),
}

/// What a robot is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RobotState {
    /// Still at its pose.
    AtPose,
    /// Moving towards its pose.
    Moving,
    /// Stopped where it was, short of its pose: commands or FSM heartbeats are stale.
    Holding,
    /// Stopped by a fault of the robot's ([`RobotFault`]): no command is taken until a person
    /// has cleared it and restarted the driver.
    Faulted,
}

/// Why a robot is faulted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RobotFault {
    /// A protective stop.
    ProtectiveStop,
    /// An emergency stop.
    EmergencyStop,
    /// Another safety stop.
    Safety,
    /// The arm lost power or its brakes engaged.
    Power,
    /// A connection to the controller ended.
    Disconnected,
    /// The controller's state stream went silent.
    Timeout,
}

/// What a [`RobotStatus`] says about the last command the robot took.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TakenCommand {
    /// The `seq` of the frame that triggered it.
    pub seq: u64,
    /// That frame's `t_sensor_ns`.
    pub t_sensor_ns: u64,
    /// When the driver received the command.
    pub t_received_ns: u64,
}

const HOME_CODE: u32 = u32::MAX;

/// One table per code: the only place a value and its number meet. Each table gives `encode` and
/// `decode` (`None` for a number that is not in it).
macro_rules! code_table {
    ($table:ident, $type:ty { $($value:path = $code:literal),+ $(,)? }) => {
        mod $table {
            use super::*;

            pub(super) fn encode(value: $type) -> u32 {
                match value {
                    $($value => $code,)+
                }
            }

            pub(super) fn decode(code: u32) -> Option<$type> {
                match code {
                    $($code => Some($value),)+
                    _ => None,
                }
            }
        }
    };
}

code_table!(intention_code, Intention {
    Intention::Rest = 0,
    Intention::Motion = 1,
});

code_table!(state_code, FsmState {
    FsmState::Home = 0,
    FsmState::EvidenceAccumulation = 1,
    FsmState::SendCommand = 2,
    FsmState::OnTarget = 3,
    FsmState::BackMovement = 4,
});

code_table!(robot_state_code, RobotState {
    RobotState::AtPose = 0,
    RobotState::Moving = 1,
    RobotState::Holding = 2,
    RobotState::Faulted = 3,
});

code_table!(fault_code, RobotFault {
    RobotFault::ProtectiveStop = 1,
    RobotFault::EmergencyStop = 2,
    RobotFault::Safety = 3,
    RobotFault::Power = 4,
    RobotFault::Disconnected = 5,
    RobotFault::Timeout = 6,
});

fn unknown(message: &'static str, field: &'static str, code: u32) -> WireError {
    WireError::UnknownCode {
        message,
        field,
        code,
    }
}

fn state_of(code: u32, field: &'static str) -> Result<FsmState, WireError> {
    state_code::decode(code).ok_or_else(|| unknown("FsmStatus", field, code))
}

/// A count or index as the wire's `u32`; the values are bounded (samples of one accumulation,
/// class indices), so saturating never happens in practice and never wraps.
fn narrow(value: usize) -> u32 {
    u32::try_from(value).unwrap_or(u32::MAX)
}

/// `(kind, target)` of an action: 1 go to `target`, 2 go home.
fn action_code(action: Option<Action>) -> (u32, u32) {
    match action {
        None => (0, 0),
        Some(Action::GoTo { target }) => (1, narrow(target)),
        Some(Action::GoHome) => (2, 0),
    }
}

fn action_of(message: &'static str, kind: u32, target: u32) -> Result<Option<Action>, WireError> {
    match kind {
        0 => Ok(None),
        1 => Ok(Some(Action::GoTo {
            target: target as usize,
        })),
        2 => Ok(Some(Action::GoHome)),
        code => Err(unknown(message, "kind", code)),
    }
}

impl SensorFrame {
    /// A frame of `values` sampled at `origin`.
    pub fn new(origin: FrameOrigin, values: Frame) -> Self {
        Self {
            seq: origin.stamp.seq,
            t_sensor_ns: origin.t_sensor_ns,
            t_sent_ns: 0,
            stream: origin.stamp.stream,
            values,
        }
    }

    /// Where the frame sits in its stream, and when it was sampled.
    pub fn origin(&self) -> FrameOrigin {
        origin(self.stream, self.seq, self.t_sensor_ns)
    }
}

fn origin(stream: u64, seq: u64, t_sensor_ns: u64) -> FrameOrigin {
    FrameOrigin {
        stamp: Stamp { stream, seq },
        t_sensor_ns,
    }
}

impl Prediction {
    /// What predictor instance `epoch` said about the frame of `origin`, received at
    /// `t_received_ns`.
    pub fn new(
        origin: FrameOrigin,
        epoch: u64,
        t_received_ns: u64,
        prediction: &FramePrediction,
    ) -> Self {
        Self {
            seq: origin.stamp.seq,
            t_sensor_ns: origin.t_sensor_ns,
            t_received_ns,
            t_sent_ns: 0,
            stream: origin.stamp.stream,
            epoch,
            p_motion: prediction.p_motion,
            intention_feature: prediction.intention_feature,
            log_likelihood_total: prediction.log_likelihood_total,
            posteriors: prediction.posteriors,
            classes: narrow(prediction.classes),
            intention: intention_code::encode(prediction.intention),
        }
    }

    /// The frame it is about.
    pub fn origin(&self) -> FrameOrigin {
        origin(self.stream, self.seq, self.t_sensor_ns)
    }
}

impl TryFrom<&Prediction> for FramePrediction {
    type Error = WireError;

    fn try_from(p: &Prediction) -> Result<Self, WireError> {
        let classes = usize::try_from(p.classes)
            .ok()
            .filter(|c| (2..=MAX_CLASSES).contains(c))
            .ok_or(WireError::ClassCount { classes: p.classes })?;
        let intention = intention_code::decode(p.intention)
            .ok_or_else(|| unknown("Prediction", "intention", p.intention))?;
        for &posterior in &p.posteriors[..classes] {
            checked("posteriors", posterior, true)?;
        }
        // The log of a likelihood total that underflowed is −∞; NaN or +∞ never is one.
        if p.log_likelihood_total.is_nan() || p.log_likelihood_total == f64::INFINITY {
            checked("log_likelihood_total", p.log_likelihood_total, false)?;
        }
        Ok(FramePrediction {
            p_motion: checked("p_motion", p.p_motion, true)?,
            intention,
            intention_feature: checked("intention_feature", p.intention_feature, false)?,
            classes,
            posteriors: p.posteriors,
            log_likelihood_total: p.log_likelihood_total,
        })
    }
}

impl FsmStatus {
    /// What the FSM did, in `step`, with the prediction of the frame of `origin` received at
    /// `t_received_ns`.
    pub fn new(origin: FrameOrigin, t_received_ns: u64, step: &DecisionStep) -> Self {
        let (action, target) = action_code(step.fsm.action);
        Self {
            seq: origin.stamp.seq,
            t_sensor_ns: origin.t_sensor_ns,
            t_received_ns,
            t_sent_ns: 0,
            stream: origin.stamp.stream,
            ratio: step.ratio,
            from: state_code::encode(step.fsm.from),
            to: state_code::encode(step.fsm.to),
            action,
            target,
            samples: narrow(step.samples),
            prediction: narrow(step.prediction),
        }
    }

    /// The frame it is about.
    pub fn origin(&self) -> FrameOrigin {
        origin(self.stream, self.seq, self.t_sensor_ns)
    }
}

impl TryFrom<&FsmStatus> for DecisionStep {
    type Error = WireError;

    fn try_from(s: &FsmStatus) -> Result<Self, WireError> {
        Ok(DecisionStep {
            fsm: FsmStep {
                from: state_of(s.from, "from")?,
                to: state_of(s.to, "to")?,
                action: action_of("FsmStatus", s.action, s.target)?,
            },
            samples: s.samples as usize,
            prediction: s.prediction as usize,
            ratio: s.ratio,
        })
    }
}

impl RobotCommand {
    /// `action`, triggered by the frame of `origin`.
    pub fn new(origin: FrameOrigin, action: Action) -> Self {
        let (kind, target) = action_code(Some(action));
        Self {
            seq: origin.stamp.seq,
            t_sensor_ns: origin.t_sensor_ns,
            t_sent_ns: 0,
            stream: origin.stamp.stream,
            kind,
            target,
        }
    }

    /// The frame that triggered it.
    pub fn origin(&self) -> FrameOrigin {
        origin(self.stream, self.seq, self.t_sensor_ns)
    }
}

impl TryFrom<&RobotCommand> for Action {
    type Error = WireError;

    fn try_from(c: &RobotCommand) -> Result<Self, WireError> {
        action_of("RobotCommand", c.kind, c.target)?.ok_or(unknown("RobotCommand", "kind", 0))
    }
}

impl OperatorCommand {
    /// The bridge's `seq`-th command, `action`, received at `t_received_ns`.
    pub fn new(seq: u64, t_received_ns: u64, action: Action) -> Self {
        let (kind, target) = action_code(Some(action));
        Self {
            seq,
            t_received_ns,
            t_sent_ns: 0,
            kind,
            target,
        }
    }
}

impl TryFrom<&OperatorCommand> for Action {
    type Error = WireError;

    fn try_from(c: &OperatorCommand) -> Result<Self, WireError> {
        action_of("OperatorCommand", c.kind, c.target)?.ok_or(unknown("OperatorCommand", "kind", 0))
    }
}

fn pose_code(pose: Pose) -> u32 {
    match pose {
        Pose::Home => HOME_CODE,
        Pose::Target(t) => narrow(t),
    }
}

impl RobotStatus {
    /// The robot in `state`, at or towards `pose`, after taking `command` (received at
    /// `t_received_ns`), or before taking any.
    pub fn new(command: Option<(&RobotCommand, u64)>, state: RobotState, pose: Pose) -> Self {
        let taken = command.map(|(c, t)| TakenCommand {
            seq: c.seq,
            t_sensor_ns: c.t_sensor_ns,
            t_received_ns: t,
        });
        Self {
            t_sent_ns: 0,
            command_seq: taken.map_or(0, |c| c.seq),
            command_t_sensor_ns: taken.map_or(0, |c| c.t_sensor_ns),
            command_t_received_ns: taken.map_or(0, |c| c.t_received_ns),
            commanded: u32::from(taken.is_some()),
            state: robot_state_code::encode(state),
            pose: pose_code(pose),
            fault: 0,
        }
    }

    /// The robot stopped by `fault`, at or short of `pose`.
    pub fn faulted(command: Option<(&RobotCommand, u64)>, fault: RobotFault, pose: Pose) -> Self {
        Self {
            fault: fault_code::encode(fault),
            ..Self::new(command, RobotState::Faulted, pose)
        }
    }

    /// Why it is faulted, when its state is [`RobotState::Faulted`].
    pub fn fault(&self) -> Result<Option<RobotFault>, WireError> {
        match self.fault {
            0 => Ok(None),
            code => fault_code::decode(code)
                .map(Some)
                .ok_or_else(|| unknown("RobotStatus", "fault", code)),
        }
    }

    /// The last command the robot took, if it took any.
    pub fn last_command(&self) -> Option<TakenCommand> {
        (self.commanded != 0).then_some(TakenCommand {
            seq: self.command_seq,
            t_sensor_ns: self.command_t_sensor_ns,
            t_received_ns: self.command_t_received_ns,
        })
    }

    /// What the robot is doing.
    pub fn state(&self) -> Result<RobotState, WireError> {
        robot_state_code::decode(self.state)
            .ok_or_else(|| unknown("RobotStatus", "state", self.state))
    }

    /// The pose it is at or moves to.
    pub fn pose(&self) -> Result<Pose, WireError> {
        match self.pose {
            HOME_CODE => Ok(Pose::Home),
            t if (t as usize) < MAX_CLASSES => Ok(Pose::Target(t as usize)),
            code => Err(unknown("RobotStatus", "pose", code)),
        }
    }
}

/// Prompt codes of a [`Cue`].
const READY: u32 = 1;
const GO: u32 = 2;
const BACK_HOME: u32 = 3;
const DONE: u32 = 4;

impl Cue {
    /// The cue of `scheduled`.
    pub fn new(scheduled: &Scheduled) -> Self {
        let (prompt, target, seconds) = match scheduled.prompt {
            Prompt::Ready { target, seconds } => (READY, narrow(target), seconds),
            Prompt::Go { target } => (GO, narrow(target), 0),
            Prompt::Home => (BACK_HOME, 0, 0),
            Prompt::Done => (DONE, 0, 0),
        };
        Self {
            t_sent_ns: 0,
            frame: scheduled.frame as u64,
            trial: narrow(scheduled.trial),
            prompt,
            target,
            seconds,
        }
    }
}

impl TryFrom<&Cue> for Scheduled {
    type Error = WireError;

    fn try_from(c: &Cue) -> Result<Self, WireError> {
        let target = c.target as usize;
        if matches!(c.prompt, READY | GO) && target >= MAX_CLASSES {
            return Err(unknown("Cue", "target", c.target));
        }
        let prompt = match c.prompt {
            READY => Prompt::Ready {
                target,
                seconds: c.seconds,
            },
            GO => Prompt::Go { target },
            BACK_HOME => Prompt::Home,
            DONE => Prompt::Done,
            code => return Err(unknown("Cue", "prompt", code)),
        };
        Ok(Self {
            frame: usize::try_from(c.frame).unwrap_or(usize::MAX),
            trial: c.trial as usize,
            prompt,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_cue_survives_the_wire_and_an_unknown_prompt_or_target_is_refused() {
        for prompt in [
            Prompt::Ready {
                target: 7,
                seconds: 2,
            },
            Prompt::Go { target: 3 },
            Prompt::Home,
            Prompt::Done,
        ] {
            let scheduled = Scheduled {
                frame: 1234,
                trial: 5,
                prompt,
            };
            assert_eq!(Scheduled::try_from(&Cue::new(&scheduled)), Ok(scheduled));
        }
        let mut cue = Cue::new(&Scheduled {
            frame: 0,
            trial: 0,
            prompt: Prompt::Go { target: 1 },
        });
        cue.target = MAX_CLASSES as u32;
        assert_eq!(
            Scheduled::try_from(&cue),
            Err(unknown("Cue", "target", MAX_CLASSES as u32))
        );
        cue.prompt = 9;
        assert_eq!(Scheduled::try_from(&cue), Err(unknown("Cue", "prompt", 9)));
    }

    const AT: FrameOrigin = FrameOrigin {
        stamp: Stamp { stream: 7, seq: 42 },
        t_sensor_ns: 1_000,
    };

    fn prediction() -> FramePrediction {
        let mut posteriors = [0.0; MAX_CLASSES];
        posteriors[..4].copy_from_slice(&[0.1, 0.2, 0.3, 0.4]);
        FramePrediction {
            p_motion: 0.75,
            intention: Intention::Motion,
            intention_feature: 0.3,
            classes: 4,
            posteriors,
            log_likelihood_total: -2.5,
        }
    }

    #[test]
    fn every_domain_value_survives_the_wire_unchanged() {
        let p = prediction();
        let message = Prediction::new(AT, 9, 2_000, &p);
        assert_eq!(message.origin(), AT);
        assert_eq!(FramePrediction::try_from(&message), Ok(p));

        for from in FsmState::ALL {
            for to in FsmState::ALL {
                for action in [None, Some(Action::GoHome), Some(Action::GoTo { target: 3 })] {
                    let step = DecisionStep {
                        fsm: FsmStep { from, to, action },
                        samples: 17,
                        prediction: 2,
                        ratio: 0.625,
                    };
                    let status = FsmStatus::new(AT, 3_000, &step);
                    assert_eq!(DecisionStep::try_from(&status), Ok(step));
                }
            }
        }
        for action in [Action::GoHome, Action::GoTo { target: 15 }] {
            let command = RobotCommand::new(AT, action);
            assert_eq!(Action::try_from(&command), Ok(action));
            assert_eq!(command.origin(), AT);
        }
        for action in [Action::GoHome, Action::GoTo { target: 15 }] {
            let asked = OperatorCommand::new(7, 9_000, action);
            assert_eq!(Action::try_from(&asked), Ok(action));
            assert_eq!((asked.seq, asked.t_received_ns), (7, 9_000));
        }
        let command = RobotCommand::new(AT, Action::GoTo { target: 2 });
        for state in [
            RobotState::AtPose,
            RobotState::Moving,
            RobotState::Holding,
            RobotState::Faulted,
        ] {
            for pose in [Pose::Home, Pose::Target(0), Pose::Target(15)] {
                let status = RobotStatus::new(Some((&command, 5)), state, pose);
                assert_eq!((status.state(), status.pose()), (Ok(state), Ok(pose)));
                assert_eq!(
                    status.last_command(),
                    Some(TakenCommand {
                        seq: 42,
                        t_sensor_ns: AT.t_sensor_ns,
                        t_received_ns: 5
                    })
                );
            }
        }
        assert_eq!(
            RobotStatus::new(None, RobotState::AtPose, Pose::Home).last_command(),
            None
        );
        assert_eq!(
            status_fault(&RobotStatus::new(None, RobotState::Holding, Pose::Home)),
            None
        );
        for fault in [
            RobotFault::ProtectiveStop,
            RobotFault::EmergencyStop,
            RobotFault::Safety,
            RobotFault::Power,
            RobotFault::Disconnected,
            RobotFault::Timeout,
        ] {
            let status = RobotStatus::faulted(Some((&command, 5)), fault, Pose::Target(2));
            assert_eq!(status.state(), Ok(RobotState::Faulted));
            assert_eq!(status_fault(&status), Some(fault));
            assert_eq!(status.last_command().map(|c| c.seq), Some(42));
        }
    }

    fn status_fault(status: &RobotStatus) -> Option<RobotFault> {
        status.fault().unwrap()
    }

    #[test]
    fn unknown_codes_and_impossible_counts_are_refused() {
        let mut asked = OperatorCommand::new(0, 0, Action::GoHome);
        for kind in [0, 3] {
            asked.kind = kind;
            let error = Action::try_from(&asked).unwrap_err();
            assert!(
                error.to_string().contains("OperatorCommand.kind"),
                "{error}"
            );
        }
        let mut message = Prediction::new(AT, 9, 2_000, &prediction());
        message.intention = 2;
        assert!(matches!(
            FramePrediction::try_from(&message),
            Err(WireError::UnknownCode {
                field: "intention",
                code: 2,
                ..
            })
        ));
        for classes in [0, 1, 17, u32::MAX] {
            message.intention = 0;
            message.classes = classes;
            assert_eq!(
                FramePrediction::try_from(&message),
                Err(WireError::ClassCount { classes })
            );
        }
        let mut status = FsmStatus::new(
            AT,
            0,
            &DecisionStep {
                fsm: FsmStep {
                    from: FsmState::Home,
                    to: FsmState::Home,
                    action: None,
                },
                samples: 0,
                prediction: 0,
                ratio: 0.0,
            },
        );
        status.to = 5;
        assert!(DecisionStep::try_from(&status).is_err());
        status.to = 0;
        status.action = 3;
        assert!(DecisionStep::try_from(&status).is_err());

        let mut command = RobotCommand::new(AT, Action::GoHome);
        for kind in [0, 3, u32::MAX] {
            command.kind = kind;
            let error = Action::try_from(&command).unwrap_err();
            assert!(error.to_string().contains("RobotCommand.kind"), "{error}");
        }
        let mut message = Prediction::new(AT, 9, 2_000, &prediction());
        for (field, value) in [
            ("p_motion", f64::NAN),
            ("p_motion", 1.5),
            ("posteriors", -0.1),
            ("posteriors", f64::NAN),
            ("intention_feature", f64::INFINITY),
            ("log_likelihood_total", f64::NAN),
        ] {
            let mut bad = message;
            match field {
                "p_motion" => bad.p_motion = value,
                "posteriors" => bad.posteriors[3] = value,
                "intention_feature" => bad.intention_feature = value,
                _ => bad.log_likelihood_total = value,
            }
            match FramePrediction::try_from(&bad) {
                Err(WireError::Value { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field} = {value}: {other:?}"),
            }
        }
        // Beyond the class count, posteriors are not read; an underflowed total is −∞.
        message.posteriors[4] = f64::NAN;
        message.log_likelihood_total = f64::NEG_INFINITY;
        assert!(FramePrediction::try_from(&message).is_ok());

        let mut robot = RobotStatus::new(None, RobotState::AtPose, Pose::Home);
        robot.state = 9;
        robot.pose = 16;
        robot.fault = 7;
        assert!(robot.state().is_err() && robot.pose().is_err() && robot.fault().is_err());
    }
}
