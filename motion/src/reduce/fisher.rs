//! Fisher discriminant projection (multi-class LDA as a dimensionality reduction).

use nalgebra::{DMatrix, DVector};

use super::ReduceError;
use crate::linalg::{mean_and_covariance, symmetric_eigen_descending};

/// Checks the regularisation ε: finite and ≥ 0.
pub(super) fn check_regularisation(regularisation: f64) -> Result<(), ReduceError> {
    if regularisation.is_finite() && regularisation >= 0.0 {
        Ok(())
    } else {
        Err(ReduceError::BadParameter(
            "Fisher regularisation must be finite and ≥ 0",
        ))
    }
}

/// A fitted Fisher projection: `y = x·W` with `W` the first `C = L − 1` generalized eigenvectors of
/// `S_B w = λ S_W w`, in descending order of λ.
///
/// `S_W = Σ_k p_k Σ̂_k` (class covariances weighted by class frequency) and `S_B = S_T − S_W`, as
/// scikit-learn's `LinearDiscriminantAnalysis(solver='eigen')`. The problem is solved through
/// Cholesky whitening: `S_W = LLᵀ`, the symmetric eigenproblem of `L⁻¹ S_B L⁻ᵀ = UΛUᵀ`, then
/// `W = L⁻ᵀU`, so that `Wᵀ S_W W = I`. The paper's `S_W⁻¹(S_W + S_B)` has the same eigenvectors with
/// eigenvalues `1 + λ`. Like scikit-learn, the projection does not centre `x`.
///
/// Regularisation: `S_W + ε·(tr S_W / d)·I`, with `ε` relative to the mean within-class variance.
/// It keeps the problem solvable when a channel is constant within classes or when a class has fewer
/// samples than dimensions, where `S_W` is singular.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FisherProjection {
    scalings: DMatrix<f64>,
    eigenvalues: DVector<f64>,
}

impl FisherProjection {
    /// Fits on the rows of `x` with class labels `0..classes`; keeps `classes − 1` directions.
    pub fn fit(
        x: &DMatrix<f64>,
        labels: &[usize],
        classes: usize,
        regularisation: f64,
    ) -> Result<Self, ReduceError> {
        let (n, d) = x.shape();
        if classes < 2 {
            return Err(ReduceError::BadParameter(
                "a Fisher projection needs at least 2 classes",
            ));
        }
        check_regularisation(regularisation)?;
        super::check_labels(n, labels, classes)?;
        if classes - 1 > d {
            return Err(ReduceError::BadParameter(
                "a Fisher projection needs more dimensions than classes − 1",
            ));
        }
        let mut within = DMatrix::zeros(d, d);
        for class in 0..classes {
            let rows: Vec<usize> = (0..n).filter(|&i| labels[i] == class).collect();
            let xc = x.select_rows(&rows);
            let (_, cov) = mean_and_covariance(&xc);
            within += cov * (rows.len() as f64 / n as f64);
        }
        let (_, total) = mean_and_covariance(x);
        let between = total - &within;
        within += DMatrix::identity(d, d) * (regularisation * within.trace() / d as f64);

        let chol = within
            .clone()
            .cholesky()
            .ok_or(ReduceError::SingularWithinClass)?;
        let l = chol.l();
        let l_inv = l
            .clone()
            .solve_lower_triangular(&DMatrix::identity(d, d))
            .ok_or(ReduceError::SingularWithinClass)?;
        let whitened = &l_inv * between * l_inv.transpose();
        let whitened = (&whitened + whitened.transpose()) * 0.5;
        let (values, vectors) = symmetric_eigen_descending(whitened)?;
        let c = classes - 1;
        let scalings = l_inv.transpose() * vectors.columns(0, c);
        Ok(Self {
            scalings,
            eigenvalues: values.rows(0, c).into_owned(),
        })
    }

    /// `W`, `d × C`: one projection direction per column.
    pub fn scalings(&self) -> &DMatrix<f64> {
        &self.scalings
    }

    /// Projects one sample of `d` values: `out[j] = Σ_i x_i W_ij` for the `C` directions, without
    /// allocating. This is the map a reducer's `fda` block applies to a frame, minus its selection of
    /// the frame's channels; it is public for callers that project samples of another width than a
    /// frame, such as the benchmark of the per-step cost on high-density sEMG (64 or 128 channels).
    #[inline]
    pub fn transform(&self, x: &[f64], out: &mut [f64]) {
        debug_assert_eq!(x.len(), self.scalings.nrows());
        for (o, w) in out.iter_mut().zip(self.scalings.column_iter()) {
            *o = x.iter().zip(w.iter()).map(|(x, w)| x * w).sum();
        }
    }

    /// The generalized eigenvalues λ of the kept directions, descending (between- over within-class
    /// variance along each).
    pub fn eigenvalues(&self) -> &DVector<f64> {
        &self.eigenvalues
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transform_of_a_sample_is_its_row_of_the_projected_matrix() {
        // Three classes in 4 dimensions, separated along the first two.
        let labels: Vec<usize> = (0..30).map(|i| i % 3).collect();
        let x = DMatrix::from_fn(30, 4, |i, j| {
            let class = labels[i] as f64;
            let spread = ((i * 7 + j * 3) % 5) as f64 * 0.1;
            if j < 2 {
                class * (j + 1) as f64 + spread
            } else {
                spread
            }
        });
        let sut = FisherProjection::fit(&x, &labels, 3, 1e-8).unwrap();
        let projected = &x * sut.scalings();
        let mut out = [f64::NAN; 2];
        for i in [0, 13, 29] {
            let row: Vec<f64> = x.row(i).iter().copied().collect();
            sut.transform(&row, &mut out);
            for (j, y) in out.iter().enumerate() {
                assert!((y - projected[(i, j)]).abs() < 1e-12, "{i} {j}: {y}");
            }
        }
    }
}
