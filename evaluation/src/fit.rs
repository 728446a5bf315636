//! Fitting a whole [`Model`] from labelled recordings.
//!
//! The intention HMM sees exactly what the online predictor sees: the gyro speed through the causal
//! band-pass, started as [`SpeedFilter`] starts it, one sequence per recording.
//! The reducer and the per-class GMMs are fitted on the inputs of the frames of forward movements,
//! each labelled with its class; derived inputs come from [`input_rows`], the predictor's own
//! stage behind the fitted intention filter. Thresholds and FSM counts come in as parameters:
//! choosing them is the job of cross-validation ([`train`](crate::train)).

use nalgebra::DMatrix;
use reachcast_datasets::{ClassListMismatch, Session, check_class_lists};
use reachcast_motion::cusum::CusumError;
use reachcast_motion::dsp::{FilterBand, Section};
use reachcast_motion::evidence::{DecisionRule, RuleError};
use reachcast_motion::features::{FrameError, gyro_speed, validate_frame};
use reachcast_motion::fsm::{FsmParams, FsmParamsError};
use reachcast_motion::gmm::{DirectionModel, DirectionParams, DirectionValidParams, GmmError};
use reachcast_motion::hmm::{HmmError, HmmParams, HmmValidParams};
use reachcast_motion::inputs::{FeatureSet, input_rows};
use reachcast_motion::model::{
    IntentionDetector, IntentionFilterError, IntentionModel, MODEL_FORMAT, MODEL_VERSION, Model,
    ModelError,
};
use reachcast_motion::predictor::SpeedFilter;
use reachcast_motion::reduce::{ReduceError, Reducer, ReducerParams, ReducerValidParams};
use reachcast_motion::{CHANNELS, Frame};

/// One recording: its frames and, per frame, the class of the forward movement it belongs to
/// (`None` at rest and on the way back).
#[derive(Debug, Clone, Copy)]
pub struct LabelledRecording<'a> {
    /// Frames at the model's sample rate.
    pub frames: &'a [Frame],
    /// One entry per frame.
    pub labels: &'a [Option<usize>],
}

/// Everything a fit needs besides the data. Unchecked; see [`TrainingParams::check`].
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
    /// What reads REST or MOTION online from the HMM's states (the paper's HMM filter).
    pub intention_detector: IntentionDetector,
    /// What the reducer reads per frame (the paper's 28 channels).
    pub features: FeatureSet,
    /// The reducer.
    pub reducer: ReducerParams,
    /// The direction GMMs.
    pub direction: DirectionParams,
    /// The stopping rule.
    pub rule: DecisionRule,
    /// X and Y.
    pub fsm: FsmParams,
}

/// The band of the causal intention filter: the paper's 0.01-3 Hz.
pub const INTENTION_BAND: FilterBand = FilterBand::BandPass {
    low: 0.01,
    high: 3.0,
};

impl TrainingParams {
    /// The paper's settings with the given reducer, rule and FSM counts.
    pub fn new(reducer: ReducerParams, rule: DecisionRule, fsm: FsmParams) -> Self {
        Self {
            sample_rate_hz: 100.0,
            intention_band: INTENTION_BAND,
            intention_order: 4,
            hmm: HmmParams::new(2),
            intention_detector: IntentionDetector::Hmm,
            features: FeatureSet::Paper,
            reducer,
            direction: DirectionParams::default(),
            rule,
            fsm,
        }
    }

    /// The settings of the demo and of the tests and benchmarks that need a model quickly: the
    /// paper's with fixed thresholds (th_r = 0.9, th_s = 40 samples) and FSM counts (X = 10,
    /// Y = 60 samples) instead of cross-validated ones, so a model is fitted on simulated sessions
    /// in about a second. [`train`](crate::train::train) chooses both from the data instead.
    pub fn demo(reducer: ReducerParams) -> Self {
        Self::new(
            reducer,
            DecisionRule::new(0.9, 40.0),
            FsmParams::new(10, 60),
        )
    }

    /// Checks every part, and designs the intention filter (so an order, or a band the sample rate
    /// cannot carry, that gives no usable filter is refused here, before any data is read).
    pub fn check(&self) -> Result<TrainingValidParams, TrainingParamsError> {
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return Err(TrainingParamsError::SampleRate(self.sample_rate_hz));
        }
        let sections = IntentionModel::design(
            self.intention_order,
            self.intention_band,
            self.sample_rate_hz,
        )?;
        let hmm = self.hmm.check()?;
        if self.hmm.states() != 2 {
            return Err(TrainingParamsError::IntentionStates(self.hmm.states()));
        }
        self.intention_detector.check()?;
        self.rule.validate()?;
        self.fsm.validate()?;
        Ok(TrainingValidParams {
            sample_rate_hz: self.sample_rate_hz,
            intention_band: self.intention_band,
            intention_order: self.intention_order,
            sections,
            hmm,
            intention_detector: self.intention_detector,
            features: self.features,
            reducer: self.reducer.check()?,
            direction: self.direction.check()?,
            rule: self.rule,
            fsm: self.fsm,
        })
    }
}

/// Why [`TrainingParams`] were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainingParamsError {
    /// The frame rate is not a rate.
    #[error("sample rate {0} Hz must be positive and finite")]
    SampleRate(f64),
    /// The intention filter cannot be designed or used: an order out of range, a band edge beyond
    /// Nyquist, or an unstable design.
    #[error("{0}")]
    IntentionFilter(#[from] IntentionFilterError),
    /// The intention HMM must have the two states REST and MOTION.
    #[error("the intention HMM has 2 states (REST and MOTION), not {0}")]
    IntentionStates(usize),
    /// A detector that cannot run.
    #[error("intention detector: {0}; give `--cusum-threshold` a positive number of nats")]
    IntentionDetector(#[from] CusumError),
    /// The HMM's fitting parameters.
    #[error("intention HMM: {0}")]
    Hmm(#[from] HmmError),
    /// The reducer's parameters.
    #[error("feature reduction: {0}")]
    Reducer(#[from] ReduceError),
    /// The GMMs' parameters.
    #[error("direction GMMs: {0}")]
    Direction(#[from] GmmError),
    /// The thresholds.
    #[error("stopping rule: {0}")]
    Rule(#[from] RuleError),
    /// X and Y.
    #[error("FSM: {0}")]
    Fsm(#[from] FsmParamsError),
}

/// Checked [`TrainingParams`], with the intention filter designed.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingValidParams {
    sample_rate_hz: f64,
    intention_band: FilterBand,
    intention_order: usize,
    sections: Vec<Section>,
    hmm: HmmValidParams,
    intention_detector: IntentionDetector,
    features: FeatureSet,
    reducer: ReducerValidParams,
    direction: DirectionValidParams,
    rule: DecisionRule,
    fsm: FsmParams,
}

/// Why a model could not be fitted.
#[derive(Debug, thiserror::Error)]
pub enum TrainingError {
    /// The parameters were refused.
    #[error("training parameters: {0}")]
    Params(#[from] TrainingParamsError),
    /// Nothing to fit on.
    #[error("no recording to train on; give at least one session")]
    NoRecording,
    /// Per-session labels that do not match the sessions.
    #[error("{labels} label sequences for {sessions} sessions; give one per session")]
    LabelSequences {
        /// Label sequences given.
        labels: usize,
        /// Sessions given.
        sessions: usize,
    },
    /// Labels that do not match the frames.
    #[error("recording {recording} has {frames} frames but {labels} labels; give one per frame")]
    LabelCount {
        /// Recording index.
        recording: usize,
        /// Its frames.
        frames: usize,
        /// Its labels.
        labels: usize,
    },
    /// A label beyond the class names.
    #[error(
        "recording {recording}, frame {frame}: class {class} of {classes} classes; label with indices into the class names"
    )]
    ClassOutOfRange {
        /// Recording index.
        recording: usize,
        /// Frame index.
        frame: usize,
        /// The label.
        class: usize,
        /// Class names given.
        classes: usize,
    },
    /// Sessions of different class lists.
    #[error("{0}")]
    Classes(#[from] ClassListMismatch),
    /// A frame is not what an armband can produce.
    #[error("recording {recording}, frame {frame}: {source}; check the recording's source")]
    Frame {
        /// Recording index.
        recording: usize,
        /// Frame index.
        frame: usize,
        /// What is wrong.
        #[source]
        source: FrameError,
    },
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
    #[error("the fitted model: {0}")]
    Model(#[from] ModelError),
}

/// The causally filtered gyro speed of a recording, as the online predictor computes it.
fn intention_feature(sections: &[Section], mean_speed: f64, frames: &[Frame]) -> Vec<f64> {
    let mut filter =
        SpeedFilter::new(sections.to_vec(), mean_speed).expect("designed filters have sections");
    frames.iter().map(|f| filter.step(gyro_speed(f))).collect()
}

/// Fits motion direction alone: the reducer on inputs `x` (`n × width`) with class labels, then
/// the per-class GMMs on the reduced inputs.
pub fn fit_direction(
    x: &DMatrix<f64>,
    labels: &[usize],
    classes: usize,
    reducer: &ReducerValidParams,
    direction: &DirectionValidParams,
) -> Result<(Reducer, DirectionModel), TrainingError> {
    let reducer = reducer.fit(x, labels, classes)?;
    let reduced = reducer.transform_rows(x);
    let direction = direction.fit(&reduced, labels, classes)?;
    Ok((reducer, direction))
}

impl TrainingValidParams {
    /// Fits motion intention alone on recordings (checked frames): the training mean speed, the
    /// HMM on the causally filtered speed, and the detector.
    pub fn fit_intention(&self, recordings: &[&[Frame]]) -> Result<IntentionModel, TrainingError> {
        let (count, total) = recordings
            .iter()
            .flat_map(|r| r.iter().map(gyro_speed))
            .fold((0usize, 0.0), |(n, s), v| (n + 1, s + v));
        let mean_speed = total / count.max(1) as f64;
        let features: Vec<Vec<f64>> = recordings
            .iter()
            .map(|r| intention_feature(&self.sections, mean_speed, r))
            .collect();
        let sequences: Vec<&[f64]> = features.iter().map(Vec::as_slice).collect();
        Ok(IntentionModel {
            band: self.intention_band,
            order: self.intention_order,
            sections: self.sections.clone(),
            mean_speed,
            hmm: self.hmm.fit(&sequences)?,
            detector: self.intention_detector,
        })
    }

    /// Fits a model on labelled recordings with class names `classes`.
    pub fn fit(
        &self,
        recordings: &[LabelledRecording<'_>],
        classes: Vec<String>,
    ) -> Result<Model, TrainingError> {
        if recordings.is_empty() {
            return Err(TrainingError::NoRecording);
        }
        for (recording, r) in recordings.iter().enumerate() {
            if r.frames.len() != r.labels.len() {
                return Err(TrainingError::LabelCount {
                    recording,
                    frames: r.frames.len(),
                    labels: r.labels.len(),
                });
            }
            for (frame, (f, l)) in r.frames.iter().zip(r.labels).enumerate() {
                validate_frame(f).map_err(|source| TrainingError::Frame {
                    recording,
                    frame,
                    source,
                })?;
                if let Some(class) = *l
                    && class >= classes.len()
                {
                    return Err(TrainingError::ClassOutOfRange {
                        recording,
                        frame,
                        class,
                        classes: classes.len(),
                    });
                }
            }
        }
        let frames: Vec<&[Frame]> = recordings.iter().map(|r| r.frames).collect();
        let intention = self.fit_intention(&frames)?;

        let width = self.features.width();
        let mut rows = Vec::new();
        let mut labels = Vec::new();
        for r in recordings {
            let inputs = input_rows(&intention, self.features, self.sample_rate_hz, r.frames);
            for (row, l) in inputs.chunks_exact(width).zip(r.labels) {
                if let Some(class) = *l {
                    rows.extend_from_slice(row);
                    labels.push(class);
                }
            }
        }
        let x = DMatrix::from_row_slice(labels.len(), width, &rows);
        let (reducer, direction) =
            fit_direction(&x, &labels, classes.len(), &self.reducer, &self.direction)?;

        let model = Model {
            format: MODEL_FORMAT.into(),
            version: MODEL_VERSION,
            channels: CHANNELS,
            sample_rate_hz: self.sample_rate_hz,
            classes,
            intention,
            features: self.features,
            reducer,
            direction,
            rule: self.rule,
            fsm: self.fsm,
            training: None,
        };
        model.validate()?;
        Ok(model)
    }
}

/// Fits a model on sessions whose trial times are known (simulated ones), labelling each frame of a
/// forward movement with its trial's class. All sessions must share one class list.
pub fn fit_on_sessions(
    sessions: &[Session],
    params: &TrainingParams,
) -> Result<Model, TrainingError> {
    let first = sessions.first().ok_or(TrainingError::NoRecording)?;
    check_class_lists(sessions)?;
    let labels: Vec<Vec<Option<usize>>> = sessions.iter().map(Session::forward_labels).collect();
    fit_labelled(sessions, &labels, first.classes.clone(), params)
}

/// Fits a model with class names `classes` on sessions with, per session and frame, the class of the
/// forward movement the frame belongs to (`None` elsewhere).
pub fn fit_labelled(
    sessions: &[Session],
    labels: &[Vec<Option<usize>>],
    classes: Vec<String>,
    params: &TrainingParams,
) -> Result<Model, TrainingError> {
    if labels.len() != sessions.len() {
        return Err(TrainingError::LabelSequences {
            labels: labels.len(),
            sessions: sessions.len(),
        });
    }
    let recordings: Vec<LabelledRecording<'_>> = sessions
        .iter()
        .zip(labels)
        .map(|(s, l)| LabelledRecording {
            frames: &s.frames,
            labels: l,
        })
        .collect();
    params.check()?.fit(&recordings, classes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachcast_datasets::simulate::{SimParams, simulate_subject};
    use reachcast_motion::dsp::ButterworthError;
    use reachcast_motion::reduce::ReducerKind;

    fn demo() -> TrainingParams {
        TrainingParams::demo(ReducerParams::new(ReducerKind::Fda))
    }

    fn refused(params: TrainingParams) -> TrainingParamsError {
        params.check().unwrap_err()
    }

    #[test]
    fn a_sample_rate_that_is_not_positive_is_refused() {
        for sample_rate_hz in [0.0, -100.0, f64::NAN] {
            let err = refused(TrainingParams {
                sample_rate_hz,
                ..demo()
            });
            assert!(
                matches!(err, TrainingParamsError::SampleRate(r) if r.to_bits() == sample_rate_hz.to_bits()),
                "{err}"
            );
        }
    }

    #[test]
    fn a_zero_intention_order_is_refused() {
        let err = refused(TrainingParams {
            intention_order: 0,
            ..demo()
        });
        assert_eq!(
            err,
            TrainingParamsError::IntentionFilter(IntentionFilterError::Order(0))
        );
    }

    #[test]
    fn an_intention_band_beyond_nyquist_is_refused() {
        let err = refused(TrainingParams {
            intention_band: FilterBand::BandPass {
                low: 0.01,
                high: 60.0,
            },
            ..demo()
        });
        assert_eq!(
            err,
            TrainingParamsError::IntentionFilter(IntentionFilterError::Band(
                ButterworthError::BadEdge {
                    edge: 60.0,
                    nyquist: 50.0
                }
            ))
        );
    }

    #[test]
    fn invalid_hmm_params_are_refused() {
        let err = refused(TrainingParams {
            hmm: HmmParams::new(2).restarts(0),
            ..demo()
        });
        assert!(matches!(
            err,
            TrainingParamsError::Hmm(HmmError::BadParameter(_))
        ));
    }

    #[test]
    fn an_intention_hmm_of_three_states_is_refused() {
        let err = refused(TrainingParams {
            hmm: HmmParams::new(3),
            ..demo()
        });
        assert_eq!(err, TrainingParamsError::IntentionStates(3));
    }

    #[test]
    fn invalid_reducer_params_are_refused() {
        let err = refused(TrainingParams {
            reducer: ReducerParams {
                fisher_regularisation: -1.0,
                ..ReducerParams::new(ReducerKind::Fda)
            },
            ..demo()
        });
        assert!(matches!(
            err,
            TrainingParamsError::Reducer(ReduceError::BadParameter(_))
        ));
    }

    #[test]
    fn invalid_direction_params_are_refused() {
        let err = refused(TrainingParams {
            direction: DirectionParams {
                min_components: 0,
                ..DirectionParams::default()
            },
            ..demo()
        });
        assert!(matches!(
            err,
            TrainingParamsError::Direction(GmmError::BadParameter(_))
        ));
    }

    #[test]
    fn a_rule_out_of_range_is_refused() {
        let err = refused(TrainingParams {
            rule: DecisionRule::new(0.9, 0.0),
            ..demo()
        });
        assert_eq!(err, TrainingParamsError::Rule(RuleError::SumThreshold(0.0)));
    }

    #[test]
    fn zero_fsm_counts_are_refused() {
        let err = refused(TrainingParams {
            fsm: FsmParams::new(10, 0),
            ..demo()
        });
        assert_eq!(
            err,
            TrainingParamsError::Fsm(FsmParamsError::ZeroCount { x: 10, y: 0 })
        );
    }

    #[test]
    fn the_demo_params_are_the_papers_with_fixed_thresholds_and_counts() {
        let reducer = ReducerParams::new(ReducerKind::Pca);
        let demo = TrainingParams::demo(reducer);
        assert_eq!(
            demo,
            TrainingParams::new(
                reducer,
                DecisionRule::new(0.9, 40.0),
                FsmParams::new(10, 60)
            )
        );
        assert!(demo.check().is_ok());
    }

    #[test]
    fn recordings_that_do_not_fit_their_labels_are_refused() {
        let valid = demo().check().unwrap();
        let classes = vec!["N".to_string(), "S".to_string()];
        let fit_one = |frames: &[Frame], labels: &[Option<usize>]| {
            valid
                .fit(&[LabelledRecording { frames, labels }], classes.clone())
                .unwrap_err()
        };
        let frames = [[0.0; CHANNELS]; 3];
        assert!(matches!(
            valid.fit(&[], classes.clone()),
            Err(TrainingError::NoRecording)
        ));
        assert!(matches!(
            fit_one(&frames, &[None, Some(0)]),
            TrainingError::LabelCount {
                recording: 0,
                frames: 3,
                labels: 2
            }
        ));
        assert!(matches!(
            fit_one(&frames, &[None, Some(1), Some(2)]),
            TrainingError::ClassOutOfRange {
                recording: 0,
                frame: 2,
                class: 2,
                classes: 2
            }
        ));
        let mut broken = frames;
        broken[1][4] = f64::NAN;
        assert!(matches!(
            fit_one(&broken, &[None; 3]),
            TrainingError::Frame {
                recording: 0,
                frame: 1,
                source: FrameError::NotFinite { channel: 4 }
            }
        ));
    }

    fn simulated(classes: usize, seed: u64) -> Vec<Session> {
        simulate_subject(
            0,
            &SimParams {
                classes,
                sessions: 2,
                repetitions: 3,
                seed,
            },
        )
        .unwrap()
    }

    #[test]
    fn sessions_of_two_class_lists_or_without_labels_are_refused() {
        let mut sessions = simulated(4, 1);
        sessions.push(simulated(8, 1).remove(0));
        let err = fit_on_sessions(&sessions, &demo()).unwrap_err();
        assert!(
            matches!(&err, TrainingError::Classes(m) if m.classes.len() == 8),
            "{err}"
        );
        assert!(matches!(
            fit_on_sessions(&[], &demo()),
            Err(TrainingError::NoRecording)
        ));
        let err = fit_labelled(&sessions[..2], &[], vec!["N".into()], &demo()).unwrap_err();
        assert!(matches!(
            err,
            TrainingError::LabelSequences {
                labels: 0,
                sessions: 2
            }
        ));
    }

    #[test]
    fn a_model_on_derived_features_is_fitted_on_what_the_predictor_computes_live() {
        use reachcast_motion::predictor::{DirectionClassifier, Predictor};
        let sessions = simulated(4, 3);
        // Each derived set's first derived input, and its value before any movement.
        for (features, at_rest) in [
            (FeatureSet::RotationSinceOnset, 1.0),
            (FeatureSet::TimeSinceOnset, 0.0),
        ] {
            let mut params = demo();
            params.features = features;
            let model = fit_on_sessions(&sessions, &params).unwrap();
            assert_eq!(model.features, features);
            assert_eq!(model.reducer.inputs(), features.width());
            assert_eq!(Model::from_json(&model.to_json()).unwrap(), model);

            let frames = &sessions[1].frames;
            let rows = input_rows(&model.intention, model.features, 100.0, frames);
            let classifier =
                DirectionClassifier::new(model.reducer.clone(), model.direction.clone());
            let mut predictor = Predictor::new(&model);
            let mut offline = [0.0; reachcast_motion::MAX_CLASSES];
            let mut moving = 0;
            for (frame, row) in frames.iter().zip(rows.chunks_exact(features.width())) {
                let live = predictor.step(frame).unwrap();
                classifier.posteriors(row, &mut offline);
                assert_eq!(live.posteriors, offline, "{}", features.name());
                moving += usize::from((row[CHANNELS] - at_rest).abs() > 1e-3);
            }
            // The derived input leaves its rest value while the arm moves.
            assert!(
                moving > frames.len() / 20,
                "{}: {moving} of {}",
                features.name(),
                frames.len()
            );
        }
    }

    #[test]
    fn a_model_fitted_on_simulated_sessions_carries_the_given_rule_and_counts() {
        let sessions = simulated(4, 2);
        let model = fit_on_sessions(&sessions, &demo()).unwrap();
        assert_eq!(model.classes, ["N", "E", "S", "W"]);
        assert_eq!(model.rule, DecisionRule::new(0.9, 40.0));
        assert_eq!(model.fsm, FsmParams::new(10, 60));
        assert_eq!((model.reducer.dim(), model.direction.classes()), (3, 4));
        // REST is the quieter state: its mean filtered speed is below MOTION's.
        let means = model.intention.hmm.means();
        assert!(means[0] < means[1], "{means:?}");
        assert_eq!(model.intention.order, 4);
    }
}
