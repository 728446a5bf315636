//! The controller's modes as RTDE and the dashboard number and name them (the RTDE guide's
//! `robot_mode`, `safety_mode` and `runtime_state`).

/// `robot_mode`: whether the arm is powered and its brakes released.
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
            8 => "UPDATING_FIRMWARE",
            _ => "UNKNOWN",
        }
    }
}

/// `safety_mode`: what the safety system lets the arm do.
pub mod safety_mode {
    /// Normal operation.
    pub const NORMAL: i32 = 1;
    /// Normal, within the reduced limits: the arm still moves.
    pub const REDUCED: i32 = 2;
    /// Stopped by a protective stop.
    pub const PROTECTIVE_STOP: i32 = 3;
    /// Stopped by the system's emergency stop (the cell's).
    pub const SYSTEM_EMERGENCY_STOP: i32 = 6;
    /// Stopped by the robot's emergency stop (the pendant's).
    pub const ROBOT_EMERGENCY_STOP: i32 = 7;

    /// The dashboard's name of mode `m`.
    pub fn name(m: i32) -> &'static str {
        match m {
            NORMAL => "NORMAL",
            REDUCED => "REDUCED",
            PROTECTIVE_STOP => "PROTECTIVE_STOP",
            4 => "RECOVERY",
            5 => "SAFEGUARD_STOP",
            SYSTEM_EMERGENCY_STOP => "SYSTEM_EMERGENCY_STOP",
            ROBOT_EMERGENCY_STOP => "ROBOT_EMERGENCY_STOP",
            8 => "VIOLATION",
            9 => "FAULT",
            10 => "VALIDATE_JOINT_ID",
            11 => "UNDEFINED_SAFETY_MODE",
            12 => "AUTOMATIC_MODE_SAFEGUARD_STOP",
            13 => "SYSTEM_THREE_POSITION_ENABLING_STOP",
            _ => "UNKNOWN",
        }
    }
}

/// `runtime_state`: the program's state.
pub mod runtime_state {
    /// No program runs.
    pub const STOPPED: u32 = 1;
    /// A program runs.
    pub const PLAYING: u32 = 2;
}
