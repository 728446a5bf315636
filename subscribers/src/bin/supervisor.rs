//! `supervisor`: runs one launch file until Ctrl-C.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::Parser;
use reachcast_subscribers::launch::LaunchConfig;
use reachcast_subscribers::supervisor::{Event, Supervisor};

/// Starts the processes of a launch file, restarts any that dies, stops all on Ctrl-C.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// The launch file (TOML).
    config: std::path::PathBuf,
}

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("supervisor", run())
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    let config = LaunchConfig::load(&args.config)?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))?;
    let mut report = |e: &Event| match e {
        Event::Started {
            name,
            pid,
            restarts,
        } => eprintln!("supervisor: {name} running (pid {pid}, {restarts} restarts)"),
        Event::Exited {
            name,
            status,
            restart_in,
            ..
        } => match restart_in {
            Some(d) => eprintln!(
                "supervisor: {name} exited ({status}); restarting in {} ms",
                d.as_millis()
            ),
            None => eprintln!("supervisor: {name} exited ({status})"),
        },
    };
    let supervisor = Supervisor::start(&config, &mut report)?;
    eprintln!(
        "supervisor: iceoryx2 prefix {}",
        supervisor.isolation().prefix
    );
    supervisor.run(&stop, &mut report)?;
    eprintln!("supervisor: all processes stopped, shared memory removed");
    Ok(())
}
