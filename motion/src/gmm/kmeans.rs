//! k-means with k-means++ seeding: the start of every GMM fit.

use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A k-means clustering: centres (one per row), the label of each training row and the inertia.
#[derive(Debug, Clone, PartialEq)]
pub struct KMeans {
    /// `k × d`, one centre per row.
    pub centres: DMatrix<f64>,
    /// Nearest centre of each training row.
    pub labels: Vec<usize>,
    /// Sum of squared distances of the rows to their centres.
    pub inertia: f64,
    /// Lloyd iterations run.
    pub iterations: usize,
}

fn squared_distance(x: &DMatrix<f64>, i: usize, c: &DMatrix<f64>, k: usize) -> f64 {
    (0..x.ncols())
        .map(|j| (x[(i, j)] - c[(k, j)]).powi(2))
        .sum()
}

/// k-means++ seeding (Arthur and Vassilvitskii): the first centre uniformly, each next one with
/// probability proportional to the squared distance to the nearest centre chosen so far.
pub fn kmeans_plus_plus(x: &DMatrix<f64>, k: usize, rng: &mut Xoshiro256PlusPlus) -> DMatrix<f64> {
    let (n, d) = x.shape();
    let mut centres = DMatrix::zeros(k, d);
    centres.row_mut(0).copy_from(&x.row(rng.random_range(0..n)));
    let mut nearest: Vec<f64> = (0..n)
        .map(|i| squared_distance(x, i, &centres, 0))
        .collect();
    for c in 1..k {
        let total: f64 = nearest.iter().sum();
        let pick = if total > 0.0 {
            let mut target = rng.random::<f64>() * total;
            nearest
                .iter()
                .position(|&w| {
                    target -= w;
                    target <= 0.0
                })
                .unwrap_or(n - 1)
        } else {
            rng.random_range(0..n)
        };
        centres.row_mut(c).copy_from(&x.row(pick));
        for (i, best) in nearest.iter_mut().enumerate() {
            *best = best.min(squared_distance(x, i, &centres, c));
        }
    }
    centres
}

/// Lloyd iterations from `centres` until the total squared centre shift drops to `tol` or below
/// (scikit-learn's rule; its default is 1e-4 of the mean per-feature variance) or `max_iter` is
/// reached. An empty cluster keeps its centre.
pub fn lloyd(x: &DMatrix<f64>, mut centres: DMatrix<f64>, max_iter: usize, tol: f64) -> KMeans {
    let (n, d) = x.shape();
    let k = centres.nrows();
    let assign = |centres: &DMatrix<f64>| -> Vec<usize> {
        (0..n)
            .map(|i| {
                (0..k)
                    .map(|c| (c, squared_distance(x, i, centres, c)))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map_or(0, |(c, _)| c)
            })
            .collect()
    };
    let mut labels = assign(&centres);
    let mut iterations = 0;
    while iterations < max_iter {
        iterations += 1;
        let mut sums = DMatrix::zeros(k, d);
        let mut counts = vec![0usize; k];
        for (i, &l) in labels.iter().enumerate() {
            counts[l] += 1;
            let mut row = sums.row_mut(l);
            row += x.row(i);
        }
        let mut shift = 0.0;
        for (c, &count) in counts.iter().enumerate() {
            if count > 0 {
                let new = sums.row(c) / count as f64;
                shift += (&new - centres.row(c)).norm_squared();
                centres.row_mut(c).copy_from(&new);
            }
        }
        labels = assign(&centres);
        if shift <= tol {
            break;
        }
    }
    let inertia = labels
        .iter()
        .enumerate()
        .map(|(i, &l)| squared_distance(x, i, &centres, l))
        .sum();
    KMeans {
        centres,
        labels,
        inertia,
        iterations,
    }
}

/// k-means++ then Lloyd, `restarts` times from one seed; the lowest inertia wins. `tol` as in
/// [`lloyd`], relative to the mean per-feature variance.
pub fn kmeans(x: &DMatrix<f64>, k: usize, restarts: usize, seed: u64) -> KMeans {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mean_var = x.column_iter().map(|c| c.variance()).sum::<f64>() / x.ncols() as f64;
    let tol = 1e-4 * mean_var;
    (0..restarts.max(1))
        .map(|_| lloyd(x, kmeans_plus_plus(x, k, &mut rng), 300, tol))
        .min_by(|a, b| a.inertia.total_cmp(&b.inertia))
        .expect("at least one restart")
}
