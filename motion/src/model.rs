//! The model file: every fitted part the predictor and the FSM need, versioned and self-describing.
//!
//! JSON, so a person can read what a model holds. Loading checks, before anything runs on it, the
//! format tag, the version, the channel count, the class count of every part, the reducer's output
//! against the GMMs' input, and each part's own invariants; each failure says what does not fit.

use std::path::Path;

use crate::CHANNELS;

use crate::dsp::{FilterBand, Section};
use crate::evidence::DecisionRule;
use crate::fsm::FsmParams;
use crate::gmm::DirectionModel;
use crate::hmm::Hmm;
use crate::reduce::Reducer;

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
    #[error("model does not fit: {0}")]
    DoesNotFit(String),
}

impl Model {
    /// Checks every shape and invariant.
    pub fn validate(&self) -> Result<(), ModelError> {
        let misfit = |s: String| Err(ModelError::DoesNotFit(s));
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
        if self.channels != CHANNELS {
            return misfit(format!(
                "trained on {} channels, frames here have {CHANNELS}",
                self.channels
            ));
        }
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return misfit(format!("sample rate {} Hz", self.sample_rate_hz));
        }
        let classes = self.classes.len();
        if self.direction.classes() != classes {
            return misfit(format!(
                "{classes} class names but {} class GMMs",
                self.direction.classes()
            ));
        }
        if self.reducer.dim() != self.direction.dim() {
            return misfit(format!(
                "the reducer outputs {} features but the GMMs take {}",
                self.reducer.dim(),
                self.direction.dim()
            ));
        }
        if self.intention.sections.is_empty() {
            return misfit("the intention filter has no section".into());
        }
        if !(self.intention.mean_speed.is_finite() && self.intention.mean_speed >= 0.0) {
            return misfit(format!("mean gyro speed {}", self.intention.mean_speed));
        }
        if self.intention.hmm.states() != 2 {
            return misfit(format!(
                "the intention HMM has {} states, 2 are needed",
                self.intention.hmm.states()
            ));
        }
        self.intention
            .hmm
            .validate()
            .map_err(|e| ModelError::DoesNotFit(e.to_string()))?;
        self.reducer.validate().map_err(ModelError::DoesNotFit)?;
        self.rule.validate().map_err(ModelError::DoesNotFit)?;
        self.fsm.validate().map_err(ModelError::DoesNotFit)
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
