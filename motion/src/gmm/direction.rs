//! One mixture per movement direction, and the per-sample class posteriors.

use nalgebra::DMatrix;

use super::{GaussianMixture, GmmError, GmmParams, GmmValidParams, MAX_COMPONENTS};

/// The most classes (directions) a model may have. Fixed so that the per-frame posteriors live in
/// arrays (no allocation per step) and fixed-size messages can carry them.
pub const MAX_CLASSES: usize = 16;

/// A class count outside 2..=[`MAX_CLASSES`]: one class leaves nothing to decide, more than
/// [`MAX_CLASSES`] do not fit the per-frame posteriors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{0} classes; 2 to {MAX_CLASSES} are supported")]
pub struct ClassCountError(pub usize);

/// The one check of a class count, for the model file, the fit and the evidence accumulator alike.
pub fn check_class_count(classes: usize) -> Result<usize, ClassCountError> {
    if (2..=MAX_CLASSES).contains(&classes) {
        Ok(classes)
    } else {
        Err(ClassCountError(classes))
    }
}

/// Unchecked parameters of a [`DirectionModel`] fit; see [`DirectionParams::check`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DirectionParams {
    /// Fewest components tried per class.
    pub min_components: usize,
    /// Most components tried per class; the number is chosen by BIC within the range.
    pub max_components: usize,
    /// Everything else of each class's fit (`components` is overridden by the BIC search).
    pub gmm: GmmParams,
}

impl Default for DirectionParams {
    fn default() -> Self {
        Self {
            min_components: 1,
            max_components: 3,
            gmm: GmmParams::new(1),
        }
    }
}

impl DirectionParams {
    /// Checks the component range `1 ≤ min ≤ max` and the mixture parameters at the largest count.
    pub fn check(&self) -> Result<DirectionValidParams, GmmError> {
        if self.min_components == 0 || self.min_components > self.max_components {
            return Err(GmmError::BadParameter(
                "component range must be 1 ≤ min ≤ max",
            ));
        }
        GmmParams {
            components: self.max_components,
            ..self.gmm
        }
        .check()?;
        Ok(DirectionValidParams(*self))
    }

    /// Checks the parameters and fits; see [`DirectionValidParams::fit`].
    pub fn fit(
        &self,
        features: &DMatrix<f64>,
        labels: &[usize],
        classes: usize,
    ) -> Result<DirectionModel, GmmError> {
        self.check()?.fit(features, labels, classes)
    }
}

/// Checked [`DirectionParams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionValidParams(DirectionParams);

impl DirectionValidParams {
    /// The parameters, as given.
    pub fn params(&self) -> &DirectionParams {
        &self.0
    }

    /// Fits one mixture per class on the rows of `features` whose label is that class, choosing each
    /// class's component count by the lowest BIC.
    pub fn fit(
        &self,
        features: &DMatrix<f64>,
        labels: &[usize],
        classes: usize,
    ) -> Result<DirectionModel, GmmError> {
        let params = &self.0;
        check_class_count(classes)?;
        if labels.len() != features.nrows() {
            return Err(GmmError::BadParameter(
                "one label per feature row is needed",
            ));
        }
        let mut mixtures = Vec::with_capacity(classes);
        for class in 0..classes {
            let rows: Vec<usize> = (0..labels.len()).filter(|&i| labels[i] == class).collect();
            let x = features.select_rows(&rows);
            let wrap = |source| GmmError::Class {
                class,
                source: Box::new(source),
            };
            let mut best: Option<(f64, GaussianMixture)> = None;
            for k in params.min_components..=params.max_components {
                // Valid: 1 ≤ k ≤ max_components, and the rest was checked with max_components.
                let gmm_params = GmmValidParams(GmmParams {
                    components: k,
                    ..params.gmm
                });
                let gmm = match gmm_params.fit(&x) {
                    Ok(g) => g,
                    // More components than the class supports: keep the best so far.
                    Err(GmmError::NotEnoughSamples { .. }) if best.is_some() => break,
                    Err(e) => return Err(wrap(e)),
                };
                let bic = gmm.bic(&x);
                if best.as_ref().is_none_or(|(b, _)| bic < *b) {
                    best = Some((bic, gmm));
                }
            }
            mixtures.push(best.expect("the range holds at least one count").1);
        }
        DirectionModel::new(mixtures)
    }
}

/// Per-class mixtures over the same features.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DirectionModel {
    classes: Vec<GaussianMixture>,
}

impl DirectionModel {
    /// A model from one mixture per class, all over the same features.
    pub fn new(classes: Vec<GaussianMixture>) -> Result<Self, GmmError> {
        let model = Self { classes };
        model.validate()?;
        Ok(model)
    }

    /// Checks the class count ([`check_class_count`]), every mixture's parameters
    /// ([`GaussianMixture::validate`], naming the class) and that all take the same features; used on
    /// models read from disk too. Once it holds, nothing here indexes past a class or a feature.
    pub fn validate(&self) -> Result<(), GmmError> {
        let classes = &self.classes;
        check_class_count(classes.len())?;
        for (class, gmm) in classes.iter().enumerate() {
            gmm.validate().map_err(|source| GmmError::Class {
                class,
                source: Box::new(source),
            })?;
        }
        if classes.iter().any(|g| g.dim() != classes[0].dim()) {
            return Err(GmmError::MixedDimensions);
        }
        Ok(())
    }

    /// Number of classes L.
    pub fn classes(&self) -> usize {
        self.classes.len()
    }

    /// Feature dimension.
    pub fn dim(&self) -> usize {
        self.classes[0].dim()
    }

    /// The mixture of each class.
    pub fn mixtures(&self) -> &[GaussianMixture] {
        &self.classes
    }

    /// `log ρ_l = log p(ξ | class l)` for every class into `out[..classes()]`.
    #[inline]
    pub fn log_likelihoods(&self, features: &[f64], out: &mut [f64]) {
        for (o, g) in out.iter_mut().zip(&self.classes) {
            *o = g.log_density(features);
        }
    }

    /// `ρ̃` of one sample into `out[..classes()]`, returning `log Σ_m ρ_m`: what
    /// [`log_likelihoods`](Self::log_likelihoods) then [`posteriors`](Self::posteriors) give, up
    /// to rounding, in one log-sum-exp over every component of every class. With
    /// `t_lk = log π_lk + log N(ξ; μ_lk, Σ_lk)` and `M` the largest of them,
    /// `ρ̃_l = Σ_k e^(t_lk − M) / Σ_m Σ_k e^(t_mk − M)` and `log Σ_m ρ_m = M + log Σ_m Σ_k e^(t_mk − M)`:
    /// one exponential per component and one logarithm per sample, where the two steps take
    /// another exponential and logarithm per class. Does not allocate.
    #[inline]
    pub fn class_posteriors(&self, features: &[f64], out: &mut [f64]) -> f64 {
        let mut terms = [[0.0; MAX_COMPONENTS]; MAX_CLASSES];
        let mut counts = [0; MAX_CLASSES];
        let mut max = f64::NEG_INFINITY;
        for ((t, count), g) in terms.iter_mut().zip(&mut counts).zip(&self.classes) {
            let class_terms = g.weighted_log_densities(features, t);
            *count = class_terms.len();
            max = class_terms.iter().copied().fold(max, f64::max);
        }
        let out = &mut out[..self.classes.len()];
        if max == f64::NEG_INFINITY || max.is_nan() {
            out.fill(1.0 / self.classes.len() as f64);
            return max;
        }
        let mut sum = 0.0;
        for ((o, t), &count) in out.iter_mut().zip(&terms).zip(&counts) {
            *o = t[..count].iter().map(|t| (t - max).exp()).sum();
            sum += *o;
        }
        out.iter_mut().for_each(|o| *o /= sum);
        max + sum.ln()
    }

    /// `ρ̃_l = ρ_l / Σ_m ρ_m` from the class log-likelihoods, by log-sum-exp (equal class priors): a
    /// sample whose densities all underflow still gets a proper distribution. Writes
    /// `out[..classes()]` and returns `log Σ_m ρ_m`.
    #[inline]
    pub fn posteriors(log_likelihoods: &[f64], out: &mut [f64]) -> f64 {
        let max = log_likelihoods
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        if max == f64::NEG_INFINITY || max.is_nan() {
            let uniform = 1.0 / log_likelihoods.len() as f64;
            out.iter_mut()
                .take(log_likelihoods.len())
                .for_each(|o| *o = uniform);
            return max;
        }
        let mut sum = 0.0;
        for (o, l) in out.iter_mut().zip(log_likelihoods) {
            *o = (l - max).exp();
            sum += *o;
        }
        out.iter_mut()
            .take(log_likelihoods.len())
            .for_each(|o| *o /= sum);
        max + sum.ln()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gmm::MAX_COMPONENTS;
    use proptest::prelude::*;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn blobs(per_class: usize, classes: usize, d: usize) -> (DMatrix<f64>, Vec<usize>) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        let labels: Vec<usize> = (0..per_class * classes).map(|i| i % classes).collect();
        let x = DMatrix::from_fn(labels.len(), d, |i, j| {
            let centre = if j == labels[i] % d { 3.0 } else { 0.0 };
            centre + rng.random::<f64>() - 0.5 + 0.3 * (rng.random::<f64>() - 0.5)
        });
        (x, labels)
    }

    #[test]
    fn class_posteriors_pick_the_generating_class() {
        let (x, labels) = blobs(60, 4, 3);
        let sut = DirectionParams::default().fit(&x, &labels, 4).unwrap();
        assert_eq!((sut.classes(), sut.dim()), (4, 3));
        let mut ll = [0.0; MAX_CLASSES];
        let mut post = [0.0; MAX_CLASSES];
        let mut correct = 0;
        for (i, &label) in labels.iter().enumerate() {
            let row: Vec<f64> = x.row(i).iter().copied().collect();
            sut.log_likelihoods(&row, &mut ll);
            DirectionModel::posteriors(&ll[..4], &mut post);
            let best = (0..4).max_by(|&a, &b| post[a].total_cmp(&post[b])).unwrap();
            correct += usize::from(best == label);
        }
        // Classes 0 and 3 share a centre in 3 dimensions: about 3/4 are separable.
        assert!(correct as f64 / labels.len() as f64 > 0.7, "{correct}");
    }

    #[test]
    fn class_posteriors_in_one_pass_match_the_two_steps_up_to_rounding() {
        let (x, labels) = blobs(60, 4, 3);
        let sut = DirectionParams::default().fit(&x, &labels, 4).unwrap();
        let (mut ll, mut two_steps, mut one_pass) = ([0.0; 4], [0.0; 4], [0.0; 4]);
        for i in 0..x.nrows() {
            // Far from the data too, where every density is tiny.
            let row: Vec<f64> = x.row(i).iter().map(|v| v * (1 + i % 3) as f64).collect();
            sut.log_likelihoods(&row, &mut ll);
            let total = DirectionModel::posteriors(&ll, &mut two_steps);
            let fused = sut.class_posteriors(&row, &mut one_pass);
            assert!(
                (fused - total).abs() <= 1e-12 * total.abs().max(1.0),
                "{fused} {total}"
            );
            for (a, b) in one_pass.iter().zip(&two_steps) {
                assert!((a - b).abs() <= 1e-12, "{one_pass:?} {two_steps:?}");
            }
        }
    }

    #[test]
    fn a_class_with_fewer_samples_than_features_fails() {
        let (x, mut labels) = blobs(30, 3, 5);
        // Leave class 2 with 4 samples in 5 dimensions.
        let mut kept = 0;
        for l in labels.iter_mut().filter(|l| **l == 2) {
            kept += 1;
            if kept > 4 {
                *l = 0;
            }
        }
        let err = DirectionParams::default().fit(&x, &labels, 3).unwrap_err();
        assert!(
            matches!(&err, GmmError::Class { class: 2, source } if matches!(**source, GmmError::NotEnoughSamples { samples: 4, features: 5, .. })),
            "{err}"
        );
        let mut nan = x.clone();
        nan[(7, 1)] = f64::NAN;
        assert!(matches!(
            DirectionParams::default().fit(&nan, &blobs(30, 3, 5).1, 3),
            Err(GmmError::Class { .. })
        ));
    }

    #[test]
    fn an_empty_or_inverted_component_range_is_refused() {
        for (min_components, max_components) in [(0, 3), (3, 2)] {
            let params = DirectionParams {
                min_components,
                max_components,
                ..DirectionParams::default()
            };
            assert_eq!(
                params.check(),
                Err(GmmError::BadParameter(
                    "component range must be 1 ≤ min ≤ max"
                ))
            );
        }
    }

    #[test]
    fn invalid_mixture_params_are_refused_at_the_largest_count() {
        let params = DirectionParams {
            max_components: MAX_COMPONENTS + 1,
            ..DirectionParams::default()
        };
        assert_eq!(
            params.check(),
            Err(GmmError::BadParameter("too many components"))
        );
        let params = DirectionParams {
            gmm: GmmParams {
                reg_covar: -1.0,
                ..GmmParams::new(1)
            },
            ..DirectionParams::default()
        };
        assert_eq!(
            params.check(),
            Err(GmmError::BadParameter(
                "reg_covar and tol must be finite and ≥ 0"
            ))
        );
    }

    #[test]
    fn one_class_or_a_label_count_that_differs_from_the_rows_is_refused_at_the_fit() {
        let (x, labels) = blobs(20, 2, 2);
        let params = DirectionParams::default();
        assert_eq!(
            params.fit(&x, &labels, 1),
            Err(GmmError::ClassCount(ClassCountError(1)))
        );
        assert_eq!(
            params.fit(&x, &labels[1..], 2),
            Err(GmmError::BadParameter(
                "one label per feature row is needed"
            ))
        );
    }

    #[test]
    fn one_class_or_mixtures_over_different_features_are_refused() {
        let gmm = |d: usize| {
            GaussianMixture::new(
                nalgebra::DVector::from_element(1, 1.0),
                DMatrix::zeros(1, d),
                vec![DMatrix::identity(d, d)],
            )
            .unwrap()
        };
        assert_eq!(
            DirectionModel::new(vec![gmm(2)]),
            Err(GmmError::ClassCount(ClassCountError(1)))
        );
        assert_eq!(
            DirectionModel::new(vec![gmm(2); MAX_CLASSES + 1]),
            Err(GmmError::ClassCount(ClassCountError(MAX_CLASSES + 1)))
        );
        assert_eq!(
            DirectionModel::new(vec![gmm(2), gmm(3)]),
            Err(GmmError::MixedDimensions)
        );
        assert_eq!(DirectionModel::new(vec![gmm(2); 3]).unwrap().dim(), 2);
    }

    proptest! {
        #[test]
        fn posteriors_sum_to_one_whatever_the_likelihoods(
            ll in prop::collection::vec(-1e5f64..1e3, 2..MAX_CLASSES),
        ) {
            let mut out = [0.0; MAX_CLASSES];
            let total = DirectionModel::posteriors(&ll, &mut out);
            prop_assert!((out[..ll.len()].iter().sum::<f64>() - 1.0).abs() < 1e-12);
            prop_assert!(out[..ll.len()].iter().all(|p| (0.0..=1.0).contains(p)));
            prop_assert!(total >= ll.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        }
    }
}
