//! `fsm`: predictions in, FSM statuses and robot commands out.

use clap::Parser;
use reachcast_motion::model::Model;
use reachcast_shared_types::transport::Isolation;
use reachcast_subscribers::nodes::run_fsm;

/// Runs evidence accumulation, the stopping rule and the five-state machine of a trained model.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// The model file (`reachcast train`).
    #[arg(long)]
    model: std::path::PathBuf,
}

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("fsm", run())
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    let model = Model::load(&args.model)?;
    run_fsm(&model, &Isolation::from_env())?;
    Ok(())
}
