//! The kinematic stand-in for a robot: taught poses, motion at a fixed speed, arrival, holding.

use reachcast_shared_types::seam::Pose;

use super::{CommandError, Event, Robot};

/// Tool speed of the stand-in, m/s.
pub const SPEED_M_S: f64 = 0.5;

/// Where the robot is and where it goes.
#[derive(Debug, Clone, PartialEq)]
pub struct SimRobot {
    home: [f64; 2],
    targets: Vec<[f64; 2]>,
    position: [f64; 2],
    goal: Option<Pose>,
}

impl SimRobot {
    /// A robot at home with target poses evenly around it at `reach` metres, class 0 straight ahead
    /// (N) and the others clockwise, as the simulator lays the targets out.
    pub fn taught(classes: usize, reach: f64) -> Self {
        let targets = (0..classes)
            .map(|c| {
                let a = std::f64::consts::FRAC_PI_2
                    - 2.0 * std::f64::consts::PI * c as f64 / classes as f64;
                [reach * a.cos(), reach * a.sin()]
            })
            .collect();
        Self {
            home: [0.0, 0.0],
            targets,
            position: [0.0, 0.0],
            goal: None,
        }
    }

    /// Goes to the taught pose of `target`, or refuses a target that is not taught.
    pub fn go_to(&mut self, target: usize) -> Result<(), CommandError> {
        if target >= self.targets.len() {
            return Err(CommandError::UnknownTarget {
                target,
                taught: self.targets.len(),
            });
        }
        self.goal = Some(Pose::Target(target));
        Ok(())
    }

    /// Goes home.
    pub fn go_home(&mut self) {
        self.goal = Some(Pose::Home);
    }

    /// Stops where it is until the next command.
    pub fn hold(&mut self) {
        self.goal = None;
    }

    /// Where it is going; `None` when still.
    pub fn goal(&self) -> Option<Pose> {
        self.goal
    }

    /// Current tool position, m.
    pub fn position(&self) -> [f64; 2] {
        self.position
    }

    /// Advances by `dt` seconds; returns the pose reached, if it was reached in this step.
    pub fn tick(&mut self, dt: f64) -> Option<Pose> {
        let goal = self.goal?;
        let to = match goal {
            Pose::Home => self.home,
            Pose::Target(t) => self.targets[t],
        };
        let d = [to[0] - self.position[0], to[1] - self.position[1]];
        let distance = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let step = SPEED_M_S * dt;
        if distance <= step {
            self.position = to;
            self.goal = None;
            Some(goal)
        } else {
            self.position = [
                self.position[0] + d[0] / distance * step,
                self.position[1] + d[1] / distance * step,
            ];
            None
        }
    }
}

impl Robot for SimRobot {
    fn go(&mut self, pose: Pose) -> Result<(), CommandError> {
        match pose {
            Pose::Home => {
                self.go_home();
                Ok(())
            }
            Pose::Target(target) => self.go_to(target),
        }
    }

    fn hold(&mut self) {
        SimRobot::hold(self);
    }

    fn goal(&self) -> Option<Pose> {
        SimRobot::goal(self)
    }

    fn at(&self) -> Option<Pose> {
        if self.goal.is_some() {
            return None;
        }
        core::iter::once((Pose::Home, self.home))
            .chain(
                self.targets
                    .iter()
                    .enumerate()
                    .map(|(t, &p)| (Pose::Target(t), p)),
            )
            .find(|(_, p)| *p == self.position)
            .map(|(pose, _)| pose)
    }

    fn tick(&mut self, dt: f64) -> Option<Event> {
        SimRobot::tick(self, dt).map(Event::Reached)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_untaught_targets_then_moves_arrives_and_holds() {
        let mut sut = SimRobot::taught(4, 0.15);
        assert_eq!(
            sut.go_to(4),
            Err(CommandError::UnknownTarget {
                target: 4,
                taught: 4
            })
        );
        sut.go_to(1).unwrap(); // E
        let mut arrived = None;
        for _ in 0..100 {
            if let Some(pose) = sut.tick(0.01) {
                arrived = Some(pose);
                break;
            }
        }
        assert_eq!(arrived, Some(Pose::Target(1)));
        assert!((sut.position()[0] - 0.15).abs() < 1e-9 && sut.position()[1].abs() < 1e-9);
        sut.go_home();
        sut.tick(0.1);
        sut.hold();
        let held = sut.position();
        assert_eq!(sut.goal(), None);
        assert_eq!(sut.tick(1.0), None);
        assert_eq!(sut.position(), held);
    }
}
