//! Fitting a whole [`Model`] from labelled recordings.
//!
//! The intention HMM sees exactly what the online predictor sees: the gyro speed through the causal
//! band-pass, started as [`SpeedFilter`] starts it, one sequence per recording.
//! The reducer and the per-class GMMs are fitted on the frames of forward movements, each labelled
//! with its class. Thresholds and FSM counts come in as parameters: choosing them is the job of
//! cross-validation on top of this.

use crate::{CHANNELS, Frame};
use nalgebra::DMatrix;

use crate::dsp::{ButterworthError, FilterBand, Section, butterworth};
use crate::evidence::DecisionRule;
use crate::features::{FrameError, gyro_speed, validate_frame};
use crate::fsm::FsmParams;
use crate::gmm::{DirectionModel, DirectionParams, GmmError};
use crate::hmm::{HmmError, HmmParams};
use crate::model::{IntentionModel, MODEL_FORMAT, MODEL_VERSION, Model, ModelError};
use crate::predictor::SpeedFilter;
use crate::reduce::{ReduceError, Reducer, ReducerParams};

/// One recording: its frames and, per frame, the class of the forward movement it belongs to
/// (`None` at rest and on the way back).
#[derive(Debug, Clone, Copy)]
pub struct LabelledRecording<'a> {
    /// Frames at the model's sample rate.
    pub frames: &'a [Frame],
    /// One entry per frame.
    pub labels: &'a [Option<usize>],
}

/// Everything a fit needs besides the data.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingParams {
    /// Frame rate, Hz.
    pub sample_rate_hz: f64,
    /// Band of the causal intention filter (the paper's 0.01-3 Hz).
    pub intention_band: FilterBand,
    /// Its prototype order (the paper's 4).
    pub intention_order: usize,
    /// The intention HMM (2 states).
    pub hmm: HmmParams,
    /// The reducer.
    pub reducer: ReducerParams,
    /// The direction GMMs.
    pub direction: DirectionParams,
    /// The stopping rule.
    pub rule: DecisionRule,
    /// X and Y.
    pub fsm: FsmParams,
}

impl TrainingParams {
    /// The paper's settings with the given reducer, rule and FSM counts.
    pub fn new(reducer: ReducerParams, rule: DecisionRule, fsm: FsmParams) -> Self {
        Self {
            sample_rate_hz: 100.0,
            intention_band: FilterBand::BandPass {
                low: 0.01,
                high: 3.0,
            },
            intention_order: 4,
            hmm: HmmParams::new(2),
            reducer,
            direction: DirectionParams::default(),
            rule,
            fsm,
        }
    }
}

/// Why a model could not be fitted.
#[derive(Debug, thiserror::Error)]
pub enum TrainingError {
    /// No recording, or labels that do not match the frames.
    #[error("training data: {0}")]
    Data(String),
    /// A frame is not what an armband can produce.
    #[error("recording {recording}, frame {frame}: {source}")]
    Frame {
        /// Recording index.
        recording: usize,
        /// Frame index.
        frame: usize,
        /// What is wrong.
        #[source]
        source: FrameError,
    },
    /// The intention filter.
    #[error("intention filter: {0}")]
    Filter(#[from] ButterworthError),
    /// The HMM.
    #[error("intention HMM: {0}")]
    Hmm(#[from] HmmError),
    /// The reducer.
    #[error("feature reduction: {0}")]
    Reduce(#[from] ReduceError),
    /// The GMMs.
    #[error("direction GMMs: {0}")]
    Gmm(#[from] GmmError),
    /// The assembled model is inconsistent.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// The causally filtered gyro speed of a recording, as the online predictor computes it.
pub fn intention_feature(sections: &[Section], mean_speed: f64, frames: &[Frame]) -> Vec<f64> {
    let mut filter =
        SpeedFilter::new(sections.to_vec(), mean_speed).expect("designed filters have sections");
    frames.iter().map(|f| filter.step(gyro_speed(f))).collect()
}

/// Fits motion direction alone: the reducer on frames `x` (`n × 28`) with class labels, then the
/// per-class GMMs on the reduced frames.
pub fn fit_direction(
    x: &DMatrix<f64>,
    labels: &[usize],
    classes: usize,
    reducer: &ReducerParams,
    direction: &DirectionParams,
) -> Result<(Reducer, DirectionModel), TrainingError> {
    let reducer = reducer.fit(x, labels, classes)?;
    let reduced = reducer.transform_rows(x);
    let direction = direction.fit(&reduced, labels, classes)?;
    Ok((reducer, direction))
}

/// Fits a model on labelled recordings with class names `classes`.
pub fn fit_model(
    recordings: &[LabelledRecording<'_>],
    classes: Vec<String>,
    params: &TrainingParams,
) -> Result<Model, TrainingError> {
    if recordings.is_empty() {
        return Err(TrainingError::Data("no recording".into()));
    }
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for (recording, r) in recordings.iter().enumerate() {
        if r.frames.len() != r.labels.len() {
            return Err(TrainingError::Data(format!(
                "recording {recording} has {} frames but {} labels",
                r.frames.len(),
                r.labels.len()
            )));
        }
        for (frame, (f, l)) in r.frames.iter().zip(r.labels).enumerate() {
            validate_frame(f).map_err(|source| TrainingError::Frame {
                recording,
                frame,
                source,
            })?;
            if let Some(l) = *l {
                if l >= classes.len() {
                    return Err(TrainingError::Data(format!(
                        "recording {recording}, frame {frame}: class {l} of {} classes",
                        classes.len()
                    )));
                }
                rows.extend_from_slice(f);
                labels.push(l);
            }
        }
    }
    let sections = butterworth(
        params.intention_order,
        params.intention_band,
        params.sample_rate_hz,
    )?;
    let (count, total) = recordings
        .iter()
        .flat_map(|r| r.frames.iter().map(gyro_speed))
        .fold((0usize, 0.0), |(n, s), v| (n + 1, s + v));
    let mean_speed = total / count.max(1) as f64;
    let features: Vec<Vec<f64>> = recordings
        .iter()
        .map(|r| intention_feature(&sections, mean_speed, r.frames))
        .collect();
    let sequences: Vec<&[f64]> = features.iter().map(Vec::as_slice).collect();
    let intention = IntentionModel {
        band: params.intention_band,
        order: params.intention_order,
        sections,
        mean_speed,
        hmm: params.hmm.fit(&sequences)?,
    };

    let x = DMatrix::from_row_slice(labels.len(), CHANNELS, &rows);
    let (reducer, direction) = fit_direction(
        &x,
        &labels,
        classes.len(),
        &params.reducer,
        &params.direction,
    )?;

    let model = Model {
        format: MODEL_FORMAT.into(),
        version: MODEL_VERSION,
        channels: CHANNELS,
        sample_rate_hz: params.sample_rate_hz,
        classes,
        intention,
        reducer,
        direction,
        rule: params.rule,
        fsm: params.fsm,
    };
    model.validate()?;
    Ok(model)
}
