//! The controller's RTDE output variables by name, with their types: what a setup reply says of
//! each name a client asks for. The fixed names are those of the RTDE guide that a client of this
//! project or ur-rtde's default list asks for; the general purpose registers are numbered.

use crate::rtde::VariableType;

/// Output variables with a fixed name.
const FIXED: [(&str, VariableType); 39] = {
    use VariableType::*;
    [
        ("timestamp", Double),
        ("target_q", Vector6d),
        ("target_qd", Vector6d),
        ("target_qdd", Vector6d),
        ("target_current", Vector6d),
        ("target_moment", Vector6d),
        ("actual_q", Vector6d),
        ("actual_qd", Vector6d),
        ("actual_current", Vector6d),
        ("joint_control_output", Vector6d),
        ("actual_TCP_pose", Vector6d),
        ("actual_TCP_speed", Vector6d),
        ("actual_TCP_force", Vector6d),
        ("target_TCP_pose", Vector6d),
        ("target_TCP_speed", Vector6d),
        ("actual_digital_input_bits", Uint64),
        ("joint_temperatures", Vector6d),
        ("actual_execution_time", Double),
        ("robot_mode", Int32),
        ("joint_mode", Vector6Int32),
        ("safety_mode", Int32),
        ("actual_tool_accelerometer", Vector3d),
        ("speed_scaling", Double),
        ("target_speed_fraction", Double),
        ("actual_momentum", Double),
        ("actual_main_voltage", Double),
        ("actual_robot_voltage", Double),
        ("actual_robot_current", Double),
        ("actual_joint_voltage", Vector6d),
        ("actual_digital_output_bits", Uint64),
        ("runtime_state", Uint32),
        ("standard_analog_input0", Double),
        ("standard_analog_input1", Double),
        ("standard_analog_output0", Double),
        ("standard_analog_output1", Double),
        ("robot_status_bits", Uint32),
        ("safety_status_bits", Uint32),
        ("ft_raw_wrench", Vector6d),
        ("payload", Double),
    ]
};

/// Output variables of a payload: its centre of gravity and inertia.
const PAYLOAD: [(&str, VariableType); 2] = [
    ("payload_cog", VariableType::Vector3d),
    ("payload_inertia", VariableType::Vector6d),
];

/// How many general purpose registers of each kind (0-23 on older controllers, 0-47 since 3.4 and
/// 5.0).
pub const REGISTERS: usize = 48;

/// A numbered output register: its kind and number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Register {
    /// `output_int_register_N`.
    Int(usize),
    /// `output_double_register_N`.
    Double(usize),
}

impl Register {
    /// The register `name` names, if any.
    pub fn parse(name: &str) -> Option<Self> {
        let number = |prefix: &str| -> Option<usize> {
            let n: usize = name.strip_prefix(prefix)?.parse().ok()?;
            (n < REGISTERS).then_some(n)
        };
        number("output_int_register_")
            .map(Self::Int)
            .or_else(|| number("output_double_register_").map(Self::Double))
    }
}

/// The type of output variable `name`, if the controller has one of that name.
pub fn output_type(name: &str) -> Option<VariableType> {
    FIXED
        .iter()
        .chain(&PAYLOAD)
        .find(|(n, _)| *n == name)
        .map(|&(_, t)| t)
        .or_else(|| {
            Register::parse(name).map(|r| match r {
                Register::Int(_) => VariableType::Int32,
                Register::Double(_) => VariableType::Double,
            })
        })
}
