//! `reachcast demo`: the whole job on the built-in simulator — train, then run a held-out session
//! through the four processes and report what the robot was told.

use std::ops::Range;
use std::time::{Duration, Instant};

use clap::Args;
use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_evaluation::fit::{TrainingParams, fit_on_sessions};
use reachcast_evaluation::test::{CommandScore, Verdict, judge};
use reachcast_evaluation::train::{CHOSEN_UP_TO, PAPER_ORDER};
use reachcast_motion::fsm::Action;
use reachcast_motion::reduce::{ReducerKind, ReducerParams};
use reachcast_shared_types::probe::Latency;
use reachcast_shared_types::seam::{Pose, RobotState};
use reachcast_subscribers::pipeline::Seen;
use reachcast_subscribers::supervisor::Event;

use reachcast_subscribers::launch::{LaunchConfig, write_robot};
use reachcast_ur::fake::robot::Robot;
use reachcast_ur::fake::{Fake, Series};

use crate::replay::{DriveUr, FaultArgs, replay};

/// The robot a demo drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DemoRobot {
    /// The kinematic stand-in.
    Sim,
    /// A UR10 with the taught poses of config/ur10.toml, on a fake controller the demo starts on
    /// a loopback address of its own; the robot-driver drives it over RTDE, URScript and the
    /// dashboard as it would a real one.
    Ur,
}

/// Options of `reachcast demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Targets: 4 (N, E, S, W) or 8 (with the diagonals).
    #[arg(long, default_value_t = 4)]
    classes: usize,
    /// Seed of the simulated subject.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Feature reducer: none, pca, pca-nmf, fda, fda-imu, imu.
    #[arg(long, default_value = "fda")]
    reducer: ReducerKind,
    /// Order of the causal intention band-pass. Default: 1 for up to 4 classes (on the simulator
    /// it sees the onset ~115 ms sooner than the paper's 4 at equal accuracy), the paper's 4 for
    /// more (where deciding that early costs accuracy).
    #[arg(long)]
    intention_order: Option<usize>,
    /// Repetitions of each direction in the held-out session.
    #[arg(long, default_value_t = 2)]
    repetitions: usize,
    /// Replay the held-out session as fast as the processes take it instead of in real time.
    #[arg(long)]
    as_fast_as_possible: bool,
    /// Where the model and the held-out session are written.
    #[arg(long, default_value = "target/reachcast-demo")]
    out: std::path::PathBuf,
    /// Print only the summary, not every transition.
    #[arg(long)]
    quiet: bool,
    /// The robot: the stand-in, or a UR10 on a fake controller.
    #[arg(long, value_enum, default_value_t = DemoRobot::Sim)]
    robot: DemoRobot,
    #[command(flatten)]
    faults: FaultArgs,
}

/// A fake UR10 controller, at home, on a loopback address of its own, and the cell of
/// config/ur10.toml (which teaches 4 directions) written into `out` for the driver.
fn fake_ur(out: &std::path::Path, classes: usize) -> Result<Fake, Box<dyn std::error::Error>> {
    let cell = LaunchConfig::ur10()
        .robot
        .ok_or("config/ur10.toml has no [robot] table")?;
    cell.validate(classes)
        .map_err(|e| format!("config/ur10.toml: {e}; run the UR demo with --classes 4"))?;
    write_robot(&out.join("cell.toml"), &cell)?;
    let fake = Fake::on_free_loopback(Series::Cb3, Robot::at(cell.poses.home))?;
    println!(
        "fake UR10 controller on {} (RTDE 30004, URScript 30002, dashboard 29999), the arm at home",
        fake.host()
    );
    Ok(fake)
}

/// Runs the demo.
pub fn run(args: &DemoArgs) -> Result<(), Box<dyn std::error::Error>> {
    let started = Instant::now();
    let training = simulate_subject(
        0,
        &SimParams {
            classes: args.classes,
            sessions: 4,
            repetitions: 5,
            seed: args.seed,
        },
    )?;
    // The same subject (the seed draws it first), a fifth session of its own.
    let held_out = simulate_subject(
        0,
        &SimParams {
            classes: args.classes,
            sessions: 5,
            repetitions: args.repetitions,
            seed: args.seed,
        },
    )?
    .pop()
    .ok_or("the simulator made no session")?;
    let mut params = TrainingParams::demo(ReducerParams::new(args.reducer));
    params.intention_order = args
        .intention_order
        .unwrap_or(if args.classes <= CHOSEN_UP_TO {
            1
        } else {
            PAPER_ORDER
        });
    let model = fit_on_sessions(&training, &params)?;
    std::fs::create_dir_all(&args.out)?;
    let model_path = args.out.join("model.json");
    model.save(&model_path)?;
    println!(
        "simulated subject {} and trained on 4 sessions ({} reducer → {} features) in {:.1} s; model: {}",
        held_out.subject,
        args.reducer.name(),
        model.reducer.dim(),
        started.elapsed().as_secs_f64(),
        model_path.display()
    );
    println!(
        "held-out session: {} trials, {:.0} s, {} through sensor → predictor → fsm → robot-driver:\n",
        held_out.trials.len(),
        held_out.duration_s(),
        if args.as_fast_as_possible {
            "as fast as possible"
        } else {
            "in real time"
        }
    );

    let rate = held_out.sample_rate_hz;
    let class_name = |c: usize| held_out.classes.get(c).map_or("?", String::as_str);
    let movements: Vec<(Range<usize>, usize)> = held_out
        .trials
        .iter()
        .filter_map(|t| t.forward.clone().map(|r| (r, t.class)))
        .collect();
    let fake = match args.robot {
        DemoRobot::Sim => None,
        DemoRobot::Ur => Some(fake_ur(&args.out, args.classes)?),
    };
    let cell_file = args.out.join("cell.toml");
    let ur = fake.as_ref().map(|fake| DriveUr {
        host: fake.host(),
        cell: &cell_file,
    });
    let quiet = args.quiet;
    let mut commands: Vec<(usize, usize)> = Vec::new();
    let replayed = replay(
        &held_out,
        &model_path,
        &args.out,
        !args.as_fast_as_possible,
        ur,
        |seen| match seen {
            Seen::Process(Event::Exited { name, status, .. }) if !quiet => {
                println!("            [{name} exited: {status}]")
            }
            Seen::Process(Event::Started {
                name,
                restarts: 1..,
                ..
            }) if !quiet => println!("            [{name} restarted]"),
            Seen::Transition { seq, from, to } if !quiet => {
                println!("{:8.2} s  {from:?} → {to:?}", seq as f64 / rate);
            }
            Seen::Command { seq, action } => {
                if let Action::GoTo { target } = action {
                    commands.push((seq as usize, target));
                }
                if quiet {
                    return;
                }
                let (what, verdict) = match action {
                    Action::GoHome => ("go home".to_string(), String::new()),
                    Action::GoTo { target } => (
                        format!("go to {}", class_name(target)),
                        match judge(&movements, seq as usize, target) {
                            Verdict::Right { after, .. } => format!(
                                "✓ {:.0} ms after the movement began",
                                after as f64 / rate * 1e3
                            ),
                            Verdict::Wrong { class, .. } => {
                                format!("✗ the subject reaches {}", class_name(class))
                            }
                            Verdict::Outside => "✗ outside any forward movement".into(),
                        },
                    ),
                };
                println!(
                    "{:8.2} s      robot ← {what:<9} {verdict}",
                    seq as f64 / rate
                );
            }
            Seen::Robot {
                state: RobotState::AtPose,
                pose,
            } if !quiet => {
                let pose = match pose {
                    Pose::Home => "home",
                    Pose::Target(t) => class_name(t),
                };
                println!("            robot at {pose}");
            }
            Seen::Robot {
                state: RobotState::Faulted,
                ..
            } => println!("            robot faulted: it takes no command"),
            _ => {}
        },
    )?;

    let score = CommandScore::of(&movements, &commands, held_out.classes.len());
    let trials = held_out.trials.len();
    let delays: Vec<f64> = score
        .delays
        .iter()
        .map(|&d| d as f64 / rate * 1e3)
        .collect();
    let (mean, sd) = reachcast_evaluation::grid::mean_std(&delays);
    println!("\nsummary:");
    println!(
        "  trials {trials}: {} correct commands ({:.1} %), {} wrong, {} without a command",
        score.correct,
        100.0 * score.correct as f64 / trials as f64,
        score.decisions - score.correct,
        score.missed
    );
    println!("  time from movement onset to command: {mean:.0} ± {sd:.0} ms");
    println!("  {}", replayed.faults);
    if let Some(fake) = &fake {
        let (programs, q) = fake.with_robot(|r| (r.history.len(), r.q));
        println!(
            "  UR10 (fake controller at {}): {programs} URScript programs run; the arm ends at {q:.3?} rad",
            fake.host()
        );
    }
    let observed = &replayed.observed;
    let summary = |pairs: &mut dyn Iterator<Item = (u64, u64)>| {
        let mut latency = Latency::new();
        for (from, to) in pairs {
            latency.record(Duration::from_nanos(to.saturating_sub(from)));
        }
        latency.summary()
    };
    println!(
        "  predictor step:                 {}",
        summary(
            &mut observed
                .predictions
                .iter()
                .map(|p| (p.t_received_ns, p.t_sent_ns))
        )
    );
    println!(
        "  fsm step:                       {}",
        summary(
            &mut observed
                .statuses
                .iter()
                .map(|s| (s.t_received_ns, s.t_sent_ns))
        )
    );
    println!(
        "  sensor → fsm status sent:       {}",
        summary(
            &mut observed
                .statuses
                .iter()
                .map(|s| (s.t_sensor_ns, s.t_sent_ns))
        )
    );
    println!(
        "  sensor → robot-driver (command):{}",
        summary(
            &mut observed
                .robot
                .iter()
                .filter(|r| r.state() == Ok(RobotState::Moving))
                .filter_map(|r| r.last_command())
                .map(|c| (c.t_sensor_ns, c.t_received_ns))
        )
    );
    args.faults.check(&replayed.faults)?;
    Ok(())
}
