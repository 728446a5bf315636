//! `predictor`: frames in, P(MOTION) and class posteriors out.

use clap::Parser;
use iceoryx2::prelude::*;
use reachcast_motion::model::Model;
use reachcast_motion::online::PREDICTOR_TIMEOUT;
use reachcast_shared_types::serve::Serve;
use reachcast_shared_types::transport::{Isolation, node, now_ns, receiver, sender};
use reachcast_subscribers::handlers::PredictorHandler;

/// Runs the predictor stage of a trained model on the frames of the sensor process.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// The model file (`reachcast train`).
    #[arg(long)]
    model: std::path::PathBuf,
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
    Serve::new()
        .input(&frames)
        .deadline(PREDICTOR_TIMEOUT)
        .run(&mut handler)?;
    Ok(())
}
