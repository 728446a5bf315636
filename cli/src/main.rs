//! `reachcast`: the command-line tool.

mod data;
mod demo;
mod evaluate;
mod export;
mod figures;
mod monitor;
mod plot;
mod record;
mod replay;
mod replay_eval;
mod simulate;
mod test_model;
mod train;

use std::process::ExitCode;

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
    /// Simulate subjects (two armbands on a reaching arm) and write their sessions as files.
    Simulate(simulate::SimulateArgs),
    /// Draw a session's channels with the offline REST/MOTION segmentation over them, as a PNG.
    PlotSession(plot::PlotArgs),
    /// Train a model per subject: segmentation, HMM, reducer and GMMs, cross-validated thresholds.
    Train(train::TrainArgs),
    /// Test a trained model on other recordings, per segmented movement and through the live stages.
    TestModel(test_model::TestModelArgs),
    /// Cross-validated evaluation: the paper's figures and tables as PNG, Markdown, CSV and JSON.
    Evaluate(evaluate::EvaluateArgs),
    /// Write sessions (simulated, recorded or converted) as rosbag2 MCAP files with ROS 2 message
    /// types, optionally replayed through a model, or as session files.
    Export(export::ExportArgs),
    /// Replay recordings through the four live processes and score them as test-model's live block.
    ReplayEval(replay_eval::ReplayEvalArgs),
    /// Cue an operator through the training protocol (shuffled targets, ~2 s on each, rest) and
    /// write the session for `train`; with the simulator's subject following the cues by default.
    Record(record::RecordArgs),
    /// A live view of a running launch in the terminal: the FSM's state and history, P(MOTION),
    /// class posteriors, accumulated evidence against the thresholds, the robot and latencies.
    Monitor(monitor::MonitorArgs),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Demo(args) => demo::run(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::PlotSession(args) => plot::run(&args),
        Command::Train(args) => train::run(&args),
        Command::TestModel(args) => test_model::run(&args),
        Command::Evaluate(args) => evaluate::run(&args),
        Command::Export(args) => export::run(&args),
        Command::ReplayEval(args) => replay_eval::run(&args),
        Command::Record(args) => record::run(&args),
        Command::Monitor(args) => monitor::run(&args),
    };
    // Every error's message already names its cause and place.
    reachcast_shared_types::process::exit_code("reachcast", result)
}
