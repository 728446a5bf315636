//! The (th_r, th_s) grid: accuracy and time to decision of every pair under cross-validation, and the
//! paper's selection rule.

use crate::curves::EvidenceCurve;

/// The thresholds tried.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Grid {
    /// Ratio thresholds th_r.
    pub ratios: Vec<f64>,
    /// Sum thresholds th_s, in samples.
    pub sums: Vec<f64>,
}

impl Default for Grid {
    /// th_r 0.05, 0.10, …, 0.95, 0.99 and th_s 5, 10, …, 150 samples.
    fn default() -> Self {
        let mut ratios: Vec<f64> = (1..=19).map(|i| i as f64 * 0.05).collect();
        ratios.push(0.99);
        Self {
            ratios,
            sums: (1..=30).map(|i| i as f64 * 5.0).collect(),
        }
    }
}

/// One cross-validated test movement: its fold, class, length and evidence curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    /// Fold it was tested in.
    pub fold: usize,
    /// True class.
    pub class: usize,
    /// The curve from its onset.
    pub curve: EvidenceCurve,
}

/// What one threshold pair gives.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CellStats {
    /// th_r.
    pub ratio_threshold: f64,
    /// th_s.
    pub sum_threshold: f64,
    /// Mean over folds of the share of movements decided correctly (undecided ones count as wrong).
    pub accuracy: f64,
    /// Its standard deviation over folds.
    pub accuracy_std: f64,
    /// Mean time from onset to decision, s (an undecided movement counts with its whole duration).
    pub time_s: f64,
    /// Its standard deviation over movements.
    pub time_std_s: f64,
    /// Mean time to decision as a share of the movement's duration.
    pub share_of_movement: f64,
    /// Share of movements with no decision.
    pub undecided: f64,
}

/// Scores one threshold pair over cross-validated movements.
pub fn cell(
    scored: &[Scored],
    folds: usize,
    ratio_threshold: f64,
    sum_threshold: f64,
    rate_hz: f64,
) -> CellStats {
    let mut correct = vec![0usize; folds];
    let mut count = vec![0usize; folds];
    let (mut times, mut shares) = (Vec::with_capacity(scored.len()), 0.0);
    let mut undecided = 0;
    for s in scored {
        count[s.fold] += 1;
        let t = match s.curve.decision(ratio_threshold, sum_threshold) {
            Some((t, class)) => {
                correct[s.fold] += usize::from(class == s.class);
                t
            }
            None => {
                undecided += 1;
                s.curve.len()
            }
        };
        times.push(t as f64 / rate_hz);
        shares += t as f64 / s.curve.len() as f64;
    }
    let per_fold: Vec<f64> = (0..folds)
        .filter(|&f| count[f] > 0)
        .map(|f| correct[f] as f64 / count[f] as f64)
        .collect();
    let (accuracy, accuracy_std) = mean_std(&per_fold);
    let (time_s, time_std_s) = mean_std(&times);
    let n = scored.len().max(1) as f64;
    CellStats {
        ratio_threshold,
        sum_threshold,
        accuracy,
        accuracy_std,
        time_s,
        time_std_s,
        share_of_movement: shares / n,
        undecided: undecided as f64 / n,
    }
}

/// Mean and population standard deviation; zeros for an empty slice.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
    (mean, var.sqrt())
}

/// Every cell of the grid, `[ratio index][sum index]`.
pub fn evaluate(grid: &Grid, scored: &[Scored], folds: usize, rate_hz: f64) -> Vec<Vec<CellStats>> {
    grid.ratios
        .iter()
        .map(|&r| {
            grid.sums
                .iter()
                .map(|&s| cell(scored, folds, r, s, rate_hz))
                .collect()
        })
        .collect()
}

/// The selected pair and whether it met the requested confidence.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Selection {
    /// The cell chosen.
    pub cell: CellStats,
    /// The accuracy asked for.
    pub confidence: f64,
    /// Whether the chosen cell reaches it (if no cell does, the most accurate one is chosen).
    pub met: bool,
}

/// The paper's rule: the least mean time to decision among the cells whose mean accuracy reaches
/// `confidence`; if none does, the most accurate cell (ties: the faster).
pub fn select(cells: &[Vec<CellStats>], confidence: f64) -> Selection {
    let all = cells.iter().flatten();
    let faster = |a: &&CellStats, b: &&CellStats| a.time_s.total_cmp(&b.time_s);
    match all
        .clone()
        .filter(|c| c.accuracy >= confidence)
        .min_by(faster)
    {
        Some(cell) => Selection {
            cell: *cell,
            confidence,
            met: true,
        },
        None => Selection {
            cell: *all
                .min_by(|a, b| {
                    b.accuracy
                        .total_cmp(&a.accuracy)
                        .then(a.time_s.total_cmp(&b.time_s))
                })
                .expect("the grid has cells"),
            confidence,
            met: false,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(prediction: Vec<usize>, ratio: Vec<f64>) -> EvidenceCurve {
        EvidenceCurve { prediction, ratio }
    }

    #[test]
    fn cells_and_selection_follow_the_definitions_works() {
        // Two movements of class 0, one per fold: one becomes confident early and right, one late.
        let scored = vec![
            Scored {
                fold: 0,
                class: 0,
                curve: curve(vec![1, 0, 0, 0], vec![0.2, 0.6, 0.9, 0.95]),
            },
            Scored {
                fold: 1,
                class: 0,
                curve: curve(vec![1, 1, 0, 0], vec![0.1, 0.5, 0.7, 0.8]),
            },
        ];
        let early = cell(&scored, 2, 0.55, 100.0, 100.0);
        // Movement 1 decides at t = 1 (0.6 > 0.55, class 0); movement 2 at t = 2 (0.7, class 0).
        assert_eq!(early.accuracy, 1.0);
        assert!((early.time_s - 0.015).abs() < 1e-12);
        assert!((early.share_of_movement - (1.0 / 4.0 + 2.0 / 4.0) / 2.0).abs() < 1e-12);
        let hasty = cell(&scored, 2, 0.05, 100.0, 100.0);
        assert_eq!(hasty.accuracy, 0.0);
        let never = cell(&scored, 2, 0.99, 100.0, 100.0);
        assert_eq!((never.accuracy, never.undecided), (0.0, 1.0));
        let by_count = cell(&scored, 2, 0.99, 2.0, 100.0);
        assert_eq!(by_count.accuracy, 1.0); // both decided at t = 2, class 0

        let cells = vec![vec![hasty, by_count], vec![early, never]];
        let chosen = select(&cells, 0.9);
        assert!(chosen.met);
        assert_eq!(chosen.cell, early);
        let impossible = select(&[vec![hasty, never]], 0.9);
        assert!(!impossible.met);
    }
}
