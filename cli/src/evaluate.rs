//! `reachcast evaluate`: the paper's offline figures and tables for a folder of recordings.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use reachcast_evaluation::report::{
    CURVE_PERCENTS, ClassSetReport, StepTime, TABLE_PERCENTS, class_set, class_sets,
};
use reachcast_latency::time_online_chain;
use reachcast_motion::reduce::ReducerKind;

use crate::data::{DataArgs, FitArgs};
use reachcast_latency::plot::register_font;

use crate::figures::{accuracy_curves, heat_map};

/// Options of `reachcast evaluate`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    #[command(flatten)]
    data: DataArgs,
    #[command(flatten)]
    fit: FitArgs,
    /// Folder for the figures, tables, `index.md` and `summary.json` (created if missing).
    #[arg(long)]
    out: PathBuf,
}

fn slug(name: &str) -> String {
    name.replace(' ', "-")
}

/// Runs `evaluate`.
pub fn run(args: &EvaluateArgs) -> Result<(), Box<dyn std::error::Error>> {
    let started = Instant::now();
    let subjects = args.data.subjects()?;
    let sets = class_sets(subjects)?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    register_font()?;
    let total: usize = sets
        .iter()
        .map(|set| set.subjects.len() * ReducerKind::ALL.len() * args.fit.folds)
        .sum();
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "cross-validating [{bar:40}] {pos}/{len} folds {elapsed} (eta {eta})",
        )
        .expect("valid template"),
    );
    let mut reports = Vec::new();
    for set in &sets {
        reports.push(class_set(
            set,
            args.fit.folds,
            args.fit.direction(),
            &|| bar.inc(1),
            &|model, recordings| {
                let s = time_online_chain(model, recordings).summary();
                StepTime {
                    steps: s.count,
                    p50_us: s.p50.as_secs_f64() * 1e6,
                    p99_us: s.p99.as_secs_f64() * 1e6,
                }
            },
        )?);
    }
    bar.finish_and_clear();

    let mut index = String::new();
    writeln!(index, "# Offline evaluation\n")?;
    writeln!(
        index,
        "Data: `{}`, {} subject(s); {}-fold stratified cross-validation per subject; the offline segmentation gives the movements and their onsets. Made in {:.0} s.\n",
        args.data.data.display(),
        reports[0].subjects.len(),
        args.fit.folds,
        started.elapsed().as_secs_f64()
    )?;
    for report in &reports {
        write_set(report, &args.out, &mut index)?;
    }
    write_comparison(&reports, &args.out, &mut index)?;
    std::fs::write(args.out.join("index.md"), index)?;
    std::fs::write(
        args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary(&reports))?,
    )?;
    println!(
        "report written to {} ({:.0} s)",
        args.out.join("index.md").display(),
        started.elapsed().as_secs_f64()
    );
    for report in &reports {
        let fda = &report.curves[ReducerKind::ALL
            .iter()
            .position(|&k| k == ReducerKind::Fda)
            .expect("listed")];
        let top = report.comparison.last().expect("confidences");
        println!(
            "  {}: FDA accuracy at 20/50/100 % of the movement {:.1} / {:.1} / {:.1} %; at {:.0} % confidence {:.1} % after {:.0} ms ({:.0} % of the movement)",
            report.name,
            100.0 * fda.mean[1],
            100.0 * fda.mean[4],
            100.0 * fda.mean[9],
            100.0 * top.confidence,
            100.0 * top.accuracy.0,
            1e3 * top.time_s.0,
            100.0 * top.share_of_movement
        );
    }
    Ok(())
}

fn write_set(
    report: &ClassSetReport,
    out: &Path,
    index: &mut String,
) -> Result<(), Box<dyn std::error::Error>> {
    let slug = slug(&report.name);
    let figure = format!("accuracy-{slug}.png");
    accuracy_curves(report, &out.join(&figure))?;
    writeln!(
        index,
        "## {} ({})\n",
        report.name,
        report.classes.join(", ")
    )?;
    writeln!(index, "![accuracy along the movement]({figure})\n")?;

    let mut csv = String::from("reducer,percent,mean,std");
    for s in &report.subjects {
        write!(csv, ",{s}")?;
    }
    csv.push('\n');
    writeln!(
        index,
        "| reducer | {} |",
        CURVE_PERCENTS.map(|p| format!("{p} %")).join(" | ")
    )?;
    writeln!(index, "|---|{}", "---|".repeat(CURVE_PERCENTS.len()))?;
    for curve in &report.curves {
        let cells: Vec<String> = curve
            .mean
            .iter()
            .zip(&curve.std)
            .map(|(m, s)| format!("{:.1} ± {:.1}", 100.0 * m, 100.0 * s))
            .collect();
        writeln!(
            index,
            "| {} | {} |",
            curve.reducer.name(),
            cells.join(" | ")
        )?;
        for (i, p) in CURVE_PERCENTS.iter().enumerate() {
            write!(
                csv,
                "{},{p},{:.4},{:.4}",
                curve.reducer.name(),
                curve.mean[i],
                curve.std[i]
            )?;
            for subject in &curve.per_subject {
                write!(csv, ",{:.4}", subject[i])?;
            }
            csv.push('\n');
        }
    }
    std::fs::write(out.join(format!("accuracy-{slug}.csv")), csv)?;

    let (acc, time) = (
        format!("grid-accuracy-{slug}.png"),
        format!("grid-time-{slug}.png"),
    );
    let subject = &report.subjects[0];
    heat_map(
        &report.grid,
        &report.first_subject_grid,
        |c| c.accuracy,
        &format!(
            "{} — {subject}, FDA: cross-validated accuracy [%] for each (th_r, th_s)",
            report.name
        ),
        &out.join(&acc),
    )?;
    heat_map(
        &report.grid,
        &report.first_subject_grid,
        |c| 1e3 * c.time_s,
        &format!(
            "{} — {subject}, FDA: mean time from onset to decision [ms] for each (th_r, th_s)",
            report.name
        ),
        &out.join(&time),
    )?;
    writeln!(
        index,
        "\nThe grid of subject {subject} (FDA):\n\n![grid accuracy]({acc})\n![grid time]({time})\n"
    )?;

    let confidence = *report.confidences.last().expect("confidences");
    writeln!(
        index,
        "Selected thresholds per subject at {:.0} % confidence (FDA):\n",
        100.0 * confidence
    )?;
    writeln!(
        index,
        "| subject | th_r | th_s | acc. [%] | time [s] | % of movement | confidence met |"
    )?;
    writeln!(index, "|---|---|---|---|---|---|---|")?;
    let mut csv = String::from(
        "subject,confidence,th_r,th_s,accuracy,accuracy_std,time_s,time_std_s,share_of_movement,met\n",
    );
    for s in &report.selections {
        for sel in &s.selections {
            let c = sel.cell;
            writeln!(
                csv,
                "{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{}",
                s.subject,
                sel.confidence,
                c.ratio_threshold,
                c.sum_threshold,
                c.accuracy,
                c.accuracy_std,
                c.time_s,
                c.time_std_s,
                c.share_of_movement,
                sel.met
            )?;
        }
        let sel = s.selections.last().expect("confidences");
        let c = sel.cell;
        writeln!(
            index,
            "| {} | {:.2} | {:.0} | {:.1} ± {:.1} | {:.2} ± {:.2} | {:.0} % | {} |",
            s.subject,
            c.ratio_threshold,
            c.sum_threshold,
            100.0 * c.accuracy,
            100.0 * c.accuracy_std,
            c.time_s,
            c.time_std_s,
            100.0 * c.share_of_movement,
            if sel.met { "yes" } else { "no" }
        )?;
    }
    std::fs::write(out.join(format!("thresholds-{slug}.csv")), csv)?;
    index.push('\n');
    Ok(())
}

fn write_comparison(
    reports: &[ClassSetReport],
    out: &Path,
    index: &mut String,
) -> Result<(), Box<dyn std::error::Error>> {
    writeln!(index, "## Comparison (FDA, means over subjects)\n")?;
    writeln!(
        index,
        "| classes | req. conf. | acc. [%] | time [s] | % of movement | subjects meeting it | corr. class. at {} | proc. time per step |",
        TABLE_PERCENTS.map(|p| format!("{p} %")).join(" / ")
    )?;
    writeln!(index, "|---|---|---|---|---|---|---|---|")?;
    let mut csv = String::from(
        "classes,confidence,accuracy,accuracy_std,time_s,time_std_s,share_of_movement,subjects_met,correct_20,correct_40,correct_60,step_p50_us,step_p99_us\n",
    );
    for r in reports {
        let correct = r
            .correct_at
            .iter()
            .map(|c| format!("{:.1} %", 100.0 * c))
            .collect::<Vec<_>>()
            .join(" / ");
        for row in &r.comparison {
            writeln!(
                index,
                "| {} | {:.0} % | {:.1} ± {:.1} | {:.2} ± {:.2} | {:.0} % | {}/{} | {correct} | p50 {:.2} µs, p99 {:.2} µs |",
                r.name,
                100.0 * row.confidence,
                100.0 * row.accuracy.0,
                100.0 * row.accuracy.1,
                row.time_s.0,
                row.time_s.1,
                100.0 * row.share_of_movement,
                row.subjects_met,
                r.subjects.len(),
                r.step_time.p50_us,
                r.step_time.p99_us
            )?;
            writeln!(
                csv,
                "{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{},{:.4},{:.4},{:.4},{:.3},{:.3}",
                r.name,
                row.confidence,
                row.accuracy.0,
                row.accuracy.1,
                row.time_s.0,
                row.time_s.1,
                row.share_of_movement,
                row.subjects_met,
                r.correct_at[0],
                r.correct_at[1],
                r.correct_at[2],
                r.step_time.p50_us,
                r.step_time.p99_us
            )?;
        }
    }
    std::fs::write(out.join("comparison.csv"), csv)?;
    writeln!(
        index,
        "\nTime is from the segmentation's onset to the decision; a movement that the rule never decides counts as wrong, with its whole duration. Processing time: one predictor + decision step with the first subject's model, over its recordings."
    )?;
    Ok(())
}

fn summary(reports: &[ClassSetReport]) -> serde_json::Value {
    let sets: Vec<serde_json::Value> = reports
        .iter()
        .map(|r| {
            let curves: serde_json::Map<String, serde_json::Value> = r
                .curves
                .iter()
                .map(|c| {
                    let at: serde_json::Map<String, serde_json::Value> = CURVE_PERCENTS
                        .iter()
                        .zip(&c.mean)
                        .map(|(p, m)| (p.to_string(), serde_json::json!(m)))
                        .collect();
                    (c.reducer.name().to_string(), serde_json::Value::Object(at))
                })
                .collect();
            serde_json::json!({
                "name": r.name,
                "classes": r.classes,
                "subjects": r.subjects,
                "accuracy_at_pct": curves,
                "comparison": r.comparison,
                "correct_at_pct": TABLE_PERCENTS.iter().zip(&r.correct_at).map(|(p, c)| (p.to_string(), serde_json::json!(c))).collect::<serde_json::Map<_, _>>(),
                "step_time_us": { "p50": r.step_time.p50_us, "p99": r.step_time.p99_us, "steps": r.step_time.steps },
            })
        })
        .collect();
    serde_json::json!({ "class_sets": sets })
}
