//! `robot-driver`: robot commands in, robot motion and status out (the kinematic stand-in).

use std::time::Duration;

use clap::Parser;
use iceoryx2::prelude::*;
use reachcast_motion::model::Model;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{FsmStatus, RobotCommand, RobotStatus};
use reachcast_shared_types::process::{Transport, WireArgs};
use reachcast_shared_types::transport::{Wire, node};
use reachcast_shared_types::uds::Uds;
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
    #[command(flatten)]
    wire: WireArgs,
}

/// Distance of the taught target poses from home, m: the simulator's reach.
const REACH_M: f64 = 0.15;

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("robot-driver", run())
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    let model = Model::load(&args.model)?;
    let isolation = Isolation::from_env();
    match args.wire.transport {
        Transport::Iceoryx2 => serve(
            &node::<ipc::Service>("robot-driver", &isolation)?,
            &model,
            &args,
        ),
        Transport::Uds => serve(&Uds::new(&isolation, "robot-driver")?, &model, &args),
    }
}

fn serve<W: Wire>(wire: &W, model: &Model, args: &Args) -> Result<(), Box<dyn core::error::Error>> {
    let heartbeats = wire.receiver::<FsmStatus>()?;
    let commands = wire.receiver::<RobotCommand>()?;
    let mut handler = RobotDriverHandler::new(
        SimRobot::taught(model.classes.len(), REACH_M),
        Duration::from_millis(args.deadline_ms),
        wire.sender::<RobotStatus>()?,
    );
    let serve = robot_driver_loop(&heartbeats, &commands);
    args.wire.run("robot-driver", serve, &mut handler)?;
    Ok(())
}
