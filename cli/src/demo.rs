//! `reachcast demo`: the whole job on the built-in simulator, in one process.

use std::time::Instant;

use clap::Args;
use reachcast_datasets::fit_on_sessions;
use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_latency::Latency;
use reachcast_motion::decision::DecisionFsm;
use reachcast_motion::evidence::DecisionRule;
use reachcast_motion::fsm::{Action, FsmParams};
use reachcast_motion::model::Model;
use reachcast_motion::predictor::Predictor;
use reachcast_motion::reduce::{ReducerKind, ReducerParams};
use reachcast_motion::training::TrainingParams;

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
    /// Ratio threshold th_r of the stopping rule.
    #[arg(long, default_value_t = 0.9)]
    ratio_threshold: f64,
    /// Sum threshold th_s of the stopping rule, in samples.
    #[arg(long, default_value_t = 40.0)]
    sum_threshold: f64,
    /// Where to write the trained model.
    #[arg(long, default_value = "target/reachcast-demo-model.json")]
    model: std::path::PathBuf,
    /// Print only the summary, not every transition.
    #[arg(long)]
    quiet: bool,
}

/// Runs the demo.
pub fn run(args: &DemoArgs) -> Result<(), Box<dyn std::error::Error>> {
    let sim = SimParams {
        classes: args.classes,
        sessions: 4,
        repetitions: 5,
        seed: args.seed,
    };
    let started = Instant::now();
    let mut sessions = simulate_subject(0, &sim)?;
    let held_out = sessions.pop().ok_or("the simulator made no session")?;
    let frames: usize = sessions.iter().map(|s| s.frames.len()).sum();
    println!(
        "simulated subject {} ({} classes): {} training sessions ({:.0} s), 1 held-out session ({:.0} s), in {:.1} s",
        held_out.subject,
        args.classes,
        sessions.len(),
        frames as f64 / held_out.sample_rate_hz,
        held_out.duration_s(),
        started.elapsed().as_secs_f64()
    );

    let params = TrainingParams::new(
        ReducerParams::new(args.reducer),
        DecisionRule::new(args.ratio_threshold, args.sum_threshold),
        FsmParams { x: 10, y: 60 },
    );
    let started = Instant::now();
    let model = fit_on_sessions(&sessions, &params)?;
    if let Some(dir) = args.model.parent() {
        std::fs::create_dir_all(dir)?;
    }
    model.save(&args.model)?;
    let model = Model::load(&args.model)?;
    println!(
        "trained in {:.1} s: {} reducer → {} features, {} Gaussians; model written to {}",
        started.elapsed().as_secs_f64(),
        args.reducer.name(),
        model.reducer.dim(),
        model
            .direction
            .mixtures()
            .iter()
            .map(|g| g.n_components())
            .sum::<usize>(),
        args.model.display()
    );

    println!(
        "\nheld-out session through predictor → decision FSM (time, transition, command to the robot):"
    );
    let mut predictor = Predictor::new(&model);
    let mut decision = DecisionFsm::new(&model);
    let mut latency = Latency::new();
    let class_of = |frame: usize| {
        held_out
            .trials
            .iter()
            .find(|t| t.forward.as_ref().is_some_and(|r| r.contains(&frame)))
    };
    let (mut correct, mut wrong, mut delays) = (0usize, 0usize, Vec::new());
    for (i, frame) in held_out.frames.iter().enumerate() {
        let t0 = Instant::now();
        let prediction = predictor.step(frame)?;
        let step = decision.step(&prediction);
        latency.record(t0.elapsed());
        if step.fsm.from == step.fsm.to && step.fsm.action.is_none() {
            continue;
        }
        let time = i as f64 / held_out.sample_rate_hz;
        let told = match step.fsm.action {
            Some(Action::GoTo { target }) => {
                let verdict = match class_of(i) {
                    Some(trial) if trial.class == target => {
                        correct += 1;
                        let onset = trial.forward.as_ref().map_or(i, |r| r.start);
                        delays.push((i - onset) as f64 / held_out.sample_rate_hz * 1e3);
                        format!("✓ {:.0} ms after onset", delays[delays.len() - 1])
                    }
                    Some(trial) => {
                        wrong += 1;
                        format!("✗ the subject reaches {}", model.classes[trial.class])
                    }
                    None => {
                        wrong += 1;
                        "✗ outside any forward movement".into()
                    }
                };
                format!("robot: go to {:<3} {verdict}", model.classes[target])
            }
            Some(Action::GoHome) => "robot: go home".into(),
            None => String::new(),
        };
        if !args.quiet {
            println!(
                "{time:8.2} s  {:?} → {:?}  {told}",
                step.fsm.from, step.fsm.to
            );
        }
    }

    let trials = held_out.trials.len();
    let mean = delays.iter().sum::<f64>() / delays.len().max(1) as f64;
    let sd = (delays.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / delays.len().max(1) as f64)
        .sqrt();
    println!("\nsummary:");
    println!(
        "  trials {trials}: {correct} correct commands ({:.1} %), {wrong} wrong, {} without a command",
        100.0 * correct as f64 / trials as f64,
        trials.saturating_sub(correct + wrong)
    );
    println!("  time from movement onset to command: {mean:.0} ± {sd:.0} ms");
    println!(
        "  per-step processing (predictor + decision): {}",
        latency.summary()
    );
    Ok(())
}
