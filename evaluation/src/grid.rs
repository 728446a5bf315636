//! The (th_r, th_s) grid: accuracy and time to decision of every pair under cross-validation, and the
//! paper's selection rule.

use reachcast_motion::evidence::{DecisionRule, RuleError};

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
/// `confidence`; if none does, the most accurate cell (ties: the faster). `cells` must not be empty,
/// as the grid of a checked [`RuleParams`] is not.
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

/// How the stopping rule's thresholds are chosen: the cross-validated accuracy they must reach, the
/// pairs tried, and the stratified fold split they are scored on. Unchecked; see
/// [`RuleParams::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct RuleParams {
    /// The accuracy the selected pair must reach, in (0, 1].
    pub confidence: f64,
    /// The pairs tried.
    pub grid: Grid,
    /// Cross-validation folds, at least 2.
    pub folds: usize,
    /// Seed of the fold split.
    pub seed: u64,
}

impl Default for RuleParams {
    /// The paper's procedure: 95 % confidence, the default grid, 5 folds.
    fn default() -> Self {
        Self {
            confidence: 0.95,
            grid: Grid::default(),
            folds: 5,
            seed: 0,
        }
    }
}

/// Why [`RuleParams`] were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RuleParamsError {
    /// An accuracy no selection can be held to.
    #[error("confidence {0} must be in (0, 1]")]
    Confidence(f64),
    /// No threshold pair to try.
    #[error("the threshold grid is empty; give at least one th_r and one th_s")]
    EmptyGrid,
    /// A threshold that no model may carry.
    #[error("threshold grid: {0}")]
    Threshold(#[from] RuleError),
    /// Fewer than two folds leave nothing to train or nothing to test on.
    #[error("cross-validation needs at least 2 folds, not {0}")]
    Folds(usize),
}

impl RuleParams {
    /// Checks the confidence, that the grid holds pairs a model may carry, and the fold count.
    pub fn check(&self) -> Result<RuleValidParams, RuleParamsError> {
        if !(self.confidence > 0.0 && self.confidence <= 1.0) {
            return Err(RuleParamsError::Confidence(self.confidence));
        }
        let (Some(&ratio), Some(&sum)) = (self.grid.ratios.first(), self.grid.sums.first()) else {
            return Err(RuleParamsError::EmptyGrid);
        };
        for &r in &self.grid.ratios {
            DecisionRule::new(r, sum).validate()?;
        }
        for &s in &self.grid.sums {
            DecisionRule::new(ratio, s).validate()?;
        }
        if self.folds < 2 {
            return Err(RuleParamsError::Folds(self.folds));
        }
        Ok(RuleValidParams(self.clone()))
    }
}

/// Checked [`RuleParams`].
#[derive(Debug, Clone, PartialEq)]
pub struct RuleValidParams(RuleParams);

/// The thresholds chosen, with the grid they were chosen from.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleSelection {
    /// Rule T with the selected pair.
    pub rule: DecisionRule,
    /// The cross-validated grid, `[ratio][sum]`.
    pub cells: Vec<Vec<CellStats>>,
    /// The selected cell and whether it met the confidence.
    pub selection: Selection,
}

impl RuleValidParams {
    /// Cross-validation folds.
    pub fn folds(&self) -> usize {
        self.0.folds
    }

    /// Seed of the fold split.
    pub fn seed(&self) -> u64 {
        self.0.seed
    }

    /// Scores every pair of the grid on movements cross-validated over [`folds`](Self::folds)
    /// folds at `rate_hz`, and selects by the paper's rule ([`select`]).
    pub fn fit(&self, scored: &[Scored], rate_hz: f64) -> RuleSelection {
        let cells = evaluate(&self.0.grid, scored, self.0.folds, rate_hz);
        let selection = select(&cells, self.0.confidence);
        RuleSelection {
            rule: DecisionRule::new(selection.cell.ratio_threshold, selection.cell.sum_threshold),
            cells,
            selection,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(prediction: Vec<usize>, ratio: Vec<f64>) -> EvidenceCurve {
        EvidenceCurve { prediction, ratio }
    }

    #[test]
    fn cells_and_selection_follow_the_definitions() {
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

    #[test]
    fn a_confidence_outside_0_1_is_refused() {
        for confidence in [0.0, 1.01, f64::NAN] {
            let params = RuleParams {
                confidence,
                ..RuleParams::default()
            };
            assert!(
                matches!(params.check(), Err(RuleParamsError::Confidence(c)) if c.to_bits() == confidence.to_bits()),
                "{confidence}"
            );
        }
        let certain = RuleParams {
            confidence: 1.0,
            ..RuleParams::default()
        };
        assert!(certain.check().is_ok());
    }

    #[test]
    fn an_empty_grid_is_refused() {
        for grid in [
            Grid {
                ratios: Vec::new(),
                ..Grid::default()
            },
            Grid {
                sums: Vec::new(),
                ..Grid::default()
            },
        ] {
            let params = RuleParams {
                grid,
                ..RuleParams::default()
            };
            assert_eq!(params.check(), Err(RuleParamsError::EmptyGrid));
        }
    }

    #[test]
    fn a_grid_threshold_no_model_may_carry_is_refused() {
        let ratio = RuleParams {
            grid: Grid {
                ratios: vec![0.5, 1.2],
                sums: vec![10.0],
            },
            ..RuleParams::default()
        };
        assert_eq!(
            ratio.check(),
            Err(RuleParamsError::Threshold(RuleError::RatioThreshold(1.2)))
        );
        let sum = RuleParams {
            grid: Grid {
                ratios: vec![0.5],
                sums: vec![10.0, 0.0],
            },
            ..RuleParams::default()
        };
        assert_eq!(
            sum.check(),
            Err(RuleParamsError::Threshold(RuleError::SumThreshold(0.0)))
        );
    }

    #[test]
    fn fewer_than_two_folds_are_refused() {
        for folds in [0, 1] {
            let params = RuleParams {
                folds,
                ..RuleParams::default()
            };
            assert_eq!(params.check(), Err(RuleParamsError::Folds(folds)));
        }
    }

    #[test]
    fn the_fitted_rule_carries_the_selected_pair() {
        // One movement per fold, both decided right at t = 1 by th_r = 0.5 and never by 0.9.
        let scored: Vec<Scored> = (0..2)
            .map(|fold| Scored {
                fold,
                class: 0,
                curve: curve(vec![0, 0, 0], vec![0.3, 0.6, 0.7]),
            })
            .collect();
        let params = RuleParams {
            confidence: 0.9,
            grid: Grid {
                ratios: vec![0.5, 0.9],
                sums: vec![50.0],
            },
            folds: 2,
            seed: 0,
        };
        let fitted = params.check().unwrap().fit(&scored, 100.0);
        assert_eq!(fitted.rule, DecisionRule::new(0.5, 50.0));
        assert!(fitted.selection.met);
        assert_eq!(fitted.cells.len(), 2);
        assert_eq!(fitted.cells[0][0], fitted.selection.cell);
        assert!((fitted.selection.cell.time_s - 0.01).abs() < 1e-12);
    }
}
