//! `fsm`: predictions in, FSM statuses and robot commands out.

use clap::Parser;
use iceoryx2::prelude::*;
use reachcast_motion::model::Model;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::transport::{node, receiver, sender};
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
}

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("fsm", run())
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    let model = Model::load(&args.model)?;
    let node = node::<ipc::Service>("fsm", &Isolation::from_env())?;
    let predictions = receiver(&node)?;
    let mut handler = FsmHandler::new(&model, sender(&node)?, sender(&node)?);
    fsm_loop(&predictions, args.lock_step).run(&mut handler)?;
    Ok(())
}
