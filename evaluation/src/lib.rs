//! Training and offline evaluation of reachcast models.
//!
//! [`movements`] turns sessions and their offline segmentation into labelled forward movements;
//! [`folds`] splits them for stratified cross-validation; [`curves`] runs evidence accumulation along
//! a movement once, so that every cell of the [`grid`] of thresholds is scored from the same
//! per-sample posteriors; [`train`] picks the thresholds and X, Y and fits the model; [`test`](mod@test) holds
//! a model to other recordings, offline per movement and through the live stages; [`report`] computes
//! the figures and tables of the paper's offline evaluation.

pub mod curves;
pub mod folds;
pub mod grid;
pub mod movements;
pub mod report;
pub mod test;
pub mod train;

pub use movements::{Movement, Subject};

/// Why training or evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The recordings do not give what the procedure needs.
    #[error("{0}")]
    Data(String),
    /// Segmentation failed.
    #[error("segmentation: {0}")]
    Segmentation(#[from] reachcast_motion::segmentation::SegmentationError),
    /// A fit failed.
    #[error("training: {0}")]
    Training(#[from] reachcast_motion::training::TrainingError),
}
