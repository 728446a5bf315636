//! `reachcast demo`: the whole job on the built-in simulator — train, then run a held-out session
//! through the four processes and report what the robot was told.

use std::time::{Duration, Instant};

use clap::Args;
use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_evaluation::fit::{TrainingParams, fit_on_sessions};
use reachcast_latency::Latency;
use reachcast_motion::fsm::FsmState;
use reachcast_motion::reduce::{ReducerKind, ReducerParams};
use reachcast_shared_types::messages::{HOME_POSE, command, robot};
use reachcast_subscribers::pipeline::Seen;
use reachcast_subscribers::supervisor::Event;

use crate::live::replay;

/// Options of `reachcast demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Targets: 4 (N, E, S, W) or 8 (with the diagonals).
    #[arg(long, default_value_t = 4)]
    classes: usize,
    /// Seed of the simulated subject.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Feature reducer: none, pca, pca-nmf, fda, fda-imu.
    #[arg(long, default_value = "fda")]
    reducer: ReducerKind,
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
    let params = TrainingParams::demo(ReducerParams::new(args.reducer));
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
    let trial_at = |seq: u64| {
        held_out.trials.iter().find(|t| {
            t.forward
                .as_ref()
                .is_some_and(|r| r.contains(&(seq as usize)))
        })
    };
    let (mut correct, mut wrong, mut delays) = (0usize, 0usize, Vec::new());
    let quiet = args.quiet;
    let observed = replay(
        &held_out,
        &model_path,
        &args.out,
        !args.as_fast_as_possible,
        |seen| match seen {
            Seen::Process(Event::Exited { name, status, .. }) if !quiet => {
                println!("            [{name} exited: {status}]")
            }
            Seen::Transition(s) if !quiet => {
                let state =
                    |v: u32| FsmState::from_index(v).map_or("?".to_string(), |s| format!("{s:?}"));
                println!(
                    "{:8.2} s  {} → {}",
                    s.seq as f64 / rate,
                    state(s.from),
                    state(s.to)
                );
            }
            Seen::Command(c) => {
                let verdict = if c.kind == command::GO_HOME {
                    String::new()
                } else {
                    match trial_at(c.seq) {
                        Some(t) if t.class == c.target as usize => {
                            correct += 1;
                            let onset = t.forward.as_ref().map_or(c.seq as usize, |r| r.start);
                            delays.push((c.seq as usize - onset) as f64 / rate * 1e3);
                            format!(
                                "✓ {:.0} ms after the movement began",
                                delays[delays.len() - 1]
                            )
                        }
                        Some(t) => {
                            wrong += 1;
                            format!("✗ the subject reaches {}", held_out.classes[t.class])
                        }
                        None => {
                            wrong += 1;
                            "✗ outside any forward movement".into()
                        }
                    }
                };
                if !quiet {
                    let what = if c.kind == command::GO_TO {
                        format!(
                            "go to {}",
                            held_out
                                .classes
                                .get(c.target as usize)
                                .map_or("?", String::as_str)
                        )
                    } else {
                        "go home".into()
                    };
                    println!(
                        "{:8.2} s      robot ← {what:<9} {verdict}",
                        c.seq as f64 / rate
                    );
                }
            }
            Seen::Robot(r) if !quiet && r.state == robot::AT_POSE => {
                let pose = if r.pose == HOME_POSE {
                    "home".into()
                } else {
                    held_out
                        .classes
                        .get(r.pose as usize)
                        .cloned()
                        .unwrap_or_default()
                };
                println!("            robot at {pose}");
            }
            _ => {}
        },
    )?;

    let trials = held_out.trials.len();
    let (mean, sd) = reachcast_evaluation::grid::mean_std(&delays);
    println!("\nsummary:");
    println!(
        "  trials {trials}: {correct} correct commands ({:.1} %), {wrong} wrong, {} without a command",
        100.0 * correct as f64 / trials as f64,
        trials.saturating_sub(correct + wrong)
    );
    println!("  time from movement onset to command: {mean:.0} ± {sd:.0} ms");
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
                .filter(|r| r.command_seq > 0)
                .map(|r| (r.t_sensor_ns, r.t_received_ns))
        )
    );
    Ok(())
}
