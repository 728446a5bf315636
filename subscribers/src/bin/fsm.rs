//! `fsm`: predictions and robot statuses in, FSM statuses and robot commands out.

use clap::Parser;
use iceoryx2::prelude::*;
use reachcast_motion::model::Model;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{
    FsmStatus, OperatorCommand, Prediction, RobotCommand, RobotStatus,
};
use reachcast_shared_types::process::{Transport, WireArgs};
use reachcast_shared_types::transport::{Wire, node};
use reachcast_shared_types::uds::Uds;
use reachcast_subscribers::handlers::{FsmHandler, fsm_loop};

/// Runs evidence accumulation, the stopping rule and the five-state machine of a trained model.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// The model file (`reachcast train`).
    #[arg(long)]
    model: std::path::PathBuf,
    /// The sensor replays in lock-step with the chain (as fast as possible): no timeout of
    /// silence, since a pause is then the chain's own, not the stream's.
    #[arg(long)]
    lock_step: bool,
    /// Also take operators' commands (`operator-command`, from `ros2-bridge in`): the robot home
    /// or to a taught target, with the checks of the FSM's own.
    #[arg(long)]
    operator_commands: bool,
    #[command(flatten)]
    wire: WireArgs,
}

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("fsm", run())
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    let model = Model::load(&args.model)?;
    let isolation = Isolation::from_env();
    match args.wire.transport {
        Transport::Iceoryx2 => serve(&node::<ipc::Service>("fsm", &isolation)?, &model, &args),
        Transport::Uds => serve(&Uds::new(&isolation, "fsm")?, &model, &args),
    }
}

fn serve<W: Wire>(wire: &W, model: &Model, args: &Args) -> Result<(), Box<dyn core::error::Error>> {
    let predictions = wire.receiver::<Prediction>()?;
    let robot = wire.receiver::<RobotStatus>()?;
    let mut handler = FsmHandler::new(
        model,
        wire.sender::<FsmStatus>()?,
        wire.sender::<RobotCommand>()?,
    );
    let operator = args
        .operator_commands
        .then(|| wire.receiver::<OperatorCommand>())
        .transpose()?;
    let serve = fsm_loop(&predictions, &robot, args.lock_step).input_if(operator.as_ref());
    args.wire.run("fsm", serve, &mut handler)?;
    Ok(())
}
