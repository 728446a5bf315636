//! Small dense linear-algebra helpers on top of nalgebra, with the conventions the fitting code needs.
//!
//! Data matrices hold one sample per row. Covariances are the biased (1/n) estimates, as
//! scikit-learn's LDA and GMM use them.

use nalgebra::{DMatrix, DVector};

/// Why a decomposition failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LinalgError {
    /// The symmetric eigen-solver did not converge within its iteration limit.
    #[error("symmetric eigen-decomposition did not converge")]
    NoConvergence,
}

/// Column means and the biased covariance of the rows of `x`.
pub fn mean_and_covariance(x: &DMatrix<f64>) -> (DVector<f64>, DMatrix<f64>) {
    let n = x.nrows().max(1) as f64;
    let mean = x.row_sum().transpose() / n;
    let mut centred = x.clone();
    for mut row in centred.row_iter_mut() {
        row -= mean.transpose();
    }
    let cov = centred.tr_mul(&centred) / n;
    (mean, cov)
}

/// Eigenvalues in descending order and the matching unit eigenvectors (columns) of a symmetric
/// matrix. nalgebra's solver with an explicit iteration limit: the non-symmetric one has none.
pub fn symmetric_eigen_descending(
    m: DMatrix<f64>,
) -> Result<(DVector<f64>, DMatrix<f64>), LinalgError> {
    let eig = m
        .try_symmetric_eigen(f64::EPSILON, 10_000)
        .ok_or(LinalgError::NoConvergence)?;
    let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let values = DVector::from_iterator(order.len(), order.iter().map(|&i| eig.eigenvalues[i]));
    let vectors = DMatrix::from_columns(
        &order
            .iter()
            .map(|&i| eig.eigenvectors.column(i))
            .collect::<Vec<_>>(),
    );
    Ok((values, vectors))
}

/// Principal angles (radians, ascending) between the column spaces of `a` and `b`: the arccosines of
/// the singular values of `Q_aᵀ Q_b` for orthonormal bases `Q`. Zero angles mean the same subspace
/// whatever the basis, sign or scaling of the columns.
pub fn principal_angles(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Vec<f64> {
    let qa = a.clone().qr().q();
    let qb = b.clone().qr().q();
    let mut angles: Vec<f64> = (qa.transpose() * qb)
        .singular_values()
        .iter()
        .map(|s| s.clamp(-1.0, 1.0).acos())
        .collect();
    angles.sort_by(f64::total_cmp);
    angles
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn covariance_is_biased() {
        let x = DMatrix::from_row_slice(4, 2, &[1.0, 2.0, 3.0, 2.0, 1.0, 4.0, 3.0, 4.0]);
        let (mean, cov) = mean_and_covariance(&x);
        assert_eq!(mean.as_slice(), &[2.0, 3.0]);
        assert_eq!(cov.as_slice(), &[1.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn eigen_is_descending_and_angles_ignore_basis() {
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        let (values, vectors) = symmetric_eigen_descending(m).unwrap();
        assert!((values[0] - 3.0).abs() < 1e-12 && (values[1] - 1.0).abs() < 1e-12);
        let scaled = vectors.column(0) * -5.0;
        let a = DMatrix::from_columns(&[vectors.column(0)]);
        let b = DMatrix::from_columns(&[scaled.column(0)]);
        assert!(principal_angles(&a, &b)[0] < 1e-7);
    }
}
