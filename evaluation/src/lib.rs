//! Training and offline evaluation of reachcast models.
//!
//! [`movements`] turns sessions and their offline segmentation into labelled forward movements;
//! stratified folds split them for cross-validation; [`curves`] runs evidence accumulation along a
//! movement once, so that every cell of the [`grid`] of thresholds is scored from the same
//! per-sample posteriors; [`fit`] fits a whole model from labelled recordings; [`train`] picks the
//! thresholds and, with [`timing`], X and Y, then fits the model; [`test`](mod@test) holds a model to
//! other recordings, offline per movement and through the live stages; [`report`] computes the
//! figures and tables of the paper's offline evaluation.

pub mod curves;
pub mod fit;
pub mod folds;
pub mod grid;
pub mod inputs;
pub mod intention;
pub mod movements;
pub mod peer;
pub mod report;
pub mod test;
pub mod timing;
pub mod train;

pub use movements::{Movement, Subject};

use reachcast_datasets::{ClassListMismatch, SessionError};
use reachcast_motion::model::RateMismatch;
use reachcast_motion::segmentation::SegmentationError;

use crate::fit::TrainingError;
use crate::grid::RuleParamsError;
use crate::train::TrainOptionsError;

/// Why training or evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A subject without recordings.
    #[error("subject {subject} has no session")]
    NoSession {
        /// The subject.
        subject: String,
    },
    /// Nothing to evaluate.
    #[error("no subject to evaluate; give recordings with `--data`")]
    NoSubject,
    /// Sessions of one subject with different class lists.
    #[error("{0}")]
    Classes(#[from] ClassListMismatch),
    /// A session whose protocol contradicts its class names or frames.
    #[error("{subject} session {session}: {source}; fix the recording's protocol")]
    Protocol {
        /// The subject.
        subject: String,
        /// The session.
        session: u32,
        /// The field and what is wrong with it.
        #[source]
        source: SessionError,
    },
    /// Sessions of one subject at different frame rates.
    #[error(
        "{subject}: session {session} is at {rate_hz} Hz, session {first_session} at {first_rate_hz} Hz; use recordings of one rate together"
    )]
    MixedRates {
        /// The subject.
        subject: String,
        /// The odd session.
        session: u32,
        /// Its rate.
        rate_hz: f64,
        /// The first session.
        first_session: u32,
        /// Its rate.
        first_rate_hz: f64,
    },
    /// A model used on recordings of another rate.
    #[error("subject {subject}: {source}")]
    Rate {
        /// The subject.
        subject: String,
        /// The two rates.
        #[source]
        source: RateMismatch,
    },
    /// The segmentation found no movement to train on.
    #[error(
        "subject {subject}: no movement found; check the segmentation with `reachcast plot-session`"
    )]
    NoMovement {
        /// The subject.
        subject: String,
    },
    /// The recordings hold no labelled movement to score.
    #[error(
        "no labelled movement in the recordings; check the segmentation with `reachcast plot-session`"
    )]
    NoLabelledMovement,
    /// The segmentation disagrees with the protocol, so movements cannot be labelled.
    #[error(
        "{subject} session {session}: the segmentation found {found} movements, the protocol has {trials} trials (2 movements each); check the segmentation with `reachcast plot-session` and adjust its parameters"
    )]
    SegmentationMismatch {
        /// The subject.
        subject: String,
        /// The session.
        session: u32,
        /// Movements found.
        found: usize,
        /// Trials of the protocol.
        trials: usize,
    },
    /// A class too rare for the fold count.
    #[error(
        "class {class} has {movements} movements; {folds}-fold cross-validation needs at least {folds}: record more repetitions or use fewer folds (--folds)"
    )]
    TooFewMovements {
        /// The class.
        class: String,
        /// Its movements.
        movements: usize,
        /// Folds asked for.
        folds: usize,
    },
    /// The recordings have a class the model was not trained on.
    #[error(
        "the recordings have class {class}, the model knows {known:?}; test on recordings of the model's classes or retrain with `reachcast train`"
    )]
    ClassNotInModel {
        /// The class of the recordings.
        class: String,
        /// The model's classes.
        known: Vec<String>,
    },
    /// The offline block cannot score a rule that sums likelihood mass.
    #[error(
        "the offline block scores the paper's sample-count sum criterion; this model's rule sums likelihood mass: score it live with `reachcast replay-eval`"
    )]
    LikelihoodMassRule,
    /// A frame no armband can produce.
    #[error("{subject} session {session}, frame {frame}: {source}; check the recording")]
    Frame {
        /// The subject.
        subject: String,
        /// The session.
        session: u32,
        /// The frame.
        frame: usize,
        /// What is wrong with it.
        #[source]
        source: reachcast_motion::features::FrameError,
    },
    /// A live record that does not cover its session.
    #[error(
        "{subject} session {session}: {recorded} frames recorded, {segmented} in the session; score every session with a record of all its frames"
    )]
    RecordLength {
        /// The subject.
        subject: String,
        /// The session.
        session: u32,
        /// Frames in the record.
        recorded: usize,
        /// Frames in the session.
        segmented: usize,
    },
    /// Segmentation failed.
    #[error("segmentation: {0}")]
    Segmentation(#[from] SegmentationError),
    /// A part of a session that cannot be one.
    #[error("{0}")]
    Part(#[from] reachcast_datasets::PartError),
    /// A fit failed.
    #[error("training: {0}")]
    Training(#[from] TrainingError),
    /// The training options were refused.
    #[error("training options: {0}")]
    Options(#[from] TrainOptionsError),
    /// The threshold-selection parameters were refused.
    #[error("threshold selection: {0}")]
    Rule(#[from] RuleParamsError),
}
