//! `supervisor`: runs one launch file until SIGINT (Ctrl-C), SIGTERM or SIGHUP.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::Parser;
use reachcast_subscribers::launch::LaunchConfig;
use reachcast_subscribers::supervisor::{Event, Supervisor};

/// Starts the processes of a launch file, restarts any that dies, and stops all on SIGINT (Ctrl-C),
/// SIGTERM or SIGHUP, then removes what the launch made.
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
    // Before anything starts, so a signal during the start still stops everything.
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))?;
    let config = LaunchConfig::load(&args.config)?;
    let claim = config.isolation().claim()?;
    if claim.cleaned_nodes() > 0 {
        eprintln!(
            "supervisor: removed the resources of {} dead process(es) of an earlier launch",
            claim.cleaned_nodes()
        );
    }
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
    let supervisor = Supervisor::start(&config, &claim, &mut report)?;
    let isolation = supervisor.isolation();
    eprintln!(
        "supervisor: iceoryx2 prefix {}, root {}",
        isolation.prefix, isolation.root
    );
    let ran = supervisor.run(&stop, &mut report);
    let released = claim.release()?;
    for file in &released.left {
        eprintln!("supervisor: left {}: not this launch's own", file.display());
    }
    if !released.alive.is_empty() {
        eprintln!(
            "supervisor: kept the shared memory: {} still use it",
            released.alive.join(", ")
        );
    }
    ran?;
    eprintln!("supervisor: all processes stopped, shared memory removed");
    Ok(())
}
