//! Per-frame processing time of the online stages, as percentiles.
//!
//! `cargo bench -p reachcast-latency --bench predictor_step`
//!
//! For 4 and 8 classes, the paper's method and each option beyond it (the rotation since the onset
//! that the prediction stage integrates per frame; the time since the onset it counts; evidence
//! summed from log posteriors), trains a model (FDA + per-class GMMs) on
//! a simulated subject, then times
//! every step of the online stages over repeated passes of a held-out session, as the processes run
//! them: the prediction stage (stream check, frame validation, causal filter, HMM step, Fisher
//! projection, GMM class posteriors) and the decision stage (stream check, evidence, rule T, FSM).
//! Prints the percentiles of each, and of the timer itself for reference.

use std::hint::black_box;
use std::time::Instant;

use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_evaluation::fit::{TrainingParams, fit_on_sessions};
use reachcast_motion::evidence::{Accumulation, DecisionRule};
use reachcast_motion::inputs::FeatureSet;
use reachcast_motion::online::{CHAIN_EPOCH, DecisionStage, PredictionStage, Stamp};
use reachcast_motion::reduce::{ReducerKind, ReducerParams};
use reachcast_shared_types::probe::Latency;

const STEPS: usize = 500_000;

fn main() {
    let mut timer = Latency::new();
    for _ in 0..100_000 {
        let t = Instant::now();
        timer.record(black_box(t).elapsed());
    }
    println!("timer overhead            {}", timer.summary());
    for classes in [4, 8] {
        let mut sessions = simulate_subject(
            0,
            &SimParams {
                classes,
                sessions: 3,
                repetitions: 5,
                seed: 42,
            },
        )
        .expect("4 or 8 classes");
        let held_out = sessions.pop().expect("3 sessions");
        // The paper's inputs and evidence, then each option beyond it.
        let variants = [
            (FeatureSet::Paper, Accumulation::Posteriors),
            (FeatureSet::RotationSinceOnset, Accumulation::Posteriors),
            (FeatureSet::TimeSinceOnset, Accumulation::Posteriors),
            (FeatureSet::Paper, Accumulation::LogPosteriors),
        ];
        for (features, accumulation) in variants {
            let mut params = TrainingParams::demo(ReducerParams::new(ReducerKind::Fda));
            params.features = features;
            if accumulation == Accumulation::LogPosteriors {
                // A margin like those chosen on the real files.
                params.rule = DecisionRule::of(accumulation, 40.0, params.rule.sum_threshold);
            }
            let model = fit_on_sessions(&sessions, &params).expect("simulated data trains");
            let components: usize = model
                .direction
                .mixtures()
                .iter()
                .map(|g| g.n_components())
                .sum();

            let mut predictor = PredictionStage::new(&model);
            let mut decision = DecisionStage::new(&model);
            let (mut predict, mut decide, mut both) =
                (Latency::new(), Latency::new(), Latency::new());
            for (seq, frame) in held_out.frames.iter().cycle().take(STEPS).enumerate() {
                let stamp = Stamp {
                    stream: 0,
                    seq: seq as u64,
                };
                let t0 = Instant::now();
                let prediction = predictor
                    .step(stamp, black_box(frame))
                    .expect("valid frames");
                let t1 = Instant::now();
                black_box(decision.step(CHAIN_EPOCH, stamp, black_box(&prediction))).ok();
                let t2 = Instant::now();
                predict.record(t1 - t0);
                decide.record(t2 - t1);
                both.record(t2 - t0);
            }
            println!(
                "{classes} classes, {} inputs, {}-D features, {components} Gaussians in all, {} evidence:",
                features.name(),
                model.reducer.dim(),
                accumulation.name()
            );
            println!("  prediction stage step   {}", predict.summary());
            println!("  decision stage step     {}", decide.summary());
            println!("  predictor + decision    {}", both.summary());
        }
    }
}
