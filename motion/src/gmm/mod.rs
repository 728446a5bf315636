//! Gaussian mixtures for motion direction: one mixture per class on the reduced features, and the
//! normalised class posteriors ρ̃ they give per sample.

mod direction;
pub mod kmeans;
mod mixture;

pub use direction::{
    ClassCountError, DirectionModel, DirectionParams, DirectionValidParams, MAX_CLASSES,
    check_class_count,
};
pub use mixture::{GaussianMixture, GmmParams, GmmValidParams, MAX_COMPONENTS};

use crate::limits::{MAX_LEVEL, MAX_VARIANCE, PROBABILITY_SUM_TOLERANCE};
use crate::reduce::MAX_DIM;

/// Why a mixture could not be fitted or built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GmmError {
    /// A parameter is out of range.
    #[error("GMM parameter: {0}")]
    BadParameter(&'static str),
    /// Not enough samples for a full-covariance fit.
    #[error(
        "{samples} samples for {features} features and {components} components: a full covariance needs more samples than features"
    )]
    NotEnoughSamples {
        /// Samples given.
        samples: usize,
        /// Feature dimension.
        features: usize,
        /// Components asked for.
        components: usize,
    },
    /// A feature value is NaN or infinite.
    #[error("sample {sample}: feature is not finite")]
    NotFinite {
        /// Row index.
        sample: usize,
    },
    /// A covariance lost positive definiteness.
    #[error("covariances[{component}] is not positive definite; raise reg_covar")]
    NotPositiveDefinite {
        /// Component index.
        component: usize,
    },
    /// Weights, means and covariances of different component counts, or none.
    #[error(
        "{weights} weights, {components}×{features} means and {covariances} covariances do not describe one mixture"
    )]
    Shapes {
        /// Weights given.
        weights: usize,
        /// Rows of the means.
        components: usize,
        /// Columns of the means.
        features: usize,
        /// Covariances given.
        covariances: usize,
    },
    /// More components or features than per-sample scoring holds.
    #[error(
        "{components} components of {features} features; at most {MAX_COMPONENTS} components of {MAX_DIM} features are supported"
    )]
    TooLarge {
        /// Components.
        components: usize,
        /// Features.
        features: usize,
    },
    /// The weights are not a probability vector of positive weights.
    #[error(
        "weights: each must be positive and all must sum to 1 within {PROBABILITY_SUM_TOLERANCE:e} (they sum to {sum:?})"
    )]
    Weights {
        /// What they sum to.
        sum: f64,
    },
    /// A mean that is not finite or beyond [`MAX_LEVEL`].
    #[error("means[{component}]: {value:?} is not a finite feature value within ±{MAX_LEVEL:e}")]
    Mean {
        /// Component index.
        component: usize,
        /// The offending value.
        value: f64,
    },
    /// A covariance of another shape.
    #[error("covariances[{component}] is not a {features}×{features} matrix")]
    Covariance {
        /// Component index.
        component: usize,
        /// Feature dimension.
        features: usize,
    },
    /// A covariance entry that is not finite or beyond [`MAX_VARIANCE`].
    #[error("covariances[{component}]: entry {value:?} is not finite within ±{MAX_VARIANCE:e}")]
    CovarianceEntry {
        /// Component index.
        component: usize,
        /// The offending value.
        value: f64,
    },
    /// A covariance that is not symmetric.
    #[error("covariances[{component}] is not symmetric")]
    Asymmetric {
        /// Component index.
        component: usize,
    },
    /// A direction model of fewer than 2 or more than [`MAX_CLASSES`] classes.
    #[error("{0}")]
    ClassCount(#[from] ClassCountError),
    /// Class mixtures over different features.
    #[error("class mixtures differ in feature dimension")]
    MixedDimensions,
    /// A class of the direction model could not be fitted.
    #[error("class {class}: {source}")]
    Class {
        /// Class index.
        class: usize,
        /// What went wrong.
        #[source]
        source: Box<GmmError>,
    },
}
