//! The model file: every fitted part the predictor and the FSM need, versioned and self-describing.
//!
//! JSON, so a person can read what a model holds. Loading checks, before anything runs on it, the
//! format tag, the version, the channel count, the class count of every part, the reducer's output
//! against the GMMs' input, and each part's own invariants; each failure says what does not fit.

use std::path::Path;

use crate::CHANNELS;

use crate::cusum::{Cusum, CusumError, check_threshold};
use crate::dsp::{
    ButterworthError, FilterBand, Section, UnstableSection, butterworth, check_stable,
};
use crate::evidence::{DecisionRule, RuleError};
use crate::fsm::{FsmParams, FsmParamsError};
use crate::gmm::{ClassCountError, DirectionModel, GmmError, check_class_count};
use crate::hmm::{Hmm, HmmError};
use crate::inputs::FeatureSet;
use crate::limits::{MAX_LEVEL, MAX_SAMPLE_RATE_HZ, within};
use crate::reduce::{ReduceError, Reducer};
use crate::training::{Training, TrainingRecordError};

/// The value of the `format` field.
pub const MODEL_FORMAT: &str = "reachcast-model";

/// The version this build writes. Version 2 added the intention detector and the FSM mode; a
/// build that reads only version 1 would run such a model as the paper's HMM and out-and-back FSM,
/// so it must refuse it. Version 3 added the feature set, which an older build would feed only
/// the frame's channels, version 4 the rule's accumulation, whose margin in nats an older build
/// would read as a ratio, version 5 the rule's decision at a movement's end, which an older
/// build would not make, and version 6 the rule's lookback, which an older build would ignore. A
/// new name in an existing field, such as a feature set, needs no new version: an older build
/// refuses the name it does not know instead of misreading it.
pub const MODEL_VERSION: u32 = 6;

/// The oldest version this build reads: version 1 files have the paper's detector and FSM, and
/// files before version 3 the paper's features.
pub const OLDEST_READABLE_VERSION: u32 = 1;

/// What decides REST or MOTION from the filtered speed, both on the fitted HMM's two Gaussians.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IntentionDetector {
    /// The paper's: the HMM's forward filter, MOTION while P(MOTION) > 0.5.
    #[default]
    Hmm,
    /// A two-sided CUSUM of the log-likelihood ratio of the HMM's MOTION and REST Gaussians
    /// ([`Cusum`]): a change once its evidence reaches `threshold` nats, however long the state
    /// before it lasted.
    Cusum {
        /// h, nats.
        threshold: f64,
    },
}

impl IntentionDetector {
    /// Checks what the detector carries (a CUSUM's threshold), before any data is read.
    pub fn check(&self) -> Result<(), CusumError> {
        match *self {
            IntentionDetector::Hmm => Ok(()),
            IntentionDetector::Cusum { threshold } => check_threshold(threshold),
        }
    }
}

/// Motion intention: the causal band-pass and the two-state HMM on its output.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IntentionModel {
    /// Band of the Butterworth filter, as designed.
    pub band: FilterBand,
    /// Prototype order.
    pub order: usize,
    /// The sections, as run.
    pub sections: Vec<Section>,
    /// Mean gyro speed of the training recordings, rad/s: where a DC-blocking filter starts.
    pub mean_speed: f64,
    /// State 0 REST, state 1 MOTION.
    pub hmm: Hmm,
    /// What reads the HMM's states online; model files without one use the HMM.
    #[serde(default)]
    pub detector: IntentionDetector,
}

/// The highest prototype order of the intention filter; the paper uses 4.
///
/// Each order adds delay. Through the 0.01-3 Hz band-pass at 100 Hz, a 1 s bump of gyro speed (a
/// movement) raises the filtered speed by 0.5 rad/s 0.31 s after it starts at order 4, 0.45 s at 8,
/// 0.73 s at 16 and 1.88 s at 50, when the movement has long ended: the HMM then sees motion only
/// after the movements, no command falls in one, and the cross-validation (which scores motion
/// direction from the segmented onsets) cannot see it. The poles of all these designs stay inside
/// the unit circle (0.99998 at order 50), so [`check_stable`] alone would not refuse them.
pub const MAX_INTENTION_ORDER: usize = 8;

/// Why an intention filter could not be designed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum IntentionFilterError {
    /// An order above [`MAX_INTENTION_ORDER`] (or 0).
    #[error(
        "intention filter order {0} is outside 1-{MAX_INTENTION_ORDER}; lower the order (`--intention-order`, the paper's is 4)"
    )]
    Order(usize),
    /// The band does not fit the sample rate.
    #[error("intention filter band: {0}")]
    Band(#[from] ButterworthError),
    /// The design is unstable in floating point.
    #[error(
        "an order-{order} intention filter is unstable at this band and rate ({source}); lower the order (`--intention-order`, the paper's is 4)"
    )]
    Unstable {
        /// The prototype order asked for.
        order: usize,
        /// The section that is unstable.
        #[source]
        source: UnstableSection,
    },
}

impl IntentionModel {
    /// Checks the filter (its band and order at `sample_rate_hz`, the section count they give,
    /// every section stable), the DC-blocking start and the two-state HMM with REST below MOTION.
    fn fits(&self, sample_rate_hz: f64) -> Result<(), Misfit> {
        if self.sections.is_empty() {
            return Err(Misfit::NoIntentionFilter);
        }
        let expected = Self::section_count(self.order, self.band);
        if expected != self.sections.len() {
            return Err(Misfit::IntentionSections {
                order: self.order,
                expected,
                found: self.sections.len(),
            });
        }
        // The order is now bounded by the file's own sections: designing it costs what reading did.
        butterworth(self.order, self.band, sample_rate_hz)?;
        check_stable(&self.sections)?;
        if !(within(self.mean_speed, MAX_LEVEL) && self.mean_speed >= 0.0) {
            return Err(Misfit::MeanSpeed(self.mean_speed));
        }
        if self.hmm.states() != 2 {
            return Err(Misfit::IntentionStates(self.hmm.states()));
        }
        self.hmm.validate()?;
        let means = self.hmm.means();
        if means[0] >= means[1] {
            return Err(Misfit::RestAboveMotion {
                rest: means[0],
                motion: means[1],
            });
        }
        if let IntentionDetector::Cusum { threshold } = self.detector {
            self.cusum(threshold)?;
        }
        Ok(())
    }

    /// The CUSUM between the HMM's REST and MOTION Gaussians, with threshold `threshold` nats.
    pub fn cusum(&self, threshold: f64) -> Result<Cusum, CusumError> {
        let (m, v) = (self.hmm.means(), self.hmm.variances());
        Cusum::new([m[0], m[1]], [v[0], v[1]], threshold)
    }

    /// Designs the causal intention band-pass, `order` (1 to [`MAX_INTENTION_ORDER`]) over `band` at
    /// `sample_rate_hz`, and checks that it is stable ([`check_stable`], the same check a model file
    /// gets): training calls it before any cross-validation, so a filter the predictor cannot use
    /// fails at once rather than after a cross-validation that scores the direction model alone.
    pub fn design(
        order: usize,
        band: FilterBand,
        sample_rate_hz: f64,
    ) -> Result<Vec<Section>, IntentionFilterError> {
        Self::check_order(order)?;
        let sections = butterworth(order, band, sample_rate_hz)?;
        check_stable(&sections)
            .map_err(|source| IntentionFilterError::Unstable { order, source })?;
        Ok(sections)
    }

    /// Checks that `order` is 1 to [`MAX_INTENTION_ORDER`], before any data is read.
    pub fn check_order(order: usize) -> Result<(), IntentionFilterError> {
        if (1..=MAX_INTENTION_ORDER).contains(&order) {
            Ok(())
        } else {
            Err(IntentionFilterError::Order(order))
        }
    }

    /// The number of sections of an order-`order` design of `band`: a band-pass has `2·order` poles,
    /// two per section; a low- or high-pass has `order`, the odd one in a first-order section.
    fn section_count(order: usize, band: FilterBand) -> usize {
        match band {
            FilterBand::BandPass { .. } => order,
            FilterBand::LowPass { .. } | FilterBand::HighPass { .. } => order.div_ceil(2),
        }
    }
}

/// A trained reachcast model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Model {
    /// Always [`MODEL_FORMAT`].
    pub format: String,
    /// [`MODEL_VERSION`] for models this build writes; from [`OLDEST_READABLE_VERSION`] on for
    /// models it reads.
    pub version: u32,
    /// Channels per frame the model was trained on.
    pub channels: usize,
    /// Frame rate, Hz.
    pub sample_rate_hz: f64,
    /// Class names, in class-index order (e.g. `N`, `E`, `S`, `W`).
    pub classes: Vec<String>,
    /// Motion intention.
    pub intention: IntentionModel,
    /// What the reducer reads per frame.
    #[serde(default)]
    pub features: FeatureSet,
    /// Feature reduction.
    pub reducer: Reducer,
    /// Per-class GMMs.
    pub direction: DirectionModel,
    /// The stopping rule.
    pub rule: DecisionRule,
    /// X and Y.
    pub fsm: FsmParams,
    /// How it was trained; `None` in files written before that was recorded, and in models whose
    /// rule was set rather than chosen by cross-validation (the demo's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training: Option<Training>,
}

/// Why a model could not be read, written or used.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid JSON for a model.
    #[error("model file is malformed: {0}")]
    Parse(#[from] serde_json::Error),
    /// The file is something else.
    #[error("not a reachcast model (format is {found:?}, expected \"{MODEL_FORMAT}\")")]
    WrongFormat {
        /// The format tag found.
        found: Option<String>,
    },
    /// The file has another version.
    #[error(
        "model version {found} is not supported by this build (versions {OLDEST_READABLE_VERSION}-{MODEL_VERSION}); retrain with `reachcast train`"
    )]
    Version {
        /// The version found.
        found: u64,
    },
    /// The parts do not fit together or with this build.
    #[error("model does not fit: {0}; retrain it with `reachcast train`")]
    DoesNotFit(#[from] Misfit),
}

/// What in a model does not fit this build or the model's other parts. Each message starts with the
/// field, as the file names it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Misfit {
    /// Frames of another channel layout.
    #[error("channels: trained on {0} channels, frames here have {CHANNELS}")]
    Channels(usize),
    /// The frame rate is not a rate.
    #[error("sample_rate_hz: {0:?} Hz is not a frame rate in (0, {MAX_SAMPLE_RATE_HZ}]")]
    SampleRate(f64),
    /// Fewer than two classes, or more than the fixed-size posteriors hold.
    #[error("classes: {0}")]
    ClassCount(#[from] ClassCountError),
    /// A class name that is empty or repeats an earlier one: commands would be ambiguous.
    #[error("classes[{index}]: {name:?} is empty or repeats an earlier class name")]
    ClassName {
        /// Its index.
        index: usize,
        /// The name.
        name: String,
    },
    /// Class names and class GMMs differ in number.
    #[error("direction.classes: {names} class names but {gmms} class GMMs")]
    ClassGmms {
        /// Class names.
        names: usize,
        /// Class GMMs.
        gmms: usize,
    },
    /// The reducer reads another input count than the feature set gives.
    #[error(
        "reducer.inputs: the reducer reads {reducer} inputs but the {features} features are {width}"
    )]
    Inputs {
        /// The feature set's name.
        features: &'static str,
        /// Its inputs per frame.
        width: usize,
        /// The reducer's.
        reducer: usize,
    },
    /// The GMMs take another feature count than the reducer gives.
    #[error("direction: the GMMs take {gmms} features but the reducer outputs {reducer}")]
    Features {
        /// Features the reducer outputs.
        reducer: usize,
        /// Features the GMMs take.
        gmms: usize,
    },
    /// The intention filter is empty.
    #[error("intention.sections: the filter has no section")]
    NoIntentionFilter,
    /// The intention filter's band or order cannot be designed at the model's rate.
    #[error("intention.band: {0}")]
    IntentionBand(#[from] ButterworthError),
    /// The sections are not as many as the order and band give.
    #[error(
        "intention.sections: {found} sections, but an order-{order} design of intention.band has {expected}"
    )]
    IntentionSections {
        /// The prototype order.
        order: usize,
        /// Sections the design has.
        expected: usize,
        /// Sections in the file.
        found: usize,
    },
    /// A section of the intention filter is unstable or not finite.
    #[error("intention.{0}")]
    IntentionFilter(#[from] UnstableSection),
    /// The DC-blocking start of the intention filter is not a speed.
    #[error("intention.mean_speed: {0:?} rad/s is not a finite speed in [0, {MAX_LEVEL:e}]")]
    MeanSpeed(f64),
    /// The intention HMM is not the two-state REST/MOTION model.
    #[error("intention.hmm: {0} states, 2 (REST and MOTION) are needed")]
    IntentionStates(usize),
    /// The REST state is not the quieter one: the predictor would read rest as motion.
    #[error(
        "intention.hmm.means: REST (state 0) at {rest:?} is not below MOTION (state 1) at {motion:?}"
    )]
    RestAboveMotion {
        /// Mean of state 0.
        rest: f64,
        /// Mean of state 1.
        motion: f64,
    },
    /// A CUSUM detector that cannot run.
    #[error("intention.detector: {0}")]
    Cusum(#[from] CusumError),
    /// The intention HMM is malformed.
    #[error("intention.hmm: {0}")]
    Hmm(#[from] HmmError),
    /// The reducer is malformed.
    #[error("reducer: {0}")]
    Reducer(#[from] ReduceError),
    /// The class GMMs are malformed.
    #[error("direction: {0}")]
    Direction(#[from] GmmError),
    /// The stopping rule's thresholds are out of range.
    #[error("rule.{0}")]
    Rule(#[from] RuleError),
    /// The FSM counts are out of range.
    #[error("fsm: {0}")]
    Fsm(#[from] FsmParamsError),
    /// The training record holds what no training writes.
    #[error("training.{0}")]
    Training(#[from] TrainingRecordError),
}

/// A model used on frames of another rate than it was trained at: its filter band, its HMM and its
/// time thresholds would all be off by the ratio.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "the model was trained at {model_hz} Hz but the frames are at {data_hz} Hz; use recordings at the model's rate or train a model at theirs"
)]
pub struct RateMismatch {
    /// The model's `sample_rate_hz`.
    pub model_hz: f64,
    /// The frames' rate.
    pub data_hz: f64,
}

impl Model {
    /// Checks every shape and invariant.
    pub fn validate(&self) -> Result<(), ModelError> {
        if self.format != MODEL_FORMAT {
            return Err(ModelError::WrongFormat {
                found: Some(self.format.clone()),
            });
        }
        if !(OLDEST_READABLE_VERSION..=MODEL_VERSION).contains(&self.version) {
            return Err(ModelError::Version {
                found: self.version.into(),
            });
        }
        Ok(self.fits()?)
    }

    /// Checks that the parts fit this build and each other, in the order that keeps every later
    /// check meaningful (the class count before the GMMs are indexed, the section count before the
    /// filter is designed).
    fn fits(&self) -> Result<(), Misfit> {
        if self.channels != CHANNELS {
            return Err(Misfit::Channels(self.channels));
        }
        if !(self.sample_rate_hz > 0.0 && self.sample_rate_hz <= MAX_SAMPLE_RATE_HZ) {
            return Err(Misfit::SampleRate(self.sample_rate_hz));
        }
        let classes = check_class_count(self.classes.len())?;
        for (index, name) in self.classes.iter().enumerate() {
            if name.is_empty() || self.classes[..index].contains(name) {
                return Err(Misfit::ClassName {
                    index,
                    name: name.clone(),
                });
            }
        }
        if self.direction.classes() != classes {
            return Err(Misfit::ClassGmms {
                names: classes,
                gmms: self.direction.classes(),
            });
        }
        self.direction.validate()?;
        self.reducer.validate()?;
        if self.reducer.inputs() != self.features.width() {
            return Err(Misfit::Inputs {
                features: self.features.name(),
                width: self.features.width(),
                reducer: self.reducer.inputs(),
            });
        }
        if self.reducer.dim() != self.direction.dim() {
            return Err(Misfit::Features {
                reducer: self.reducer.dim(),
                gmms: self.direction.dim(),
            });
        }
        self.intention.fits(self.sample_rate_hz)?;
        self.rule.validate()?;
        self.fsm.validate()?;
        if let Some(training) = &self.training {
            training.validate()?;
        }
        Ok(())
    }

    /// Refuses frames of another rate than the model's; called wherever a model meets recordings.
    /// Rates are compared to a part in 10⁹, so the same rate written with other digits still fits.
    pub fn check_rate(&self, data_hz: f64) -> Result<(), RateMismatch> {
        let model_hz = self.sample_rate_hz;
        if (model_hz - data_hz).abs() <= 1e-9 * model_hz {
            Ok(())
        } else {
            Err(RateMismatch { model_hz, data_hz })
        }
    }

    /// Parses and validates a model. The format and version are checked before the rest is parsed, so
    /// a file from another version says so instead of failing on a field.
    pub fn from_json(text: &str) -> Result<Self, ModelError> {
        let value: serde_json::Value = serde_json::from_str(text)?;
        let format = value.get("format").and_then(|f| f.as_str());
        if format != Some(MODEL_FORMAT) {
            return Err(ModelError::WrongFormat {
                found: format.map(str::to_owned),
            });
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(v)
                if (u64::from(OLDEST_READABLE_VERSION)..=u64::from(MODEL_VERSION)).contains(&v) => {
            }
            found => {
                return Err(ModelError::Version {
                    found: found.unwrap_or(0),
                });
            }
        }
        let model: Model = serde_json::from_value(value)?;
        model.validate()?;
        Ok(model)
    }

    /// The model as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("models serialise")
    }

    /// Reads and validates a model file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_json(&text)
    }

    /// Writes the model file.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), ModelError> {
        let path = path.as_ref();
        std::fs::write(path, self.to_json()).map_err(|source| ModelError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsp::butterworth;
    use crate::evidence::Accumulation;
    use crate::gmm::DirectionParams;
    use crate::reduce::{ReducerKind, ReducerParams};
    use nalgebra::DMatrix;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// A small model fitted by hand: two classes apart in one channel, projected to one feature.
    fn model() -> Model {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let labels: Vec<usize> = (0..60).map(|i| i % 2).collect();
        let x = DMatrix::from_fn(60, CHANNELS, |i, c| {
            let apart = if c == 0 { 3.0 * labels[i] as f64 } else { 0.0 };
            1.0 + rng.random::<f64>() + apart
        });
        let reducer = ReducerParams::new(ReducerKind::Fda)
            .fit(&x, &labels, 2)
            .unwrap();
        let direction = DirectionParams::default()
            .fit(&reducer.transform_rows(&x), &labels, 2)
            .unwrap();
        let band = FilterBand::LowPass { cutoff: 3.0 };
        Model {
            format: MODEL_FORMAT.into(),
            version: MODEL_VERSION,
            channels: CHANNELS,
            sample_rate_hz: 100.0,
            classes: vec!["N".into(), "S".into()],
            intention: IntentionModel {
                band,
                order: 2,
                sections: butterworth(2, band, 100.0).unwrap(),
                mean_speed: 0.3,
                hmm: Hmm::new(
                    vec![0.5, 0.5],
                    vec![vec![0.9, 0.1], vec![0.1, 0.9]],
                    vec![0.0, 1.0],
                    vec![1.0, 1.0],
                )
                .unwrap(),
                detector: IntentionDetector::Hmm,
            },
            features: FeatureSet::Paper,
            reducer,
            direction,
            rule: DecisionRule::new(0.9, 40.0),
            fsm: FsmParams::new(10, 60),
            training: None,
        }
    }

    /// The model's JSON with `edit` applied, read back.
    fn edited(edit: impl FnOnce(&mut serde_json::Value)) -> Result<Model, ModelError> {
        let mut value: serde_json::Value = serde_json::from_str(&model().to_json()).unwrap();
        edit(&mut value);
        Model::from_json(&value.to_string())
    }

    fn misfit(result: Result<Model, ModelError>) -> Misfit {
        match result {
            Err(ModelError::DoesNotFit(m)) => m,
            other => panic!("expected a misfit, got {other:?}"),
        }
    }

    #[test]
    fn a_model_reads_back_as_written() {
        assert_eq!(Model::from_json(&model().to_json()).unwrap(), model());
    }

    #[test]
    fn the_training_record_reads_back_is_optional_and_is_checked_by_field() {
        let record: Training = serde_json::from_value(serde_json::json!({
            "movements": 86, "direction": DirectionParams::default(), "confidence": 0.9,
            "max_decision_ms": 200.0, "folds": 5, "split": "blocked",
            "expected": { "accuracy": 0.9, "accuracy_std": 0.07, "decision_ms": 159.0,
                          "decision_std_ms": 103.0, "reached_confidence": true }
        }))
        .unwrap();
        let trained = Model {
            training: Some(record),
            ..model()
        };
        assert_eq!(Model::from_json(&trained.to_json()).unwrap(), trained);
        // Written without one: no field, and read back as none.
        assert!(!model().to_json().contains("\"training\""));
        assert_eq!(Model::from_json(&model().to_json()).unwrap().training, None);
        let mut value: serde_json::Value = serde_json::from_str(&trained.to_json()).unwrap();
        value["training"]["folds"] = 1.into();
        let err = Model::from_json(&value.to_string())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("training.folds: cross-validation needs at least 2 folds, not 1"),
            "{err}"
        );
    }

    #[test]
    fn a_version_2_file_reads_with_the_papers_features_accumulation_and_lookback() {
        let older = edited(|v| {
            v["version"] = 2.into();
            let model = v.as_object_mut().unwrap();
            model.remove("features");
            model["reducer"].as_object_mut().unwrap().remove("inputs");
            let rule = model["rule"].as_object_mut().unwrap();
            rule.remove("accumulation");
            rule.remove("lookback");
        })
        .unwrap();
        assert_eq!(older.features, FeatureSet::Paper);
        assert_eq!(older.reducer.inputs(), CHANNELS);
        assert_eq!(older.rule.accumulation, Accumulation::Posteriors);
        assert_eq!(older.rule.lookback, 0);
    }

    #[test]
    fn a_feature_set_the_reducer_does_not_read_is_refused() {
        let err = misfit(edited(|v| v["features"] = "rotation-since-onset".into()));
        assert_eq!(
            err,
            Misfit::Inputs {
                features: "rotation-since-onset",
                width: 46,
                reducer: 28
            }
        );
        assert!(
            err.to_string()
                .starts_with("reducer.inputs: the reducer reads 28 inputs"),
            "{err}"
        );
        let err = misfit(edited(|v| v["reducer"]["inputs"] = 47.into()));
        assert_eq!(err, Misfit::Reducer(ReduceError::Inputs(47)));
    }

    #[test]
    fn a_model_file_with_0_or_17_classes_is_refused() {
        let err = misfit(edited(|v| {
            v["classes"] = serde_json::json!([]);
            v["direction"]["classes"] = serde_json::json!([]);
        }));
        assert_eq!(err, Misfit::ClassCount(ClassCountError(0)));
        let err = misfit(edited(|v| {
            let gmm = v["direction"]["classes"][0].clone();
            v["classes"] = (0..17).map(|i| format!("D{i}")).collect();
            v["direction"]["classes"] = vec![gmm; 17].into();
        }));
        assert_eq!(err, Misfit::ClassCount(ClassCountError(17)));
    }

    #[test]
    fn class_names_and_gmms_of_different_counts_are_refused() {
        let err = misfit(edited(|v| {
            v["classes"] = serde_json::json!(["N", "E", "S"])
        }));
        assert_eq!(err, Misfit::ClassGmms { names: 3, gmms: 2 });
    }

    #[test]
    fn another_channel_layout_is_refused_with_what_to_do() {
        let err = edited(|v| v["channels"] = 27.into()).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("trained on 27 channels") && text.contains("retrain it with"),
            "{text}"
        );
    }

    #[test]
    fn a_part_that_is_out_of_range_is_refused_with_its_own_error_as_the_source() {
        let err = edited(|v| v["fsm"]["x"] = 0.into()).unwrap_err();
        let cause = std::error::Error::source(&err).expect("the misfit");
        let part = cause.source().expect("the FSM's error");
        assert_eq!(
            part.downcast_ref::<FsmParamsError>(),
            Some(&FsmParamsError::ZeroCount { x: 0, y: 60 })
        );
        assert!(err.to_string().contains("FSM counts must be at least 1"));
        let err = misfit(edited(|v| v["rule"]["ratio_threshold"] = 1.5.into()));
        assert_eq!(err, Misfit::Rule(RuleError::RatioThreshold(1.5)));
    }

    /// The misfit of a model edited in memory (for values JSON cannot carry, such as NaN).
    fn misfit_of(edit: impl FnOnce(&mut Model)) -> Misfit {
        let mut m = model();
        edit(&mut m);
        match m.validate() {
            Err(ModelError::DoesNotFit(misfit)) => misfit,
            other => panic!("expected a misfit, got {other:?}"),
        }
    }

    /// The whole message of a refused file.
    fn message(result: Result<Model, ModelError>) -> String {
        result.unwrap_err().to_string()
    }

    #[test]
    fn a_model_with_an_unstable_intention_filter_is_refused_naming_the_section() {
        // Poles of z² − 2z + 1.0018: a complex pair of magnitude √1.0018.
        let unstable = |v: &mut serde_json::Value| {
            v["intention"]["sections"][0]["a"] = serde_json::json!([1.0, -2.0, 1.0018])
        };
        assert_eq!(
            misfit(edited(unstable)),
            Misfit::IntentionFilter(UnstableSection::Pole {
                section: 0,
                magnitude: 1.0018f64.sqrt()
            })
        );
        let text = message(edited(unstable));
        assert!(
            text.contains("intention.sections[0]: pole magnitude 1.0008")
                && text.contains("the filter is unstable")
                && text.contains("retrain it with `reachcast train`"),
            "{text}"
        );
        assert_eq!(
            misfit_of(
                |m| m.intention.sections[0] = Section::new([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0])
            ),
            Misfit::IntentionFilter(UnstableSection::NotFinite { section: 0 })
        );
    }

    #[test]
    fn intention_sections_that_the_order_and_band_do_not_give_are_refused() {
        let err = misfit(edited(|v| {
            let section = v["intention"]["sections"][0].clone();
            v["intention"]["sections"] = vec![section; 3].into();
        }));
        assert_eq!(
            err,
            Misfit::IntentionSections {
                order: 2,
                expected: 1,
                found: 3
            }
        );
        // A band the model's rate cannot carry.
        let err = misfit(edited(|v| {
            v["intention"]["band"]["low-pass"]["cutoff"] = 80.0.into()
        }));
        assert!(
            matches!(err, Misfit::IntentionBand(ButterworthError::BadEdge { .. })),
            "{err}"
        );
        assert!(err.to_string().starts_with("intention.band:"), "{err}");
    }

    #[test]
    fn a_model_of_another_rate_than_the_data_is_refused() {
        let sut = model();
        assert_eq!(sut.check_rate(100.0), Ok(()));
        let err = sut.check_rate(50.0).unwrap_err();
        assert_eq!(
            err,
            RateMismatch {
                model_hz: 100.0,
                data_hz: 50.0
            }
        );
        assert!(
            err.to_string()
                .contains("trained at 100 Hz but the frames are at 50 Hz")
        );
        for rate in [0.0, -100.0, 1e308] {
            assert_eq!(
                misfit(edited(|v| v["sample_rate_hz"] = rate.into())),
                Misfit::SampleRate(rate)
            );
        }
    }

    #[test]
    fn absurd_magnitudes_are_refused_naming_the_field() {
        type Edit = fn(&mut serde_json::Value);
        let cases: [(Edit, &str); 6] = [
            (
                |v| v["intention"]["mean_speed"] = 1e308.into(),
                "intention.mean_speed: 1e308",
            ),
            (
                |v| v["intention"]["hmm"]["means"][1] = 1e308.into(),
                "intention.hmm: means[1]: 1e308",
            ),
            (
                |v| v["intention"]["hmm"]["variances"][0] = 1e308.into(),
                "intention.hmm: variances[0]: 1e308",
            ),
            (
                |v| v["rule"]["sum_threshold"] = 1e308.into(),
                "rule.sum_threshold = 1e308",
            ),
            (
                |v| v["rule"]["lookback"] = 1000.into(),
                "rule.lookback = 1000 samples",
            ),
            (
                |v| v["direction"]["classes"][1]["means"][0][0] = 1e308.into(),
                "direction: class 1: means[0]: 1e308",
            ),
        ];
        for (edit, field) in cases {
            let text = message(edited(edit));
            assert!(text.contains(field), "{field}: {text}");
        }
        assert_eq!(
            misfit(edited(|v| v["intention"]["mean_speed"] = 1e308.into())),
            Misfit::MeanSpeed(1e308)
        );
        assert!(matches!(
            misfit(edited(|v| v["direction"]["classes"][1]["means"][0][0] = 1e308.into())),
            Misfit::Direction(GmmError::Class { class: 1, source })
                if *source == GmmError::Mean { component: 0, value: 1e308 }
        ));
    }

    #[test]
    fn nan_values_are_refused_naming_the_field() {
        assert!(matches!(
            misfit_of(|m| m.intention.mean_speed = f64::NAN),
            Misfit::MeanSpeed(v) if v.is_nan()
        ));
        assert!(matches!(
            misfit_of(|m| m.rule.ratio_threshold = f64::NAN),
            Misfit::Rule(RuleError::RatioThreshold(v)) if v.is_nan()
        ));
        assert!(matches!(
            misfit_of(|m| m.sample_rate_hz = f64::NAN),
            Misfit::SampleRate(v) if v.is_nan()
        ));
    }

    #[test]
    fn gmm_weights_that_do_not_sum_to_1_are_refused_naming_the_class() {
        // nalgebra writes a vector as [data, rows, columns].
        let err = misfit(edited(|v| {
            v["direction"]["classes"][1]["weights"][0][0] = 0.5.into();
        }));
        match &err {
            Misfit::Direction(GmmError::Class { class: 1, source }) => {
                assert!(
                    matches!(**source, GmmError::Weights { sum } if sum != 1.0),
                    "{source}"
                )
            }
            other => panic!("{other:?}"),
        }
        assert!(
            err.to_string().starts_with("direction: class 1: weights:"),
            "{err}"
        );
    }

    #[test]
    fn a_reducer_channel_outside_the_frame_is_refused() {
        let err = misfit(edited(|v| {
            v["reducer"]["blocks"][0]["channels"][0] = 40.into()
        }));
        assert_eq!(
            err,
            Misfit::Reducer(ReduceError::BlockChannel {
                block: 0,
                channel: 40,
                inputs: 28
            })
        );
        assert!(
            err.to_string()
                .starts_with("reducer: blocks[0].channels: channel 40"),
            "{err}"
        );
    }

    #[test]
    fn a_rest_state_above_the_motion_state_is_refused() {
        let err = misfit(edited(|v| {
            v["intention"]["hmm"]["means"] = serde_json::json!([1.0, 0.0])
        }));
        assert_eq!(
            err,
            Misfit::RestAboveMotion {
                rest: 1.0,
                motion: 0.0
            }
        );
    }

    #[test]
    fn empty_or_repeated_class_names_are_refused() {
        assert_eq!(
            misfit(edited(|v| v["classes"] = serde_json::json!(["N", "N"]))),
            Misfit::ClassName {
                index: 1,
                name: "N".into()
            }
        );
        assert_eq!(
            misfit(edited(|v| v["classes"] = serde_json::json!(["", "S"]))),
            Misfit::ClassName {
                index: 0,
                name: String::new()
            }
        );
    }

    #[test]
    fn the_intention_order_is_bounded_and_its_design_checked_for_stability() {
        let band = FilterBand::BandPass {
            low: 0.01,
            high: 3.0,
        };
        assert_eq!(
            IntentionModel::design(4, band, 100.0).unwrap(),
            butterworth(4, band, 100.0).unwrap()
        );
        for order in [0, MAX_INTENTION_ORDER + 1, 50] {
            assert_eq!(
                IntentionModel::design(order, band, 100.0),
                Err(IntentionFilterError::Order(order))
            );
        }
        assert!(matches!(
            IntentionModel::design(4, band, 5.0),
            Err(IntentionFilterError::Band(ButterworthError::BadEdge { .. }))
        ));
    }
}
