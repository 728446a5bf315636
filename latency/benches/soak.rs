//! Soak: the pipeline paced at 100 Hz for minutes while a random process is killed with SIGKILL
//! every few seconds; what the robot was told, what was lost, and whether memory stays flat.
//!
//! ```sh
//! cargo build --release -p reachcast-publishers -p reachcast-subscribers   # the processes
//! cargo bench -p reachcast-latency --bench soak -- --minutes 10 --kill-every-s 20
//! ```
//!
//! Trains a 4-class model on a simulated subject, writes a held-out session of that subject long
//! enough for the whole soak, and launches the pipeline's graph on it as a real-time launch runs:
//! every process restarted when it dies, the sensor included (a killed sensor's next run starts a
//! new stream from the session's first frame, and one that reaches the session's end starts over
//! the same way). The victims are drawn from the running processes with a seeded generator;
//! `--spare-sensor` leaves the sensor alone. At the end it prints one table: commands sent and how
//! many were right (every stream replays the session from frame 0, so a command's `seq` is the
//! session frame whose movement it is judged against), restarts, frames sent and lost, commands
//! from stale evidence (goal: zero), and the resident memory of each process. The definitions of
//! lost frames and stale commands are those of `reachcast_subscribers::pipeline::faults`. A command
//! outside every movement is put down to the latest restart before its frame when that restart was
//! less than [`AFTERMATH`] earlier: a restarted predictor or fsm sends the FSM Home mid-movement,
//! and the return movement can then read as a new one.
//!
//! RSS is `VmRSS` of `/proc/<pid>/status`, sampled twice a second: "start" is the first sample taken
//! once an instance has run for [`WARM`] (so loading is over), "end" the last sample of the instance
//! alive at the end. A process restarted during the soak shows its first instance's start and its
//! last instance's start and end.

use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use clap::Parser;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use reachcast_datasets::format::write_session;
use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_evaluation::fit::{TrainingParams, fit_on_sessions};
use reachcast_evaluation::test::{Verdict, judge};
use reachcast_motion::fsm::Action;
use reachcast_motion::reduce::{ReducerKind, ReducerParams};
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::transport::now_ns;
use reachcast_subscribers::launch::LaunchConfig;
use reachcast_subscribers::pipeline::{Faults, Seen, Sent, Until, run};
use reachcast_subscribers::supervisor::Event;

/// The pipeline paced at 100 Hz with a random process killed every `--kill-every-s`.
#[derive(Debug, Parser)]
struct Args {
    /// How long the soak runs, minutes.
    #[arg(long, default_value_t = 10.0)]
    minutes: f64,
    /// Seconds between two kills.
    #[arg(long, default_value_t = 20.0)]
    kill_every_s: f64,
    /// Seed of the simulated subject and of the choice of victims.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Never kill the sensor.
    #[arg(long)]
    spare_sensor: bool,
    /// Passed by `cargo bench`; ignored.
    #[arg(long, hide = true)]
    bench: bool,
}

/// An instance has loaded its model (or session) after this long: its RSS from then on is its
/// working size.
const WARM: Duration = Duration::from_secs(2);

/// How often RSS is sampled and the next kill is checked for.
const SAMPLE: Duration = Duration::from_millis(500);

/// A command outside every movement this soon after a restart is put down to that restart.
const AFTERMATH: Duration = Duration::from_secs(5);

/// Seconds of simulated session per repetition of the 4 directions (a trial is ~5.5 s).
const SECONDS_PER_REPETITION: f64 = 20.0;

/// One process of the launch: its running instance and its memory, kB.
#[derive(Debug, Clone, Default)]
struct Tracked {
    pid: Option<u32>,
    since: Option<Instant>,
    first_start_kb: Option<u64>,
    start_kb: Option<u64>,
    end_kb: Option<u64>,
    killed: u32,
    /// When each restart happened, CLOCK_MONOTONIC ns (the clock of the messages' `t_sensor_ns`).
    restarted_ns: Vec<u64>,
}

type Processes = Arc<Mutex<BTreeMap<String, Tracked>>>;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let duration = Duration::try_from_secs_f64(args.minutes * 60.0)
        .map_err(|_| format!("--minutes {} is not a duration", args.minutes))?;
    let kill_every = Duration::try_from_secs_f64(args.kill_every_s)
        .map_err(|_| format!("--kill-every-s {} is not a duration", args.kill_every_s))?;

    let dir = std::env::temp_dir().join(format!("reachcast-soak-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let training = simulate_subject(
        0,
        &SimParams {
            classes: 4,
            sessions: 4,
            repetitions: 5,
            seed: args.seed,
        },
    )?;
    let repetitions = (duration.as_secs_f64() / SECONDS_PER_REPETITION).ceil() as usize + 1;
    let session = simulate_subject(
        0,
        &SimParams {
            classes: 4,
            sessions: 5,
            repetitions,
            seed: args.seed,
        },
    )?
    .pop()
    .ok_or("the simulator made no session")?;
    let model = fit_on_sessions(
        &training,
        &TrainingParams::demo(ReducerParams::new(ReducerKind::Fda)),
    )?;
    let model_path = dir.join("model.json");
    model.save(&model_path)?;
    let session_path = dir.join("soak.session.csv");
    write_session(&session, &session_path)?;
    println!(
        "soak: {:.1} min, SIGKILL to a random process every {:.0} s (sensor {}); session of {} trials, {:.0} s",
        args.minutes,
        args.kill_every_s,
        if args.spare_sensor {
            "spared"
        } else {
            "included"
        },
        session.trials.len(),
        session.duration_s()
    );

    let mut config = LaunchConfig::pipeline();
    config.set_var("model", model_path.display().to_string());
    config.isolation = Some(Isolation::private("soak"));
    config.process_mut("sensor")?.args = ["--source", "replay", "--path"]
        .map(String::from)
        .into_iter()
        .chain([session_path.display().to_string()])
        .collect();
    for p in &mut config.process {
        p.restart = true;
        p.finish = false;
    }

    let processes: Processes = Arc::default();
    let stop = Arc::new(AtomicBool::new(false));
    let killer = {
        let (processes, stop) = (Arc::clone(&processes), Arc::clone(&stop));
        let spare_sensor = args.spare_sensor;
        let rng = Xoshiro256PlusPlus::seed_from_u64(args.seed);
        std::thread::spawn(move || {
            kill_and_sample(&processes, &stop, kill_every, spare_sensor, rng)
        })
    };
    let started = Instant::now();
    let observed = run(&config, Until::Elapsed(duration), |seen| {
        if let Seen::Process(event) = seen {
            track(&processes, event, started);
        }
    });
    stop.store(true, Ordering::Relaxed);
    killer.join().map_err(|_| "the killer thread panicked")?;
    let observed = observed?;
    let _ = std::fs::remove_dir_all(&dir);

    let faults = Faults::of(&observed, Sent::AsSeen);
    let movements: Vec<(Range<usize>, usize)> = session
        .trials
        .iter()
        .filter_map(|t| t.forward.clone().map(|r| (r, t.class)))
        .collect();
    let processes = processes
        .lock()
        .map_err(|_| "the process table is poisoned")?;
    let (mut goto, mut home, mut right, mut wrong, mut outside) = (0, 0, 0, 0, 0);
    let mut after_restart: BTreeMap<&str, usize> = BTreeMap::new();
    for command in &observed.commands {
        match Action::try_from(command) {
            Ok(Action::GoTo { target }) => {
                goto += 1;
                match judge(&movements, command.seq as usize, target) {
                    Verdict::Right { .. } => right += 1,
                    Verdict::Wrong { .. } => wrong += 1,
                    Verdict::Outside => {
                        outside += 1;
                        if let Some(name) = restarted_before(&processes, command.t_sensor_ns) {
                            *after_restart.entry(name).or_default() += 1;
                        }
                    }
                }
            }
            Ok(Action::GoHome) => home += 1,
            Err(_) => {}
        }
    }
    let streams = observed
        .statuses
        .iter()
        .map(|s| s.stream)
        .collect::<std::collections::BTreeSet<_>>()
        .len();

    println!("\nafter {:.1} min:", started.elapsed().as_secs_f64() / 60.0);
    println!(
        "  commands sent       {} ({goto} go-to, {home} go-home)",
        goto + home
    );
    println!(
        "  go-to right         {right} of {goto} ({:.1} %); {wrong} to the wrong target, {outside} outside a movement",
        100.0 * right as f64 / goto.max(1) as f64
    );
    println!(
        "  frames              {} sent in {streams} streams, {} lost ({:.2} %)",
        faults.frames_sent,
        faults.frames_lost,
        100.0 * faults.frames_lost as f64 / faults.frames_sent.max(1) as f64
    );
    let attributed: Vec<String> = after_restart
        .iter()
        .map(|(name, n)| format!("{n} after a {name} restart"))
        .collect();
    println!(
        "  outside a movement  {outside}: {} within {} s of a restart ({})",
        after_restart.values().sum::<usize>(),
        AFTERMATH.as_secs(),
        attributed.join(", ")
    );
    println!("  stale commands      {}", faults.stale_commands);
    println!(
        "\n  {:<13} {:>6} {:>8} {:>16} {:>16} {:>10}",
        "process", "killed", "restarts", "RSS first start", "RSS last start", "RSS end"
    );
    let kb = |v: Option<u64>| v.map_or("-".to_string(), |kb| format!("{kb} kB"));
    for (name, restarts) in &faults.restarts {
        let p = processes.get(name).cloned().unwrap_or_default();
        println!(
            "  {name:<13} {:>6} {restarts:>8} {:>16} {:>16} {:>10}",
            p.killed,
            kb(p.first_start_kb),
            kb(p.start_kb),
            kb(p.end_kb)
        );
    }
    Ok(())
}

/// Follows the supervisor's events: which instance of each process runs since when.
fn track(processes: &Processes, event: &Event, started: Instant) {
    let Ok(mut processes) = processes.lock() else {
        return;
    };
    match event {
        Event::Started {
            name,
            pid,
            restarts,
        } => {
            let p = processes.entry(name.clone()).or_default();
            p.pid = Some(*pid);
            p.since = Some(Instant::now());
            p.start_kb = None;
            p.end_kb = None;
            if *restarts > 0 {
                p.restarted_ns.push(now_ns());
                println!(
                    "{:7.1} s  {name} restarted (pid {pid})",
                    started.elapsed().as_secs_f64()
                );
            }
        }
        Event::Exited { name, .. } => {
            if let Some(p) = processes.get_mut(name) {
                p.pid = None;
            }
        }
    }
}

/// The process whose restart came last before `t_ns`, if less than [`AFTERMATH`] before.
fn restarted_before(processes: &BTreeMap<String, Tracked>, t_ns: u64) -> Option<&str> {
    processes
        .iter()
        .filter_map(|(name, p)| {
            let last = p.restarted_ns.iter().filter(|&&r| r <= t_ns).max()?;
            Some((*last, name.as_str()))
        })
        .max()
        .filter(|(last, _)| t_ns - last < AFTERMATH.as_nanos() as u64)
        .map(|(_, name)| name)
}

/// Until `stop`: samples every running process's RSS each [`SAMPLE`], and every `kill_every`
/// sends SIGKILL to one running process drawn by `rng`.
fn kill_and_sample(
    processes: &Processes,
    stop: &AtomicBool,
    kill_every: Duration,
    spare_sensor: bool,
    mut rng: Xoshiro256PlusPlus,
) {
    let started = Instant::now();
    let mut next_kill = started + kill_every;
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(SAMPLE);
        let Ok(mut processes) = processes.lock() else {
            return;
        };
        for p in processes.values_mut() {
            let (Some(pid), Some(since)) = (p.pid, p.since) else {
                continue;
            };
            let Some(kb) = rss_kb(pid) else { continue };
            if since.elapsed() >= WARM {
                p.start_kb.get_or_insert(kb);
                p.first_start_kb.get_or_insert(kb);
                p.end_kb = Some(kb);
            }
        }
        if Instant::now() < next_kill {
            continue;
        }
        next_kill += kill_every;
        let running: Vec<(&String, u32)> = processes
            .iter()
            .filter(|(name, _)| !(spare_sensor && *name == "sensor"))
            .filter_map(|(name, p)| p.pid.map(|pid| (name, pid)))
            .collect();
        if running.is_empty() {
            continue;
        }
        let (name, pid) = running[rng.random_range(0..running.len())];
        let name = name.clone();
        if let Ok(raw) = i32::try_from(pid)
            && kill(Pid::from_raw(raw), Signal::SIGKILL).is_ok()
        {
            println!(
                "{:7.1} s  SIGKILL {name} (pid {pid})",
                started.elapsed().as_secs_f64()
            );
            if let Some(p) = processes.get_mut(&name) {
                p.killed += 1;
            }
        }
    }
}

/// `VmRSS` of a process, kB.
fn rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|line| line.strip_prefix("VmRSS:"))
        .and_then(|rest| rest.trim().trim_end_matches("kB").trim().parse().ok())
}
