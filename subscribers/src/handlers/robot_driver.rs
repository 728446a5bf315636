//! The robot-driver process: commands and the FSM's heartbeats in, robot motion and status out.

use core::time::Duration;

use reachcast_motion::fsm::Action;
use reachcast_shared_types::messages::{FsmStatus, RobotCommand, RobotStatus};
use reachcast_shared_types::process::Throttle;
use reachcast_shared_types::seam::{Pose, RobotFault, RobotState};
use reachcast_shared_types::serve::{Flow, Handler, Ports, Publish, Receive, Serve, Source};
use reachcast_shared_types::transport::{Topic, TransportError};

use crate::robot::{CommandError, Event, Robot, SimRobot};

/// Period of the robot driver's motion and watchdog tick.
pub const ROBOT_TICK: Duration = Duration::from_millis(10);

/// The robot-driver process's serve loop: heartbeats first, so a command is judged against the
/// freshest heartbeat there is, then commands, and the motion and watchdog tick.
pub fn robot_driver_loop<'a, H: Receive<FsmStatus> + Receive<RobotCommand>>(
    heartbeats: &'a dyn Source<FsmStatus>,
    commands: &'a dyn Source<RobotCommand>,
) -> Serve<'a, H> {
    Serve::new()
        .input(heartbeats)
        .input(commands)
        .interval(ROBOT_TICK)
}

/// How far in the future a command's `t_sensor_ns` may lie: every process reads one
/// CLOCK_MONOTONIC, so anything beyond a reading's jitter is a corrupt or foreign stamp.
const CLOCK_SLACK_NS: u64 = 1_000_000;

/// Drives a robot: the kinematic stand-in by default, or a UR arm. It refuses a command that
/// cannot be read, names a target that is not taught, is older than the deadline (counted from
/// its frame's `t_sensor_ns`) or stamped in the future, or comes while the FSM's heartbeat (its
/// status, every frame) is older than the deadline or the robot is faulted; and it holds position
/// when the heartbeat gets older than the deadline while it moves. Every taken command, every
/// change of state and every fault is published.
#[derive(Debug)]
pub struct RobotDriverHandler<R, B = SimRobot> {
    robot: B,
    deadline_ns: u64,
    last_heartbeat_ns: Option<u64>,
    last_tick_ns: Option<u64>,
    taken: Option<(RobotCommand, u64)>,
    pose: Pose,
    refused: Throttle,
    out: R,
}

impl<R: Publish<RobotStatus>, B: Robot> RobotDriverHandler<R, B> {
    /// A driver of `robot`, at home, with a `deadline` for commands and heartbeats.
    pub fn new(robot: B, deadline: Duration, out: R) -> Self {
        Self {
            robot,
            deadline_ns: u64::try_from(deadline.as_nanos()).unwrap_or(u64::MAX),
            last_heartbeat_ns: None,
            last_tick_ns: None,
            taken: None,
            pose: Pose::Home,
            refused: Throttle::default(),
            out,
        }
    }

    /// Where its statuses went.
    pub fn output(&self) -> &R {
        &self.out
    }

    /// The robot.
    pub fn robot(&self) -> &B {
        &self.robot
    }

    /// Commands refused so far.
    pub fn refused(&self) -> u64 {
        self.refused.occurrences()
    }

    fn publish(&mut self, state: RobotState, pose: Pose) -> Result<(), TransportError> {
        self.pose = pose;
        let status = RobotStatus::new(self.taken(), state, pose);
        self.out.publish(status)
    }

    fn publish_fault(&mut self, fault: RobotFault) -> Result<(), TransportError> {
        let status = RobotStatus::faulted(self.taken(), fault, self.pose);
        self.out.publish(status)
    }

    /// The last command taken, and when.
    fn taken(&self) -> Option<(&RobotCommand, u64)> {
        self.taken.as_ref().map(|(c, t)| (c, *t))
    }

    /// Whether the last heartbeat is older than the deadline (or there was none).
    fn unsupervised(&self, now_ns: u64) -> bool {
        self.last_heartbeat_ns
            .is_none_or(|h| now_ns.saturating_sub(h) > self.deadline_ns)
    }

    fn take(&mut self, command: &RobotCommand, now_ns: u64) -> Result<Pose, CommandError> {
        if command.t_sensor_ns > now_ns.saturating_add(CLOCK_SLACK_NS) {
            return Err(CommandError::FromTheFuture {
                ahead_us: (command.t_sensor_ns - now_ns) / 1_000,
            });
        }
        if self.unsupervised(now_ns) {
            return Err(CommandError::Unsupervised {
                deadline_ms: self.deadline_ns / 1_000_000,
            });
        }
        let age_ns = now_ns.saturating_sub(command.t_sensor_ns);
        if age_ns > self.deadline_ns {
            return Err(CommandError::Stale {
                age_ms: age_ns / 1_000_000,
                deadline_ms: self.deadline_ns / 1_000_000,
            });
        }
        let pose = match Action::try_from(command)? {
            Action::GoTo { target } => Pose::Target(target),
            Action::GoHome => Pose::Home,
        };
        self.robot.go(pose)?;
        Ok(pose)
    }
}

impl<R, B> Ports for RobotDriverHandler<R, B> {
    const PUBLISHES: &'static [&'static str] = &[RobotStatus::NAME];
    const SUBSCRIBES: &'static [&'static str] = &[FsmStatus::NAME, RobotCommand::NAME];
}

impl<R: Publish<RobotStatus>, B: Robot> Handler for RobotDriverHandler<R, B> {
    /// Says where the robot is, so a driver that restarts (after a fault was cleared, say) is
    /// heard: at its taught pose, or holding short of home.
    fn start(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        self.last_tick_ns = Some(now_ns);
        match self.robot.at() {
            Some(pose) => self.publish(RobotState::AtPose, pose)?,
            None => self.publish(RobotState::Holding, Pose::Home)?,
        }
        Ok(Flow::Continue)
    }

    /// Moves the robot by the time since the last tick; holds it if the heartbeat is stale.
    fn tick(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        let dt = now_ns.saturating_sub(self.last_tick_ns.unwrap_or(now_ns)) as f64 * 1e-9;
        self.last_tick_ns = Some(now_ns);
        if self.unsupervised(now_ns) && self.robot.goal().is_some() {
            self.robot.hold();
            eprintln!(
                "robot-driver: FSM heartbeat older than {} ms: holding position",
                self.deadline_ns / 1_000_000
            );
            self.publish(RobotState::Holding, self.pose)?;
        } else {
            match self.robot.tick(dt) {
                Some(Event::Reached(pose)) => self.publish(RobotState::AtPose, pose)?,
                Some(Event::Fault { fault, why }) => {
                    eprintln!(
                        "robot-driver: robot fault: {why}; the arm is stopped and takes no command until the fault is cleared and the driver restarted"
                    );
                    self.publish_fault(fault)?;
                }
                None => {}
            }
        }
        Ok(Flow::Continue)
    }
}

impl<R: Publish<RobotStatus>, B: Robot> Receive<FsmStatus> for RobotDriverHandler<R, B> {
    fn receive(&mut self, _heartbeat: &FsmStatus, now_ns: u64) -> Result<Flow, TransportError> {
        self.last_heartbeat_ns = Some(now_ns);
        Ok(Flow::Continue)
    }
}

impl<R: Publish<RobotStatus>, B: Robot> Receive<RobotCommand> for RobotDriverHandler<R, B> {
    fn receive(&mut self, command: &RobotCommand, now_ns: u64) -> Result<Flow, TransportError> {
        match self.take(command, now_ns) {
            Ok(pose) => {
                self.taken = Some((*command, now_ns));
                self.publish(RobotState::Moving, pose)?;
            }
            Err(e) => self
                .refused
                .warn(|| format!("robot-driver: command {} refused: {e}", command.seq)),
        }
        Ok(Flow::Continue)
    }
}
