//! `robot-driver`: robot commands in, robot motion and status out — the kinematic stand-in, or a
//! Universal Robots arm over its controller's interfaces.
//!
//! ```text
//! robot-driver --model model.json                                        # the stand-in
//! robot-driver --model model.json --robot ur --host 192.168.1.10 --cell config/ur10.toml
//! ```

use std::net::IpAddr;
use std::path::PathBuf;
use std::time::Duration;

use clap::{Parser, ValueEnum};
use iceoryx2::prelude::*;
use reachcast_motion::model::Model;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{FsmStatus, RobotCommand, RobotStatus};
use reachcast_shared_types::process::{Transport, WireArgs};
use reachcast_shared_types::transport::{Wire, node};
use reachcast_shared_types::uds::Uds;
use reachcast_subscribers::handlers::{RobotDriverHandler, robot_driver_loop};
use reachcast_subscribers::launch::robot_of;
use reachcast_subscribers::robot::{Robot, SimRobot, UrRobot};
use reachcast_ur::cell::Cell;
use reachcast_ur::driver::BroughtUp;

/// Which robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Kind {
    /// The kinematic stand-in: taught poses around home, reached at 0.5 m/s.
    Sim,
    /// A Universal Robots arm (UR10) at `--host`, with the cell of `--cell`.
    Ur,
}

/// Drives the robot: taught poses for the model's targets and home.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// The model file: its classes are the taught target poses.
    #[arg(long)]
    model: PathBuf,
    /// Commands older than this, or FSM heartbeats older than this, stop the robot (ms).
    #[arg(long, default_value_t = 200)]
    deadline_ms: u64,
    /// The robot.
    #[arg(long, value_enum, default_value_t = Kind::Sim)]
    robot: Kind,
    /// The UR controller's address: the only one the driver connects to.
    #[arg(long, required_if_eq("robot", "ur"))]
    host: Option<IpAddr>,
    /// A file with the cell's `[robot]` table (a launch file, such as config/ur10.toml).
    #[arg(long, required_if_eq("robot", "ur"))]
    cell: Option<PathBuf>,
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
    match (args.robot, args.host, &args.cell) {
        (Kind::Ur, Some(host), Some(cell)) => {
            let cell = robot_of(cell)?;
            cell.validate(model.classes.len())?;
            println!(
                "robot-driver: the cell's taught poses (check them against the pendant):\n{}",
                cell.poses.table()
            );
            let (robot, up) = UrRobot::connect(host, cell.clone())?;
            println!("{}", brought_up(host, &up, &cell));
            on_wire(robot, &args)
        }
        _ => on_wire(SimRobot::taught(model.classes.len(), REACH_M), &args),
    }
}

/// What the driver found at bring-up, in a line.
fn brought_up(host: IpAddr, up: &BroughtUp, cell: &Cell) -> String {
    let v = up.version;
    let at = cell.pose_at(&up.state.q).map_or_else(
        || format!("between poses at {:?}", up.state.q),
        |pose| format!("at {pose}"),
    );
    let orphan = up.stopped_orphan.as_ref().map_or(String::new(), |name| {
        format!("; stopped {name}, which a previous driver left running")
    });
    format!(
        "robot-driver: UR at {host} (software {}.{}.{}), ready; the arm is {at}{orphan}",
        v.major, v.minor, v.bugfix
    )
}

fn on_wire<B: Robot>(robot: B, args: &Args) -> Result<(), Box<dyn core::error::Error>> {
    let isolation = Isolation::from_env();
    match args.wire.transport {
        Transport::Iceoryx2 => serve(
            &node::<ipc::Service>("robot-driver", &isolation)?,
            robot,
            args,
        ),
        Transport::Uds => serve(&Uds::new(&isolation, "robot-driver")?, robot, args),
    }
}

fn serve<W: Wire, B: Robot>(
    wire: &W,
    robot: B,
    args: &Args,
) -> Result<(), Box<dyn core::error::Error>> {
    let heartbeats = wire.receiver::<FsmStatus>()?;
    let commands = wire.receiver::<RobotCommand>()?;
    let mut handler = RobotDriverHandler::new(
        robot,
        Duration::from_millis(args.deadline_ms),
        wire.sender::<RobotStatus>()?,
    );
    let serve = robot_driver_loop(&heartbeats, &commands);
    args.wire.run("robot-driver", serve, &mut handler)?;
    Ok(())
}
