//! `reachcast test-model`: a trained model on other recordings.

use clap::Args;
use reachcast_evaluation::test::{PERCENTS, live, segmented};
use reachcast_motion::model::Model;

use crate::data::DataArgs;

/// Options of `reachcast test-model`.
#[derive(Debug, Args)]
pub struct TestModelArgs {
    /// The model file.
    #[arg(long)]
    model: std::path::PathBuf,
    #[command(flatten)]
    data: DataArgs,
    /// Print one JSON object (`segmented` and `live` blocks) instead of a summary.
    #[arg(long)]
    json: bool,
}

/// Runs `test-model`.
pub fn run(args: &TestModelArgs) -> Result<(), Box<dyn std::error::Error>> {
    let model = Model::load(&args.model)?;
    let subjects = args.data.subjects()?;
    let segmented = segmented(&model, &subjects)?;
    let live = live(&model, &subjects)?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "segmented": segmented, "live": live })
        );
        return Ok(());
    }
    println!(
        "segmented: {} movements, {:.1} % correct, decided {:.0} ± {:.0} ms after onset ({} undecided); at 10/20/30/50/100 % of the movement: {}",
        segmented.movements,
        100.0 * segmented.accuracy,
        segmented.mean_decision_ms,
        segmented.std_decision_ms,
        segmented.undecided,
        PERCENTS
            .iter()
            .map(|p| format!("{:.1} %", 100.0 * segmented.accuracy_at_pct[&p.to_string()]))
            .collect::<Vec<_>>()
            .join(" / ")
    );
    println!(
        "live: {} commands, {:.1} % correct, {:.0} ± {:.0} ms after onset ({} movements' first command right, {:.0} ms after onset, median {:.0} ms); {} outside movements, {} movements without a command; HMM agrees with the segmentation on {:.1} % of frames; {:.1} % of {} FSM transitions wrong",
        live.decisions,
        100.0 * live.accuracy,
        live.mean_decision_ms,
        live.std_decision_ms,
        live.first_right,
        live.mean_first_right_ms,
        live.median_first_right_ms,
        live.outside_movements,
        live.missed_movements,
        100.0 * live.hmm_agreement,
        100.0 * live.wrong_transitions,
        live.transitions
    );
    Ok(())
}
