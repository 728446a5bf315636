//! Non-negative matrix factorisation of sEMG envelopes into muscle synergies.
//!
//! `X ≈ W·H` with `X` (samples × channels) non-negative, `H` (rank × channels) the synergies and `W`
//! (samples × rank) their activations. (The paper writes the product as `HW` with the roles of the
//! letters swapped; scikit-learn's naming is used here.) Fitting is Lee and Seung's multiplicative
//! update for the Frobenius norm, `W` first then `H`, with scikit-learn's guard of replacing a zero
//! denominator by float32 epsilon.

use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::ReduceError;

/// float32 machine epsilon, scikit-learn's guard against zero denominators.
const EPSILON: f64 = f32::EPSILON as f64;

/// Iterations of the per-sample activation solve.
const TRANSFORM_ITERATIONS: usize = 40;

/// How the rank (number of synergies) is chosen.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NmfRank {
    /// Exactly this rank.
    Fixed(usize),
    /// The smallest rank up to `max` whose variance accounted for, `1 − ‖X − WH‖² / ‖X‖²`, reaches
    /// `target` (0-1); `max` if none does.
    Vaf {
        /// Required VAF, 0 < target < 1.
        target: f64,
        /// Largest rank tried.
        max: usize,
    },
}

/// Unchecked NMF training parameters; see [`NmfParams::check`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NmfParams {
    /// Rank choice.
    pub rank: NmfRank,
    /// Most multiplicative updates per fit.
    pub max_iter: usize,
    /// Stop when the relative error decrease over 10 iterations falls below this (relative to the
    /// error at the start, as scikit-learn).
    pub tol: f64,
    /// Seed of the random start.
    pub seed: u64,
}

impl Default for NmfParams {
    fn default() -> Self {
        Self {
            rank: NmfRank::Vaf {
                target: 0.9,
                max: 8,
            },
            max_iter: 500,
            tol: 1e-5,
            seed: 0,
        }
    }
}

/// A fitted factorisation: the synergies `H`, and what the per-sample projection needs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Nmf {
    components: DMatrix<f64>,
    /// `H Hᵀ`, rank × rank.
    gram: DMatrix<f64>,
    /// `Hᵀ (H Hᵀ)⁻¹`, channels × rank: the least-squares start of the activation solve.
    pseudo_inverse: DMatrix<f64>,
    vaf: f64,
}

/// One multiplicative-update sweep: `W ← W ⊙ (XHᵀ) ⊘ (WHHᵀ)`, then `H ← H ⊙ (WᵀX) ⊘ (WᵀWH)`.
pub fn multiplicative_updates(
    x: &DMatrix<f64>,
    mut w: DMatrix<f64>,
    mut h: DMatrix<f64>,
    iterations: usize,
) -> (DMatrix<f64>, DMatrix<f64>) {
    for _ in 0..iterations {
        sweep(x, &mut w, &mut h);
    }
    (w, h)
}

fn sweep(x: &DMatrix<f64>, w: &mut DMatrix<f64>, h: &mut DMatrix<f64>) {
    let num = x * h.transpose();
    let den = &*w * (&*h * h.transpose());
    w.zip_zip_apply(&num, &den, |v, n, d| {
        *v *= n / if d == 0.0 { EPSILON } else { d }
    });
    let num = w.transpose() * x;
    let den = (w.transpose() * &*w) * &*h;
    h.zip_zip_apply(&num, &den, |v, n, d| {
        *v *= n / if d == 0.0 { EPSILON } else { d }
    });
}

fn frobenius_error(x: &DMatrix<f64>, w: &DMatrix<f64>, h: &DMatrix<f64>) -> f64 {
    (x - w * h).norm()
}

impl NmfParams {
    /// Checks what holds whatever the data: a rank of at least 1 (a VAF target strictly between 0
    /// and 1), at least one iteration, a finite non-negative tolerance. (That the rank fits the
    /// channels is checked by the fit.)
    pub fn check(&self) -> Result<NmfValidParams, ReduceError> {
        let bad = |what| Err(ReduceError::BadParameter(what));
        match self.rank {
            NmfRank::Fixed(0) | NmfRank::Vaf { max: 0, .. } => {
                return bad("NMF rank must be at least 1");
            }
            NmfRank::Vaf { target, .. } if !(target > 0.0 && target < 1.0) => {
                return bad("NMF VAF target must be in (0, 1)");
            }
            _ => {}
        }
        if self.max_iter == 0 {
            return bad("NMF max_iter must be at least 1");
        }
        if !(self.tol.is_finite() && self.tol >= 0.0) {
            return bad("NMF tol must be finite and ≥ 0");
        }
        Ok(NmfValidParams(*self))
    }

    /// Checks the parameters and fits on the rows of `x`, which must be non-negative.
    pub fn fit(&self, x: &DMatrix<f64>) -> Result<Nmf, ReduceError> {
        self.check()?.fit(x)
    }
}

/// Checked [`NmfParams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NmfValidParams(pub(super) NmfParams);

impl NmfValidParams {
    /// Fits on the rows of `x`, which must be non-negative.
    pub fn fit(&self, x: &DMatrix<f64>) -> Result<Nmf, ReduceError> {
        let (n, m) = x.shape();
        if let Some(i) = x.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(ReduceError::NegativeInput {
                sample: i % n,
                channel: i / n,
            });
        }
        let total = x.norm_squared();
        if total == 0.0 {
            return Err(ReduceError::NoVariance);
        }
        let ranks = match self.0.rank {
            NmfRank::Fixed(rank) | NmfRank::Vaf { max: rank, .. } if rank > m => {
                return Err(ReduceError::RankAboveChannels { rank, channels: m });
            }
            NmfRank::Fixed(r) => r..=r,
            NmfRank::Vaf { max, .. } => 1..=max,
        };
        if n < *ranks.end() {
            return Err(ReduceError::NotEnoughSamples {
                need: *ranks.end(),
                got: n,
            });
        }
        let mut last = None;
        for r in ranks {
            let h = self.factorise(x, r);
            let vaf = 1.0 - frobenius_error(x, &h.0, &h.1).powi(2) / total;
            let done = match self.0.rank {
                NmfRank::Vaf { target, .. } => vaf >= target,
                NmfRank::Fixed(_) => true,
            };
            last = Some((h.1, vaf));
            if done {
                break;
            }
        }
        let (components, vaf) = last.expect("at least one rank is tried");
        Nmf::from_components(components, vaf)
    }

    /// Random start scaled as scikit-learn's `init='random'` (`√(mean X / r)·|N(0,1)|`), then
    /// multiplicative updates until the error stalls.
    fn factorise(&self, x: &DMatrix<f64>, r: usize) -> (DMatrix<f64>, DMatrix<f64>) {
        let (n, m) = x.shape();
        let params = &self.0;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(params.seed ^ r as u64);
        let scale = (x.mean() / r as f64).sqrt();
        let mut draw = |_, _| scale * (rng.random::<f64>() + 1e-3);
        let mut w = DMatrix::from_fn(n, r, &mut draw);
        let mut h = DMatrix::from_fn(r, m, &mut draw);
        let initial = frobenius_error(x, &w, &h);
        let mut previous = initial;
        for iteration in 1..=params.max_iter {
            sweep(x, &mut w, &mut h);
            if iteration % 10 == 0 {
                let error = frobenius_error(x, &w, &h);
                if (previous - error) / initial < params.tol {
                    break;
                }
                previous = error;
            }
        }
        (w, h)
    }
}

impl Nmf {
    /// A factorisation from given synergies (rank × channels, non-negative, full row rank).
    pub fn from_components(components: DMatrix<f64>, vaf: f64) -> Result<Self, ReduceError> {
        let gram = &components * components.transpose();
        let inverse = gram
            .clone()
            .try_inverse()
            .ok_or(ReduceError::SingularSynergies)?;
        let pseudo_inverse = components.transpose() * inverse;
        Ok(Self {
            components,
            gram,
            pseudo_inverse,
            vaf,
        })
    }

    /// The synergies `H`, one per row.
    pub fn components(&self) -> &DMatrix<f64> {
        &self.components
    }

    /// `H Hᵀ`, rank × rank.
    pub fn gram(&self) -> &DMatrix<f64> {
        &self.gram
    }

    /// `Hᵀ (H Hᵀ)⁻¹`, channels × rank.
    pub fn pseudo_inverse(&self) -> &DMatrix<f64> {
        &self.pseudo_inverse
    }

    /// Whether this factorisation's matrices fit each other and `channels` input channels, with at
    /// least one synergy and at most [`MAX_DIM`](super::MAX_DIM): the shapes
    /// [`activations`](Self::activations) indexes.
    pub fn takes(&self, channels: usize) -> bool {
        let r = self.rank();
        (1..=super::MAX_DIM).contains(&r)
            && self.components.ncols() == channels
            && self.gram.shape() == (r, r)
            && self.pseudo_inverse.shape() == (channels, r)
    }

    /// Number of synergies.
    pub fn rank(&self) -> usize {
        self.components.nrows()
    }

    /// Variance accounted for on the training data.
    pub fn vaf(&self) -> f64 {
        self.vaf
    }

    /// The activations of one sample, `argmin_{w ≥ 0} ‖x − wH‖`, into `out` (length = rank), without
    /// allocating: the clipped least-squares solution refined by a fixed number of multiplicative
    /// updates with `H` held. Negative inputs count as 0.
    pub fn activations(&self, x: &[f64], out: &mut [f64]) {
        let r = self.rank();
        let mut xht = [0.0; super::MAX_DIM];
        for k in 0..r {
            let mut dot = 0.0;
            let mut ls = 0.0;
            for (c, &v) in x.iter().enumerate() {
                let v = v.max(0.0);
                dot += v * self.components[(k, c)];
                ls += v * self.pseudo_inverse[(c, k)];
            }
            xht[k] = dot;
            out[k] = ls.max(EPSILON);
        }
        for _ in 0..TRANSFORM_ITERATIONS {
            for k in 0..r {
                let den: f64 = (0..r).map(|j| out[j] * self.gram[(j, k)]).sum();
                out[k] *= xht[k] / if den == 0.0 { EPSILON } else { den };
            }
        }
    }

    /// Activations of every row of `x`.
    pub fn transform(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let mut out = DMatrix::zeros(x.nrows(), self.rank());
        let mut row = vec![0.0; x.ncols()];
        let mut act = vec![0.0; self.rank()];
        for i in 0..x.nrows() {
            row.iter_mut()
                .zip(x.row(i).iter())
                .for_each(|(r, v)| *r = *v);
            self.activations(&row, &mut act);
            out.row_mut(i)
                .copy_from(&DVector::from_column_slice(&act).transpose());
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(params: NmfParams) -> ReduceError {
        params.check().unwrap_err()
    }

    #[test]
    fn a_rank_of_zero_is_refused() {
        let fixed = NmfParams {
            rank: NmfRank::Fixed(0),
            ..NmfParams::default()
        };
        let vaf = NmfParams {
            rank: NmfRank::Vaf {
                target: 0.9,
                max: 0,
            },
            ..NmfParams::default()
        };
        for params in [fixed, vaf] {
            assert_eq!(
                refused(params),
                ReduceError::BadParameter("NMF rank must be at least 1")
            );
        }
    }

    #[test]
    fn a_vaf_target_outside_0_1_is_refused() {
        for target in [0.0, 1.0, f64::NAN] {
            let params = NmfParams {
                rank: NmfRank::Vaf { target, max: 4 },
                ..NmfParams::default()
            };
            assert_eq!(
                refused(params),
                ReduceError::BadParameter("NMF VAF target must be in (0, 1)")
            );
        }
    }

    #[test]
    fn zero_iterations_are_refused() {
        let params = NmfParams {
            max_iter: 0,
            ..NmfParams::default()
        };
        assert_eq!(
            refused(params),
            ReduceError::BadParameter("NMF max_iter must be at least 1")
        );
    }

    #[test]
    fn a_negative_tolerance_is_refused() {
        let params = NmfParams {
            tol: -1e-5,
            ..NmfParams::default()
        };
        assert_eq!(
            refused(params),
            ReduceError::BadParameter("NMF tol must be finite and ≥ 0")
        );
    }

    #[test]
    fn a_rank_above_the_channels_is_refused_at_the_fit() {
        let x = DMatrix::from_fn(20, 3, |i, j| 1.0 + ((i + 2 * j) % 4) as f64);
        let params = NmfParams {
            rank: NmfRank::Fixed(4),
            ..NmfParams::default()
        };
        assert_eq!(
            params.fit(&x),
            Err(ReduceError::RankAboveChannels {
                rank: 4,
                channels: 3
            })
        );
        let fitted = NmfParams {
            rank: NmfRank::Fixed(3),
            ..params
        }
        .fit(&x)
        .unwrap();
        assert_eq!(fitted.rank(), 3);
    }
}
