//! `reachcast replay-eval`: held-out recordings through the live processes, scored like test-model.

use clap::Args;
use reachcast_evaluation::test::score_live;
use reachcast_motion::model::Model;
use reachcast_subscribers::pipeline::Faults;

use crate::data::DataArgs;
use crate::replay::{FaultArgs, record, replay};

/// Options of `reachcast replay-eval`.
#[derive(Debug, Args)]
pub struct ReplayEvalArgs {
    /// The model file.
    #[arg(long)]
    model: std::path::PathBuf,
    #[command(flatten)]
    data: DataArgs,
    /// Replay at the recordings' rate instead of as fast as the chain takes the frames.
    #[arg(long)]
    paced: bool,
    /// Print one JSON object with a `live` block (the keys of `test-model --json`'s) and a `faults`
    /// block (restarts per process, exits, frames sent and lost, stale commands, `clean`).
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    faults: FaultArgs,
}

/// Runs `replay-eval`.
pub fn run(args: &ReplayEvalArgs) -> Result<(), Box<dyn std::error::Error>> {
    // Read (and checked) once up front: a model that does not fit fails before any replay.
    let model = Model::load(&args.model)?;
    let subjects = args.data.subjects()?;
    let scratch = std::env::temp_dir().join(format!("reachcast-replay-{}", std::process::id()));
    let mut records = Vec::new();
    let mut faults = Faults::default();
    for subject in &subjects {
        let mut per_session = Vec::new();
        for session in &subject.sessions {
            if !args.json {
                eprintln!(
                    "replaying {} session {} ({} frames)",
                    session.subject,
                    session.session,
                    session.frames.len()
                );
            }
            let replayed = replay(session, &args.model, &scratch, args.paced, None, |_| {})?;
            if !args.json && !replayed.faults.clean {
                eprintln!("  {}", replayed.faults);
            }
            faults.add(&replayed.faults);
            per_session.push(record(&replayed.observed, session.frames.len()));
        }
        records.push(per_session);
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let live = score_live(&model, &subjects, &records)?;
    if args.json {
        println!("{}", serde_json::json!({ "live": live, "faults": faults }));
    } else {
        println!(
            "live (processes): {} commands, {:.1} % correct, {:.0} ± {:.0} ms after onset ({} movements' first command right, median {:.0} ms); HMM agreement {:.1} %; {:.1} % of {} FSM transitions wrong",
            live.decisions,
            100.0 * live.accuracy,
            live.mean_decision_ms,
            live.std_decision_ms,
            live.first_right,
            live.median_first_right_ms,
            100.0 * live.hmm_agreement,
            100.0 * live.wrong_transitions,
            live.transitions
        );
        println!("{faults}");
    }
    args.faults.check(&faults)?;
    Ok(())
}
