//! `reachcast export`: sessions of any source written as rosbag2 MCAP files or as session files.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use reachcast_datasets::format::{SESSION_EXTENSION, write_session};
use reachcast_datasets::rosbag::MCAP_EXTENSION;
use reachcast_datasets::{RecordingFormat, Session};
use reachcast_motion::model::Model;
use reachcast_ros2_bridge::bag::write_session as write_session_mcap;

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

/// A session's file name: `<subject>-session<N><extension>`, with every character of the subject
/// that is not a letter, digit, `-`, `_` or `.` replaced by `_` (a subject comes from the data).
fn file_name(subject: &str, session: u32, extension: &str) -> String {
    let subject: String = subject
        .chars()
        .map(|c| match c {
            c if c.is_alphanumeric() || matches!(c, '-' | '_' | '.') => c,
            _ => '_',
        })
        .collect();
    format!("{subject}-session{session}{extension}")
}

/// Runs `export`.
pub fn run(args: &ExportArgs) -> Result<(), Box<dyn std::error::Error>> {
    if args.model.is_some() && args.format != ExportFormat::Mcap {
        return Err("--model replays sessions into MCAP files: it needs --format mcap".into());
    }
    let model = args.model.as_ref().map(Model::load).transpose()?;
    let (format, sessions) = args.data.sessions()?;
    let extension = match args.format {
        ExportFormat::Mcap => MCAP_EXTENSION,
        ExportFormat::Session => SESSION_EXTENSION,
    };
    let names: Vec<String> = sessions
        .iter()
        .map(|s| file_name(&s.subject, s.session, extension))
        .collect();
    // Everything that can be refused is, before a file is written.
    for (i, (session, name)) in sessions.iter().zip(&names).enumerate() {
        if names[..i].contains(name) {
            return Err(format!("two sessions would both be written as {name}").into());
        }
        if let Some(model) = &model {
            model
                .check_rate(session.sample_rate_hz)
                .map_err(|e| format!("{} session {}: {e}", session.subject, session.session))?;
        }
    }
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let started = Instant::now();
    for (i, (session, name)) in sessions.iter().zip(&names).enumerate() {
        let path = args.out.join(name);
        // Written beside, then renamed: a failure leaves no partial file for a later open to trip on.
        let partial = args.out.join(format!(".{name}.partial"));
        let written = match args.format {
            ExportFormat::Mcap => write_mcap(&partial, session, format, model.as_ref()),
            ExportFormat::Session => write_session(session, &partial).map_err(|e| e.to_string()),
        }
        .and_then(|()| std::fs::rename(&partial, &path).map_err(|e| e.to_string()));
        if let Err(e) = written {
            let _ = std::fs::remove_file(&partial);
            return Err(format!("{}: {e}", path.display()).into());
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

/// Writes `session` to `path` as an MCAP file, synced to the disk.
fn write_mcap(
    path: &Path,
    session: &Session,
    format: RecordingFormat,
    model: Option<&Model>,
) -> Result<(), String> {
    let file = File::create(path).map_err(|e| e.to_string())?;
    let out = write_session_mcap(BufWriter::new(file), session, format, model)
        .map_err(|e| e.to_string())?;
    let file = out.into_inner().map_err(|e| e.into_error().to_string())?;
    file.sync_all().map_err(|e| e.to_string())
}
