//! `predictor`: frames in, P(MOTION) and class posteriors out.

use clap::Parser;
use reachcast_motion::model::Model;
use reachcast_shared_types::transport::Isolation;
use reachcast_subscribers::nodes::run_predictor;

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
    run_predictor(&model, &Isolation::from_env())?;
    Ok(())
}
