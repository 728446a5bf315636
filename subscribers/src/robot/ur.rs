//! A Universal Robots arm as the driver's [`Robot`]: each command a program to a taught pose,
//! arrival read from RTDE, and the first fault the end of motion until a person restarts the
//! driver.

use std::net::IpAddr;

use reachcast_shared_types::seam::{Pose, RobotFault};
use reachcast_ur::cell::Cell;
use reachcast_ur::driver::{BroughtUp, DriverError, Fault, Ur};
use reachcast_ur::poses::Which;

use super::{CommandError, Event, Robot};

/// A UR arm, brought up.
#[derive(Debug)]
pub struct UrRobot {
    ur: Ur,
    goal: Option<(Pose, i32)>,
    fault: Option<String>,
    unreported: Option<Event>,
}

impl UrRobot {
    /// Brings up the robot of `cell` at `host` ([`Ur::connect`]).
    pub fn connect(host: IpAddr, cell: Cell) -> Result<(Self, BroughtUp), DriverError> {
        let (ur, up) = Ur::connect(host, cell)?;
        Ok((
            Self {
                ur,
                goal: None,
                fault: None,
                unreported: None,
            },
            up,
        ))
    }

    /// The driver underneath.
    pub fn driver(&self) -> &Ur {
        &self.ur
    }

    /// Records `fault`, to be reported by the next tick, and stops what can still be stopped.
    fn fail(&mut self, fault: &Fault) {
        self.goal = None;
        // A stop can still reach an arm whose RTDE stream failed; a refused one changes nothing.
        let _ = self.ur.stop();
        let why = fault.to_string();
        self.fault = Some(why.clone());
        self.unreported = Some(Event::Fault {
            fault: kind(fault),
            why,
        });
    }
}

fn pose(which: Which) -> Pose {
    match which {
        Which::Home => Pose::Home,
        Which::Target(t) => Pose::Target(t),
    }
}

fn which(pose: Pose) -> Which {
    match pose {
        Pose::Home => Which::Home,
        Pose::Target(t) => Which::Target(t),
    }
}

fn kind(fault: &Fault) -> RobotFault {
    match fault {
        Fault::ProtectiveStop => RobotFault::ProtectiveStop,
        Fault::EmergencyStop(_) => RobotFault::EmergencyStop,
        Fault::Safety(_) => RobotFault::Safety,
        Fault::Power(_) => RobotFault::Power,
        Fault::Disconnected(_) => RobotFault::Disconnected,
        Fault::Timeout(_) => RobotFault::Timeout,
    }
}

impl Robot for UrRobot {
    fn go(&mut self, pose: Pose) -> Result<(), CommandError> {
        if let Some(why) = &self.fault {
            return Err(CommandError::Faulted(why.clone()));
        }
        let taught = self.ur.cell().poses.targets.len();
        if let Pose::Target(target) = pose
            && target >= taught
        {
            return Err(CommandError::UnknownTarget { target, taught });
        }
        match self.ur.go(which(pose)) {
            Ok(id) => {
                self.goal = Some((pose, id));
                Ok(())
            }
            Err(DriverError::Fault(fault)) => {
                self.fail(&fault);
                Err(CommandError::Faulted(fault.to_string()))
            }
            Err(e) => {
                let fault = Fault::Disconnected(e.to_string());
                self.fail(&fault);
                Err(CommandError::Faulted(fault.to_string()))
            }
        }
    }

    fn hold(&mut self) {
        if self.goal.take().is_some()
            && let Err(e) = self.ur.stop()
        {
            self.fail(&Fault::Disconnected(e.to_string()));
        }
    }

    fn goal(&self) -> Option<Pose> {
        self.goal.map(|(pose, _)| pose)
    }

    fn at(&self) -> Option<Pose> {
        let state = self.ur.observe().ok().filter(|_| self.goal.is_none())?;
        self.ur.cell().pose_at(&state.q).map(pose)
    }

    fn tick(&mut self, _dt: f64) -> Option<Event> {
        if self.fault.is_some() {
            return self.unreported.take();
        }
        match self.ur.observe() {
            Err(fault) => {
                self.fail(&fault);
                self.unreported.take()
            }
            Ok(state) => {
                let (pose, id) = self.goal?;
                self.ur.arrived(&state, which(pose), id).then(|| {
                    self.goal = None;
                    Event::Reached(pose)
                })
            }
        }
    }
}
