//! What a benchmark says: a table per run, the iceoryx2 / Unix-socket ratios, a JSON file of
//! everything, and the budget check.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::time::Duration;

use reachcast_shared_types::probe::{Latency, ProcessTimes, Summary};
use serde::Serialize;

use crate::chain::{Measured, Wait};
use crate::stages::{END_TO_END, Kind, Stage, process_times, stage_latencies};

/// Percentiles of one stage, in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Median, ns.
    pub p50_ns: u64,
    /// 90th percentile, ns.
    pub p90_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// 99.9th percentile, ns.
    pub p999_ns: u64,
    /// Largest, ns.
    pub max_ns: u64,
}

impl From<Summary> for Percentiles {
    fn from(s: Summary) -> Self {
        let ns = |d: Duration| d.as_nanos() as u64;
        Self {
            count: s.count,
            p50_ns: ns(s.p50),
            p90_ns: ns(s.p90),
            p99_ns: ns(s.p99),
            p999_ns: ns(s.p999),
            max_ns: ns(s.max),
        }
    }
}

/// CPU time of one process over a run, from `/proc`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cpu {
    /// User time, ms.
    pub user_ms: f64,
    /// Kernel time, ms.
    pub system_ms: f64,
    /// Time on a CPU, ms (exact).
    pub on_cpu_ms: f64,
    /// Time runnable, waiting for a CPU, ms.
    pub run_queue_ms: f64,
    /// Times it gave up the CPU by waiting.
    pub voluntary_switches: u64,
    /// Times it was preempted.
    pub involuntary_switches: u64,
    /// Time on a CPU per frame, µs.
    pub on_cpu_us_per_frame: f64,
}

impl Cpu {
    fn of(t: &ProcessTimes, frames: usize) -> Self {
        let ms = |ns: u64| ns as f64 / 1e6;
        Self {
            user_ms: ms(t.user_ns),
            system_ms: ms(t.system_ns),
            on_cpu_ms: ms(t.on_cpu_ns),
            run_queue_ms: ms(t.run_queue_ns),
            voluntary_switches: t.voluntary_switches,
            involuntary_switches: t.involuntary_switches,
            on_cpu_us_per_frame: t.on_cpu_ns as f64 / 1e3 / frames.max(1) as f64,
        }
    }
}

/// One stage of a run.
#[derive(Debug, Clone, Serialize)]
pub struct StageRow {
    /// Its name.
    pub stage: String,
    /// `step`, `hop`, `end-to-end` or `wake-up`.
    pub kind: &'static str,
    /// Its percentiles.
    #[serde(flatten)]
    pub percentiles: Percentiles,
}

impl StageRow {
    fn of((stage, latency): &(Stage, Latency)) -> Self {
        Self {
            stage: stage.name.into(),
            kind: match stage.kind {
                Kind::Step => "step",
                Kind::Hop => "hop",
                Kind::EndToEnd => "end-to-end",
                Kind::Wake => "wake-up",
            },
            percentiles: latency.summary().into(),
        }
    }
}

/// One run, as reported.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// The variant's name.
    pub name: String,
    /// `iceoryx2` or `uds`.
    pub transport: &'static str,
    /// The spin before blocking, µs (0: blocking).
    pub spin_us: u64,
    /// `paced` or `afap`.
    pub pacing: &'static str,
    /// Frames the sensor sent.
    pub frames: usize,
    /// Whether the other core was loaded.
    pub hog: bool,
    /// Whether the chain ran as on two hosts, its frames crossing on ROS 2.
    pub two_hosts: bool,
    /// How long the chain ran, s.
    pub seconds: f64,
    /// Percentiles per stage, in pipeline order.
    pub stages: Vec<StageRow>,
    /// CPU time per process.
    pub cpu: BTreeMap<String, Cpu>,
    #[serde(skip)]
    latencies: Vec<(Stage, Latency)>,
}

impl RunReport {
    /// The report of a measured run.
    pub fn of(m: &Measured) -> Self {
        let latencies = stage_latencies(&m.logs);
        let frames = m.variant.pacing.frames();
        Self {
            name: m.variant.name(),
            transport: if m.variant.wait.is_iceoryx2() {
                "iceoryx2"
            } else {
                "uds"
            },
            spin_us: match m.variant.wait {
                Wait::Spin(us) => us,
                _ => 0,
            },
            pacing: m.variant.pacing.name(),
            frames,
            hog: m.variant.hog,
            two_hosts: m.variant.two_hosts,
            seconds: m.elapsed.as_secs_f64(),
            stages: latencies.iter().map(StageRow::of).collect(),
            cpu: process_times(&m.logs)
                .iter()
                .map(|(p, t)| (p.clone(), Cpu::of(t, frames)))
                .collect(),
            latencies,
        }
    }

    /// Each stage's histogram.
    pub fn latencies(&self) -> &[(Stage, Latency)] {
        &self.latencies
    }

    /// The percentiles of stage `name`.
    pub fn stage(&self, name: &str) -> Option<&Percentiles> {
        self.stages
            .iter()
            .find(|r| r.stage == name)
            .map(|r| &r.percentiles)
    }

    /// The run as a table: count, p50, p90, p99, p99.9, max per stage (µs), then CPU time.
    pub fn table(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(
            t,
            "{} — {} frames in {:.1} s",
            self.name, self.frames, self.seconds
        );
        let _ = writeln!(
            t,
            "  {:<26} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10}",
            "µs", "count", "p50", "p90", "p99", "p99.9", "max"
        );
        let us = |ns: u64| ns as f64 / 1e3;
        for StageRow {
            stage: name,
            percentiles: p,
            ..
        } in &self.stages
        {
            let _ = writeln!(
                t,
                "  {:<26} {:>9} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>10.2}",
                name,
                p.count,
                us(p.p50_ns),
                us(p.p90_ns),
                us(p.p99_ns),
                us(p.p999_ns),
                us(p.max_ns)
            );
        }
        let _ = writeln!(
            t,
            "  {:<26} {:>9} {:>9} {:>9} {:>9} {:>9}",
            "cpu", "user ms", "sys ms", "on-cpu ms", "µs/frame", "switches"
        );
        for (process, c) in &self.cpu {
            let _ = writeln!(
                t,
                "  {:<26} {:>9.0} {:>9.0} {:>9.1} {:>9.2} {:>9}",
                process,
                c.user_ms,
                c.system_ms,
                c.on_cpu_ms,
                c.on_cpu_us_per_frame,
                c.voluntary_switches + c.involuntary_switches
            );
        }
        t
    }
}

/// iceoryx2 against Unix sockets at one stage, in runs of the same pacing and load.
#[derive(Debug, Clone, Serialize)]
pub struct Ratio {
    /// The iceoryx2 run.
    pub iceoryx2: String,
    /// The Unix socket run.
    pub uds: String,
    /// The stage.
    pub stage: String,
    /// iceoryx2 / uds at p50 (below 1: iceoryx2 is faster).
    pub p50: f64,
    /// At p99.
    pub p99: f64,
    /// At p99.9.
    pub p999: f64,
}

impl Ratio {
    /// Whether iceoryx2 is ahead at p50 and p99.
    pub fn iceoryx2_ahead(&self) -> bool {
        self.p50 < 1.0 && self.p99 < 1.0
    }
}

/// The ratios of every iceoryx2 run to the Unix socket run of the same pacing and load, at the
/// end-to-end stage and each hop.
pub fn ratios(runs: &[RunReport]) -> Vec<Ratio> {
    let mut out = Vec::new();
    for uds in runs.iter().filter(|r| r.transport == "uds") {
        for iox in runs
            .iter()
            .filter(|r| r.transport == "iceoryx2" && r.pacing == uds.pacing && r.hog == uds.hog)
            .filter(|r| r.two_hosts == uds.two_hosts)
        {
            for row in &iox.stages {
                let (stage, a) = (&row.stage, &row.percentiles);
                let Some(b) = uds.stage(stage) else { continue };
                if !matches!(row.kind, "hop" | "end-to-end") {
                    continue;
                }
                let r = |x: u64, y: u64| x as f64 / y.max(1) as f64;
                out.push(Ratio {
                    iceoryx2: iox.name.clone(),
                    uds: uds.name.clone(),
                    stage: stage.clone(),
                    p50: r(a.p50_ns, b.p50_ns),
                    p99: r(a.p99_ns, b.p99_ns),
                    p999: r(a.p999_ns, b.p999_ns),
                });
            }
        }
    }
    out
}

/// The way across two hosts beside the same chain on one, from the frame's sampling to the
/// predictor: on one host the predictor's age of the frame; on two, the way across (sampled on the
/// sensor PC → the robot PC's bridge) and the bridge's hop to the predictor.
#[derive(Debug, Clone, Serialize)]
pub struct Crossing {
    /// The one-host run.
    pub one_host: String,
    /// The two-hosts run.
    pub two_hosts: String,
    /// One host: sampled → predictor.
    pub one_host_age: Percentiles,
    /// Two hosts: sampled → robot PC's bridge, across ROS 2.
    pub across: Percentiles,
    /// Two hosts: the robot PC's bridge → predictor.
    pub bridge_hop: Percentiles,
    /// What two hosts add before the predictor at p50, ns: `across` + `bridge_hop` −
    /// `one_host_age`, each at p50 (a sum of percentiles: an estimate, not a percentile of the
    /// sum).
    pub added_p50_ns: i64,
    /// The same at p99.
    pub added_p99_ns: i64,
}

/// The two-hosts runs, each beside the one-host run of the same transport, pacing and load.
pub fn crossings(runs: &[RunReport]) -> Vec<Crossing> {
    let mut out = Vec::new();
    for two in runs.iter().filter(|r| r.two_hosts) {
        let one = runs.iter().find(|r| {
            !r.two_hosts
                && (r.transport, r.spin_us, r.pacing, r.hog)
                    == (two.transport, two.spin_us, two.pacing, two.hog)
        });
        let (Some(one), Some(a), Some(b)) = (
            one,
            two.stage("sensor → bridge-in (ROS 2)"),
            two.stage("sensor → predictor"),
        ) else {
            continue;
        };
        let Some(h) = one.stage("sampled → predictor") else {
            continue;
        };
        let added = |x: u64, y: u64, z: u64| x as i64 + y as i64 - z as i64;
        out.push(Crossing {
            one_host: one.name.clone(),
            two_hosts: two.name.clone(),
            one_host_age: *h,
            across: *a,
            bridge_hop: *b,
            added_p50_ns: added(a.p50_ns, b.p50_ns, h.p50_ns),
            added_p99_ns: added(a.p99_ns, b.p99_ns, h.p99_ns),
        });
    }
    out
}

/// The crossings as a table, µs.
pub fn crossings_table(crossings: &[Crossing]) -> String {
    let mut t = String::new();
    let us = |ns: u64| ns as f64 / 1e3;
    for c in crossings {
        let _ = writeln!(
            t,
            "two hosts (ROS 2) beside one\n  {:<28} {:<30} {:>9} {:>9} {:>9}",
            "µs", "stage", "p50", "p99", "p99.9"
        );
        for (run, stage, p) in [
            (&c.one_host, "sampled → predictor", &c.one_host_age),
            (&c.two_hosts, "sensor → bridge-in (ROS 2)", &c.across),
            (&c.two_hosts, "bridge-in → predictor", &c.bridge_hop),
        ] {
            let _ = writeln!(
                t,
                "  {:<28} {:<30} {:>9.1} {:>9.1} {:>9.1}",
                run,
                stage,
                us(p.p50_ns),
                us(p.p99_ns),
                us(p.p999_ns)
            );
        }
        let _ = writeln!(
            t,
            "  two hosts add ~{:.1} µs at p50, ~{:.1} µs at p99 before the predictor",
            c.added_p50_ns as f64 / 1e3,
            c.added_p99_ns as f64 / 1e3
        );
    }
    t
}

/// The ratios table: end to end first.
pub fn ratios_table(ratios: &[Ratio]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "iceoryx2 / uds (below 1: iceoryx2 faster)\n  {:<34} {:<24} {:>6} {:>6} {:>6}",
        "runs", "stage", "p50", "p99", "p99.9"
    );
    let mut sorted: Vec<&Ratio> = ratios.iter().collect();
    sorted.sort_by_key(|r| (r.stage != END_TO_END, r.iceoryx2.clone()));
    for r in sorted {
        let _ = writeln!(
            t,
            "  {:<34} {:<24} {:>6.2} {:>6.2} {:>6.2}",
            format!("{} / {}", r.iceoryx2, r.uds),
            r.stage,
            r.p50,
            r.p99,
            r.p999
        );
    }
    t
}

/// A stage over the budget.
#[derive(Debug, Clone, PartialEq)]
pub struct OverBudget {
    /// The run.
    pub run: String,
    /// The stage.
    pub stage: String,
    /// Its p99.9.
    pub p999: Duration,
}

/// Every per-step stage of `runs` whose p99.9 exceeds `budget`.
pub fn over_budget(runs: &[RunReport], budget: Duration) -> Vec<OverBudget> {
    runs.iter()
        .flat_map(|run| {
            run.latencies
                .iter()
                .filter(|(s, _)| s.kind == Kind::Step)
                .filter(move |(_, l)| l.quantile(0.999) > budget)
                .map(|(s, l)| OverBudget {
                    run: run.name.clone(),
                    stage: s.name.into(),
                    p999: l.quantile(0.999),
                })
        })
        .collect()
}

/// Everything a benchmark measured, as written to its JSON file.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// When it ended, s since 1970 (UTC).
    pub unix_time_s: u64,
    /// The machine.
    pub machine: Machine,
    /// The per-step budget checked, ns, if one was.
    pub budget_ns: Option<u64>,
    /// Every run.
    pub runs: Vec<RunReport>,
    /// iceoryx2 / uds.
    pub ratios: Vec<Ratio>,
    /// Two hosts beside one.
    pub crossings: Vec<Crossing>,
}

/// What machine a benchmark ran on.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// CPUs this process may use.
    pub cpus: usize,
    /// The CPU's model name (`/proc/cpuinfo`).
    pub cpu_model: String,
    /// The kernel release (`/proc/sys/kernel/osrelease`).
    pub kernel: String,
}

impl Machine {
    /// This machine.
    pub fn this() -> Self {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        Self {
            cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            cpu_model: cpuinfo
                .lines()
                .find_map(|l| l.strip_prefix("model name"))
                .and_then(|l| l.split_once(':'))
                .map_or_else(|| "unknown".into(), |(_, m)| m.trim().to_string()),
            kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
                .map_or_else(|_| "unknown".into(), |k| k.trim().to_string()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chain::{Pacing, Variant};
    use crate::stages::STAGES;

    fn run(wait: Wait, e2e_ns: u64, step_ns: u64) -> RunReport {
        let latency = |ns: u64| {
            let mut l = Latency::new();
            for k in 0..1000 {
                l.record_ns(ns + k % 10);
            }
            l
        };
        let stage = |name: &str| *STAGES.iter().find(|s| s.name == name).unwrap();
        let latencies = vec![
            (stage("predictor step"), latency(step_ns)),
            (stage(END_TO_END), latency(e2e_ns)),
        ];
        let variant = Variant {
            wait,
            pacing: Pacing::Paced(1000),
            hog: true,
            warm: false,
            two_hosts: false,
        };
        RunReport {
            name: variant.name(),
            transport: if wait.is_iceoryx2() {
                "iceoryx2"
            } else {
                "uds"
            },
            spin_us: 0,
            pacing: "paced",
            frames: 1000,
            hog: true,
            two_hosts: false,
            seconds: 10.0,
            stages: latencies.iter().map(StageRow::of).collect(),
            cpu: BTreeMap::new(),
            latencies,
        }
    }

    /// A run whose stages `stages` took the given ns, on one host or two.
    fn hops(two_hosts: bool, stages: &[(&str, u64)]) -> RunReport {
        let mut report = run(Wait::Block, 0, 0);
        report.latencies = stages
            .iter()
            .map(|&(name, ns)| {
                let mut l = Latency::new();
                (0..100).for_each(|_| l.record_ns(ns));
                (*STAGES.iter().find(|s| s.name == name).unwrap(), l)
            })
            .collect();
        report.stages = report.latencies.iter().map(StageRow::of).collect();
        report.two_hosts = two_hosts;
        if two_hosts {
            report.name.push_str("-two-hosts");
        }
        report
    }

    #[test]
    fn a_two_hosts_run_is_set_beside_the_one_host_run_of_its_kind() {
        let runs = [
            hops(false, &[("sampled → predictor", 30_000)]),
            hops(
                true,
                &[
                    ("sensor → bridge-in (ROS 2)", 200_000),
                    ("sensor → predictor", 40_000),
                ],
            ),
        ];
        let c = crossings(&runs);
        assert_eq!(c.len(), 1);
        assert_eq!(
            (c[0].one_host.as_str(), c[0].two_hosts.as_str()),
            ("iceoryx2-paced-hog", "iceoryx2-paced-hog-two-hosts")
        );
        // 200 + 40 − 30 µs, to the histograms' 3 significant digits.
        assert!((c[0].added_p50_ns - 210_000).abs() < 300, "{:?}", c[0]);
        assert!(crossings_table(&c).contains("add ~210"));
        assert!(ratios(&runs).is_empty(), "no uds run, no ratio");
    }

    #[test]
    fn ratios_pair_runs_of_the_same_pacing_and_load_at_hops_and_end_to_end_only() {
        let runs = [run(Wait::Block, 20_000, 900), run(Wait::Uds, 40_000, 900)];
        let ratios = ratios(&runs);
        assert_eq!(ratios.len(), 1, "steps are not compared: {ratios:?}");
        let r = &ratios[0];
        assert_eq!(
            (r.iceoryx2.as_str(), r.uds.as_str()),
            ("iceoryx2-paced-hog", "uds-paced-hog")
        );
        assert!((r.p50 - 0.5).abs() < 0.01, "{r:?}");
        assert!(r.iceoryx2_ahead());
        assert!(ratios_table(&ratios).contains("0.50"));
    }

    #[test]
    fn the_budget_names_each_step_over_it() {
        let runs = [
            run(Wait::Block, 20_000, 900),
            run(Wait::Uds, 40_000, 4_000_000),
        ];
        assert_eq!(over_budget(&runs, Duration::from_millis(3)).len(), 1);
        let over = &over_budget(&runs, Duration::from_millis(3))[0];
        assert_eq!(
            (over.run.as_str(), over.stage.as_str()),
            ("uds-paced-hog", "predictor step")
        );
        assert!(over.p999 > Duration::from_millis(3));
        assert!(over_budget(&runs, Duration::from_millis(5)).is_empty());
        assert!(
            over_budget(&runs[..1], Duration::from_micros(1)).is_empty(),
            "an end-to-end stage of 20 µs is not a step"
        );
    }
}
