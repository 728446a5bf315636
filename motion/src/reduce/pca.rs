//! Principal component analysis by eigen-decomposition of the covariance.

use nalgebra::{DMatrix, DVector};

use super::ReduceError;
use crate::linalg::{mean_and_covariance, symmetric_eigen_descending};

/// How many principal components to keep.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PcaComponents {
    /// Exactly this many.
    Count(usize),
    /// The fewest whose cumulative explained-variance ratio exceeds this fraction (0 < f < 1), as
    /// scikit-learn's `PCA(n_components=f)`.
    Variance(f64),
}

impl PcaComponents {
    /// Checks what holds whatever the data: at least one component, a fraction strictly between 0
    /// and 1. (That a count fits the data's dimension is checked by [`Pca::fit`].)
    pub fn check(self) -> Result<Self, ReduceError> {
        match self {
            PcaComponents::Count(0) => {
                Err(ReduceError::BadParameter("PCA keeps at least 1 component"))
            }
            PcaComponents::Variance(f) if !(f > 0.0 && f < 1.0) => Err(ReduceError::BadParameter(
                "PCA keeps a variance fraction in (0, 1)",
            )),
            _ => Ok(self),
        }
    }
}

/// A fitted PCA: `y = (x − mean)·Vᵀ` with the components `V` as rows.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pca {
    mean: DVector<f64>,
    /// One component per row, unit length; each signed so its largest-magnitude entry is positive
    /// (scikit-learn's convention), so refits give the same signs.
    components: DMatrix<f64>,
    explained_variance: DVector<f64>,
    explained_variance_ratio: DVector<f64>,
}

impl Pca {
    /// Fits on the rows of `x`.
    pub fn fit(x: &DMatrix<f64>, keep: PcaComponents) -> Result<Self, ReduceError> {
        let keep = keep.check()?;
        let (n, d) = x.shape();
        if n < 2 {
            return Err(ReduceError::NotEnoughSamples { need: 2, got: n });
        }
        let (mean, cov) = mean_and_covariance(x);
        // scikit-learn's explained variance uses the unbiased (n − 1) estimate.
        let (values, vectors) = symmetric_eigen_descending(cov * (n as f64 / (n as f64 - 1.0)))?;
        let values = values.map(|v| v.max(0.0));
        let total: f64 = values.sum();
        if total <= 0.0 {
            return Err(ReduceError::NoVariance);
        }
        let ratio = &values / total;
        let k = match keep {
            PcaComponents::Count(k) if k <= d => k,
            PcaComponents::Count(_) => {
                return Err(ReduceError::BadParameter(
                    "PCA keeps at most as many components as the data has dimensions",
                ));
            }
            PcaComponents::Variance(f) => {
                let mut cumulative = 0.0;
                ratio
                    .iter()
                    .position(|r| {
                        cumulative += r;
                        cumulative > f
                    })
                    .map_or(d, |i| i + 1)
            }
        };
        let mut components = vectors.columns(0, k).transpose();
        for mut row in components.row_iter_mut() {
            let (i, _) = row.iter().enumerate().fold((0, 0.0), |best, (i, v)| {
                if v.abs() > best.1 { (i, v.abs()) } else { best }
            });
            if row[i] < 0.0 {
                row.neg_mut();
            }
        }
        Ok(Self {
            mean,
            components,
            explained_variance: values.rows(0, k).into_owned(),
            explained_variance_ratio: ratio.rows(0, k).into_owned(),
        })
    }

    /// Components, one per row.
    pub fn components(&self) -> &DMatrix<f64> {
        &self.components
    }

    /// The mean removed before projecting.
    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }

    /// Variance along each kept component (unbiased).
    pub fn explained_variance(&self) -> &DVector<f64> {
        &self.explained_variance
    }

    /// Share of the total variance along each kept component.
    pub fn explained_variance_ratio(&self) -> &DVector<f64> {
        &self.explained_variance_ratio
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_components_or_a_fraction_outside_0_1_is_refused() {
        for keep in [
            PcaComponents::Count(0),
            PcaComponents::Variance(0.0),
            PcaComponents::Variance(1.0),
            PcaComponents::Variance(f64::NAN),
        ] {
            assert!(
                matches!(keep.check(), Err(ReduceError::BadParameter(_))),
                "{keep:?}"
            );
        }
        assert_eq!(
            PcaComponents::Variance(0.9).check(),
            Ok(PcaComponents::Variance(0.9))
        );
    }

    #[test]
    fn more_components_than_dimensions_are_refused() {
        let x = DMatrix::from_fn(10, 3, |i, j| ((i * 7 + j * 3) % 5) as f64);
        assert_eq!(
            Pca::fit(&x, PcaComponents::Count(4)),
            Err(ReduceError::BadParameter(
                "PCA keeps at most as many components as the data has dimensions"
            ))
        );
        assert_eq!(
            Pca::fit(&x, PcaComponents::Count(3))
                .unwrap()
                .components()
                .nrows(),
            3
        );
    }
}
