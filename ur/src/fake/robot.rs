//! The fake controller's robot: its joints, its modes and its registers, which every server of the
//! fake reads and the faults it is told to inject change.

use std::time::Instant;

use crate::kinematics::{Joints, forward};
use crate::rtde::{Value, VariableType};
use crate::variables::{REGISTERS, Register};

/// `robot_mode` values (RTDE guide).
pub mod robot_mode {
    /// Powered off.
    pub const POWER_OFF: i32 = 3;
    /// Powered, brakes engaged.
    pub const IDLE: i32 = 5;
    /// Ready to move.
    pub const RUNNING: i32 = 7;

    /// The dashboard's name of mode `m`.
    pub fn name(m: i32) -> &'static str {
        match m {
            -1 => "NO_CONTROLLER",
            0 => "DISCONNECTED",
            1 => "CONFIRM_SAFETY",
            2 => "BOOTING",
            POWER_OFF => "POWER_OFF",
            4 => "POWER_ON",
            IDLE => "IDLE",
            6 => "BACKDRIVE",
            RUNNING => "RUNNING",
            _ => "UNKNOWN",
        }
    }
}

/// `safety_mode` values (RTDE guide).
pub mod safety_mode {
    /// Normal operation.
    pub const NORMAL: i32 = 1;
    /// Stopped by a protective stop.
    pub const PROTECTIVE_STOP: i32 = 3;

    /// The dashboard's name of mode `m`.
    pub fn name(m: i32) -> &'static str {
        match m {
            NORMAL => "NORMAL",
            2 => "REDUCED",
            PROTECTIVE_STOP => "PROTECTIVE_STOP",
            4 => "RECOVERY",
            5 => "SAFEGUARD_STOP",
            6 => "SYSTEM_EMERGENCY_STOP",
            7 => "ROBOT_EMERGENCY_STOP",
            8 => "VIOLATION",
            9 => "FAULT",
            _ => "UNKNOWN",
        }
    }
}

/// `runtime_state` values (RTDE guide): the program's state.
pub mod runtime_state {
    /// No program runs.
    pub const STOPPED: u32 = 1;
    /// A program runs.
    pub const PLAYING: u32 = 2;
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
}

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
