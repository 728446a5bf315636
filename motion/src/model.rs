//! The model file: every fitted part the predictor and the FSM need, versioned and self-describing.
//!
//! JSON, so a person can read what a model holds. Loading checks, before anything runs on it, the
//! format tag, the version, the channel count, the class count of every part, the reducer's output
//! against the GMMs' input, and each part's own invariants; each failure says what does not fit.

use std::path::Path;

use crate::CHANNELS;

use crate::dsp::{FilterBand, Section};
use crate::evidence::{DecisionRule, RuleError};
use crate::fsm::{FsmParams, FsmParamsError};
use crate::gmm::{DirectionModel, GmmError, MAX_CLASSES};
use crate::hmm::{Hmm, HmmError};
use crate::reduce::{ReduceError, Reducer};

/// The value of the `format` field.
pub const MODEL_FORMAT: &str = "reachcast-model";

/// The version this build reads and writes.
pub const MODEL_VERSION: u32 = 1;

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
}

/// A trained reachcast model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Model {
    /// Always [`MODEL_FORMAT`].
    pub format: String,
    /// Always [`MODEL_VERSION`] for models this build writes.
    pub version: u32,
    /// Channels per frame the model was trained on.
    pub channels: usize,
    /// Frame rate, Hz.
    pub sample_rate_hz: f64,
    /// Class names, in class-index order (e.g. `N`, `E`, `S`, `W`).
    pub classes: Vec<String>,
    /// Motion intention.
    pub intention: IntentionModel,
    /// Feature reduction.
    pub reducer: Reducer,
    /// Per-class GMMs.
    pub direction: DirectionModel,
    /// The stopping rule.
    pub rule: DecisionRule,
    /// X and Y.
    pub fsm: FsmParams,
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
        "model version {found} is not supported by this build (version {MODEL_VERSION}); retrain with `reachcast train`"
    )]
    Version {
        /// The version found.
        found: u64,
    },
    /// The parts do not fit together or with this build.
    #[error("model does not fit: {0}; retrain it with `reachcast train`")]
    DoesNotFit(#[from] Misfit),
}

/// What in a model does not fit this build or the model's other parts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Misfit {
    /// Frames of another channel layout.
    #[error("trained on {0} channels, frames here have {CHANNELS}")]
    Channels(usize),
    /// The frame rate is not a rate.
    #[error("sample rate {0} Hz is not positive and finite")]
    SampleRate(f64),
    /// Fewer than two classes, or more than the fixed-size posteriors hold.
    #[error("{0} classes; 2 to {MAX_CLASSES} are supported")]
    ClassCount(usize),
    /// Class names and class GMMs differ in number.
    #[error("{names} class names but {gmms} class GMMs")]
    ClassGmms {
        /// Class names.
        names: usize,
        /// Class GMMs.
        gmms: usize,
    },
    /// The GMMs take another feature count than the reducer gives.
    #[error("the reducer outputs {reducer} features but the GMMs take {gmms}")]
    Features {
        /// Features the reducer outputs.
        reducer: usize,
        /// Features the GMMs take.
        gmms: usize,
    },
    /// The intention filter is empty.
    #[error("the intention filter has no section")]
    NoIntentionFilter,
    /// The DC-blocking start of the intention filter is not a speed.
    #[error("mean gyro speed {0} rad/s is not finite and ≥ 0")]
    MeanSpeed(f64),
    /// The intention HMM is not the two-state REST/MOTION model.
    #[error("the intention HMM has {0} states, 2 are needed")]
    IntentionStates(usize),
    /// The intention HMM is malformed.
    #[error("intention HMM: {0}")]
    Hmm(#[from] HmmError),
    /// The reducer is malformed.
    #[error("reducer: {0}")]
    Reducer(#[from] ReduceError),
    /// The class GMMs are malformed.
    #[error("direction GMMs: {0}")]
    Direction(#[from] GmmError),
    /// The stopping rule's thresholds are out of range.
    #[error("stopping rule: {0}")]
    Rule(#[from] RuleError),
    /// The FSM counts are out of range.
    #[error("FSM: {0}")]
    Fsm(#[from] FsmParamsError),
}

impl Model {
    /// Checks every shape and invariant.
    pub fn validate(&self) -> Result<(), ModelError> {
        if self.format != MODEL_FORMAT {
            return Err(ModelError::WrongFormat {
                found: Some(self.format.clone()),
            });
        }
        if self.version != MODEL_VERSION {
            return Err(ModelError::Version {
                found: self.version.into(),
            });
        }
        Ok(self.fits()?)
    }

    /// Checks that the parts fit this build and each other, in the order that keeps every later
    /// check meaningful (the class count before the GMMs are indexed).
    fn fits(&self) -> Result<(), Misfit> {
        if self.channels != CHANNELS {
            return Err(Misfit::Channels(self.channels));
        }
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return Err(Misfit::SampleRate(self.sample_rate_hz));
        }
        let classes = self.classes.len();
        if !(2..=MAX_CLASSES).contains(&classes) {
            return Err(Misfit::ClassCount(classes));
        }
        if self.direction.classes() != classes {
            return Err(Misfit::ClassGmms {
                names: classes,
                gmms: self.direction.classes(),
            });
        }
        self.direction.validate()?;
        if self.reducer.dim() != self.direction.dim() {
            return Err(Misfit::Features {
                reducer: self.reducer.dim(),
                gmms: self.direction.dim(),
            });
        }
        let intention = &self.intention;
        if intention.sections.is_empty() {
            return Err(Misfit::NoIntentionFilter);
        }
        if !(intention.mean_speed.is_finite() && intention.mean_speed >= 0.0) {
            return Err(Misfit::MeanSpeed(intention.mean_speed));
        }
        if intention.hmm.states() != 2 {
            return Err(Misfit::IntentionStates(intention.hmm.states()));
        }
        intention.hmm.validate()?;
        self.reducer.validate()?;
        self.rule.validate()?;
        self.fsm.validate()?;
        Ok(())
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
            Some(v) if v == u64::from(MODEL_VERSION) => {}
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
            },
            reducer,
            direction,
            rule: DecisionRule::new(0.9, 40.0),
            fsm: FsmParams { x: 10, y: 60 },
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
    fn a_model_file_with_0_or_17_classes_is_refused() {
        let err = misfit(edited(|v| {
            v["classes"] = serde_json::json!([]);
            v["direction"]["classes"] = serde_json::json!([]);
        }));
        assert_eq!(err, Misfit::ClassCount(0));
        let err = misfit(edited(|v| {
            let gmm = v["direction"]["classes"][0].clone();
            v["classes"] = (0..17).map(|i| format!("D{i}")).collect();
            v["direction"]["classes"] = vec![gmm; 17].into();
        }));
        assert_eq!(err, Misfit::ClassCount(17));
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
}
