//! Gaussian mixtures for motion direction: one mixture per class on the reduced features, and the
//! normalised class posteriors ρ̃ they give per sample.

mod direction;
pub mod kmeans;
mod mixture;

pub use direction::{DirectionModel, DirectionParams, DirectionValidParams, MAX_CLASSES};
pub use mixture::{GaussianMixture, GmmParams, GmmValidParams, MAX_COMPONENTS};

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
    /// Given parameters do not describe a mixture.
    #[error("GMM parameters: {0}")]
    InvalidModel(String),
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
