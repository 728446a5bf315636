//! The loops of the predictor, fsm and robot-driver processes.
//!
//! Safe reactions, documented once here:
//! - a frame with NaN or out-of-range values is not predicted (logged); the FSM then sees a gap;
//! - any gap in the predictions — a skipped frame, a new sensor session, a restarted predictor
//!   (new `epoch`), or no prediction for [`FSM_TIMEOUT`] — sends the FSM back to Home with no
//!   evidence, so no command ever comes from stale or partial evidence;
//! - the robot driver refuses targets that are not taught poses and commands older than its
//!   deadline, and holds position when the FSM's heartbeat (its status, every frame) is older than
//!   the deadline.

use core::time::Duration;

use iceoryx2::prelude::*;
use reachcast_motion::decision::DecisionFsm;
use reachcast_motion::fsm::{Action, Intention};
use reachcast_motion::model::Model;
use reachcast_motion::predictor::Predictor;
use reachcast_shared_types::messages::{
    FsmStatus, HOME_POSE, Prediction, RobotCommand, RobotStatus, SensorFrame, command, robot,
};
use reachcast_shared_types::transport::{
    Isolation, Receiver, Sender, Topic, TransportError, node, now_ns, receiver, sender,
};

use crate::robot::{CommandError, SimRobot};

/// Without frames for this long the predictor forgets the stream.
pub const PREDICTOR_TIMEOUT: Duration = Duration::from_millis(500);

/// Without predictions for this long the FSM returns to Home.
pub const FSM_TIMEOUT: Duration = Duration::from_millis(200);

/// Period of the robot driver's motion and watchdog tick.
pub const ROBOT_TICK: Duration = Duration::from_millis(10);

/// Why a process stopped.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A WaitSet could not be built or run.
    #[error("waitset: {0}")]
    WaitSet(String),
}

fn waitset_error(e: impl core::fmt::Debug) -> NodeError {
    NodeError::WaitSet(format!("{e:?}"))
}

/// Prints the first few occurrences of a repeated warning, then every thousandth.
struct Throttle(u64);

impl Throttle {
    fn warn(&mut self, message: impl FnOnce() -> String) {
        self.0 += 1;
        if self.0 <= 5 || self.0.is_multiple_of(1000) {
            eprintln!("{} (occurrence {})", message(), self.0);
        }
    }
}

/// What a process does with its input.
trait Handler<T> {
    /// One message.
    fn message(&mut self, message: &T) -> Result<(), TransportError>;
    /// No message for the whole deadline.
    fn silence(&mut self);
}

/// Waits on `input`'s events with `timeout` as a watchdog, handing every message to `handler`, and
/// a deadline that passes with no message at all to its `silence`. Returns on SIGINT/SIGTERM, or with the first transport error.
fn serve<T: Topic>(
    input: &Receiver<ipc::Service, T>,
    timeout: Duration,
    handler: &mut impl Handler<T>,
) -> Result<(), NodeError> {
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(waitset_error)?;
    let guard = waitset
        .attach_deadline(input.listener(), timeout)
        .map_err(waitset_error)?;
    let mut failure = None;
    waitset
        .wait_and_process(|id| {
            // A missed deadline also drains: a message whose wake-up was sent before this
            // process's listener existed (between subscribing and listening) is still handled.
            let woken = id.has_event_from(&guard);
            if woken || id.has_missed_deadline(&guard) {
                let drained = input.drain(|m| {
                    if failure.is_none() {
                        failure = handler.message(m).err();
                    }
                });
                match drained {
                    Err(e) => failure = Some(e),
                    Ok(0) if !woken => handler.silence(),
                    Ok(_) => {}
                }
            }
            if failure.is_some() {
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        })
        .map_err(waitset_error)?;
    failure.map_or(Ok(()), |e| Err(e.into()))
}

/// The predictor stage with what it needs to tell a continuous stream from a broken one.
struct PredictorNode<'a> {
    predictor: Predictor,
    epoch: u64,
    last: Option<(u64, u64)>,
    rejected: Throttle,
    out: &'a Sender<ipc::Service, Prediction>,
}

impl Handler<SensorFrame> for PredictorNode<'_> {
    fn message(&mut self, f: &SensorFrame) -> Result<(), TransportError> {
        let t_received_ns = now_ns();
        if self.last != Some((f.session, f.seq.wrapping_sub(1))) {
            self.predictor.reset();
        }
        self.last = Some((f.session, f.seq));
        match self.predictor.step(&f.values) {
            Ok(p) => self.out.send(Prediction {
                seq: f.seq,
                t_sensor_ns: f.t_sensor_ns,
                t_received_ns,
                t_sent_ns: now_ns(),
                session: f.session,
                epoch: self.epoch,
                p_motion: p.p_motion,
                log_likelihood_total: p.log_likelihood_total,
                posteriors: p.posteriors,
                classes: p.classes as u32,
                motion: u32::from(p.intention == Intention::Motion),
            }),
            Err(e) => {
                self.rejected
                    .warn(|| format!("predictor: frame {} rejected: {e}", f.seq));
                Ok(())
            }
        }
    }

    fn silence(&mut self) {
        if self.last.take().is_some() {
            self.predictor.reset();
        }
    }
}

/// The predictor process: frames in, predictions out.
pub fn run_predictor(model: &Model, isolation: &Isolation) -> Result<(), NodeError> {
    let node = node::<ipc::Service>("predictor", isolation)?;
    let frames = receiver::<_, SensorFrame>(&node)?;
    let out = sender::<_, Prediction>(&node)?;
    let mut handler = PredictorNode {
        predictor: Predictor::new(model),
        epoch: now_ns(),
        last: None,
        rejected: Throttle(0),
        out: &out,
    };
    serve(&frames, PREDICTOR_TIMEOUT, &mut handler)
}

/// The prediction as the decision stage takes it.
fn decision_input(p: &Prediction) -> reachcast_motion::predictor::Prediction {
    reachcast_motion::predictor::Prediction {
        p_motion: p.p_motion,
        intention: if p.motion == 1 {
            Intention::Motion
        } else {
            Intention::Rest
        },
        intention_feature: 0.0,
        classes: p.classes as usize,
        posteriors: p.posteriors,
        log_likelihood_total: p.log_likelihood_total,
    }
}

/// The decision stage with what it needs to tell a continuous stream from a broken one.
struct FsmNode<'a> {
    decision: DecisionFsm,
    last: Option<(u64, u64, u64)>,
    status: &'a Sender<ipc::Service, FsmStatus>,
    commands: &'a Sender<ipc::Service, RobotCommand>,
}

impl Handler<Prediction> for FsmNode<'_> {
    fn message(&mut self, p: &Prediction) -> Result<(), TransportError> {
        let t_received_ns = now_ns();
        if self.last != Some((p.session, p.epoch, p.seq.wrapping_sub(1))) {
            self.decision.reset();
        }
        self.last = Some((p.session, p.epoch, p.seq));
        let out = self.decision.step(&decision_input(p));
        let order = match out.fsm.action {
            Some(Action::GoTo { target }) => Some((command::GO_TO, target as u32)),
            Some(Action::GoHome) => Some((command::GO_HOME, 0)),
            None => None,
        };
        if let Some((kind, target)) = order {
            self.commands.send(RobotCommand {
                seq: p.seq,
                t_sensor_ns: p.t_sensor_ns,
                t_sent_ns: now_ns(),
                session: p.session,
                kind,
                target,
            })?;
        }
        self.status.send(FsmStatus {
            seq: p.seq,
            t_sensor_ns: p.t_sensor_ns,
            t_received_ns,
            t_sent_ns: now_ns(),
            session: p.session,
            from: out.fsm.from as u32,
            to: out.fsm.to as u32,
            samples: out.samples as u32,
            commanded: u32::from(order.is_some()),
        })
    }

    fn silence(&mut self) {
        if self.last.take().is_some() {
            self.decision.reset();
        }
    }
}

/// The fsm process: predictions in; a status every step and the robot's commands out.
pub fn run_fsm(model: &Model, isolation: &Isolation) -> Result<(), NodeError> {
    let node = node::<ipc::Service>("fsm", isolation)?;
    let predictions = receiver::<_, Prediction>(&node)?;
    let status = sender::<_, FsmStatus>(&node)?;
    let commands = sender::<_, RobotCommand>(&node)?;
    let mut handler = FsmNode {
        decision: DecisionFsm::new(model),
        last: None,
        status: &status,
        commands: &commands,
    };
    serve(&predictions, FSM_TIMEOUT, &mut handler)
}

/// The robot-driver process with the kinematic stand-in robot.
pub fn run_robot_driver(
    classes: usize,
    deadline: Duration,
    isolation: &Isolation,
) -> Result<(), NodeError> {
    let node = node::<ipc::Service>("robot-driver", isolation)?;
    let commands = receiver::<_, RobotCommand>(&node)?;
    let heartbeats = receiver::<_, FsmStatus>(&node)?;
    let status = sender::<_, RobotStatus>(&node)?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(waitset_error)?;
    let on_command = waitset
        .attach_notification(commands.listener())
        .map_err(waitset_error)?;
    let on_heartbeat = waitset
        .attach_notification(heartbeats.listener())
        .map_err(waitset_error)?;
    let on_tick = waitset.attach_interval(ROBOT_TICK).map_err(waitset_error)?;
    let mut robot = SimRobot::taught(classes, 0.15);
    let deadline_ns = deadline.as_nanos() as u64;
    let mut last_heartbeat_ns: Option<u64> = None;
    let mut last = RobotStatus {
        command_seq: 0,
        t_sensor_ns: 0,
        t_received_ns: 0,
        t_sent_ns: 0,
        state: robot::AT_POSE,
        pose: HOME_POSE,
    };
    let mut failure: Option<TransportError> = None;
    let mut refused = Throttle(0);
    let mut last_tick_ns = now_ns();
    waitset
        .wait_and_process(|id| {
            let now = now_ns();
            // The tick drains too, so a wake-up lost before the listeners existed delays a
            // message by one tick at most.
            let ticked = id.has_event_from(&on_tick);
            if (ticked || id.has_event_from(&on_heartbeat))
                && let Err(e) = heartbeats.drain(|_| last_heartbeat_ns = Some(now))
            {
                failure = Some(e);
            }
            if ticked || id.has_event_from(&on_command) {
                let mut taken = Vec::new();
                if let Err(e) = commands.drain(|c| taken.push(*c)) {
                    failure = Some(e);
                }
                for c in taken {
                    let age_ns = now.saturating_sub(c.t_sensor_ns);
                    let outcome = if age_ns > deadline_ns {
                        Err(CommandError::Stale {
                            age_ms: age_ns / 1_000_000,
                            deadline_ms: deadline_ns / 1_000_000,
                        })
                    } else if c.kind == command::GO_TO {
                        robot.go_to(c.target).map(|()| c.target)
                    } else {
                        robot.go_home();
                        Ok(HOME_POSE)
                    };
                    match outcome {
                        Ok(pose) => {
                            last = RobotStatus {
                                command_seq: c.seq,
                                t_sensor_ns: c.t_sensor_ns,
                                t_received_ns: now,
                                t_sent_ns: now_ns(),
                                state: robot::MOVING,
                                pose,
                            };
                            if let Err(e) = status.send(last) {
                                failure = Some(e);
                            }
                        }
                        Err(e) => {
                            refused.warn(|| format!("robot-driver: command {} refused: {e}", c.seq))
                        }
                    }
                }
            }
            if ticked {
                let dt = (now.saturating_sub(last_tick_ns)) as f64 * 1e-9;
                last_tick_ns = now;
                let stale = last_heartbeat_ns.is_none_or(|h| now.saturating_sub(h) > deadline_ns);
                let mut changed = false;
                if stale && robot.goal().is_some() {
                    robot.hold();
                    eprintln!(
                        "robot-driver: FSM heartbeat older than {} ms: holding position",
                        deadline_ns / 1_000_000
                    );
                    last.state = robot::HOLDING;
                    changed = true;
                } else if let Some(pose) = robot.tick(dt) {
                    last.state = robot::AT_POSE;
                    last.pose = pose.map_or(HOME_POSE, |p| p as u32);
                    changed = true;
                }
                if changed {
                    last.t_sent_ns = now_ns();
                    if let Err(e) = status.send(last) {
                        failure = Some(e);
                    }
                }
            }
            if failure.is_some() {
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        })
        .map_err(waitset_error)?;
    failure.map_or(Ok(()), |e| Err(e.into()))
}
