//! How a model was trained: the settings its fitted parts do not carry, and what cross-validation
//! expected of its rule.
//!
//! A model's parts say what it does, not how it came to be: mixtures of 4 components do not say
//! whether 3 or 5 were allowed, how many k-means++ starts competed or how much was added to their
//! covariances, and a pair of thresholds does not say what accuracy it was chosen for, within what
//! time, on which folds, or what the folds gave it. [`Training`] keeps those, so that a model file
//! answers them and `reachcast test-model` can set what cross-validation promised beside what a new
//! recording gives. Nothing in it changes what the model does, so a file without it (written before
//! it was recorded) reads as having none, at the same model version.

use crate::gmm::{DirectionParams, GmmError};

/// The longest name of a fold split a model may carry.
const MAX_SPLIT_NAME: usize = 16;

/// How a model was trained. Filled in by `reachcast-evaluation`'s training procedure; a model
/// whose rule was set by hand (the demo's) has none. Unknown fields are refused: a misspelt
/// `max_decision_ms` would otherwise read as no budget.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Training {
    /// Labelled movements the model's parts were fitted on.
    pub movements: usize,
    /// The per-class mixtures' fit: component range, covariance regularisation, starts.
    pub direction: DirectionParams,
    /// The cross-validated accuracy the rule was asked to reach.
    pub confidence: f64,
    /// The mean time to decision the rule was allowed, ms; `None`: no limit.
    pub max_decision_ms: Option<f64>,
    /// Cross-validation folds the rule was scored on.
    pub folds: usize,
    /// How movements were dealt into the folds (`blocked`: contiguous time blocks of each
    /// recording; `stratified`: shuffled within each class).
    pub split: String,
    /// The grid steps around each threshold pair whose mean accuracy it was selected by (0: its
    /// own, the paper's, and what a file written before this was recorded reads as). Written only
    /// when it is not 0, so that a build that does not know it still reads a model chosen pair
    /// by pair; it refuses one chosen on a plateau, naming the field.
    #[serde(default, skip_serializing_if = "is_cell_alone")]
    pub plateau: usize,
    /// What those folds gave the rule the model carries.
    pub expected: Expected,
}

/// A plateau of no neighbours: each threshold pair chosen by its own accuracy, the paper's.
pub const CELL_ALONE: usize = 0;

/// Whether a plateau is each pair alone.
fn is_cell_alone(steps: &usize) -> bool {
    *steps == CELL_ALONE
}

/// The cross-validated figures of a model's rule, as the grid scores a cell.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expected {
    /// Mean over folds of the share of movements decided correctly.
    pub accuracy: f64,
    /// Its standard deviation over folds.
    pub accuracy_std: f64,
    /// Mean time from a movement's onset to the decision, ms; a movement left undecided counts
    /// with its whole duration.
    pub decision_ms: f64,
    /// Its standard deviation over movements, ms.
    pub decision_std_ms: f64,
    /// Whether the rule reached the confidence (on a plateau, the mean accuracy of its
    /// neighbourhood did, which `accuracy` need not); if not, it is the most accurate within the
    /// budget or, when no rule decides within it, the fastest.
    pub reached_confidence: bool,
}

/// A training record that no training could have written, by field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainingRecordError {
    /// No movement.
    #[error("movements: a model is fitted on at least one movement")]
    NoMovement,
    /// The mixtures' settings are not a fit's.
    #[error("direction: {0}")]
    Direction(#[from] GmmError),
    /// The confidence is not in (0, 1].
    #[error("confidence: {0:?} is not an accuracy in (0, 1]")]
    Confidence(f64),
    /// The budget is not a positive time.
    #[error("max_decision_ms: {0:?} is not a positive time")]
    Budget(f64),
    /// Fewer than two folds.
    #[error("folds: cross-validation needs at least 2 folds, not {0}")]
    Folds(usize),
    /// The split is not a name.
    #[error(
        "split: {0:?} is not the name of a fold split (lowercase letters, at most {MAX_SPLIT_NAME})"
    )]
    Split(String),
    /// An expected figure out of its range.
    #[error("expected.{field}: {value:?} is not {range}")]
    Expected {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        range: &'static str,
    },
}

impl Training {
    /// Checks every field against what training writes.
    pub fn validate(&self) -> Result<(), TrainingRecordError> {
        if self.movements == 0 {
            return Err(TrainingRecordError::NoMovement);
        }
        self.direction.check()?;
        if !(self.confidence > 0.0 && self.confidence <= 1.0) {
            return Err(TrainingRecordError::Confidence(self.confidence));
        }
        if let Some(ms) = self
            .max_decision_ms
            .filter(|ms| !(ms.is_finite() && *ms > 0.0))
        {
            return Err(TrainingRecordError::Budget(ms));
        }
        if self.folds < 2 {
            return Err(TrainingRecordError::Folds(self.folds));
        }
        let name = &self.split;
        if name.is_empty()
            || name.len() > MAX_SPLIT_NAME
            || !name.bytes().all(|b| b.is_ascii_lowercase())
        {
            return Err(TrainingRecordError::Split(name.clone()));
        }
        self.expected.validate()
    }
}

impl Expected {
    fn validate(&self) -> Result<(), TrainingRecordError> {
        type Fits = fn(f64) -> bool;
        let share: (&str, Fits) = ("a share in [0, 1]", |v| (0.0..=1.0).contains(&v));
        let time: (&str, Fits) = ("a finite time ≥ 0", |v| v.is_finite() && v >= 0.0);
        for (field, value, (range, fits)) in [
            ("accuracy", self.accuracy, share),
            ("accuracy_std", self.accuracy_std, share),
            ("decision_ms", self.decision_ms, time),
            ("decision_std_ms", self.decision_std_ms, time),
        ] {
            if !fits(value) {
                return Err(TrainingRecordError::Expected {
                    field,
                    value,
                    range,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn training() -> Training {
        Training {
            movements: 86,
            direction: DirectionParams::default(),
            confidence: 0.9,
            max_decision_ms: Some(200.0),
            folds: 5,
            split: "blocked".into(),
            plateau: 1,
            expected: Expected {
                accuracy: 0.908,
                accuracy_std: 0.075,
                decision_ms: 159.0,
                decision_std_ms: 103.0,
                reached_confidence: true,
            },
        }
    }

    #[test]
    fn a_record_training_writes_is_valid() {
        assert_eq!(training().validate(), Ok(()));
        let unlimited = Training {
            max_decision_ms: None,
            ..training()
        };
        assert_eq!(unlimited.validate(), Ok(()));
    }

    #[test]
    fn a_record_written_before_the_plateau_reads_as_each_cell_alone() {
        let mut json = serde_json::to_value(training()).unwrap();
        json.as_object_mut().unwrap().remove("plateau");
        let older: Training = serde_json::from_value(json).unwrap();
        assert_eq!(older.plateau, 0);
        assert_eq!(
            older,
            Training {
                plateau: 0,
                ..training()
            }
        );
        // …and a record chosen pair by pair is written as before the plateau was recorded.
        let alone = serde_json::to_value(&older).unwrap();
        assert!(alone.get("plateau").is_none(), "{alone}");
    }

    #[test]
    fn each_field_out_of_range_is_named() {
        type Edit = fn(&mut Training);
        let cases: [(Edit, &str); 14] = [
            (|t| t.movements = 0, "movements: "),
            (|t| t.direction.min_components = 0, "direction: "),
            (|t| t.direction.gmm.reg_covar = -1.0, "direction: "),
            (|t| t.confidence = 0.0, "confidence: 0.0 "),
            (
                |t| t.max_decision_ms = Some(f64::NAN),
                "max_decision_ms: NaN ",
            ),
            (|t| t.max_decision_ms = Some(0.0), "max_decision_ms: 0.0 "),
            (
                |t| t.folds = 1,
                "folds: cross-validation needs at least 2 folds, not 1",
            ),
            (|t| t.split = "Blocked\n".into(), "split: \"Blocked\\n\" "),
            (|t| t.split = String::new(), "split: \"\" "),
            (
                |t| t.split = "leave-one-out".into(),
                "split: \"leave-one-out\" ",
            ),
            (
                |t| t.split = "a".repeat(17),
                "split: \"aaaaaaaaaaaaaaaaa\" ",
            ),
            (
                |t| t.expected.accuracy_std = f64::NAN,
                "expected.accuracy_std: NaN ",
            ),
            (|t| t.expected.accuracy = 1.5, "expected.accuracy: 1.5 "),
            (
                |t| t.expected.decision_ms = -1.0,
                "expected.decision_ms: -1.0 ",
            ),
        ];
        for (edit, message) in cases {
            let mut sut = training();
            edit(&mut sut);
            let err = sut.validate().unwrap_err().to_string();
            assert!(
                err.starts_with(message),
                "{err} should start with {message}"
            );
        }
    }
}
