//! `latency`: runs the real four-process chain under the supervisor and reports the latency of
//! every stage and hop, from the timestamps the messages carry.
//!
//! ```sh
//! latency --paced 60                      # 6000 frames at 100 Hz over iceoryx2
//! latency --afap 1000000                  # a million frames as fast as the chain takes them
//! latency --paced 60 --afap 200000 --compare   # iceoryx2 blocking / spinning / Unix sockets, ± load
//! latency --paced 5 --verify              # bring-up check: exit 1 if a step's p99.9 > 3 ms
//! ```

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, SystemTime};

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_evaluation::fit::{TrainingParams, fit_on_sessions};
use reachcast_latency::chain::{self, Measured, Pacing, Variant, Wait};
use reachcast_latency::plot::percentile_plot;
use reachcast_latency::report::{
    BenchReport, Machine, RunReport, crossings, crossings_table, over_budget, ratios, ratios_table,
};
use reachcast_latency::stages::{END_TO_END, Kind};
use reachcast_motion::reduce::{ReducerKind, ReducerParams};

/// Measures the sensor → predictor → fsm → robot-driver chain: per-step processing of predictor and
/// fsm, each hop, end to end, and each process's wake-up delay, as HDR histograms. Writes a table,
/// `latency.json`, the processes' HDR interval logs (`<run>/*.hlog`) and percentile plots
/// (`*.png`) to the output folder.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Paced at the session's 100 Hz for this many seconds (the default: 10).
    #[arg(long, value_name = "SECONDS")]
    paced: Option<f64>,
    /// As fast as the chain takes frames (one in flight), for this many frames.
    #[arg(long, value_name = "FRAMES")]
    afap: Option<usize>,
    /// How messages travel: iceoryx2 or uds (Unix datagram sockets).
    #[arg(long, default_value = "iceoryx2", value_parser = ["iceoryx2", "uds"])]
    transport: String,
    /// With iceoryx2: spin this many µs before each blocking wait and around each message's and
    /// tick's due time (at most 1000).
    #[arg(long, value_name = "US")]
    spin_us: Option<u64>,
    /// Load the other core with a CPU hog during each run (with `--compare`: only loaded runs).
    #[arg(long)]
    hog: bool,
    /// Keep the chain's CPUs from idling with idle-priority spinners (what `idle=poll` does on a
    /// control PC), so no hop waits for a CPU to wake.
    #[arg(long)]
    warm: bool,
    /// Run iceoryx2 blocking, iceoryx2 spinning (with `--spin-us`) and Unix sockets, one after
    /// the other for each mode — without and with the hog, or only with it under `--hog` — and
    /// report the iceoryx2 / uds ratios.
    #[arg(long)]
    compare: bool,
    /// Exit 1, naming the stage, when a per-step p99.9 exceeds this budget (`3ms`, `500us`).
    #[arg(long, value_name = "BUDGET", num_args = 0..=1, default_missing_value = "3ms", value_parser = parse_duration)]
    verify: Option<Duration>,
    /// The model the chain runs; by default a 4-class model trained on the simulator, kept in
    /// the output folder and reused.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Where the reports go.
    #[arg(long, default_value = "target/reachcast-latency")]
    out: PathBuf,
    /// After each paced run, the same run as on two hosts: the sensor and a `ros2-bridge out` in
    /// one isolation, a `ros2-bridge in` and the stages in another (`config/two-hosts/`), the
    /// frames crossing on ROS 2 (DDS over loopback); reports the way across beside the one host's.
    #[arg(long)]
    two_hosts: bool,
    /// Only the summary: no per-run tables.
    #[arg(long)]
    quiet: bool,
}

/// `3ms`, `500us`, `2s`, or a number of milliseconds.
fn parse_duration(text: &str) -> Result<Duration, String> {
    let text = text.trim();
    let split = text
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(text.len());
    let (number, unit) = text.split_at(split);
    let value: f64 = number
        .parse()
        .map_err(|_| format!("{text:?} is not a duration like 3ms or 500us"))?;
    let seconds = match unit.trim() {
        "" | "ms" => value / 1e3,
        "us" | "µs" => value / 1e6,
        "s" => value,
        other => return Err(format!("unknown unit {other:?}: use s, ms or us")),
    };
    Duration::try_from_secs_f64(seconds)
        .ok()
        .filter(|d| !d.is_zero())
        .ok_or_else(|| format!("{text:?} is not a positive duration"))
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("latency: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The rate of the simulated session the chain replays.
const RATE_HZ: f64 = 100.0;

fn run(args: &Args) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let variants = variants(args)?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))?;
    std::fs::create_dir_all(&args.out)?;
    let model = match &args.model {
        Some(path) => path.clone(),
        None => demo_model(&args.out)?,
    };

    let mut reports = Vec::new();
    for (i, variant) in variants.iter().enumerate() {
        let bar = progress_bar(*variant, i, variants.len());
        let measured = chain::run(&model, *variant, &args.out, &stop, &mut |frames| {
            bar.set_position(frames)
        });
        bar.finish_and_clear();
        let measured = measured?;
        let report = RunReport::of(&measured);
        if !args.quiet {
            println!("{}", report.table());
        }
        plot_run(&measured, &report, &args.out)?;
        reports.push(report);
    }

    let ratios = ratios(&reports);
    if !ratios.is_empty() {
        println!("{}", ratios_table(&ratios));
    }
    let crossings = crossings(&reports);
    if !crossings.is_empty() {
        println!("{}", crossings_table(&crossings));
    }
    if reports.len() > 1 {
        let series: Vec<(String, &_)> = reports
            .iter()
            .flat_map(|r| {
                r.latencies()
                    .iter()
                    .filter(|(s, _)| s.name == END_TO_END)
                    .map(move |(_, l)| (r.name.clone(), l))
            })
            .collect();
        let path = args.out.join("end-to-end.png");
        percentile_plot(&path, "sensor → robot-driver, every run", &series)?;
        println!("end to end, every run: {}", path.display());
    }
    for r in &reports {
        if let Some(p) = r.stage(END_TO_END) {
            println!(
                "{:<28} sensor → robot-driver p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs (n = {}){}",
                r.name,
                p.p50_ns as f64 / 1e3,
                p.p99_ns as f64 / 1e3,
                p.p999_ns as f64 / 1e3,
                p.count,
                if r.two_hosts {
                    ", from the frame's arrival on the robot PC"
                } else {
                    ""
                }
            );
        }
    }
    let over = args.verify.map(|b| over_budget(&reports, b));
    let json = BenchReport {
        unix_time_s: SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
        machine: Machine::this(),
        budget_ns: args.verify.map(|b| b.as_nanos() as u64),
        runs: reports,
        ratios,
        crossings,
    };
    let path = args.out.join("latency.json");
    std::fs::write(&path, serde_json::to_string_pretty(&json)?)?;
    println!("report: {}", path.display());

    match (args.verify, over) {
        (Some(budget), Some(over)) if !over.is_empty() => {
            for o in &over {
                eprintln!(
                    "latency: over budget: {} p99.9 {:.3} ms > {:.3} ms ({})",
                    o.stage,
                    o.p999.as_secs_f64() * 1e3,
                    budget.as_secs_f64() * 1e3,
                    o.run
                );
            }
            Ok(ExitCode::FAILURE)
        }
        (Some(budget), _) => {
            println!(
                "verify: every per-step p99.9 within {:.3} ms",
                budget.as_secs_f64() * 1e3
            );
            Ok(ExitCode::SUCCESS)
        }
        _ => Ok(ExitCode::SUCCESS),
    }
}

/// The runs the options ask for, in the order they run.
fn variants(args: &Args) -> Result<Vec<Variant>, String> {
    let mut pacings = Vec::new();
    let paced = args.paced.or(if args.afap.is_none() {
        Some(10.0)
    } else {
        None
    });
    if let Some(seconds) = paced {
        let frames = (seconds * RATE_HZ).round();
        // Also refuses NaN.
        if frames.is_nan() || frames < 1.0 {
            return Err(format!("--paced {seconds}: at least 0.01 s"));
        }
        pacings.push(Pacing::Paced(frames as usize));
    }
    if let Some(frames) = args.afap {
        if frames == 0 {
            return Err("--afap 0: at least one frame".into());
        }
        pacings.push(Pacing::AsFastAsPossible(frames));
    }
    if args.spin_us.is_some_and(|us| us > 1000) {
        return Err("--spin-us: at most 1000".into());
    }
    let uds = args.transport == "uds";
    if uds && args.spin_us.is_some() {
        return Err(
            "--spin-us is for iceoryx2: a Unix socket cannot be checked without a system call"
                .into(),
        );
    }
    let waits = if args.compare {
        let spin = args.spin_us.map(Wait::Spin);
        [Some(Wait::Block), spin, Some(Wait::Uds)]
            .into_iter()
            .flatten()
            .collect()
    } else if uds {
        vec![Wait::Uds]
    } else {
        vec![args.spin_us.map_or(Wait::Block, Wait::Spin)]
    };
    let hogs: &[bool] = if args.compare && !args.hog {
        &[false, true]
    } else if args.hog {
        &[true]
    } else {
        &[false]
    };
    let mut variants = Vec::new();
    for &pacing in &pacings {
        for &hog in hogs {
            for &wait in &waits {
                let one_host = Variant {
                    wait,
                    pacing,
                    hog,
                    warm: args.warm,
                    two_hosts: false,
                };
                variants.push(one_host);
                // Lock-step needs the FSM's statuses back at the sensor, which do not cross.
                if args.two_hosts && matches!(pacing, Pacing::Paced(_)) {
                    variants.push(Variant {
                        two_hosts: true,
                        ..one_host
                    });
                }
            }
        }
    }
    Ok(variants)
}

/// A 4-class FDA model of a simulated subject, trained once into `out`.
fn demo_model(out: &Path) -> Result<PathBuf, Box<dyn std::error::Error>> {
    let path = out.join("model.json");
    if path.exists() {
        return Ok(path);
    }
    eprintln!("latency: training a 4-class model on the simulator …");
    let sessions = simulate_subject(
        0,
        &SimParams {
            classes: 4,
            sessions: 4,
            repetitions: 5,
            seed: 1,
        },
    )?;
    let model = fit_on_sessions(
        &sessions,
        &TrainingParams::demo(ReducerParams::new(ReducerKind::Fda)),
    )?;
    model.save(&path)?;
    Ok(path)
}

fn progress_bar(variant: Variant, i: usize, of: usize) -> ProgressBar {
    let bar = ProgressBar::new(variant.pacing.frames() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>30} [{bar:40}] {pos}/{len} frames, {elapsed} (eta {eta})",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(format!("{}/{of} {}", i + 1, variant.name()));
    bar
}

/// One PNG per run: its steps, hops and end to end.
fn plot_run(
    measured: &Measured,
    report: &RunReport,
    out: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let series: Vec<(String, &_)> = report
        .latencies()
        .iter()
        .filter(|(s, _)| s.kind != Kind::Wake)
        .map(|(s, l)| (s.name.to_string(), l))
        .collect();
    let path = out.join(format!("{}.png", measured.variant.name()));
    percentile_plot(
        &path,
        &format!(
            "{} — {} frames",
            measured.variant.name(),
            measured.variant.pacing.frames()
        ),
        &series,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budgets_read_as_durations_and_nonsense_is_refused() {
        assert_eq!(parse_duration("3ms"), Ok(Duration::from_millis(3)));
        assert_eq!(parse_duration("500us"), Ok(Duration::from_micros(500)));
        assert_eq!(parse_duration("2"), Ok(Duration::from_millis(2)));
        assert_eq!(parse_duration("1.5s"), Ok(Duration::from_millis(1500)));
        assert!(parse_duration("0ms").is_err());
        assert!(parse_duration("fast").is_err());
        assert!(parse_duration("3 parsecs").is_err());
    }

    #[test]
    fn compare_runs_every_wait_without_and_with_the_hog_for_each_mode() {
        let args = Args::parse_from([
            "latency",
            "--paced",
            "2",
            "--afap",
            "500",
            "--compare",
            "--spin-us",
            "50",
        ]);
        let names: Vec<String> = variants(&args).unwrap().iter().map(|v| v.name()).collect();
        assert_eq!(
            names,
            [
                "iceoryx2-paced",
                "iceoryx2-spin50-paced",
                "uds-paced",
                "iceoryx2-paced-hog",
                "iceoryx2-spin50-paced-hog",
                "uds-paced-hog",
                "iceoryx2-afap",
                "iceoryx2-spin50-afap",
                "uds-afap",
                "iceoryx2-afap-hog",
                "iceoryx2-spin50-afap-hog",
                "uds-afap-hog",
            ]
        );
        let loaded = Args::parse_from(["latency", "--paced", "1000", "--compare", "--hog"]);
        let names: Vec<String> = variants(&loaded)
            .unwrap()
            .iter()
            .map(|v| v.name())
            .collect();
        assert_eq!(names, ["iceoryx2-paced-hog", "uds-paced-hog"]);
        let one = Args::parse_from(["latency"]);
        assert_eq!(
            variants(&one).unwrap(),
            [Variant {
                wait: Wait::Block,
                pacing: Pacing::Paced(1000),
                hog: false,
                warm: false,
                two_hosts: false,
            }]
        );
        let two = Args::parse_from(["latency", "--paced", "1", "--afap", "10", "--two-hosts"]);
        let names: Vec<_> = variants(&two).unwrap().iter().map(|v| v.name()).collect();
        assert_eq!(
            names,
            [
                "iceoryx2-paced",
                "iceoryx2-paced-two-hosts",
                "iceoryx2-afap"
            ],
            "lock-step does not cross hosts"
        );
        let warm = Args::parse_from(["latency", "--paced", "1", "--hog", "--warm"]);
        assert_eq!(
            variants(&warm).unwrap()[0].name(),
            "iceoryx2-paced-hog-warm"
        );
        for bad in [
            &["latency", "--afap", "0"][..],
            &["latency", "--spin-us", "5000"],
            &["latency", "--transport", "uds", "--spin-us", "10"],
            &["latency", "--paced", "0"],
        ] {
            assert!(variants(&Args::parse_from(bad)).is_err(), "{bad:?}");
        }
    }
}
