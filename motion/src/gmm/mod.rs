//! Gaussian mixtures for motion direction: one mixture per class on the reduced features, and the
//! normalised class posteriors ρ̃ they give per sample.

mod direction;
pub mod kmeans;
mod mixture;

pub use direction::{DirectionModel, DirectionParams, DirectionValidParams, MAX_CLASSES};
pub use mixture::{GaussianMixture, GmmParams, GmmValidParams, MAX_COMPONENTS};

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
    #[error("covariance of component {component} is not positive definite; raise reg_covar")]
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
    /// The weights are not a probability vector.
    #[error("weights must be positive and sum to 1")]
    Weights,
    /// A mean is not finite.
    #[error("means must be finite")]
    Means,
    /// A covariance of another shape, or with a value that is not finite.
    #[error("covariance {component} is not a finite {features}×{features} matrix")]
    Covariance {
        /// Component index.
        component: usize,
        /// Feature dimension.
        features: usize,
    },
    /// A direction model of fewer than 2 or more than [`MAX_CLASSES`] classes.
    #[error("{0} classes; 2 to {MAX_CLASSES} are supported")]
    ClassCount(usize),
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
