//! The fake controller's robot: its joints, its modes, its registers and the program it runs,
//! which every server of the fake reads, the motion thread advances and the faults it is told to
//! inject change.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use super::script::{Program, Statement};
use crate::kinematics::{Joints, forward};
use crate::modes::{robot_mode, runtime_state, safety_mode};
use crate::rtde::{Value, VariableType};
use crate::variables::{REGISTERS, Register};

/// Faults the fake injects when told to: each a way a real cell goes wrong.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// A protective stop once the arm has moved this much longer (once).
    pub protective_stop_after: Option<Duration>,
    /// Every RTDE connection closed once it has streamed this long (once per connection).
    pub drop_rtde_after: Option<Duration>,
    /// Every secondary-interface connection closed once it is this old.
    pub drop_secondary_after: Option<Duration>,
    /// Output variables the RTDE setup answers `NOT_FOUND` to, though they exist.
    pub not_found: Vec<String>,
    /// Output variables the RTDE setup answers `IN_USE` to.
    pub in_use: Vec<String>,
    /// Every RTDE package is sent this late: a controller too loaded to keep its rate.
    pub slow: Option<Duration>,
}

/// Why a program did not start.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// The arm is not powered with its brakes released.
    #[error("program {program} not started: robot mode is {mode}")]
    NotRunning {
        /// The program.
        program: String,
        /// The robot mode's name.
        mode: &'static str,
    },
    /// A safety stop holds the arm.
    #[error("program {program} not started: safety mode is {mode}")]
    Safety {
        /// The program.
        program: String,
        /// The safety mode's name.
        mode: &'static str,
    },
}

/// A program being run.
#[derive(Debug, Clone)]
struct Running {
    name: String,
    body: VecDeque<Statement>,
    segment: Option<Segment>,
}

/// One `movej`: the joints follow a trapezoidal profile of the leading joint's speed (a triangle
/// when the move is too short to reach `v`), every joint arriving at once, as the controller's
/// own joint-space interpolation does.
#[derive(Debug, Clone)]
struct Segment {
    from: Joints,
    to: Joints,
    duration: f64,
    ramp: f64,
    elapsed: f64,
}

impl Segment {
    fn new(from: Joints, to: Joints, a: f64, v: f64) -> Self {
        let distance = from
            .iter()
            .zip(&to)
            .map(|(f, t)| (t - f).abs())
            .fold(0.0, f64::max);
        let (ramp, duration) = if distance * a < v * v {
            let ramp = (distance / a).sqrt();
            (ramp, 2.0 * ramp)
        } else {
            (v / a, distance / v + v / a)
        };
        Self {
            from,
            to,
            duration,
            ramp,
            elapsed: 0.0,
        }
    }

    /// How far along it is, 0 to 1, at `t` seconds.
    fn fraction(&self, t: f64) -> f64 {
        if self.duration <= 0.0 || t >= self.duration {
            return 1.0;
        }
        let t = t.max(0.0);
        let peak = 1.0 / (self.duration - self.ramp);
        if t < self.ramp {
            0.5 * peak / self.ramp * t * t
        } else if t <= self.duration - self.ramp {
            peak * (t - 0.5 * self.ramp)
        } else {
            let left = self.duration - t;
            1.0 - 0.5 * peak / self.ramp * left * left
        }
    }

    fn at(&self, t: f64) -> Joints {
        let s = self.fraction(t);
        core::array::from_fn(|j| self.from[j] + (self.to[j] - self.from[j]) * s)
    }
}

/// The fake robot.
#[derive(Debug, Clone)]
pub struct Robot {
    started: Instant,
    /// Joint positions, rad.
    pub q: Joints,
    /// Joint speeds, rad/s.
    pub qd: Joints,
    /// See [`robot_mode`].
    pub robot_mode: i32,
    /// See [`safety_mode`].
    pub safety_mode: i32,
    /// See [`runtime_state`].
    pub runtime_state: u32,
    /// Whether the pendant has it in remote control (e-Series).
    pub remote_control: bool,
    /// `output_int_register_N`.
    pub int_registers: [i32; REGISTERS],
    /// `output_double_register_N`.
    pub double_registers: [f64; REGISTERS],
    /// What to break, and when.
    pub faults: Faults,
    /// The names of the last [`HISTORY`] programs it started, oldest first.
    pub history: VecDeque<String>,
    program: Option<Running>,
}

/// How many program names [`Robot::history`] keeps.
pub const HISTORY: usize = 1000;

impl Robot {
    /// A robot at `q`, powered, running, in remote control, no program playing.
    pub fn at(q: Joints) -> Self {
        Self {
            started: Instant::now(),
            q,
            qd: [0.0; 6],
            robot_mode: robot_mode::RUNNING,
            safety_mode: safety_mode::NORMAL,
            runtime_state: runtime_state::STOPPED,
            remote_control: true,
            int_registers: [0; REGISTERS],
            double_registers: [0.0; REGISTERS],
            faults: Faults::default(),
            history: VecDeque::new(),
            program: None,
        }
    }

    /// The name of the program running, if one is.
    pub fn program(&self) -> Option<&str> {
        self.program.as_ref().map(|p| p.name.as_str())
    }

    /// Runs `program`, aborting the one running (as the controller does when a new `def` arrives
    /// on its secondary interface), unless the arm cannot move.
    pub fn run(&mut self, program: Program) -> Result<(), Refusal> {
        if self.robot_mode != robot_mode::RUNNING {
            return Err(Refusal::NotRunning {
                program: program.name,
                mode: robot_mode::name(self.robot_mode),
            });
        }
        if self.safety_mode != safety_mode::NORMAL {
            return Err(Refusal::Safety {
                program: program.name,
                mode: safety_mode::name(self.safety_mode),
            });
        }
        if self.history.len() == HISTORY {
            self.history.pop_front();
        }
        self.history.push_back(program.name.clone());
        self.program = Some(Running {
            name: program.name,
            body: program.body.into(),
            segment: None,
        });
        self.runtime_state = runtime_state::PLAYING;
        Ok(())
    }

    /// Stops the program where the arm is.
    pub fn abort(&mut self) {
        self.program = None;
        self.qd = [0.0; 6];
        self.runtime_state = runtime_state::STOPPED;
    }

    /// Advances the program by `dt`, in ticks of at most [`super::MOTION_PERIOD`] (a late call
    /// never jumps the arm): the arm along its `movej`, registers written as reached; a safety
    /// stop or a loss of power aborts it.
    pub fn step(&mut self, dt: Duration) {
        let mut left = dt;
        while !left.is_zero() {
            let tick = left.min(super::MOTION_PERIOD);
            left -= tick;
            self.tick(tick);
        }
    }

    fn tick(&mut self, dt: Duration) {
        if self.program.is_some()
            && (self.robot_mode != robot_mode::RUNNING || self.safety_mode != safety_mode::NORMAL)
        {
            self.abort();
        }
        let Some(program) = self.program.as_mut() else {
            return;
        };
        if let Some(segment) = program.segment.as_mut() {
            let before = self.q;
            segment.elapsed += dt.as_secs_f64();
            self.q = segment.at(segment.elapsed);
            self.qd = core::array::from_fn(|j| (self.q[j] - before[j]) / dt.as_secs_f64());
            let done = segment.elapsed >= segment.duration;
            if let Some(left) = self.faults.protective_stop_after.as_mut() {
                *left = left.saturating_sub(dt);
                if left.is_zero() {
                    // Before anything after the motion runs: a stopped program writes nothing.
                    self.faults.protective_stop_after = None;
                    self.safety_mode = safety_mode::PROTECTIVE_STOP;
                    self.abort();
                    return;
                }
            }
            if !done {
                return;
            }
            program.segment = None;
            self.qd = [0.0; 6];
        }
        loop {
            match program.body.pop_front() {
                Some(Statement::MoveJ { q, a, v }) => {
                    // Its first motion comes with the next tick.
                    program.segment = Some(Segment::new(self.q, q, a, v));
                    return;
                }
                Some(Statement::WriteRegister { register, value }) => {
                    self.int_registers[register] = value;
                }
                // The fake stops the arm where it is; a real one brakes at the given deceleration.
                Some(Statement::StopJ { .. }) => program.body.clear(),
                None => {
                    self.abort();
                    return;
                }
            }
        }
    }

    /// The value of output variable `name`, of type `t`: what the robot is where the fake models
    /// it, zero where it does not (currents, voltages, forces).
    pub fn value(&self, name: &str, t: VariableType) -> Value {
        match name {
            "timestamp" => Value::Double(self.started.elapsed().as_secs_f64()),
            "actual_q" | "target_q" => Value::Vector6d(self.q),
            "actual_qd" | "target_qd" => Value::Vector6d(self.qd),
            "actual_TCP_pose" | "target_TCP_pose" => Value::Vector6d(forward(&self.q).to_array()),
            "robot_mode" => Value::Int32(self.robot_mode),
            "safety_mode" => Value::Int32(self.safety_mode),
            "runtime_state" => Value::Uint32(self.runtime_state),
            "speed_scaling" | "target_speed_fraction" => Value::Double(1.0),
            _ => match Register::parse(name) {
                Some(Register::Int(n)) => Value::Int32(self.int_registers[n]),
                Some(Register::Double(n)) => Value::Double(self.double_registers[n]),
                None => zero(t),
            },
        }
    }
}

/// The zero of type `t`.
fn zero(t: VariableType) -> Value {
    match t {
        VariableType::Bool => Value::Bool(false),
        VariableType::Uint8 => Value::Uint8(0),
        VariableType::Uint32 => Value::Uint32(0),
        VariableType::Uint64 => Value::Uint64(0),
        VariableType::Int32 => Value::Int32(0),
        VariableType::Double => Value::Double(0.0),
        VariableType::Vector3d => Value::Vector3d([0.0; 3]),
        VariableType::Vector6d => Value::Vector6d([0.0; 6]),
        VariableType::Vector6Int32 => Value::Vector6Int32([0; 6]),
        VariableType::Vector6Uint32 => Value::Vector6Uint32([0; 6]),
    }
}
