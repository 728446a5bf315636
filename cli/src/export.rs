//! `reachcast export`: sessions of any source written as rosbag2 MCAP files or as session files.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use reachcast_datasets::format::{SESSION_EXTENSION, write_session};
use reachcast_datasets::rosbag::MCAP_EXTENSION;
use reachcast_motion::model::Model;

use crate::data::DataArgs;

/// What `export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// rosbag2 MCAP files: the ROS 2 bridge's topics in standard and reachcast_msgs types, for
    /// Foxglove, PlotJuggler, the `mcap` CLI and `ros2 bag`; reachcast reads them back as they were.
    Mcap,
    /// reachcast's session files (`*.session.csv`), e.g. to convert recordings once.
    Session,
}

/// Options of `reachcast export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The sessions to write.
    #[command(flatten)]
    data: DataArgs,
    /// The format to write.
    #[arg(long, value_enum, default_value_t = ExportFormat::Mcap)]
    format: ExportFormat,
    /// With `--format mcap`: replay every session through this model's live stages (predictor and
    /// FSM, in this process) and write their predictions, FSM steps and robot commands as well.
    #[arg(long)]
    model: Option<PathBuf>,
    /// The folder to write into (made if need be): one file per session,
    /// `<subject>-session<N>.mcap` (or `.session.csv`).
    #[arg(long)]
    out: PathBuf,
}

/// Runs `export`.
pub fn run(args: &ExportArgs) -> Result<(), Box<dyn std::error::Error>> {
    if args.model.is_some() && args.format != ExportFormat::Mcap {
        return Err("--model replays sessions into MCAP files: it needs --format mcap".into());
    }
    let model = args.model.as_ref().map(Model::load).transpose()?;
    let (format, sessions) = args.data.sessions()?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let started = Instant::now();
    for (i, session) in sessions.iter().enumerate() {
        let extension = match args.format {
            ExportFormat::Mcap => MCAP_EXTENSION,
            ExportFormat::Session => SESSION_EXTENSION,
        };
        let path = args.out.join(format!(
            "{}-session{}{extension}",
            session.subject, session.session
        ));
        let failed = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
        match args.format {
            ExportFormat::Mcap => {
                let file = File::create(&path).map_err(|e| failed(&e))?;
                let out = reachcast_ros2_bridge::bag::write_session(
                    BufWriter::new(file),
                    session,
                    format,
                    model.as_ref(),
                )
                .map_err(|e| failed(&e))?;
                out.into_inner()
                    .map_err(|e| failed(&e.into_error()))?
                    .sync_all()
                    .map_err(|e| failed(&e))?;
            }
            ExportFormat::Session => write_session(session, &path)?,
        }
        let bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
        println!(
            "[{}/{}] {} ({:.0} s, {} frames, {} trials, {:.0} kB)",
            i + 1,
            sessions.len(),
            path.display(),
            session.duration_s(),
            session.frames.len(),
            session.trials.len(),
            bytes as f64 / 1e3
        );
    }
    println!(
        "{} sessions written to {} in {:.1} s",
        sessions.len(),
        args.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
