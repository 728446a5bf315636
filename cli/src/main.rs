//! `reachcast`: the command-line tool.

mod demo;

use clap::{Parser, Subcommand};

/// Early prediction of reaching movements from two armbands, driving a collaborative robot.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate a subject, train a model on its first sessions, run a held-out session through the
    /// online stages and report what the robot was told, accuracy, decision time and step latency.
    Demo(demo::DemoArgs),
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    match Cli::parse().command {
        Command::Demo(args) => demo::run(&args),
    }
}
