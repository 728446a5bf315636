//! `robot-driver`: robot commands in, robot motion and status out (the kinematic stand-in).

use std::time::Duration;

use clap::Parser;
use reachcast_motion::model::Model;
use reachcast_shared_types::transport::Isolation;
use reachcast_subscribers::nodes::run_robot_driver;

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

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("robot-driver", run())
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    let model = Model::load(&args.model)?;
    run_robot_driver(
        model.classes.len(),
        Duration::from_millis(args.deadline_ms),
        &Isolation::from_env(),
    )?;
    Ok(())
}
