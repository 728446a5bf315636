//! `predictor`: frames in, P(MOTION) and class posteriors out.

use clap::Parser;
use iceoryx2::prelude::*;
use reachcast_motion::model::Model;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::transport::{node, now_ns, receiver, sender};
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
}

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("predictor", run())
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    let model = Model::load(&args.model)?;
    let node = node::<ipc::Service>("predictor", &Isolation::from_env())?;
    let frames = receiver(&node)?;
    // The start time tells this instance from the one before a restart.
    let mut handler = PredictorHandler::new(&model, now_ns(), sender(&node)?);
    predictor_loop(&frames, args.lock_step).run(&mut handler)?;
    Ok(())
}
