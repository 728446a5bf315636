//! `predictor`: frames in, P(MOTION) and class posteriors out.

use clap::Parser;
use iceoryx2::prelude::*;
use reachcast_motion::model::Model;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{Prediction, SensorFrame};
use reachcast_shared_types::process::{Transport, WireArgs};
use reachcast_shared_types::transport::{Wire, node, now_ns};
use reachcast_shared_types::uds::Uds;
use reachcast_subscribers::handlers::{PredictorHandler, predictor_loop};

/// Runs the predictor stage of a trained model on the frames of the sensor process.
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
    #[command(flatten)]
    wire: WireArgs,
}

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("predictor", run())
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    let model = Model::load(&args.model)?;
    let isolation = Isolation::from_env();
    match args.wire.transport {
        Transport::Iceoryx2 => serve(
            &node::<ipc::Service>("predictor", &isolation)?,
            &model,
            &args,
        ),
        Transport::Uds => serve(&Uds::new(&isolation, "predictor")?, &model, &args),
    }
}

fn serve<W: Wire>(wire: &W, model: &Model, args: &Args) -> Result<(), Box<dyn core::error::Error>> {
    let frames = wire.receiver::<SensorFrame>()?;
    // The start time tells this instance from the one before a restart.
    let mut handler = PredictorHandler::new(model, now_ns(), wire.sender::<Prediction>()?);
    let serve = predictor_loop(&frames, args.lock_step);
    args.wire.run("predictor", serve, &mut handler)?;
    Ok(())
}
