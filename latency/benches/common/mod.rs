//! The models and inputs both step-cost benchmarks run: `step_cost` times them with criterion,
//! `step_instructions` counts their instructions under callgrind. One definition, so the two
//! measure the same steps.
//!
//! - [`StageCase`]: a whole model over the 28 channels of a frame and a held-out stream of frames,
//!   for the prediction and decision stages. The simulator lays out 4 or 8 targets; 16 classes are
//!   its 8 directions with each forward movement split into its first and second half, so the
//!   model is trained by the ordinary training path on frames an armband could give.
//! - [`DirectionCase`]: the part of the prediction step whose cost grows with the channels, the
//!   Fisher projection and the per-class mixtures, on synthetic class blobs of 28, 64 or 128
//!   channels (high-density sEMG). A model file, its reducer and [`Frame`] are fixed at 28 channels,
//!   so wider inputs can only be had here.

use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use reachcast_datasets::Session;
use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_evaluation::fit::{TrainingParams, fit_labelled, fit_on_sessions};
use reachcast_motion::gmm::{DirectionModel, DirectionParams};
use reachcast_motion::model::Model;
use reachcast_motion::online::{PredictionStage, Stamp};
use reachcast_motion::predictor::FramePrediction;
use reachcast_motion::reduce::{FisherProjection, MAX_DIM, ReducerKind, ReducerParams};
use reachcast_motion::{Frame, MAX_CLASSES};

/// Seed of the simulated subject and of the synthetic blobs: every run measures the same data.
const SEED: u64 = 42;

/// A model over frames and the frames its stages are stepped on.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct StageCase {
    /// Trained on two simulated sessions of 5 repetitions per direction.
    pub model: Model,
    /// A third, held-out session of the same subject.
    pub frames: Vec<Frame>,
}

impl StageCase {
    /// A case of 4, 8 or 16 classes; see the module's documentation for 16.
    pub fn new(classes: usize) -> Self {
        let simulated = if classes == 16 { 8 } else { classes };
        let mut sessions = simulate_subject(
            0,
            &SimParams {
                classes: simulated,
                sessions: 3,
                repetitions: 5,
                seed: SEED,
            },
        )
        .expect("the simulator lays out 4 or 8 targets; 16 split 8");
        let held_out = sessions.pop().expect("3 sessions");
        let params = TrainingParams::demo(ReducerParams::new(ReducerKind::Fda));
        let model = if classes == 16 {
            let labels: Vec<Vec<Option<usize>>> = sessions.iter().map(halves).collect();
            let names = sessions[0]
                .classes
                .iter()
                .flat_map(|name| [format!("{name}.early"), format!("{name}.late")])
                .collect();
            fit_labelled(&sessions, &labels, names, &params)
        } else {
            fit_on_sessions(&sessions, &params)
        }
        .expect("simulated data trains");
        Self {
            model,
            frames: held_out.frames,
        }
    }

    /// The prediction stage's output for every frame, in order, as one stream: what the decision
    /// stage is stepped on when it is measured alone.
    pub fn predictions(&self) -> Vec<FramePrediction> {
        let mut stage = PredictionStage::new(&self.model);
        self.frames
            .iter()
            .enumerate()
            .map(|(seq, frame)| {
                stage
                    .step(stamp(seq), frame)
                    .expect("simulated frames are valid")
            })
            .collect()
    }
}

/// The stamp of frame `seq` of the one stream every case runs: stepping through the frames again
/// and again keeps the stream unbroken, so no step pays for a restart.
pub fn stamp(seq: usize) -> Stamp {
    Stamp {
        stream: 0,
        seq: seq as u64,
    }
}

/// Per frame, class `2c` in the first half of a forward movement to class `c` and `2c + 1` in its
/// second half.
fn halves(session: &Session) -> Vec<Option<usize>> {
    let mut labels = vec![None; session.frames.len()];
    for trial in &session.trials {
        if let Some(span) = &trial.forward {
            let middle = span.start + span.len() / 2;
            for (frame, label) in labels
                .iter_mut()
                .enumerate()
                .take(span.end)
                .skip(span.start)
            {
                *label = Some(2 * trial.class + usize::from(frame >= middle));
            }
        }
    }
    labels
}

/// A direction model over samples of any width and samples to score.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct DirectionCase {
    /// Fisher projection from the channels to `classes − 1` features.
    pub projection: FisherProjection,
    /// One mixture per class over the projected features, of [`COMPONENTS`] components each.
    pub direction: DirectionModel,
    /// Held-out samples, one per entry, cycled through by the steps.
    pub samples: Vec<Vec<f64>>,
}

/// Training samples per class: enough for a within-class scatter of full rank in 128 dimensions
/// and for three full-covariance components in 15.
const TRAINING_PER_CLASS: usize = 200;

/// Components per class: what the trained 4- and 8-class models choose by BIC (the blobs, one
/// Gaussian each, would get one), so that the cost is that of a model of the shape training gives.
const COMPONENTS: usize = 3;

/// Held-out samples per class.
const HELD_OUT_PER_CLASS: usize = 25;

impl DirectionCase {
    /// Fits on `classes` blobs in `channels` dimensions: class `c` is centred 3 units along
    /// channel `c`, with noise of about unit variance that is correlated between neighbouring
    /// channels (as neighbouring electrodes of a high-density grid are), so covariances are full.
    pub fn new(classes: usize, channels: usize) -> Self {
        assert!(classes <= channels, "one channel per class centre");
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(SEED);
        let mut blobs = |per_class: usize| {
            let labels: Vec<usize> = (0..per_class * classes).map(|i| i % classes).collect();
            let mut x = DMatrix::zeros(labels.len(), channels);
            for (i, &class) in labels.iter().enumerate() {
                let mut previous = 0.0;
                for c in 0..channels {
                    // Sum of three uniforms on [−1, 1): variance 1, nearly Gaussian.
                    let noise: f64 = (0..3).map(|_| 2.0 * rng.random::<f64>() - 1.0).sum();
                    previous = 0.5 * previous + noise;
                    x[(i, c)] = previous + if c == class { 3.0 } else { 0.0 };
                }
            }
            (x, labels)
        };
        let (x, labels) = blobs(TRAINING_PER_CLASS);
        let (held_out, _) = blobs(HELD_OUT_PER_CLASS);
        let projection = FisherProjection::fit(&x, &labels, classes, 1e-8)
            .expect("blobs have a within-class scatter of full rank");
        let direction = DirectionParams {
            min_components: COMPONENTS,
            max_components: COMPONENTS,
            ..DirectionParams::default()
        }
        .fit(&(&x * projection.scalings()), &labels, classes)
        .expect("projected blobs fit");
        let samples = held_out
            .row_iter()
            .map(|row| row.iter().copied().collect())
            .collect();
        Self {
            projection,
            direction,
            samples,
        }
    }

    /// One step of the direction part: the class posteriors ρ̃ of `sample` into
    /// `posteriors[..classes]`, returning `log Σ_l ρ_l`, as the predictor's direction classifier
    /// computes them from a frame. Does not allocate.
    #[inline]
    pub fn step(&self, sample: &[f64], posteriors: &mut [f64]) -> f64 {
        let dim = self.direction.dim();
        let mut features = [0.0; MAX_DIM];
        self.projection.transform(sample, &mut features[..dim]);
        let mut log_likelihoods = [0.0; MAX_CLASSES];
        self.direction
            .log_likelihoods(&features[..dim], &mut log_likelihoods);
        DirectionModel::posteriors(&log_likelihoods[..self.direction.classes()], posteriors)
    }
}
