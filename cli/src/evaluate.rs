//! `reachcast evaluate`: the paper's offline figures and tables for a folder of recordings.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use reachcast_evaluation::fit::TrainingParams;
use reachcast_evaluation::folds::Split;
use reachcast_evaluation::intention::{self, IntentionScore, VARIANTS};
use reachcast_evaluation::peer::{self, PeerReport};
use reachcast_evaluation::report::{
    CURVE_PERCENTS, ClassSetReport, EvaluateParams, ReducerChoiceRow, StepTime, TABLE_PERCENTS,
    class_set, class_sets, folds_of,
};
use reachcast_evaluation::train::ALONG_PERCENTS;
use reachcast_latency::time_online_chain;
use reachcast_motion::reduce::{ReducerKind, ReducerParams};

use crate::data::{DataArgs, Defaults, FitArgs};
use reachcast_latency::plot::register_font;

use crate::figures::{accuracy_curves, front, heat_map};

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
    /// A Python with scikit-learn (`pip install -r tools/reference/requirements.txt`): runs the
    /// scikit-learn build of the same method on the same folds and draws its front beside
    /// reachcast's. Without it the movements are written for the peer to be run by hand.
    #[arg(long, env = "REACHCAST_SKLEARN_PYTHON")]
    peer_python: Option<PathBuf>,
}

fn slug(name: &str) -> String {
    name.replace(' ', "-")
}

/// Every reducer's rule, in words: `none 71.0 % in 130 ms; pca …`.
fn reducer_rules(choice: &ReducerChoiceRow) -> String {
    choice
        .rules
        .iter()
        .map(|(kind, s)| {
            format!(
                "{} {:.1} % in {:.0} ms",
                kind.name(),
                100.0 * s.cell.accuracy,
                1e3 * s.cell.time_s
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// Runs `evaluate`.
pub fn run(args: &EvaluateArgs) -> Result<(), Box<dyn std::error::Error>> {
    let started = Instant::now();
    let subjects = args.data.subjects()?;
    let sets = class_sets(subjects)?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    register_font()?;
    let total: usize = sets.iter().map(|set| folds_of(set, args.fit.folds)).sum();
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "cross-validating [{bar:40}] {pos}/{len} folds {elapsed} (eta {eta})",
        )
        .expect("valid template"),
    );
    let params = EvaluateParams {
        folds: args.fit.folds,
        direction: args.fit.direction(&Defaults::PAPER),
        split: args.fit.split,
        max_decision_s: args.fit.max_decision_s(&Defaults::PAPER),
    };
    let mut reports = Vec::new();
    for set in &sets {
        reports.push(class_set(
            set,
            &params,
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
    // Motion intention does not depend on the class set: held to the segmentation of every
    // recording, on the set with all the classes.
    let intention = intention::compare(
        &sets.last().expect("one set at least").subjects,
        &TrainingParams::demo(ReducerParams::new(ReducerKind::Fda)),
    )?;
    let mut peers = Vec::new();
    for (set, report) in sets.iter().zip(&reports) {
        let movements = args
            .out
            .join(format!("movements-{}.csv", slug(&report.name)));
        std::fs::write(
            &movements,
            peer::movements_csv(&set.subjects[0], &report.first_subject_folds),
        )?;
        // A peer that cannot run costs its figure's line, not the evaluation.
        peers.push(args.peer_python.as_ref().and_then(|python| {
            run_peer(python, &movements, report, &args.fit, &args.out)
                .inspect_err(|e| {
                    eprintln!("{}: the scikit-learn peer is left out: {e}", report.name)
                })
                .ok()
        }));
    }

    let mut index = String::new();
    writeln!(index, "# Offline evaluation\n")?;
    writeln!(
        index,
        "Data: `{}`, {} subject(s); {}-fold {} cross-validation per subject; the offline segmentation gives the movements and their onsets. Made in {:.0} s.\n",
        args.data.data.display(),
        reports[0].subjects.len(),
        args.fit.folds,
        reports[0].splits[0].split.name(),
        started.elapsed().as_secs_f64()
    )?;
    for (report, peer) in reports.iter().zip(&peers) {
        write_set(report, &args.out, &mut index)?;
        write_front(report, peer.as_ref(), &args.out, &mut index)?;
    }
    write_intention(&intention, &mut index)?;
    write_comparison(&reports, &args.out, &mut index)?;
    std::fs::write(args.out.join("index.md"), index)?;
    std::fs::write(
        args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary(&reports, &peers, &intention))?,
    )?;
    println!(
        "report written to {} ({:.0} s)",
        args.out.join("index.md").display(),
        started.elapsed().as_secs_f64()
    );
    for report in &reports {
        let fda = report
            .curves
            .iter()
            .find(|curve| curve.reducer == ReducerKind::Fda)
            .expect("FDA is compared");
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
        let [used, other] = [&report.splits[0], &report.splits[1]];
        println!(
            "    {} folds: {} % at {} % of the movement; {} folds: {} %",
            used.split.name(),
            percents(&used.accuracy_along),
            ALONG_PERCENTS.map(|p| p.to_string()).join("/"),
            other.split.name(),
            percents(&other.accuracy_along),
        );
        if let Some(choice) = report.reducer_choices.first() {
            println!(
                "    train --reducer auto takes {} for {}: {}",
                choice.reducer.name(),
                choice.subject,
                reducer_rules(choice)
            );
        }
    }
    for (report, peer) in reports.iter().zip(&peers) {
        if let Some(peer) = peer {
            let c = peer.selection.cell;
            println!(
                "  {}, first subject, scikit-learn peer on the same folds: {} % at {} %; its rule {:.1} % after {:.0} ms",
                report.name,
                percents(&ALONG_PERCENTS.map(|p| peer.along(p).unwrap_or(f64::NAN))),
                ALONG_PERCENTS.map(|p| p.to_string()).join("/"),
                100.0 * c.accuracy,
                1e3 * c.time_s
            );
        }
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
                sel.met()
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
            if sel.met() { "yes" } else { "no" }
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

/// Runs the scikit-learn peer on the movements of a class set's first subject, at the set's top
/// confidence and the same budget, and reads its report.
fn run_peer(
    python: &Path,
    movements: &Path,
    report: &ClassSetReport,
    fit: &FitArgs,
    out: &Path,
) -> Result<PeerReport, Box<dyn std::error::Error>> {
    let script = out.join("front_peer.py");
    std::fs::write(&script, peer::SCRIPT)?;
    let written = out.join(format!("peer-{}.json", slug(&report.name)));
    let mut command = std::process::Command::new(python);
    command
        .arg(&script)
        .arg(movements)
        .arg(&written)
        .arg("--confidence")
        .arg(report.confidences.last().expect("confidences").to_string())
        .arg("--max-components")
        .arg(fit.max_components(&Defaults::PAPER).to_string())
        .arg("--n-init")
        .arg(fit.gmm_starts(&Defaults::PAPER).to_string())
        .arg("--reg-covar")
        .arg(fit.reg_covar(&Defaults::PAPER).to_string());
    if let Some(ms) = fit.max_decision_ms(&Defaults::PAPER) {
        command.arg("--max-decision-ms").arg(ms.to_string());
    }
    let run = command.output().map_err(|e| {
        format!(
            "{}: {e}; give a Python with scikit-learn as --peer-python",
            python.display()
        )
    })?;
    if !run.status.success() {
        return Err(format!(
            "the scikit-learn peer failed ({}): {}; install its packages with `pip install -r tools/reference/requirements.txt`",
            run.status,
            String::from_utf8_lossy(&run.stderr).trim()
        )
        .into());
    }
    let text =
        std::fs::read_to_string(&written).map_err(|e| format!("{}: {e}", written.display()))?;
    let peer: PeerReport =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", written.display()))?;
    if peer.movement_folds != report.first_subject_folds {
        return Err(format!(
            "{}: the peer read other folds than reachcast tested; rerun evaluate",
            written.display()
        )
        .into());
    }
    Ok(peer)
}

/// The split comparison and the accuracy-time front of one class set.
fn write_front(
    report: &ClassSetReport,
    peer: Option<&PeerReport>,
    out: &Path,
    index: &mut String,
) -> Result<(), Box<dyn std::error::Error>> {
    let slug = slug(&report.name);
    writeln!(
        index,
        "Cross-validation split (FDA, means over subjects): accuracy along the movement and the rule chosen at {:.0} % confidence. Shuffled (stratified) folds test each movement between training ones; blocked folds test on contiguous runs, as a model is used: on what comes next.\n",
        100.0 * report.confidences.last().expect("confidences")
    )?;
    writeln!(
        index,
        "| split | {} | rule acc. [%] | rule time [ms] |",
        ALONG_PERCENTS.map(|p| format!("{p} %")).join(" | ")
    )?;
    writeln!(
        index,
        "|---|{}---|---|",
        "---|".repeat(ALONG_PERCENTS.len())
    )?;
    let row = |name: &str, along: &[f64], acc: f64, time_s: f64| {
        format!(
            "| {name} | {} | {:.1} | {:.0} |",
            along
                .iter()
                .map(|a| format!("{:.1}", 100.0 * a))
                .collect::<Vec<_>>()
                .join(" | "),
            100.0 * acc,
            1e3 * time_s
        )
    };
    for s in &report.splits {
        writeln!(
            index,
            "{}",
            row(
                s.split.name(),
                &s.accuracy_along,
                s.rule_accuracy,
                s.rule_time_s
            )
        )?;
    }
    let of = |split| {
        report
            .splits
            .iter()
            .find(|s| s.split == split)
            .expect("both splits")
    };
    let (shuffled, blocked) = (of(Split::Stratified), of(Split::Blocked));
    // + 0.0 turns a −0.0 into 0.0.
    let gap: Vec<f64> = (0..ALONG_PERCENTS.len())
        .map(|i| shuffled.accuracy_along[i] - blocked.accuracy_along[i] + 0.0)
        .collect();
    writeln!(
        index,
        "{}",
        row(
            "gap, stratified − blocked",
            &gap,
            shuffled.rule_accuracy - blocked.rule_accuracy + 0.0,
            shuffled.rule_time_s - blocked.rule_time_s + 0.0
        )
    )?;
    if let Some(peer) = peer {
        let along: Vec<f64> = ALONG_PERCENTS
            .iter()
            .map(|&p| peer.along(p).unwrap_or(f64::NAN))
            .collect();
        writeln!(
            index,
            "{}",
            row(
                &format!(
                    "scikit-learn, {} (first subject)",
                    report.splits[0].split.name()
                ),
                &along,
                peer.selection.cell.accuracy,
                peer.selection.cell.time_s
            )
        )?;
    }
    writeln!(index)?;
    for choice in &report.reducer_choices {
        writeln!(
            index,
            "The reducer `train --reducer auto` takes for {} ({} folds; the default for recordings without a protocol): **{}**, {} ({}).",
            choice.subject,
            report.splits[0].split.name(),
            choice.reducer.name(),
            choice.ranking.describe(),
            reducer_rules(choice)
        )?;
    }

    let figure = format!("front-{slug}.png");
    let chosen = report.selections[0].selections.last().expect("confidences");
    front(report, chosen, peer, &out.join(&figure))?;
    writeln!(
        index,
        "\nThe accuracy-time front of subject {} (FDA, {} folds): every (th_r, th_s) of the grid, the cells no other beats on both, and the chosen one ({}){}.\n\n![accuracy-time front]({figure})\n",
        report.subjects[0],
        report.splits[0].split.name(),
        chosen.describe(),
        if peer.is_some() {
            ", beside the scikit-learn build of the same method on the same folds"
        } else {
            "; give `--peer-python` to draw the scikit-learn build of the same method beside it"
        }
    )?;
    let mut csv = String::from("source,th_r,th_s,accuracy,time_s\n");
    for c in &report.first_subject_front {
        writeln!(
            csv,
            "reachcast,{},{},{:.4},{:.4}",
            c.ratio_threshold, c.sum_threshold, c.accuracy, c.time_s
        )?;
    }
    for c in peer.iter().flat_map(|p| &p.front) {
        writeln!(
            csv,
            "scikit-learn,{},{},{:.4},{:.4}",
            c.ratio_threshold, c.sum_threshold, c.accuracy, c.time_s
        )?;
    }
    std::fs::write(out.join(format!("front-{slug}.csv")), csv)?;
    Ok(())
}

/// The intention detectors side by side.
fn write_intention(
    scores: &[IntentionScore],
    index: &mut String,
) -> Result<(), Box<dyn std::error::Error>> {
    writeln!(index, "## Motion intention\n")?;
    writeln!(
        index,
        "Each detector fitted on all but one recording and run online over that one (leave-one-recording-out{}), held to its offline segmentation; means over subjects. A movement is detected when the detector switches from REST to MOTION between {} frames before its segmented onset and its end: the switch that starts the FSM's evidence. Delay is from the segmented onset to that switch (± the subjects' mean standard deviation).\n",
        if scores.iter().all(|s| s.held_out) {
            ""
        } else {
            "; a subject with one recording is fitted and scored on it"
        },
        intention::EARLY_FRAMES
    )?;
    writeln!(
        index,
        "| detector | agreement [%] | movements detected [%] | onset delay [ms] | false onsets per minute |"
    )?;
    writeln!(index, "|---|---|---|---|---|")?;
    for (v, s) in VARIANTS.iter().zip(scores) {
        writeln!(
            index,
            "| {} | {:.1} | {:.1} | {} | {:.1} |",
            v.name,
            100.0 * s.agreement,
            100.0 * s.detected,
            match (s.onset_delay_ms, s.onset_delay_std_ms) {
                (Some(m), Some(sd)) => format!("{m:.0} ± {sd:.0}"),
                _ => "—".into(),
            },
            s.false_onsets_per_min
        )?;
    }
    index.push('\n');
    Ok(())
}

fn summary(
    reports: &[ClassSetReport],
    peers: &[Option<PeerReport>],
    intention: &[IntentionScore],
) -> serde_json::Value {
    let sets: Vec<serde_json::Value> = reports
        .iter()
        .zip(peers)
        .map(|(r, peer)| {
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
                "splits": r.splits,
                "first_subject_front": r.first_subject_front,
                "first_subject_selection": r.selections[0].selections.last(),
                "reducer_choices": r.reducer_choices,
                "peer": peer.as_ref().map(|p| serde_json::json!({
                    "peer": p.peer,
                    "accuracy_along": p.accuracy_along,
                    "selection": { "th_r": p.selection.cell.ratio_threshold, "th_s": p.selection.cell.sum_threshold, "accuracy": p.selection.cell.accuracy, "time_s": p.selection.cell.time_s, "choice": p.selection.choice },
                })),
            })
        })
        .collect();
    let intention: Vec<serde_json::Value> = VARIANTS
        .iter()
        .zip(intention)
        .map(|(v, s)| serde_json::json!({ "variant": v.name, "order": v.order, "detector": v.detector, "score": s }))
        .collect();
    serde_json::json!({ "class_sets": sets, "intention": intention })
}

/// Shares as percentages, `a / b / c`.
fn percents(shares: &[f64]) -> String {
    shares
        .iter()
        .map(|a| format!("{:.1}", 100.0 * a))
        .collect::<Vec<_>>()
        .join(" / ")
}
