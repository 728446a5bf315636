//! One mixture per movement direction, and the per-sample class posteriors.

use nalgebra::DMatrix;

use super::{GaussianMixture, GmmError, GmmParams};

/// The most classes (directions) a model may have.
pub const MAX_CLASSES: usize = 16;

/// Unchecked parameters of a [`DirectionModel`] fit.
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
    /// Fits one mixture per class on the rows of `features` whose label is that class, choosing each
    /// class's component count by the lowest BIC.
    pub fn fit(
        &self,
        features: &DMatrix<f64>,
        labels: &[usize],
        classes: usize,
    ) -> Result<DirectionModel, GmmError> {
        if !(2..=MAX_CLASSES).contains(&classes) {
            return Err(GmmError::BadParameter(
                "a direction model has 2 to 16 classes",
            ));
        }
        if self.min_components == 0 || self.min_components > self.max_components {
            return Err(GmmError::BadParameter(
                "component range must be 1 ≤ min ≤ max",
            ));
        }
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
            for k in self.min_components..=self.max_components {
                let params = GmmParams {
                    components: k,
                    ..self.gmm
                };
                let gmm = match params.fit(&x) {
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
        if !(2..=MAX_CLASSES).contains(&classes.len()) {
            return Err(GmmError::InvalidModel(format!(
                "{} classes; 2 to {MAX_CLASSES} are supported",
                classes.len()
            )));
        }
        if classes.iter().any(|g| g.dim() != classes[0].dim()) {
            return Err(GmmError::InvalidModel(
                "class mixtures differ in feature dimension".into(),
            ));
        }
        Ok(Self { classes })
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
