//! `reachcast test-model`: a trained model on other recordings.

use clap::Args;
use reachcast_evaluation::test::{PERCENTS, live, segmented};
use reachcast_motion::model::Model;

use crate::data::{DataArgs, th_r_words};

/// Options of `reachcast test-model`.
#[derive(Debug, Args)]
pub struct TestModelArgs {
    /// The model file.
    #[arg(long)]
    model: std::path::PathBuf,
    #[command(flatten)]
    data: DataArgs,
    /// Print one JSON object (`segmented` and `live` blocks, and `training`: how the model was
    /// trained and what cross-validation expected, or null for a model that does not say) instead
    /// of a summary.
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
            serde_json::json!({ "segmented": segmented, "live": live, "training": model.training })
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
    let hindsight = &segmented.hindsight;
    println!(
        "  in hindsight, {} on these movements: th_r = {}, th_s = {:.0} → {:.1} % in {:.0} ms, {}",
        if model.training.is_some() {
            "the same selection"
        } else {
            "the paper's selection (the model records no training)"
        },
        th_r_words(model.rule.accumulation, hindsight.cell.ratio_threshold),
        hindsight.cell.sum_threshold,
        100.0 * hindsight.cell.accuracy,
        1e3 * hindsight.cell.time_s,
        hindsight.describe()
    );
    if let Some(training) = &model.training {
        let (expected, here) = (&training.expected, &segmented.rule);
        println!(
            "  cross-validated in training ({} {} folds, {} movements): {:.1} ± {:.1} % in {:.0} ms; here {:+.1} points, {:+.0} ms",
            training.folds,
            training.split,
            training.movements,
            100.0 * expected.accuracy,
            100.0 * expected.accuracy_std,
            expected.decision_ms,
            100.0 * (here.accuracy - expected.accuracy),
            1e3 * here.time_s - expected.decision_ms
        );
    }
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
