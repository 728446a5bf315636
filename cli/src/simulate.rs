//! `reachcast simulate`: write simulated subjects as session files.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use reachcast_datasets::format::{SESSION_EXTENSION, write_session};
use reachcast_datasets::simulate::{SimParams, simulate_subject};

/// Options of `reachcast simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Number of subjects.
    #[arg(long, default_value_t = 4)]
    subjects: usize,
    /// Targets: 4 (N, E, S, W) or 8 (with the diagonals).
    #[arg(long, default_value_t = 8)]
    classes: usize,
    /// Sessions per subject.
    #[arg(long, default_value_t = 4)]
    sessions: usize,
    /// Repetitions of each direction per session (the paper: 5, for 20 per direction in 4 sessions).
    #[arg(long, default_value_t = 5)]
    repetitions: usize,
    /// Seed of the population: the same seed gives the same subjects.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Folder to write `s{subject}-session{k}.session.csv` files into (created if missing).
    #[arg(long)]
    out: PathBuf,
}

/// Runs `simulate`.
pub fn run(args: &SimulateArgs) -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let params = SimParams {
        classes: args.classes,
        sessions: args.sessions,
        repetitions: args.repetitions,
        seed: args.seed,
    };
    let started = Instant::now();
    let mut seconds = 0.0;
    for subject in 0..args.subjects {
        for session in simulate_subject(subject, &params)? {
            let path = args.out.join(format!(
                "{}-session{}{SESSION_EXTENSION}",
                session.subject, session.session
            ));
            write_session(&session, &path)?;
            seconds += session.duration_s();
            println!(
                "[{}/{}] {} ({:.0} s, {} trials)",
                subject + 1,
                args.subjects,
                path.display(),
                session.duration_s(),
                session.trials.len()
            );
        }
    }
    println!(
        "{} subjects × {} sessions, {:.1} min of recordings, written in {:.1} s",
        args.subjects,
        args.sessions,
        seconds / 60.0,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
