//! A subject's direction inputs for one feature set, computed once and read by every fold.

use reachcast_motion::inputs::{FeatureSet, input_rows};
use reachcast_motion::model::IntentionModel;

use crate::{Movement, Subject};

/// Per recording of a subject, the inputs of each frame row by row, as the predictor computes
/// them for a feature set.
///
/// A derived feature depends on where the intention detector found the movement to start, so it
/// is computed over whole recordings behind an intention model, not per segmented movement. The
/// intention model fitted on all of a subject's recordings serves every fold: it is fitted without
/// class labels, on the gyro speed alone, so a fold learns nothing of its test movements' classes
/// from it.
#[derive(Debug, Clone, PartialEq)]
pub struct SubjectInputs {
    features: FeatureSet,
    sessions: Vec<Vec<f64>>,
}

impl SubjectInputs {
    /// The inputs of `subject`'s recordings for `features`, behind `intention`.
    pub fn of(subject: &Subject, features: FeatureSet, intention: &IntentionModel) -> Self {
        let rate = subject.sample_rate_hz();
        Self {
            features,
            sessions: subject
                .sessions
                .iter()
                .map(|s| input_rows(intention, features, rate, &s.frames))
                .collect(),
        }
    }

    /// The paper's inputs of `subject`'s recordings: their frames, which need no intention model.
    pub fn paper(subject: &Subject) -> Self {
        Self {
            features: FeatureSet::Paper,
            sessions: subject
                .sessions
                .iter()
                .map(|s| s.frames.as_flattened().to_vec())
                .collect(),
        }
    }

    /// Inputs per frame.
    pub fn width(&self) -> usize {
        self.features.width()
    }

    /// A movement's inputs, row by row from its onset.
    pub fn movement(&self, movement: &Movement) -> &[f64] {
        let width = self.width();
        &self.sessions[movement.session][movement.frames.start * width..movement.frames.end * width]
    }
}
