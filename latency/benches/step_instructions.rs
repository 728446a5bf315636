//! N steps of one configuration, for instruction counts under callgrind.
//!
//! `tools/callgrind-steps.sh` runs this under `valgrind --tool=callgrind` with N and then 2N steps
//! of each configuration and reports `(Ir(2N) − Ir(N)) / N`: setup, loading and warm-up are the same
//! in both runs and cancel, so what remains is the cost of one step, which machine load does not
//! move. Run alone, it prints what a configuration is and the multiply-adds a step needs:
//!
//! `step_instructions --part both --classes 8 --steps 1000 --cache /tmp/cases`
//!
//! Parts: `prediction` ([`PredictionStage::step`]), `decision` ([`DecisionStage::step`] on
//! precomputed predictions), `both` (the two, as the predictor and fsm processes run them per
//! frame), over a frame's 28 channels; `direction` (the Fisher projection, the class mixtures and
//! the posteriors) over 28, 64 or 128 channels. The cases are those of `step_cost`.

mod common;

use std::error::Error;
use std::hint::black_box;
use std::path::{Path, PathBuf};

use clap::{Parser, ValueEnum};
use common::{DirectionCase, StageCase, stamp};
use reachcast_motion::online::{CHAIN_EPOCH, DecisionStage, PredictionStage};
use reachcast_motion::{CHANNELS, MAX_CLASSES};

/// Steps run before the counted ones, in both runs alike: the first steps start the intention
/// filter (its preroll) and touch every page of the model.
const WARM_UP: usize = 1000;

/// What one step is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Part {
    /// The prediction stage: frame validation, intention filter and HMM, reducer, mixtures.
    Prediction,
    /// The decision stage: evidence, stopping rule, FSM.
    Decision,
    /// The prediction and then the decision stage.
    Both,
    /// The Fisher projection, the class mixtures and the posteriors, on samples of any width.
    Direction,
}

/// Runs setup, a warm-up and then exactly `--steps` steps of one configuration.
#[derive(Debug, Parser)]
struct Args {
    /// What one step is.
    #[arg(long, value_enum)]
    part: Part,
    /// Classes: 4, 8 or 16.
    #[arg(long)]
    classes: usize,
    /// Channels per sample: 28 (a frame) for the stages, at least the classes for `direction`.
    #[arg(long, default_value_t = CHANNELS)]
    channels: usize,
    /// Steps after the warm-up.
    #[arg(long)]
    steps: usize,
    /// Folder of trained cases: a case found there is loaded, a missing one is trained and written.
    /// Training under callgrind would take about 50 times longer than natively, so a native run
    /// fills the folder and the counted runs only load and step.
    #[arg(long)]
    cache: Option<PathBuf>,
}

/// Multiply-adds one step of the direction part needs at the least, for `channels` inputs, `dims`
/// projected features and `gaussians` components over all classes: `D·d` for the projection, and
/// per Gaussian `d(d+1)/2` for the triangular product `y = Uᵀ(x − μ)` (`U` the Cholesky factor of
/// its precision) and `d` for `|y|²`. Centring, the log-sum-exp and the posteriors' normalisation
/// are `O(d)` per Gaussian or `O(1)` per class, and are left out.
fn direction_multiply_adds(channels: usize, dims: usize, gaussians: usize) -> usize {
    channels * dims + gaussians * (dims * (dims + 1) / 2 + dims)
}

/// Multiply-adds of the intention part of a prediction step: 6 for the squares of the two gyro
/// vectors, 5 per second-order section of the band-pass (transposed direct form II), and for an
/// HMM of `states` states `states²` for the forward step's transition and 2 per state for the
/// Gaussian log emission.
fn intention_multiply_adds(sections: usize, states: usize) -> usize {
    6 + 5 * sections + states * states + 2 * states
}

/// The case in `cache` under `name`, or `make()` written there.
fn cached<T>(
    cache: Option<&Path>,
    name: &str,
    make: impl FnOnce() -> T,
) -> Result<T, Box<dyn Error>>
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let Some(folder) = cache else {
        return Ok(make());
    };
    let path = folder.join(format!("{name}.json"));
    if path.exists() {
        return Ok(serde_json::from_str(&std::fs::read_to_string(&path)?)?);
    }
    let case = make();
    std::fs::create_dir_all(folder)?;
    std::fs::write(&path, serde_json::to_string(&case)?)?;
    Ok(case)
}

/// What a configuration is, printed as `key=value` fields for the script's table.
struct Shape {
    dims: usize,
    gaussians: usize,
    multiply_adds: usize,
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let (shape, checksum) = match args.part {
        Part::Direction => run_direction(&args)?,
        Part::Prediction | Part::Decision | Part::Both => run_stages(&args)?,
    };
    println!(
        "part={:?} classes={} channels={} dims={} gaussians={} multiply_adds={} steps={} checksum={checksum:e}",
        args.part,
        args.classes,
        args.channels,
        shape.dims,
        shape.gaussians,
        shape.multiply_adds,
        args.steps,
    );
    Ok(())
}

/// The direction part over `args.channels` channels; returns the shape and a checksum of the steps.
fn run_direction(args: &Args) -> Result<(Shape, f64), Box<dyn Error>> {
    let name = format!("direction-{}x{}", args.classes, args.channels);
    let case: DirectionCase = cached(args.cache.as_deref(), &name, || {
        DirectionCase::new(args.classes, args.channels)
    })?;
    case.direction.validate()?;
    let mut posteriors = [0.0; MAX_CLASSES];
    let mut checksum = 0.0;
    for i in 0..WARM_UP + args.steps {
        let sample = &case.samples[i % case.samples.len()];
        checksum += case.step(black_box(sample), &mut posteriors);
    }
    let dims = case.direction.dim();
    let gaussians = gaussians(case.direction.mixtures());
    let shape = Shape {
        dims,
        gaussians,
        multiply_adds: direction_multiply_adds(args.channels, dims, gaussians),
    };
    Ok((shape, checksum))
}

/// The prediction stage, the decision stage or both over a frame; returns the shape and a
/// checksum of the steps.
fn run_stages(args: &Args) -> Result<(Shape, f64), Box<dyn Error>> {
    if args.channels != CHANNELS {
        return Err(format!("the stages take frames of {CHANNELS} channels").into());
    }
    let name = format!("stage-{}", args.classes);
    let case: StageCase = cached(args.cache.as_deref(), &name, || {
        StageCase::new(args.classes)
    })?;
    let model = &case.model;
    model.validate()?;
    let frames = &case.frames;
    let mut prediction_stage = PredictionStage::new(model);
    let mut decision_stage = DecisionStage::new(model);
    let mut checksum = 0.0;
    let steps = 0..WARM_UP + args.steps;
    if args.part == Part::Decision {
        let predictions = case.predictions();
        for seq in steps {
            let prediction = &predictions[seq % predictions.len()];
            let step = decision_stage.step(CHAIN_EPOCH, stamp(seq), black_box(prediction))?;
            checksum += step.ratio;
        }
    } else {
        for seq in steps {
            let frame = &frames[seq % frames.len()];
            let prediction = prediction_stage.step(stamp(seq), black_box(frame))?;
            checksum += prediction.p_motion + prediction.posteriors[0];
            if args.part == Part::Both {
                checksum += decision_stage
                    .step(CHAIN_EPOCH, stamp(seq), &prediction)?
                    .ratio;
            }
        }
    }
    let dims = model.reducer.dim();
    let gaussians = gaussians(model.direction.mixtures());
    let prediction = direction_multiply_adds(CHANNELS, dims, gaussians)
        + intention_multiply_adds(
            model.intention.sections.len(),
            model.intention.hmm.means().len(),
        );
    let shape = Shape {
        dims,
        gaussians,
        // The decision stage adds the posteriors into the evidence and compares: no products.
        multiply_adds: if args.part == Part::Decision {
            0
        } else {
            prediction
        },
    };
    Ok((shape, checksum))
}

/// Components over all classes' mixtures.
fn gaussians(mixtures: &[reachcast_motion::gmm::GaussianMixture]) -> usize {
    mixtures.iter().map(|g| g.n_components()).sum()
}
