//! Hidden Markov model with scalar Gaussian emissions: Baum-Welch training and online filtering.
//!
//! Motion intention uses two states, REST and MOTION, observed through the causally band-passed gyro
//! speed. After fitting, states are ordered by ascending emission mean, so state 0 is the quietest
//! (REST) and the last state the most active (MOTION) whatever the random start found.
//!
//! The forward recursion, per sample, is
//! `α̂_t(j) = b_j(x_t) · Σ_i α̂_{t−1}(i)·a_ij / c_t` with `c_t` the normaliser, so `α̂_t` is the filtered
//! posterior `P(y_t = j | x_0..x_t)` and `log p(x_0..x_T) = Σ_t log c_t`. Emissions are evaluated in log
//! space and shifted by their maximum before exponentiation, so a sample far from every state
//! neither underflows nor turns the posterior into NaN.

use std::f64::consts::PI;

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::limits::{
    MAX_LEVEL, MAX_VARIANCE, PROBABILITY_SUM_TOLERANCE, is_probability_vector, within,
};

/// Unchecked training parameters of an [`Hmm`]; see [`HmmParams::fit`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HmmParams {
    states: usize,
    max_iter: usize,
    tol: f64,
    restarts: usize,
    var_floor: f64,
    seed: u64,
}

impl HmmParams {
    /// Parameters for an HMM of `states` states with the defaults: 200 iterations, tolerance 1e-7 on
    /// the mean log-likelihood per sample, 4 restarts, variance floor 1e-4 of the data's variance.
    pub fn new(states: usize) -> Self {
        Self {
            states,
            max_iter: 200,
            tol: 1e-7,
            restarts: 4,
            var_floor: 1e-4,
            seed: 0,
        }
    }

    /// Most Baum-Welch iterations per restart.
    pub fn max_iter(mut self, n: usize) -> Self {
        self.max_iter = n;
        self
    }

    /// Stop when the mean log-likelihood per sample gains less than this.
    pub fn tol(mut self, tol: f64) -> Self {
        self.tol = tol;
        self
    }

    /// Number of starts (the first from quantiles of the data, the others random); the best wins.
    pub fn restarts(mut self, n: usize) -> Self {
        self.restarts = n;
        self
    }

    /// Smallest state variance, as a fraction of the variance of the whole data: keeps a state from
    /// collapsing onto a few identical samples.
    pub fn var_floor(mut self, fraction: f64) -> Self {
        self.var_floor = fraction;
        self
    }

    /// Seed of the random restarts.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Number of states.
    pub fn states(&self) -> usize {
        self.states
    }

    /// Checks the parameters.
    pub fn check(self) -> Result<HmmValidParams, HmmError> {
        let bad = |name| Err(HmmError::BadParameter(name));
        if self.states < 2 {
            return bad("states must be at least 2");
        }
        if self.max_iter == 0 || self.restarts == 0 {
            return bad("max_iter and restarts must be at least 1");
        }
        if !(self.tol.is_finite() && self.tol >= 0.0) {
            return bad("tol must be finite and ≥ 0");
        }
        if !(self.var_floor > 0.0 && self.var_floor.is_finite()) {
            return bad("var_floor must be > 0");
        }
        Ok(HmmValidParams(self))
    }

    /// Checks the parameters and fits on one or more sequences.
    pub fn fit(self, sequences: &[&[f64]]) -> Result<Hmm, HmmError> {
        self.check()?.fit(sequences)
    }
}

/// Checked [`HmmParams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HmmValidParams(HmmParams);

/// Why an HMM could not be built, fitted or run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HmmError {
    /// A training parameter is out of range.
    #[error("HMM parameter: {0}")]
    BadParameter(&'static str),
    /// Fewer samples than states.
    #[error("HMM training needs at least {need} samples, got {got}")]
    NotEnoughData {
        /// Samples needed.
        need: usize,
        /// Samples given.
        got: usize,
    },
    /// A sample is NaN or infinite.
    #[error("sequence {sequence}, sample {sample}: value is not finite")]
    NotFinite {
        /// Index of the sequence.
        sequence: usize,
        /// Index of the sample in it.
        sample: usize,
    },
    /// Every sample has the same value: no state structure to find.
    #[error("the training signal is constant; an HMM needs a signal that varies")]
    ConstantSignal,
    /// Fewer than two states.
    #[error("{0} states; at least 2 are needed")]
    TooFewStates(usize),
    /// The start, transition, mean and variance shapes disagree with the state count.
    #[error(
        "{states} states need {states} start probabilities, a {states}×{states} transition matrix and {states} means and variances"
    )]
    Shapes {
        /// The state count (from the start distribution).
        states: usize,
    },
    /// The start distribution is not a probability vector.
    #[error(
        "start: probabilities must lie in [0, 1] and sum to 1 within {PROBABILITY_SUM_TOLERANCE:e} (they sum to {sum:?})"
    )]
    Start {
        /// What they sum to.
        sum: f64,
    },
    /// A transition row is not a probability vector.
    #[error(
        "transition row {row}: probabilities must lie in [0, 1] and sum to 1 within {PROBABILITY_SUM_TOLERANCE:e} (they sum to {sum:?})"
    )]
    Transition {
        /// The `from` state.
        row: usize,
        /// What the row sums to.
        sum: f64,
    },
    /// An emission mean that is not finite or beyond [`MAX_LEVEL`].
    #[error("means[{state}]: {value:?} is not a finite value within ±{MAX_LEVEL:e}")]
    Mean {
        /// The state.
        state: usize,
        /// The offending value.
        value: f64,
    },
    /// An emission variance that is not in (0, [`MAX_VARIANCE`]].
    #[error("variances[{state}]: {value:?} is not a positive variance up to {MAX_VARIANCE:e}")]
    Variance {
        /// The state.
        state: usize,
        /// The offending value.
        value: f64,
    },
}

/// A fitted HMM with scalar Gaussian emissions.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Hmm {
    start: Vec<f64>,
    /// Row-major `a_ij = P(y_t = j | y_{t−1} = i)`.
    transition: Vec<f64>,
    means: Vec<f64>,
    variances: Vec<f64>,
}

impl Hmm {
    /// An HMM from its parameters; rows of `transition` are the `from` states.
    pub fn new(
        start: Vec<f64>,
        transition: Vec<Vec<f64>>,
        means: Vec<f64>,
        variances: Vec<f64>,
    ) -> Result<Self, HmmError> {
        let hmm = Self {
            transition: transition.concat(),
            start,
            means,
            variances,
        };
        hmm.validate()?;
        if transition.iter().any(|row| row.len() != hmm.states()) {
            return Err(HmmError::Shapes {
                states: hmm.states(),
            });
        }
        Ok(hmm)
    }

    /// Checks shapes, that `start` and each transition row are probability vectors, and that the
    /// emissions are plausible (see [`crate::limits`]); used on models read from disk too.
    pub fn validate(&self) -> Result<(), HmmError> {
        let n = self.start.len();
        if n < 2 {
            return Err(HmmError::TooFewStates(n));
        }
        if self.transition.len() != n * n || self.means.len() != n || self.variances.len() != n {
            return Err(HmmError::Shapes { states: n });
        }
        if !is_probability_vector(&self.start) {
            return Err(HmmError::Start {
                sum: self.start.iter().sum(),
            });
        }
        if let Some((row, p)) = self
            .transition
            .chunks(n)
            .enumerate()
            .find(|(_, p)| !is_probability_vector(p))
        {
            return Err(HmmError::Transition {
                row,
                sum: p.iter().sum(),
            });
        }
        if let Some((state, &value)) = self
            .means
            .iter()
            .enumerate()
            .find(|(_, m)| !within(**m, MAX_LEVEL))
        {
            return Err(HmmError::Mean { state, value });
        }
        if let Some((state, &value)) = self
            .variances
            .iter()
            .enumerate()
            .find(|(_, v)| !(**v > 0.0 && within(**v, MAX_VARIANCE)))
        {
            return Err(HmmError::Variance { state, value });
        }
        Ok(())
    }

    /// Number of states.
    pub fn states(&self) -> usize {
        self.start.len()
    }

    /// Initial state distribution.
    pub fn start(&self) -> &[f64] {
        &self.start
    }

    /// `a_ij` for `from = i`, `to = j`.
    pub fn transition(&self, from: usize, to: usize) -> f64 {
        self.transition[from * self.states() + to]
    }

    /// Emission means, ascending after a fit.
    pub fn means(&self) -> &[f64] {
        &self.means
    }

    /// Emission variances.
    pub fn variances(&self) -> &[f64] {
        &self.variances
    }

    /// `log 2πσ²_j` of every state: the part of the emission log-density that does not depend on
    /// the sample, computed once per model rather than once per sample.
    fn log_norms(&self) -> Vec<f64> {
        self.variances.iter().map(|v| (2.0 * PI * v).ln()).collect()
    }

    /// `log N(x; μ_j, σ²_j)` for every state into `out`, given [`log_norms`](Self::log_norms);
    /// returns the maximum.
    #[inline]
    fn log_emissions(&self, log_norms: &[f64], x: f64, out: &mut [f64]) -> f64 {
        let mut max = f64::NEG_INFINITY;
        for (((o, m), v), c) in out
            .iter_mut()
            .zip(&self.means)
            .zip(&self.variances)
            .zip(log_norms)
        {
            *o = -0.5 * (c + (x - m) * (x - m) / v);
            max = max.max(*o);
        }
        max
    }

    /// Scaled forward pass over a sequence: the filtered posteriors (one row per sample, row-major)
    /// and the log-likelihood.
    pub fn forward(&self, x: &[f64]) -> (Vec<f64>, f64) {
        let n = self.states();
        let mut alpha = vec![0.0; x.len() * n];
        let mut filter = self.filter();
        for (t, &v) in x.iter().enumerate() {
            alpha[t * n..(t + 1) * n].copy_from_slice(filter.step(v));
        }
        (alpha, filter.log_likelihood())
    }

    /// Log-likelihood of a sequence.
    pub fn log_likelihood(&self, x: &[f64]) -> f64 {
        let mut filter = self.filter();
        for &v in x {
            filter.step(v);
        }
        filter.log_likelihood()
    }

    /// An online filter for which the chain was in `state` just before the first sample, so the
    /// first sample's prior is that state's transition row (motion intention starts in REST, state 0:
    /// a session begins with the subject at home).
    pub fn filter_from(&self, state: usize) -> HmmFilter {
        let mut filter = self.filter();
        filter.start = (0..self.states())
            .map(|j| self.transition(state, j))
            .collect();
        filter
    }

    /// An online filter starting, before the first sample, from the fitted start distribution.
    pub fn filter(&self) -> HmmFilter {
        let n = self.states();
        HmmFilter {
            hmm: self.clone(),
            log_norms: self.log_norms(),
            start: self.start.clone(),
            alpha: vec![0.0; n],
            scratch: vec![0.0; n],
            started: false,
            log_likelihood: 0.0,
        }
    }

    /// E-step statistics of one sequence, added into `acc`; returns its log-likelihood.
    fn accumulate(&self, x: &[f64], acc: &mut Stats) -> f64 {
        let n = self.states();
        let len = x.len();
        let log_norms = self.log_norms();
        let mut b = vec![0.0; len * n];
        for (t, &v) in x.iter().enumerate() {
            let row = &mut b[t * n..(t + 1) * n];
            let max = self.log_emissions(&log_norms, v, row);
            row.iter_mut().for_each(|e| *e = (*e - max).exp());
        }
        // Forward with per-step normaliser c_t (the emission shift cancels in the posteriors).
        let mut alpha = vec![0.0; len * n];
        let mut c = vec![0.0; len];
        let mut ll = 0.0;
        for t in 0..len {
            for j in 0..n {
                let prior = if t == 0 {
                    self.start[j]
                } else {
                    (0..n)
                        .map(|i| alpha[(t - 1) * n + i] * self.transition(i, j))
                        .sum()
                };
                alpha[t * n + j] = prior * b[t * n + j];
            }
            let row = &mut alpha[t * n..(t + 1) * n];
            c[t] = row.iter().sum::<f64>().max(f64::MIN_POSITIVE);
            row.iter_mut().for_each(|a| *a /= c[t]);
            ll += c[t].ln() + self.log_emissions(&log_norms, x[t], &mut acc.scratch);
        }
        let mut beta = vec![1.0; len * n];
        for t in (0..len.saturating_sub(1)).rev() {
            for i in 0..n {
                beta[t * n + i] = (0..n)
                    .map(|j| self.transition(i, j) * b[(t + 1) * n + j] * beta[(t + 1) * n + j])
                    .sum::<f64>()
                    / c[t + 1];
            }
        }
        for t in 0..len {
            let norm: f64 = (0..n).map(|j| alpha[t * n + j] * beta[t * n + j]).sum();
            for j in 0..n {
                let g = alpha[t * n + j] * beta[t * n + j] / norm;
                if t == 0 {
                    acc.start[j] += g;
                }
                acc.weight[j] += g;
                acc.sum[j] += g * x[t];
                acc.sum_sq[j] += g * x[t] * x[t];
            }
            if t + 1 < len {
                for i in 0..n {
                    for j in 0..n {
                        acc.transition[i * n + j] += alpha[t * n + i]
                            * self.transition(i, j)
                            * b[(t + 1) * n + j]
                            * beta[(t + 1) * n + j]
                            / c[t + 1];
                    }
                }
            }
        }
        ll
    }

    /// Puts the states in ascending order of their means.
    fn sorted(self) -> Self {
        let n = self.states();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| self.means[a].total_cmp(&self.means[b]));
        let pick = |v: &[f64]| order.iter().map(|&i| v[i]).collect::<Vec<_>>();
        Self {
            start: pick(&self.start),
            transition: order
                .iter()
                .flat_map(|&i| order.iter().map(move |&j| (i, j)))
                .map(|(i, j)| self.transition(i, j))
                .collect(),
            means: pick(&self.means),
            variances: pick(&self.variances),
        }
    }
}

/// Sufficient statistics of one Baum-Welch iteration.
struct Stats {
    start: Vec<f64>,
    transition: Vec<f64>,
    weight: Vec<f64>,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
    scratch: Vec<f64>,
}

impl Stats {
    fn new(n: usize) -> Self {
        Self {
            start: vec![0.0; n],
            transition: vec![0.0; n * n],
            weight: vec![0.0; n],
            sum: vec![0.0; n],
            sum_sq: vec![0.0; n],
            scratch: vec![0.0; n],
        }
    }

    /// The M-step: the HMM that maximises the expected complete-data log-likelihood.
    fn maximise(&self, sequences: usize, min_var: f64) -> Hmm {
        let n = self.start.len();
        let start = self.start.iter().map(|s| s / sequences as f64).collect();
        let mut transition = self.transition.clone();
        for row in transition.chunks_mut(n) {
            let total: f64 = row.iter().sum();
            if total > 0.0 {
                row.iter_mut().for_each(|a| *a /= total);
            } else {
                row.iter_mut().for_each(|a| *a = 1.0 / n as f64);
            }
        }
        let mut means = vec![0.0; n];
        let mut variances = vec![0.0; n];
        for j in 0..n {
            let w = self.weight[j].max(f64::MIN_POSITIVE);
            means[j] = self.sum[j] / w;
            variances[j] = (self.sum_sq[j] / w - means[j] * means[j]).max(0.0) + min_var;
        }
        Hmm {
            start,
            transition,
            means,
            variances,
        }
    }
}

impl HmmValidParams {
    /// Baum-Welch on one or more sequences (each a separate recording: no transition links the end of
    /// one to the start of the next). Returns the best of the restarts, states sorted by mean.
    pub fn fit(&self, sequences: &[&[f64]]) -> Result<Hmm, HmmError> {
        let p = self.0;
        let total: usize = sequences.iter().map(|s| s.len()).sum();
        if total < p.states.max(2) {
            return Err(HmmError::NotEnoughData {
                need: p.states.max(2),
                got: total,
            });
        }
        for (sequence, s) in sequences.iter().enumerate() {
            if let Some(sample) = s.iter().position(|v| !v.is_finite()) {
                return Err(HmmError::NotFinite { sequence, sample });
            }
        }
        let all: Vec<f64> = sequences.iter().flat_map(|s| s.iter().copied()).collect();
        let mean = all.iter().sum::<f64>() / total as f64;
        let var = all.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / total as f64;
        if var <= f64::EPSILON * mean.abs().max(1.0).powi(2) {
            return Err(HmmError::ConstantSignal);
        }
        let min_var = p.var_floor * var;
        let sequences: Vec<&[f64]> = sequences
            .iter()
            .copied()
            .filter(|s| !s.is_empty())
            .collect();

        let mut rng = Xoshiro256PlusPlus::seed_from_u64(p.seed);
        let mut sorted = all;
        sorted.sort_by(f64::total_cmp);
        let mut best: Option<(f64, Hmm)> = None;
        for restart in 0..p.restarts {
            let start = initial_model(p.states, &sorted, var, restart, &mut rng);
            let (ll, hmm) =
                baum_welch(start, &sequences, p.max_iter, p.tol * total as f64, min_var);
            if best.as_ref().is_none_or(|(b, _)| ll > *b) {
                best = Some((ll, hmm));
            }
        }
        let (_, hmm) = best.expect("at least one restart");
        Ok(hmm.sorted())
    }
}

/// A starting model: restart 0 puts the means at evenly spaced quantiles, later restarts at random
/// data points; transitions favour staying (0.9 on the diagonal for restart 0, random rows otherwise).
fn initial_model(
    n: usize,
    sorted: &[f64],
    var: f64,
    restart: usize,
    rng: &mut Xoshiro256PlusPlus,
) -> Hmm {
    let len = sorted.len();
    let means = (0..n)
        .map(|j| {
            let q = if restart == 0 {
                (j as f64 + 0.5) / n as f64
            } else {
                rng.random::<f64>()
            };
            sorted[((q * len as f64) as usize).min(len - 1)]
        })
        .collect();
    let mut transition = vec![0.0; n * n];
    for (i, row) in transition.chunks_mut(n).enumerate() {
        for (j, a) in row.iter_mut().enumerate() {
            *a = if restart == 0 {
                if i == j { 0.9 } else { 0.1 / (n - 1) as f64 }
            } else {
                rng.random::<f64>() + if i == j { n as f64 } else { 0.0 }
            };
        }
        let total: f64 = row.iter().sum();
        row.iter_mut().for_each(|a| *a /= total);
    }
    Hmm {
        start: vec![1.0 / n as f64; n],
        transition,
        means,
        variances: vec![var / n as f64; n],
    }
}

/// Iterates E and M steps until the total log-likelihood gains less than `tol`; returns the final
/// model and the log-likelihood of the data under it.
fn baum_welch(
    mut hmm: Hmm,
    sequences: &[&[f64]],
    max_iter: usize,
    tol: f64,
    min_var: f64,
) -> (f64, Hmm) {
    let mut previous = f64::NEG_INFINITY;
    for _ in 0..max_iter {
        let mut stats = Stats::new(hmm.states());
        let ll: f64 = sequences
            .iter()
            .map(|s| hmm.accumulate(s, &mut stats))
            .sum();
        let next = stats.maximise(sequences.len(), min_var);
        if ll - previous < tol {
            return (ll, hmm);
        }
        previous = ll;
        hmm = next;
    }
    let ll = sequences.iter().map(|s| hmm.log_likelihood(s)).sum();
    (ll, hmm)
}

/// The online forward filter: one [`step`](Self::step) per sample, no allocation. It owns a copy
/// of its model (a few numbers), so a stage can hold it next to anything else.
#[derive(Debug, Clone, PartialEq)]
pub struct HmmFilter {
    hmm: Hmm,
    /// The model's [`Hmm::log_norms`].
    log_norms: Vec<f64>,
    start: Vec<f64>,
    alpha: Vec<f64>,
    scratch: Vec<f64>,
    started: bool,
    log_likelihood: f64,
}

impl HmmFilter {
    /// Consumes one sample and returns the filtered posterior `P(y_t = j | x_0..x_t)` of every state.
    /// A non-finite sample is the caller's to reject; here it would poison the state.
    #[inline]
    pub fn step(&mut self, x: f64) -> &[f64] {
        let hmm = &self.hmm;
        let n = hmm.states();
        let max = hmm.log_emissions(&self.log_norms, x, &mut self.scratch);
        let mut norm = 0.0;
        for j in 0..n {
            let prior = if self.started {
                (0..n)
                    .map(|i| self.alpha[i] * hmm.transition[i * n + j])
                    .sum()
            } else {
                self.start[j]
            };
            self.scratch[j] = prior * (self.scratch[j] - max).exp();
            norm += self.scratch[j];
        }
        let norm = norm.max(f64::MIN_POSITIVE);
        for (a, s) in self.alpha.iter_mut().zip(&self.scratch) {
            *a = s / norm;
        }
        self.started = true;
        self.log_likelihood += norm.ln() + max;
        &self.alpha
    }

    /// The posterior after the last step (the first sample's prior before any).
    pub fn posterior(&self) -> &[f64] {
        if self.started {
            &self.alpha
        } else {
            &self.start
        }
    }

    /// Log-likelihood of the samples seen so far.
    pub fn log_likelihood(&self) -> f64 {
        self.log_likelihood
    }

    /// Forgets every sample: the next step starts from the start distribution.
    pub fn reset(&mut self) {
        self.started = false;
        self.log_likelihood = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_state() -> Hmm {
        Hmm::new(
            vec![0.8, 0.2],
            vec![vec![0.9, 0.1], vec![0.2, 0.8]],
            vec![0.0, 3.0],
            vec![1.0, 0.5],
        )
        .unwrap()
    }

    fn normal(x: f64, m: f64, v: f64) -> f64 {
        (-(x - m) * (x - m) / (2.0 * v)).exp() / (2.0 * PI * v).sqrt()
    }

    #[test]
    fn forward_matches_a_hand_worked_two_state_example() {
        let sut = two_state();
        let x = [0.3, 2.5];
        // t = 0: α ∝ π_j b_j(x0)
        let a0 = [0.8 * normal(0.3, 0.0, 1.0), 0.2 * normal(0.3, 3.0, 0.5)];
        let c0 = a0[0] + a0[1];
        // t = 1: α ∝ b_j(x1) Σ_i α_i a_ij
        let p = [a0[0] / c0, a0[1] / c0];
        let a1 = [
            normal(2.5, 0.0, 1.0) * (p[0] * 0.9 + p[1] * 0.2),
            normal(2.5, 3.0, 0.5) * (p[0] * 0.1 + p[1] * 0.8),
        ];
        let c1 = a1[0] + a1[1];
        let (alpha, ll) = sut.forward(&x);
        assert!((alpha[0] - p[0]).abs() < 1e-14);
        assert!((alpha[3] - a1[1] / c1).abs() < 1e-14);
        assert!((ll - (c0.ln() + c1.ln())).abs() < 1e-12);
    }

    #[test]
    fn filter_from_a_state_starts_certain_in_it() {
        let sut = two_state();
        let mut filter = sut.filter_from(0);
        assert_eq!(filter.posterior(), &[0.9, 0.1]);
        // First step: prior = row 0 of the transition matrix.
        let p = filter.step(1.5).to_vec();
        let (r, m) = (0.9 * normal(1.5, 0.0, 1.0), 0.1 * normal(1.5, 3.0, 0.5));
        assert!((p[1] - m / (r + m)).abs() < 1e-14);
        filter.reset();
        assert_eq!(filter.posterior(), &[0.9, 0.1]);
    }

    #[test]
    fn far_outlier_gives_a_finite_posterior() {
        let sut = two_state();
        let mut filter = sut.filter();
        let p = filter.step(1e6).to_vec();
        assert!(p.iter().all(|v| v.is_finite()));
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // The wider state explains a far sample better.
        assert!(p[0] > 0.999);
    }

    #[test]
    fn fit_recovers_a_known_chain() {
        let truth = two_state();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let mut state = 0;
        let x: Vec<f64> = (0..4000)
            .map(|_| {
                let r: f64 = rng.random();
                state = if r < truth.transition(state, 0) { 0 } else { 1 };
                let (u1, u2): (f64, f64) = (rng.random(), rng.random());
                let z = (-2.0 * (1.0 - u1).ln()).sqrt() * (2.0 * PI * u2).cos();
                truth.means[state] + truth.variances[state].sqrt() * z
            })
            .collect();
        let sut = HmmParams::new(2).fit(&[&x]).unwrap();
        assert!((sut.means()[0] - 0.0).abs() < 0.1 && (sut.means()[1] - 3.0).abs() < 0.1);
        assert!((sut.transition(0, 1) - 0.1).abs() < 0.03);
        assert!((sut.transition(1, 0) - 0.2).abs() < 0.04);
        assert!(sut.log_likelihood(&x) >= truth.log_likelihood(&x));
    }

    #[test]
    fn degenerate_training_input_is_refused_with_its_cause() {
        let params = HmmParams::new(2);
        assert_eq!(params.fit(&[&[1.0; 50]]), Err(HmmError::ConstantSignal));
        assert_eq!(
            params.fit(&[&[1.0]]),
            Err(HmmError::NotEnoughData { need: 2, got: 1 })
        );
        assert_eq!(
            params.fit(&[&[1.0, 2.0], &[0.0, f64::NAN]]),
            Err(HmmError::NotFinite {
                sequence: 1,
                sample: 1
            })
        );
    }

    #[test]
    fn fewer_than_two_states_are_refused() {
        assert_eq!(
            HmmParams::new(1).check(),
            Err(HmmError::BadParameter("states must be at least 2"))
        );
    }

    #[test]
    fn zero_iterations_or_restarts_are_refused() {
        for params in [HmmParams::new(2).max_iter(0), HmmParams::new(2).restarts(0)] {
            assert_eq!(
                params.check(),
                Err(HmmError::BadParameter(
                    "max_iter and restarts must be at least 1"
                ))
            );
        }
    }

    #[test]
    fn a_negative_or_infinite_tolerance_is_refused() {
        for tol in [-1e-7, f64::INFINITY] {
            assert_eq!(
                HmmParams::new(2).tol(tol).check(),
                Err(HmmError::BadParameter("tol must be finite and ≥ 0"))
            );
        }
    }

    #[test]
    fn a_variance_floor_that_is_not_positive_is_refused() {
        for floor in [0.0, f64::NAN] {
            assert_eq!(
                HmmParams::new(2).var_floor(floor).check(),
                Err(HmmError::BadParameter("var_floor must be > 0"))
            );
        }
    }

    #[test]
    fn a_model_that_is_not_an_hmm_is_refused_with_what_is_wrong() {
        let new = |start: Vec<f64>, transition: Vec<Vec<f64>>, variances: Vec<f64>| {
            let means = vec![0.0; start.len()];
            Hmm::new(start, transition, means, variances)
        };
        assert_eq!(
            new(vec![1.0], vec![vec![1.0]], vec![1.0]),
            Err(HmmError::TooFewStates(1))
        );
        assert_eq!(
            new(vec![0.5, 0.5], vec![vec![1.0, 0.0]], vec![1.0; 2]),
            Err(HmmError::Shapes { states: 2 })
        );
        assert_eq!(
            new(
                vec![0.5, 0.5],
                vec![vec![1.0], vec![0.0, 1.0, 0.0]],
                vec![1.0; 2]
            ),
            Err(HmmError::Shapes { states: 2 })
        );
        assert!(matches!(
            new(vec![0.5, 0.6], vec![vec![1.0, 0.0]; 2], vec![1.0; 2]),
            Err(HmmError::Start { sum }) if (sum - 1.1).abs() < 1e-12
        ));
        let err = new(
            vec![0.5, 0.5],
            vec![vec![1.0, 0.0], vec![1.2, -0.2]],
            vec![1.0; 2],
        )
        .unwrap_err();
        assert!(matches!(err, HmmError::Transition { row: 1, .. }), "{err}");
        assert!(err.to_string().starts_with("transition row 1:"), "{err}");
        assert_eq!(
            new(vec![0.5, 0.5], vec![vec![1.0, 0.0]; 2], vec![1.0, 0.0]),
            Err(HmmError::Variance {
                state: 1,
                value: 0.0
            })
        );
        assert_eq!(
            new(vec![0.5, 0.5], vec![vec![1.0, 0.0]; 2], vec![1e300, 1.0]),
            Err(HmmError::Variance {
                state: 0,
                value: 1e300
            })
        );
        assert_eq!(
            Hmm::new(
                vec![0.5, 0.5],
                vec![vec![1.0, 0.0]; 2],
                vec![0.0, 1e308],
                vec![1.0; 2]
            ),
            Err(HmmError::Mean {
                state: 1,
                value: 1e308
            })
        );
    }
}
