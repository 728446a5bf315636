//! `robot-driver`: robot commands in, robot motion and status out (the kinematic stand-in).

use std::time::Duration;

use clap::Parser;
use iceoryx2::prelude::*;
use reachcast_motion::model::Model;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{FsmStatus, RobotCommand};
use reachcast_shared_types::transport::{node, receiver, sender};
use reachcast_subscribers::handlers::{RobotDriverHandler, robot_driver_loop};
use reachcast_subscribers::robot::SimRobot;

/// Drives the kinematic stand-in robot: taught poses for the model's targets and home.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// The model file: its classes are the taught target poses.
    #[arg(long)]
    model: std::path::PathBuf,
    /// Commands older than this, or FSM heartbeats older than this, stop the robot (ms).
    #[arg(long, default_value_t = 200)]
    deadline_ms: u64,
}

/// Distance of the taught target poses from home, m: the simulator's reach.
const REACH_M: f64 = 0.15;

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("robot-driver", run())
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    let model = Model::load(&args.model)?;
    let node = node::<ipc::Service>("robot-driver", &Isolation::from_env())?;
    let heartbeats = receiver::<_, FsmStatus>(&node)?;
    let commands = receiver::<_, RobotCommand>(&node)?;
    let mut handler = RobotDriverHandler::new(
        SimRobot::taught(model.classes.len(), REACH_M),
        Duration::from_millis(args.deadline_ms),
        sender(&node)?,
    );
    robot_driver_loop(&heartbeats, &commands).run(&mut handler)?;
    Ok(())
}
