//! Time of one online step and of a training, with criterion's statistics.
//!
//! `cargo bench -p reachcast-latency --bench step_cost` (a filter after `--` runs some groups only,
//! e.g. `-- prediction_step`).
//!
//! Groups, each at 4, 8 and 16 classes of a model over a frame's 28 channels (see `common` for how
//! 16 classes are had):
//! - `prediction_step`: [`PredictionStage::step`] on a held-out session's frames;
//! - `decision_step`: [`DecisionStage::step`] on that session's predictions;
//! - `prediction_and_decision`: both, as the predictor and fsm processes run them per frame;
//! - `direction_step`: the Fisher projection, the class mixtures and the posteriors at 4, 8 and 16
//!   classes × 28, 64 and 128 channels, the part of the step that grows with the channels;
//! - `training`: [`fit_on_sessions`] on 1, 2 and 4 simulated sessions of 8 classes, with the
//!   frames per training as throughput.
//!
//! `predictor_step` gives the percentiles of the same steps (their tails); `step_instructions`
//! counts their instructions, which machine load does not move.

mod common;

use std::hint::black_box;
use std::time::Duration;

use common::{DirectionCase, StageCase, stamp};
use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, BenchmarkId, Criterion, SamplingMode, Throughput};
use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_evaluation::fit::{TrainingParams, fit_on_sessions};
use reachcast_motion::MAX_CLASSES;
use reachcast_motion::online::{CHAIN_EPOCH, DecisionStage, PredictionStage};
use reachcast_motion::reduce::{ReducerKind, ReducerParams};

/// Class counts of the step groups: the paper's two target sets and the most a model may have.
const CLASSES: [usize; 3] = [4, 8, 16];

/// Channel counts of `direction_step`: the two armbands, and high-density sEMG grids.
const CHANNELS: [usize; 3] = [28, 64, 128];

/// Session counts of `training`.
const SESSIONS: [usize; 3] = [1, 2, 4];

/// Steps take 0.1-10 µs, so 3 s of samples after 1 s of warm-up give tight intervals while the
/// 18 step benchmarks run in about a minute and a half.
fn configure_steps(group: &mut BenchmarkGroup<'_, WallTime>) {
    group
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
}

fn stages(c: &mut Criterion) {
    let cases: Vec<(usize, StageCase)> = CLASSES.iter().map(|&k| (k, StageCase::new(k))).collect();

    let mut group = c.benchmark_group("prediction_step");
    configure_steps(&mut group);
    for (classes, case) in &cases {
        let mut stage = PredictionStage::new(&case.model);
        let mut seq = 0;
        group.bench_function(BenchmarkId::from_parameter(classes), |b| {
            b.iter(|| {
                let frame = &case.frames[seq % case.frames.len()];
                let prediction = stage.step(stamp(seq), black_box(frame));
                seq += 1;
                prediction
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("decision_step");
    configure_steps(&mut group);
    for (classes, case) in &cases {
        let predictions = case.predictions();
        let mut stage = DecisionStage::new(&case.model);
        let mut seq = 0;
        group.bench_function(BenchmarkId::from_parameter(classes), |b| {
            b.iter(|| {
                let prediction = &predictions[seq % predictions.len()];
                let step = stage.step(CHAIN_EPOCH, stamp(seq), black_box(prediction));
                seq += 1;
                step
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("prediction_and_decision");
    configure_steps(&mut group);
    for (classes, case) in &cases {
        let mut prediction_stage = PredictionStage::new(&case.model);
        let mut decision_stage = DecisionStage::new(&case.model);
        let mut seq = 0;
        group.bench_function(BenchmarkId::from_parameter(classes), |b| {
            b.iter(|| {
                let frame = &case.frames[seq % case.frames.len()];
                let prediction = prediction_stage
                    .step(stamp(seq), black_box(frame))
                    .expect("simulated frames are valid");
                let step = decision_stage.step(CHAIN_EPOCH, stamp(seq), &prediction);
                seq += 1;
                step
            })
        });
    }
    group.finish();
}

fn direction(c: &mut Criterion) {
    let mut group = c.benchmark_group("direction_step");
    configure_steps(&mut group);
    for classes in CLASSES {
        for channels in CHANNELS {
            let case = DirectionCase::new(classes, channels);
            let mut posteriors = [0.0; MAX_CLASSES];
            let mut i = 0;
            let id = BenchmarkId::from_parameter(format!("{classes}x{channels}"));
            group.bench_function(id, |b| {
                b.iter(|| {
                    let sample = &case.samples[i % case.samples.len()];
                    i += 1;
                    case.step(black_box(sample), &mut posteriors)
                })
            });
        }
    }
    group.finish();
}

fn training(c: &mut Criterion) {
    let sessions = simulate_subject(
        0,
        &SimParams {
            classes: 8,
            sessions: *SESSIONS.iter().max().expect("session counts"),
            repetitions: 5,
            seed: 42,
        },
    )
    .expect("8 classes simulate");
    let params = TrainingParams::demo(ReducerParams::new(ReducerKind::Fda));
    let mut group = c.benchmark_group("training");
    // A training takes about 0.25 s per session: criterion's fewest samples of one training each,
    // in the flat mode meant for long benchmarks, with 4 s of measurement per session.
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1));
    for n in SESSIONS {
        let data = &sessions[..n];
        let frames: usize = data.iter().map(|s| s.frames.len()).sum();
        group
            .throughput(Throughput::Elements(frames as u64))
            .measurement_time(Duration::from_secs(4 * n as u64));
        group.bench_function(BenchmarkId::new("sessions", n), |b| {
            b.iter(|| fit_on_sessions(black_box(data), &params).expect("simulated data trains"))
        });
    }
    group.finish();
}

fn main() {
    let mut criterion = Criterion::default().configure_from_args();
    stages(&mut criterion);
    direction(&mut criterion);
    training(&mut criterion);
    criterion.final_summary();
}
