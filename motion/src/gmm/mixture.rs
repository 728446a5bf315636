//! A Gaussian mixture with full covariances, fitted by EM as scikit-learn's `GaussianMixture`.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};

use super::GmmError;
use super::kmeans::kmeans;
use crate::dimension::with_dimension;
use crate::limits::{MAX_LEVEL, MAX_VARIANCE, is_probability_vector, within};
use crate::reduce::MAX_DIM;

/// Unchecked parameters of a [`GaussianMixture`] fit; see [`GmmParams::check`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GmmParams {
    /// Number of components K.
    pub components: usize,
    /// Added to every covariance diagonal after each M-step: keeps covariances positive definite.
    pub reg_covar: f64,
    /// Stop when the mean log-likelihood per sample changes by less than this.
    pub tol: f64,
    /// Most EM iterations.
    pub max_iter: usize,
    /// Independent starts (each its own k-means++ seeding); the highest likelihood wins.
    pub restarts: usize,
    /// Seed of the k-means++ seeding.
    pub seed: u64,
}

impl GmmParams {
    /// scikit-learn's defaults for `components` components: `reg_covar` 1e-6, `tol` 1e-3, 100
    /// iterations, one start.
    pub fn new(components: usize) -> Self {
        Self {
            components,
            reg_covar: 1e-6,
            tol: 1e-3,
            max_iter: 100,
            restarts: 1,
            seed: 0,
        }
    }

    /// Checks the parameters: at least one component, iteration and start; at most
    /// [`MAX_COMPONENTS`] components; `reg_covar` and `tol` finite and ≥ 0.
    pub fn check(&self) -> Result<GmmValidParams, GmmError> {
        if self.components == 0 || self.max_iter == 0 || self.restarts == 0 {
            return Err(GmmError::BadParameter(
                "components, max_iter and restarts must be at least 1",
            ));
        }
        if self.components > MAX_COMPONENTS {
            return Err(GmmError::BadParameter("too many components"));
        }
        if !(self.reg_covar.is_finite()
            && self.reg_covar >= 0.0
            && self.tol.is_finite()
            && self.tol >= 0.0)
        {
            return Err(GmmError::BadParameter(
                "reg_covar and tol must be finite and ≥ 0",
            ));
        }
        Ok(GmmValidParams(*self))
    }

    /// Checks the parameters and fits on the rows of `x`.
    pub fn fit(&self, x: &DMatrix<f64>) -> Result<GaussianMixture, GmmError> {
        self.check()?.fit(x)
    }
}

/// Checked [`GmmParams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GmmValidParams(pub(super) GmmParams);

impl GmmValidParams {
    /// The data must have a feature, more samples than features (a full covariance) and at least
    /// one sample per component, all finite.
    fn check_data(&self, x: &DMatrix<f64>) -> Result<(), GmmError> {
        let (n, d) = x.shape();
        if d == 0 {
            return Err(GmmError::BadParameter("a GMM needs at least one feature"));
        }
        if n <= d || n < self.0.components {
            return Err(GmmError::NotEnoughSamples {
                samples: n,
                features: d,
                components: self.0.components,
            });
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(GmmError::NotFinite { sample: i % n });
        }
        Ok(())
    }

    /// Fits on the rows of `x`: k-means labels give the first responsibilities, then EM.
    pub fn fit(&self, x: &DMatrix<f64>) -> Result<GaussianMixture, GmmError> {
        self.check_data(x)?;
        let params = &self.0;
        let (n, k) = (x.nrows(), params.components);
        let mut best: Option<(f64, GaussianMixture)> = None;
        for restart in 0..params.restarts {
            let clusters = kmeans(x, k, 1, params.seed.wrapping_add(restart as u64));
            let mut resp = DMatrix::zeros(n, k);
            for (i, &l) in clusters.labels.iter().enumerate() {
                resp[(i, l)] = 1.0;
            }
            let start = GaussianMixture::maximise(x, &resp, params.reg_covar)?;
            let (gmm, lower_bound) = start.em(x, params.max_iter, params.tol, params.reg_covar)?;
            if best.as_ref().is_none_or(|(b, _)| lower_bound > *b) {
                best = Some((lower_bound, gmm));
            }
        }
        Ok(best.expect("at least one restart").1)
    }
}

/// One component with what scoring a sample needs precomputed, before [`Components`] pairs it.
#[derive(Debug, Clone, PartialEq)]
struct Component {
    mean: Vec<f64>,
    /// Upper-triangular `U`, row-major `d × d`, with `Σ⁻¹ = UUᵀ` (scikit-learn's
    /// `precisions_cholesky_`).
    precision_cholesky: Vec<f64>,
    /// `log π + (Σ_j log U_jj − d/2·log 2π)`: everything of the weighted log-density but the
    /// quadratic form.
    log_weight_norm: f64,
}

/// The components as scoring reads them: two side by side per [`ComponentPair`].
#[derive(Debug, Clone, PartialEq, Default)]
struct Components {
    count: usize,
    pairs: Vec<ComponentPair>,
}

/// Two components interleaved entry by entry (`[first, second]`), so that one pass scores both,
/// each in its own lane of the processor's two-wide vector operations, with the same arithmetic in
/// the same order as alone. The last pair of an odd count repeats its component.
#[derive(Debug, Clone, PartialEq)]
struct ComponentPair {
    mean: Vec<[f64; 2]>,
    precision_cholesky: Vec<[f64; 2]>,
    log_weight_norm: [f64; 2],
}

impl From<Vec<Component>> for Components {
    fn from(components: Vec<Component>) -> Self {
        let lanes = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| [*a, *b]).collect();
        let pairs = components
            .chunks(2)
            .map(|pair| {
                let (a, b) = (&pair[0], pair.last().expect("chunks are not empty"));
                ComponentPair {
                    mean: lanes(&a.mean, &b.mean),
                    precision_cholesky: lanes(&a.precision_cholesky, &b.precision_cholesky),
                    log_weight_norm: [a.log_weight_norm, b.log_weight_norm],
                }
            })
            .collect();
        Self {
            count: components.len(),
            pairs,
        }
    }
}

/// A fitted mixture `p(x) = Σ_k π_k N(x; μ_k, Σ_k)`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(from = "MixtureFile", into = "MixtureFile")]
pub struct GaussianMixture {
    weights: DVector<f64>,
    means: DMatrix<f64>,
    covariances: Vec<DMatrix<f64>>,
    components: Components,
}

/// What is stored on disk: the parameters only; the scoring form is rebuilt on load, and
/// [`GaussianMixture::validate`] says what is wrong with parameters from which it cannot be.
#[derive(serde::Serialize, serde::Deserialize)]
struct MixtureFile {
    weights: DVector<f64>,
    means: DMatrix<f64>,
    covariances: Vec<DMatrix<f64>>,
}

impl From<MixtureFile> for GaussianMixture {
    /// Parameters read from a file are kept as read, so that the model's validation can name the
    /// class they belong to; if they do not describe a mixture, it has no scoring form (every
    /// density is 0) until [`validate`](GaussianMixture::validate) refuses it.
    fn from(f: MixtureFile) -> Self {
        let components = scoring_form(&f.weights, &f.means, &f.covariances)
            .map(Components::from)
            .unwrap_or_default();
        Self {
            weights: f.weights,
            means: f.means,
            covariances: f.covariances,
            components,
        }
    }
}

impl From<GaussianMixture> for MixtureFile {
    fn from(g: GaussianMixture) -> Self {
        Self {
            weights: g.weights,
            means: g.means,
            covariances: g.covariances,
        }
    }
}

/// Checks the parameters of a mixture and precomputes what scoring a sample needs.
///
/// Weights form a probability vector with every weight positive; means are finite and within
/// [`MAX_LEVEL`] (features are standardised or projected, of order 1-100); covariances are
/// symmetric `d × d` matrices of finite entries within [`MAX_VARIANCE`], positive definite.
fn scoring_form(
    weights: &DVector<f64>,
    means: &DMatrix<f64>,
    covariances: &[DMatrix<f64>],
) -> Result<Vec<Component>, GmmError> {
    let (k, d) = means.shape();
    if k == 0 || d == 0 || weights.len() != k || covariances.len() != k {
        return Err(GmmError::Shapes {
            weights: weights.len(),
            components: k,
            features: d,
            covariances: covariances.len(),
        });
    }
    if k > MAX_COMPONENTS || d > MAX_DIM {
        return Err(GmmError::TooLarge {
            components: k,
            features: d,
        });
    }
    if weights.iter().any(|w| *w <= 0.0) || !is_probability_vector(weights.as_slice()) {
        return Err(GmmError::Weights { sum: weights.sum() });
    }
    for c in 0..k {
        if let Some(&value) = means.row(c).iter().find(|m| !within(**m, MAX_LEVEL)) {
            return Err(GmmError::Mean {
                component: c,
                value,
            });
        }
    }
    let mut components = Vec::with_capacity(k);
    for (c, cov) in covariances.iter().enumerate() {
        if cov.shape() != (d, d) {
            return Err(GmmError::Covariance {
                component: c,
                features: d,
            });
        }
        if let Some(&value) = cov.iter().find(|v| !within(**v, MAX_VARIANCE)) {
            return Err(GmmError::CovarianceEntry {
                component: c,
                value,
            });
        }
        // The Cholesky factorisation reads one triangle only: an asymmetric matrix would be taken
        // for another one.
        let scale = cov.amax();
        if (0..d).any(|i| (0..i).any(|j| (cov[(i, j)] - cov[(j, i)]).abs() > 1e-9 * scale)) {
            return Err(GmmError::Asymmetric { component: c });
        }
        let chol = cov
            .clone()
            .cholesky()
            .ok_or(GmmError::NotPositiveDefinite { component: c })?;
        // U = L⁻ᵀ, so Σ⁻¹ = L⁻ᵀL⁻¹ = UUᵀ.
        let l_inv = chol
            .l()
            .solve_lower_triangular(&DMatrix::identity(d, d))
            .ok_or(GmmError::NotPositiveDefinite { component: c })?;
        let u = l_inv.transpose();
        let log_det: f64 = (0..d).map(|j| u[(j, j)].ln()).sum();
        if !log_det.is_finite() {
            return Err(GmmError::NotPositiveDefinite { component: c });
        }
        let mut precision_cholesky = vec![0.0; d * d];
        for i in 0..d {
            for j in i..d {
                precision_cholesky[i * d + j] = u[(i, j)];
            }
        }
        components.push(Component {
            mean: means.row(c).iter().copied().collect(),
            precision_cholesky,
            log_weight_norm: weights[c].ln() + (log_det - 0.5 * d as f64 * (2.0 * PI).ln()),
        });
    }
    Ok(components)
}

impl GaussianMixture {
    /// A mixture from weights (summing to 1), means (`K × d`, one per row) and covariances; see
    /// [`validate`](Self::validate) for what they must be.
    pub fn new(
        weights: DVector<f64>,
        means: DMatrix<f64>,
        covariances: Vec<DMatrix<f64>>,
    ) -> Result<Self, GmmError> {
        let components = scoring_form(&weights, &means, &covariances)?.into();
        Ok(Self {
            weights,
            means,
            covariances,
            components,
        })
    }

    /// Checks that the parameters describe a mixture: shapes of one component count and feature
    /// dimension, at most [`MAX_COMPONENTS`] components of at most
    /// [`MAX_DIM`] features, positive weights summing to 1, finite and
    /// plausible means, symmetric positive-definite covariances of plausible entries (see
    /// [`crate::limits`]). Used on models read from disk.
    pub fn validate(&self) -> Result<(), GmmError> {
        scoring_form(&self.weights, &self.means, &self.covariances).map(|_| ())
    }

    /// Number of components K.
    pub fn n_components(&self) -> usize {
        self.weights.len()
    }

    /// Number of features d.
    pub fn dim(&self) -> usize {
        self.means.ncols()
    }

    /// Mixture weights π.
    pub fn weights(&self) -> &DVector<f64> {
        &self.weights
    }

    /// Means, one per row.
    pub fn means(&self) -> &DMatrix<f64> {
        &self.means
    }

    /// Covariances Σ_k.
    pub fn covariances(&self) -> &[DMatrix<f64>] {
        &self.covariances
    }

    /// `log π_k + log N(x; μ_k, Σ_k)` of every component into `terms`, returned as the slice of
    /// them (one per component; none for parameters that [`validate`](Self::validate) refuses);
    /// `x.len() == dim()`. Compiled for fixed dimensions: see [`crate::dimension`].
    #[inline]
    pub(super) fn weighted_log_densities<'t>(
        &self,
        x: &[f64],
        terms: &'t mut [f64; MAX_COMPONENTS],
    ) -> &'t [f64] {
        with_dimension!(x.len(), |d| self.weighted_log_densities_in(d, x, terms));
        &terms[..self.components.count]
    }

    /// [`weighted_log_densities`](Self::weighted_log_densities) in dimension `d`: inlined into
    /// each arm of its dispatch, where `d` is a constant.
    #[inline(always)]
    fn weighted_log_densities_in(&self, d: usize, x: &[f64], terms: &mut [f64; MAX_COMPONENTS]) {
        let x = &x[..d];
        for (t, p) in terms.chunks_exact_mut(2).zip(&self.components.pairs) {
            let mut centred = [[0.0; 2]; MAX_DIM];
            for ((z, v), m) in centred.iter_mut().zip(x).zip(&p.mean) {
                *z = [v - m[0], v - m[1]];
            }
            // y_j = Σ_{i ≤ j} (x_i − μ_i) U_ij, row i of U into every y_j at once: each y_j still
            // adds its terms in the order of i, and the rows are contiguous, independent sums.
            let mut y = [[0.0; 2]; MAX_DIM];
            for (i, (z, row)) in centred[..d]
                .iter()
                .zip(p.precision_cholesky.chunks_exact(d))
                .enumerate()
            {
                for (y, u) in y[i..d].iter_mut().zip(&row[i..]) {
                    y[0] += z[0] * u[0];
                    y[1] += z[1] * u[1];
                }
            }
            let mut quad = [0.0; 2];
            for y in &y[..d] {
                quad[0] += y[0] * y[0];
                quad[1] += y[1] * y[1];
            }
            t[0] = p.log_weight_norm[0] - 0.5 * quad[0];
            t[1] = p.log_weight_norm[1] - 0.5 * quad[1];
        }
    }

    /// `log p(x)` of one sample, without allocating.
    #[inline]
    pub fn log_density(&self, x: &[f64]) -> f64 {
        let mut terms = [0.0; MAX_COMPONENTS];
        let terms = self.weighted_log_densities(x, &mut terms);
        let max = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if max == f64::NEG_INFINITY {
            return max;
        }
        max + terms.iter().map(|t| (t - max).exp()).sum::<f64>().ln()
    }

    /// `log p(x)` of every row (scikit-learn's `score_samples`).
    pub fn score_samples(&self, x: &DMatrix<f64>) -> Vec<f64> {
        let mut row = vec![0.0; x.ncols()];
        (0..x.nrows())
            .map(|i| {
                row.iter_mut()
                    .zip(x.row(i).iter())
                    .for_each(|(r, v)| *r = *v);
                self.log_density(&row)
            })
            .collect()
    }

    /// Free parameters: `K·d(d+1)/2 + K·d + K − 1`.
    pub fn parameter_count(&self) -> usize {
        let (k, d) = (self.n_components(), self.dim());
        k * d * (d + 1) / 2 + k * d + k - 1
    }

    /// Bayesian information criterion on `x`: `−2·Σ log p(x_i) + parameters·ln n` (lower is better).
    pub fn bic(&self, x: &DMatrix<f64>) -> f64 {
        -2.0 * self.score_samples(x).iter().sum::<f64>()
            + self.parameter_count() as f64 * (x.nrows() as f64).ln()
    }

    /// E-step: responsibilities (`n × K`) and the mean log-likelihood per sample.
    fn expect(&self, x: &DMatrix<f64>) -> (DMatrix<f64>, f64) {
        let (n, k) = (x.nrows(), self.n_components());
        let mut resp = DMatrix::zeros(n, k);
        let mut row = vec![0.0; x.ncols()];
        let mut total = 0.0;
        for i in 0..n {
            row.iter_mut()
                .zip(x.row(i).iter())
                .for_each(|(r, v)| *r = *v);
            let mut terms = [0.0; MAX_COMPONENTS];
            let terms = self.weighted_log_densities(&row, &mut terms);
            let max = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let norm = max + terms.iter().map(|t| (t - max).exp()).sum::<f64>().ln();
            total += norm;
            for (c, t) in terms.iter().enumerate() {
                resp[(i, c)] = (t - norm).exp();
            }
        }
        (resp, total / n as f64)
    }

    /// M-step from responsibilities, as scikit-learn: `n_k = Σ_i r_ik + 10·eps`, weighted means and
    /// biased covariances, `reg_covar` on the diagonal, weights renormalised.
    pub(crate) fn maximise(
        x: &DMatrix<f64>,
        resp: &DMatrix<f64>,
        reg_covar: f64,
    ) -> Result<Self, GmmError> {
        let (n, d) = x.shape();
        let k = resp.ncols();
        let nk: Vec<f64> = (0..k)
            .map(|c| resp.column(c).sum() + 10.0 * f64::EPSILON)
            .collect();
        let mut means = resp.tr_mul(x);
        for (c, &w) in nk.iter().enumerate() {
            let mut row = means.row_mut(c);
            row /= w;
        }
        let mut covariances = Vec::with_capacity(k);
        for c in 0..k {
            let mut diff = x.clone();
            for (i, mut row) in diff.row_iter_mut().enumerate() {
                row -= means.row(c);
                row *= resp[(i, c)].sqrt();
            }
            let mut cov = diff.tr_mul(&diff) / nk[c];
            for j in 0..d {
                cov[(j, j)] += reg_covar;
            }
            covariances.push(cov);
        }
        let total: f64 = nk.iter().sum();
        let weights = DVector::from_iterator(k, nk.iter().map(|w| w / total));
        debug_assert_eq!(n, resp.nrows());
        Self::new(weights, means, covariances)
    }

    /// EM from this mixture: alternate E and M steps until the mean log-likelihood changes by less
    /// than `tol` or `max_iter` M-steps were made. Returns the last M-step's mixture and the mean
    /// log-likelihood of the E-step before it (scikit-learn's `lower_bound_`).
    pub fn em(
        &self,
        x: &DMatrix<f64>,
        max_iter: usize,
        tol: f64,
        reg_covar: f64,
    ) -> Result<(Self, f64), GmmError> {
        let mut current = self.clone();
        let mut lower_bound = f64::NEG_INFINITY;
        for _ in 0..max_iter {
            let previous = lower_bound;
            let (resp, mean_ll) = current.expect(x);
            current = Self::maximise(x, &resp, reg_covar)?;
            lower_bound = mean_ll;
            if (lower_bound - previous).abs() < tol {
                break;
            }
        }
        Ok((current, lower_bound))
    }
}

/// The most components one mixture may have (keeps per-sample scoring on the stack).
pub const MAX_COMPONENTS: usize = 16;

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(params: GmmParams) -> GmmError {
        params.check().unwrap_err()
    }

    #[test]
    fn zero_components_iterations_or_starts_are_refused() {
        let defaults = GmmParams::new(2);
        for params in [
            GmmParams::new(0),
            GmmParams {
                max_iter: 0,
                ..defaults
            },
            GmmParams {
                restarts: 0,
                ..defaults
            },
        ] {
            assert_eq!(
                refused(params),
                GmmError::BadParameter("components, max_iter and restarts must be at least 1")
            );
        }
        assert!(defaults.check().is_ok());
    }

    #[test]
    fn several_starts_keep_the_most_likely_of_the_single_starts_they_are_made_of() {
        // Six clusters in the plane for three components: k-means++ groups them differently
        // from one seed to the next, and EM keeps each grouping's local optimum.
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let centres = [
            (0.0, 0.0),
            (4.0, 0.0),
            (8.0, 0.5),
            (0.0, 5.0),
            (4.5, 5.0),
            (9.0, 4.0),
        ];
        let x = DMatrix::from_fn(600, 2, |i, j| {
            let (cx, cy) = centres[i % centres.len()];
            [cx, cy][j] + rng.random::<f64>() - 0.5
        });
        let likelihood = |g: &GaussianMixture| g.score_samples(&x).iter().sum::<f64>();
        let starts = 8;
        let singles: Vec<f64> = (0..starts)
            .map(|seed| {
                let params = GmmParams {
                    seed,
                    ..GmmParams::new(3)
                };
                likelihood(&params.fit(&x).unwrap())
            })
            .collect();
        let best = singles.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let worst = singles.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(best - worst > 1.0, "the starts should differ: {singles:?}");
        let several = GmmParams {
            restarts: starts as usize,
            ..GmmParams::new(3)
        };
        assert_eq!(likelihood(&several.fit(&x).unwrap()), best);
    }

    #[test]
    fn more_than_max_components_are_refused() {
        assert_eq!(
            refused(GmmParams::new(MAX_COMPONENTS + 1)),
            GmmError::BadParameter("too many components")
        );
        assert!(GmmParams::new(MAX_COMPONENTS).check().is_ok());
    }

    #[test]
    fn a_negative_or_infinite_reg_covar_or_tol_is_refused() {
        let defaults = GmmParams::new(1);
        for params in [
            GmmParams {
                reg_covar: -1e-6,
                ..defaults
            },
            GmmParams {
                tol: f64::INFINITY,
                ..defaults
            },
        ] {
            assert_eq!(
                refused(params),
                GmmError::BadParameter("reg_covar and tol must be finite and ≥ 0")
            );
        }
    }

    #[test]
    fn data_without_features_too_few_samples_or_a_nan_is_refused_at_the_fit() {
        let params = GmmParams::new(2);
        assert_eq!(
            params.fit(&DMatrix::zeros(5, 0)),
            Err(GmmError::BadParameter("a GMM needs at least one feature"))
        );
        let x = DMatrix::from_fn(3, 3, |i, j| (i + j) as f64);
        assert_eq!(
            params.fit(&x),
            Err(GmmError::NotEnoughSamples {
                samples: 3,
                features: 3,
                components: 2
            })
        );
        let mut x = DMatrix::from_fn(12, 2, |i, j| ((i * 5 + j * 3) % 7) as f64);
        x[(4, 1)] = f64::NAN;
        assert_eq!(params.fit(&x), Err(GmmError::NotFinite { sample: 4 }));
    }

    #[test]
    fn parameters_that_do_not_describe_a_mixture_are_refused_naming_the_part() {
        let weights = DVector::from_vec(vec![0.5, 0.5]);
        let means = DMatrix::zeros(2, 2);
        let covariances = vec![DMatrix::identity(2, 2); 2];
        let new = |w: &DVector<f64>, m: &DMatrix<f64>, c: &[DMatrix<f64>]| {
            GaussianMixture::new(w.clone(), m.clone(), c.to_vec())
        };
        assert!(new(&weights, &means, &covariances).is_ok());
        assert_eq!(
            new(&weights, &means, &covariances[..1]),
            Err(GmmError::Shapes {
                weights: 2,
                components: 2,
                features: 2,
                covariances: 1
            })
        );
        let k = MAX_COMPONENTS + 1;
        assert_eq!(
            new(
                &DVector::from_element(k, 1.0 / k as f64),
                &DMatrix::zeros(k, 1),
                &vec![DMatrix::identity(1, 1); k]
            ),
            Err(GmmError::TooLarge {
                components: k,
                features: 1
            })
        );
        let uneven = DVector::from_vec(vec![0.5, 0.6]);
        assert!(matches!(
            new(&uneven, &means, &covariances),
            Err(GmmError::Weights { sum }) if (sum - 1.1).abs() < 1e-12
        ));
        let negative = DVector::from_vec(vec![1.5, -0.5]);
        assert_eq!(
            new(&negative, &means, &covariances),
            Err(GmmError::Weights { sum: 1.0 })
        );
        let mut nan = means.clone();
        nan[(1, 0)] = f64::NAN;
        assert!(matches!(
            new(&weights, &nan, &covariances),
            Err(GmmError::Mean { component: 1, value }) if value.is_nan()
        ));
        let mut far = means.clone();
        far[(0, 1)] = 1e308;
        assert_eq!(
            new(&weights, &far, &covariances),
            Err(GmmError::Mean {
                component: 0,
                value: 1e308
            })
        );
        let mut huge = covariances.clone();
        huge[1][(0, 0)] = 1e300;
        assert_eq!(
            new(&weights, &means, &huge),
            Err(GmmError::CovarianceEntry {
                component: 1,
                value: 1e300
            })
        );
        let mut skew = covariances.clone();
        skew[0][(1, 0)] = 0.5;
        assert_eq!(
            new(&weights, &means, &skew),
            Err(GmmError::Asymmetric { component: 0 })
        );
        let mut wrong = covariances.clone();
        wrong[1] = DMatrix::identity(3, 3);
        assert_eq!(
            new(&weights, &means, &wrong),
            Err(GmmError::Covariance {
                component: 1,
                features: 2
            })
        );
        let mut singular = covariances;
        singular[0] = DMatrix::zeros(2, 2);
        assert_eq!(
            new(&weights, &means, &singular),
            Err(GmmError::NotPositiveDefinite { component: 0 })
        );
    }
}
