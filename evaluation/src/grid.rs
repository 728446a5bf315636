//! The (th_r, th_s) grid: accuracy and time to decision of every pair under cross-validation, and the
//! paper's selection rule.

use reachcast_motion::evidence::{Accumulation, AtEnd, DecisionRule, MAX_LOOKBACK, RuleError};
/// A plateau of no neighbours ([`select`]): each cell by its own accuracy, the paper's selection,
/// as a model's training record reads it.
pub use reachcast_motion::training::CELL_ALONE;

use crate::Subject;
use crate::curves::EvidenceCurve;
use crate::folds::Split;

/// The thresholds tried.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Grid {
    /// What the evidence adds up, and so what th_r means.
    pub accumulation: Accumulation,
    /// Ratio thresholds th_r.
    pub ratios: Vec<f64>,
    /// Sum thresholds th_s, in samples.
    pub sums: Vec<f64>,
    /// What every rule tried does with a movement that ends undecided.
    pub at_end: AtEnd,
}

impl Grid {
    /// The grid of `accumulation`: th_s 5, 10, …, 150 samples, and th_r the paper's 0.05, 0.10, …,
    /// 0.95, 0.99 or, for log posteriors, 20 margins from 1 to 1000 nats (about evenly in log:
    /// with the floor a sample moves the margin by at most 10 nats, so 1000 is beyond 100 samples).
    pub fn of(accumulation: Accumulation) -> Self {
        let ratios = match accumulation {
            Accumulation::Posteriors => {
                let mut ratios: Vec<f64> = (1..=19).map(|i| i as f64 * 0.05).collect();
                ratios.push(0.99);
                ratios
            }
            Accumulation::LogPosteriors => vec![
                1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 70.0, 100.0, 150.0,
                200.0, 300.0, 400.0, 500.0, 700.0, 1000.0,
            ],
        };
        Self {
            accumulation,
            ratios,
            sums: (1..=30).map(|i| i as f64 * 5.0).collect(),
            at_end: AtEnd::Nothing,
        }
    }

    /// The rule of one cell.
    pub fn rule(&self, ratio_threshold: f64, sum_threshold: f64) -> DecisionRule {
        DecisionRule {
            at_end: self.at_end,
            ..DecisionRule::of(self.accumulation, ratio_threshold, sum_threshold)
        }
    }
}

impl Default for Grid {
    /// The paper's: [`Grid::of`] summed posteriors.
    fn default() -> Self {
        Self::of(Accumulation::Posteriors)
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

/// Scores one rule of the grid (its threshold pair) over cross-validated movements.
pub fn cell(scored: &[Scored], folds: usize, rule: &DecisionRule, rate_hz: f64) -> CellStats {
    let mut correct = vec![0usize; folds];
    let mut count = vec![0usize; folds];
    let (mut times, mut shares) = (Vec::with_capacity(scored.len()), 0.0);
    let mut undecided = 0;
    // The grid's rules all count samples, so every curve reads them; the least a movement needs
    // for a decision at its end is the same for all.
    let at_end = rule.at_end.min_samples(rate_hz);
    for s in scored {
        count[s.fold] += 1;
        let decision = s
            .curve
            .decision_or_at_end(rule.ratio_threshold, rule.sum_threshold, at_end);
        let t = match decision {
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
        ratio_threshold: rule.ratio_threshold,
        sum_threshold: rule.sum_threshold,
        accuracy,
        accuracy_std,
        time_s,
        time_std_s,
        share_of_movement: shares / n,
        undecided: undecided as f64 / n,
    }
}

/// Share of scored movements whose accumulated prediction at `percent` % of the movement is right.
pub fn accuracy_at(scored: &[Scored], percent: u32) -> f64 {
    let correct = scored
        .iter()
        .filter(|s| s.curve.prediction_at(f64::from(percent) / 100.0) == s.class)
        .count();
    correct as f64 / scored.len().max(1) as f64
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
                .map(|&s| cell(scored, folds, &grid.rule(r, s), rate_hz))
                .collect()
        })
        .collect()
}

/// The cells no other cell beats on both counts (the accuracy-time Pareto front), fastest first:
/// each is more accurate than every faster one. Of cells with the same accuracy and time, the first
/// in grid order stands for them.
pub fn front(cells: &[Vec<CellStats>]) -> Vec<CellStats> {
    let front = front_by(cells.iter().flatten().map(|c| (c.accuracy, *c)));
    front.into_iter().map(|(_, c)| c).collect()
}

/// The [`front`] of cells each scored by the accuracy beside it.
fn front_by(cells: impl Iterator<Item = (f64, CellStats)>) -> Vec<(f64, CellStats)> {
    let mut all: Vec<(f64, CellStats)> = cells.collect();
    // Fastest first; at equal time the most accurate first, so it is the one kept (a stable sort
    // keeps grid order among equals).
    all.sort_by(|(a, ca), (b, cb)| ca.time_s.total_cmp(&cb.time_s).then(b.total_cmp(a)));
    let mut front: Vec<(f64, CellStats)> = Vec::new();
    for c in all {
        if front.last().is_none_or(|best| c.0 > best.0) {
            front.push(c);
        }
    }
    front
}

/// A plateau's reach in words: "1 grid step", "2 grid steps".
pub fn grid_steps(steps: usize) -> String {
    match steps {
        1 => "1 grid step".into(),
        steps => format!("{steps} grid steps"),
    }
}

/// Every cell with the mean accuracy of the cells within `steps` grid steps of it along both
/// thresholds (`[ratio][sum]`, the neighbourhood cut at the grid's edge), in grid order: what
/// [`select`] reads with a plateau. 0 steps is each cell's own accuracy.
fn plateau(cells: &[Vec<CellStats>], steps: usize) -> impl Iterator<Item = (f64, CellStats)> + '_ {
    // The first index within `steps` of `k` and how many there are from it (to the grid's edge).
    let near = move |k: usize| {
        let first = k.saturating_sub(steps);
        (first, (k - first).saturating_add(steps).saturating_add(1))
    };
    cells.iter().enumerate().flat_map(move |(i, row)| {
        row.iter().enumerate().map(move |(j, cell)| {
            let ((r0, rn), (s0, sn)) = (near(i), near(j));
            let (sum, n) = (cells.iter().skip(r0).take(rn))
                .flat_map(|row| row.iter().skip(s0).take(sn))
                .fold((0.0, 0), |(sum, n), c| (sum + c.accuracy, n + 1));
            // The cell itself is always among them.
            (sum / f64::from(n), *cell)
        })
    })
}

/// Why the selected cell was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Choice {
    /// The fastest cell that reaches the requested confidence (within the budget, if one was set):
    /// the paper's rule.
    Met,
    /// No cell within the budget reaches the confidence: the most accurate one within it.
    MostAccurateInBudget,
    /// No cell reaches the confidence and no budget was set: the most accurate one of all.
    MostAccurate,
    /// No cell decides within the budget: the fastest one.
    Fastest,
}

impl Choice {
    /// What the choice means, for the output of `train` and `evaluate`.
    pub fn describe(self, confidence: f64, max_decision_s: Option<f64>) -> String {
        let (confidence, budget) = (
            100.0 * confidence,
            max_decision_s.map_or(String::new(), |b| format!("{:.0} ms", 1e3 * b)),
        );
        match self {
            Choice::Met if budget.is_empty() => format!("the fastest at ≥ {confidence:.0} %"),
            Choice::Met => format!("the fastest at ≥ {confidence:.0} % within {budget}"),
            Choice::MostAccurateInBudget => format!(
                "no thresholds reach {confidence:.0} % within {budget}: the most accurate within it"
            ),
            Choice::MostAccurate => {
                format!("no thresholds reach {confidence:.0} %: the most accurate of all")
            }
            Choice::Fastest => format!("no thresholds decide within {budget}: the fastest"),
        }
    }
}

/// The selected pair and why.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Selection {
    /// The cell chosen, with its own figures.
    pub cell: CellStats,
    /// The accuracy asked for.
    pub confidence: f64,
    /// The mean time to decision allowed, s, if any.
    pub max_decision_s: Option<f64>,
    /// The grid steps, along both thresholds, whose cells' mean accuracy the choice was made on
    /// (0: each cell's own, the paper's).
    pub plateau: usize,
    /// That mean around the chosen cell: what was held to the confidence.
    pub plateau_accuracy: f64,
    /// Why this cell.
    pub choice: Choice,
}

impl Selection {
    /// Whether the chosen cell reaches the requested confidence: its own accuracy or, on a
    /// plateau, the mean accuracy around it ([`plateau_accuracy`](Self::plateau_accuracy)).
    pub fn met(&self) -> bool {
        self.choice == Choice::Met
    }

    /// What was chosen and why, in words.
    pub fn describe(&self) -> String {
        let why = self.choice.describe(self.confidence, self.max_decision_s);
        match self.plateau {
            CELL_ALONE => why,
            steps => format!(
                "{why}, each cell by the mean accuracy of those within {} of it ({:.1} % here)",
                grid_steps(steps),
                100.0 * self.plateau_accuracy
            ),
        }
    }
}

/// The mean over `[0, horizon_s]` of the best accuracy reached by then, on the front of `cells`
/// with each cell's accuracy read on a plateau of `plateau_steps` ([`select`]; 0 before its
/// fastest cell): how high the front runs over the time a rule may take.
pub fn front_area(cells: &[Vec<CellStats>], horizon_s: f64, plateau_steps: usize) -> f64 {
    let front = front_by(plateau(cells, plateau_steps));
    let area: f64 = front
        .iter()
        .enumerate()
        .take_while(|(_, (_, c))| c.time_s < horizon_s)
        .map(|(i, (accuracy, c))| {
            let until = front
                .get(i + 1)
                .map_or(horizon_s, |(_, n)| n.time_s.min(horizon_s));
            accuracy * (until - c.time_s)
        })
        .sum();
    area / horizon_s
}

/// What [`best_of`] ranked grids by.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ranking {
    /// Some selections reach the confidence: the fastest of them.
    Met,
    /// None does: [`front_area`] up to this time, s.
    FrontUpTo(f64),
}

impl Ranking {
    /// The basis of the ranking, for the output of `train` and `evaluate`.
    pub fn describe(self) -> String {
        match self {
            Ranking::Met => "the fastest rule at the confidence".into(),
            Ranking::FrontUpTo(horizon_s) => format!(
                "no rule reaches the confidence: the front that runs highest up to {:.0} ms",
                1e3 * horizon_s
            ),
        }
    }
}

/// Which of several grids for the same confidence and budget, each with its selection, ranks first,
/// and by what; what choosing among reducers goes by. Of those whose selection reaches the
/// confidence, the fastest (ties: the more accurate), as the paper's rule picks among cells. When
/// none does, the one whose front runs highest up to the budget, or without one up to the slowest
/// selection ([`front_area`], on each selection's plateau): the most accurate selections alone
/// would prefer a slow grid to one nearly as accurate in a third of the time. Ties keep the
/// earlier; `None` when `candidates` is empty.
pub fn best_of(candidates: &[(&[Vec<CellStats>], Selection)]) -> Option<(usize, Ranking)> {
    let met = candidates
        .iter()
        .enumerate()
        .filter(|(_, (_, s))| s.met())
        .min_by(|(_, (_, a)), (_, (_, b))| {
            a.cell
                .time_s
                .total_cmp(&b.cell.time_s)
                .then(b.plateau_accuracy.total_cmp(&a.plateau_accuracy))
        });
    if let Some((i, _)) = met {
        return Some((i, Ranking::Met));
    }
    let horizon_s = candidates
        .iter()
        .map(|(_, s)| s.max_decision_s.unwrap_or(s.cell.time_s))
        .fold(0.0, f64::max);
    let ranking = Ranking::FrontUpTo(horizon_s);
    if horizon_s <= 0.0 {
        return (!candidates.is_empty()).then_some((0, ranking));
    }
    let areas: Vec<f64> = candidates
        .iter()
        .map(|(cells, s)| front_area(cells, horizon_s, s.plateau))
        .collect();
    (0..areas.len())
        .reduce(|best, k| if areas[k] > areas[best] { k } else { best })
        .map(|best| (best, ranking))
}

/// The paper's rule with a budget: among the cells whose mean time to decision is within
/// `max_decision_s` (all cells without a budget), the fastest whose mean accuracy reaches
/// `confidence`; if none does, the most accurate of them (ties: the faster); if no cell is within
/// the budget, the fastest of all. The cell chosen is always on the front of the accuracies read,
/// so the choice never falls into a corner that another cell beats on accuracy and time. `cells`
/// must not be empty, as the grid of a checked [`RuleParams`] is not.
///
/// With `plateau_steps` of one or more, a cell's accuracy is read as the mean of the
/// cells within that many steps of it along both thresholds. Over a few dozen movements one
/// movement moves a cell by a point or two, so the best cell of a grid is partly the best luck
/// of its folds; its neighbours share its thresholds nearly, not its luck, and a cell on a
/// plateau carries over to new movements where a lone peak need not.
pub fn select(
    cells: &[Vec<CellStats>],
    confidence: f64,
    max_decision_s: Option<f64>,
    plateau_steps: usize,
) -> Selection {
    let front = front_by(plateau(cells, plateau_steps));
    let within: Vec<&(f64, CellStats)> = front
        .iter()
        .filter(|(_, c)| max_decision_s.is_none_or(|b| c.time_s <= b))
        .collect();
    let ((plateau_accuracy, cell), choice) =
        match (within.iter().find(|(a, _)| *a >= confidence), within.last()) {
            (Some(met), _) => (**met, Choice::Met),
            (None, Some(best)) if max_decision_s.is_some() => {
                (**best, Choice::MostAccurateInBudget)
            }
            (None, Some(best)) => (**best, Choice::MostAccurate),
            (None, None) => (front[0], Choice::Fastest),
        };
    Selection {
        cell,
        confidence,
        max_decision_s,
        plateau: plateau_steps,
        plateau_accuracy,
        choice,
    }
}

/// Where a movement's live evidence starts: how long before the live onset
/// ([`DecisionRule::lookback`], at most [`MAX_LOOKBACK`] samples). Offline the evidence starts at
/// the segmented onset whatever the lookback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lookback {
    /// This long, s (0: at the onset, the paper's); longer than [`MAX_LOOKBACK`] samples is cut
    /// to that.
    Given(f64),
    /// The chosen intention detector's mean delay behind the segmented onsets, on held-out
    /// recordings. The thresholds are chosen on evidence from the segmented onset; live, the
    /// rule then counts its samples from about where they were chosen to start.
    OnsetDelay,
}

impl Lookback {
    /// The paper's: the evidence starts at the live onset.
    pub const AT_ONSET: Self = Lookback::Given(0.0);

    /// The lookback in samples at `rate_hz`, given the detector's mean onset delay (ms; `None`:
    /// it saw no onset): rounded, at least 0 and at most [`MAX_LOOKBACK`].
    pub fn samples(self, onset_delay_ms: Option<f64>, rate_hz: f64) -> usize {
        let s = match self {
            Lookback::Given(s) => s,
            Lookback::OnsetDelay => onset_delay_ms.unwrap_or(0.0) / 1e3,
        };
        ((s * rate_hz).round().max(0.0) as usize).min(MAX_LOOKBACK)
    }
}

/// How the stopping rule's thresholds are chosen: the cross-validated accuracy they must reach, the
/// time they may take, the pairs tried, and the fold split they are scored on. Unchecked; see
/// [`RuleParams::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct RuleParams {
    /// The accuracy the selected pair must reach, in (0, 1].
    pub confidence: f64,
    /// The mean time from onset to decision the selected pair may take, s; `None`: no limit.
    pub max_decision_s: Option<f64>,
    /// The pairs tried.
    pub grid: Grid,
    /// Cross-validation folds, at least 2.
    pub folds: usize,
    /// Seed of the fold split.
    pub seed: u64,
    /// How movements are dealt into folds; `None`: as suits the recordings
    /// ([`Split::for_subject`]).
    pub split: Option<Split>,
    /// Where the live evidence starts.
    pub lookback: Lookback,
    /// The grid steps around a cell whose mean accuracy it is selected by ([`select`]).
    pub plateau: usize,
}

impl Default for RuleParams {
    /// The paper's procedure: 95 % confidence, no time limit, the default grid, 5 folds, the split
    /// that suits the recordings, the evidence from the live onset, each cell by its own accuracy.
    fn default() -> Self {
        Self {
            confidence: 0.95,
            max_decision_s: None,
            grid: Grid::default(),
            folds: 5,
            seed: 0,
            split: None,
            lookback: Lookback::AT_ONSET,
            plateau: CELL_ALONE,
        }
    }
}

/// Why [`RuleParams`] were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RuleParamsError {
    /// An accuracy no selection can be held to.
    #[error("confidence {0} must be in (0, 1]")]
    Confidence(f64),
    /// A time budget no decision can keep.
    #[error("the decision time budget must be a positive number of milliseconds, not {} ms", 1e3 * .0)]
    Budget(f64),
    /// No threshold pair to try.
    #[error("the threshold grid is empty; give at least one th_r and one th_s")]
    EmptyGrid,
    /// A threshold that no model may carry.
    #[error("threshold grid: {0}")]
    Threshold(#[from] RuleError),
    /// Fewer than two folds leave nothing to train or nothing to test on.
    #[error("cross-validation needs at least 2 folds, not {0}")]
    Folds(usize),
    /// A lookback that is not a time before the onset.
    #[error("the lookback must be 0 or more milliseconds, not {} ms", 1e3 * .0)]
    Lookback(f64),
}

impl RuleParams {
    /// Checks the confidence, the budget, that the grid holds pairs a model may carry, and the fold count.
    pub fn check(&self) -> Result<RuleValidParams, RuleParamsError> {
        if !(self.confidence > 0.0 && self.confidence <= 1.0) {
            return Err(RuleParamsError::Confidence(self.confidence));
        }
        if let Some(b) = self.max_decision_s.filter(|b| !(b.is_finite() && *b > 0.0)) {
            return Err(RuleParamsError::Budget(b));
        }
        let (Some(&ratio), Some(&sum)) = (self.grid.ratios.first(), self.grid.sums.first()) else {
            return Err(RuleParamsError::EmptyGrid);
        };
        for &r in &self.grid.ratios {
            self.grid.rule(r, sum).validate()?;
        }
        for &s in &self.grid.sums {
            self.grid.rule(ratio, s).validate()?;
        }
        if self.folds < 2 {
            return Err(RuleParamsError::Folds(self.folds));
        }
        if let Lookback::Given(s) = self.lookback
            && !(s.is_finite() && s >= 0.0)
        {
            return Err(RuleParamsError::Lookback(s));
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

    /// The split asked for, or else the one that suits `subject`.
    pub fn split_for(&self, subject: &Subject) -> Split {
        self.0.split.unwrap_or_else(|| Split::for_subject(subject))
    }

    /// What the evidence adds up.
    pub fn accumulation(&self) -> Accumulation {
        self.0.grid.accumulation
    }

    /// The confidence asked for.
    pub fn confidence(&self) -> f64 {
        self.0.confidence
    }

    /// The time budget, s, if any.
    pub fn max_decision_s(&self) -> Option<f64> {
        self.0.max_decision_s
    }

    /// Where the live evidence starts.
    pub fn lookback(&self) -> Lookback {
        self.0.lookback
    }

    /// Scores every pair of the grid on movements cross-validated over [`folds`](Self::folds)
    /// folds at `rate_hz`, and selects by the paper's rule within the budget on the plateau
    /// ([`select`]).
    pub fn fit(&self, scored: &[Scored], rate_hz: f64) -> RuleSelection {
        let cells = evaluate(&self.0.grid, scored, self.0.folds, rate_hz);
        let (confidence, budget) = (self.0.confidence, self.0.max_decision_s);
        let selection = select(&cells, confidence, budget, self.0.plateau);
        RuleSelection {
            rule: (self.0.grid).rule(selection.cell.ratio_threshold, selection.cell.sum_threshold),
            cells,
            selection,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lookback_is_the_given_time_or_the_onset_delay_in_samples_within_what_the_stage_holds() {
        assert_eq!(Lookback::Given(0.0).samples(Some(144.0), 100.0), 0);
        assert_eq!(Lookback::Given(0.144).samples(None, 100.0), 14);
        assert_eq!(Lookback::Given(0.144).samples(None, 50.0), 7);
        assert_eq!(Lookback::OnsetDelay.samples(Some(144.0), 100.0), 14);
        assert_eq!(Lookback::OnsetDelay.samples(Some(156.0), 100.0), 16);
        // No onset seen, or seen before the segmentation's: from the onset.
        assert_eq!(Lookback::OnsetDelay.samples(None, 100.0), 0);
        assert_eq!(Lookback::OnsetDelay.samples(Some(-30.0), 100.0), 0);
        // The paper's order-4 filter on the simulator, 467 ms: within 0.64 s at 100 Hz, not at 200.
        assert_eq!(Lookback::OnsetDelay.samples(Some(467.0), 100.0), 47);
        assert_eq!(
            Lookback::OnsetDelay.samples(Some(467.0), 200.0),
            MAX_LOOKBACK
        );
    }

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
        let early = cell(&scored, 2, &DecisionRule::new(0.55, 100.0), 100.0);
        // Movement 1 decides at t = 1 (0.6 > 0.55, class 0); movement 2 at t = 2 (0.7, class 0).
        assert_eq!(early.accuracy, 1.0);
        assert!((early.time_s - 0.015).abs() < 1e-12);
        assert!((early.share_of_movement - (1.0 / 4.0 + 2.0 / 4.0) / 2.0).abs() < 1e-12);
        let hasty = cell(&scored, 2, &DecisionRule::new(0.05, 100.0), 100.0);
        assert_eq!(hasty.accuracy, 0.0);
        let never = cell(&scored, 2, &DecisionRule::new(0.99, 100.0), 100.0);
        assert_eq!((never.accuracy, never.undecided), (0.0, 1.0));
        // Decided at their ends instead, both on class 0 at their last sample (t = 3): each is 4
        // samples long, and a tenth of a second is 4 samples at 40 Hz (10 at 100 Hz).
        let at_end = DecisionRule {
            at_end: AtEnd::LeadingClass,
            ..DecisionRule::new(0.99, 100.0)
        };
        let ended = cell(&scored, 2, &at_end, 40.0);
        assert_eq!((ended.accuracy, ended.undecided), (1.0, 0.0));
        assert!((ended.time_s - 3.0 / 40.0).abs() < 1e-12);
        assert!((ended.share_of_movement - 3.0 / 4.0).abs() < 1e-12);
        let too_short = cell(&scored, 2, &at_end, 100.0);
        assert_eq!((too_short.accuracy, too_short.undecided), (0.0, 1.0));
        let by_count = cell(&scored, 2, &DecisionRule::new(0.99, 2.0), 100.0);
        assert_eq!(by_count.accuracy, 1.0); // both decided at t = 2, class 0

        let cells = vec![vec![hasty, by_count], vec![early, never]];
        let chosen = select(&cells, 0.9, None, CELL_ALONE);
        assert!(chosen.met());
        assert_eq!(chosen.cell, early);
        let impossible = select(&[vec![hasty, never]], 0.9, None, CELL_ALONE);
        assert!(!impossible.met());
    }

    /// A cell with only what the front and the selection read.
    fn at(accuracy: f64, time_ms: f64) -> CellStats {
        CellStats {
            ratio_threshold: accuracy,
            sum_threshold: time_ms,
            accuracy,
            accuracy_std: 0.0,
            time_s: time_ms / 1e3,
            time_std_s: 0.0,
            share_of_movement: 0.0,
            undecided: 0.0,
        }
    }

    #[test]
    fn the_front_keeps_the_cells_no_other_beats_on_accuracy_and_time() {
        let cells = vec![
            vec![at(0.5, 100.0), at(0.7, 200.0), at(0.6, 250.0)],
            vec![at(0.5, 150.0), at(0.9, 400.0), at(0.9, 500.0)],
            vec![at(0.8, 200.0), at(0.4, 50.0), at(0.95, 900.0)],
        ];
        let sut: Vec<(f64, f64)> = front(&cells)
            .iter()
            .map(|c| (c.accuracy, 1e3 * c.time_s))
            .collect();
        assert_eq!(
            sut,
            [
                (0.4, 50.0),
                (0.5, 100.0),
                (0.8, 200.0),
                (0.9, 400.0),
                (0.95, 900.0)
            ]
        );
    }

    #[test]
    fn a_budget_takes_the_most_accurate_cell_within_it_and_says_so() {
        let cells = vec![vec![
            at(0.6, 100.0),
            at(0.8, 240.0),
            at(0.93, 300.0),
            at(0.96, 460.0),
        ]];
        // The paper's rule: the fastest at 95 %, whatever it takes.
        let paper = select(&cells, 0.95, None, CELL_ALONE);
        assert_eq!((paper.cell, paper.choice), (at(0.96, 460.0), Choice::Met));
        // Within 250 ms nothing reaches 95 %: the most accurate within it, not the corner.
        let budget = select(&cells, 0.95, Some(0.25), CELL_ALONE);
        assert_eq!(
            (budget.cell, budget.choice),
            (at(0.8, 240.0), Choice::MostAccurateInBudget)
        );
        assert!(!budget.met());
        assert!(
            budget.describe().contains("within 250 ms"),
            "{}",
            budget.describe()
        );
        // Met within the budget: the fastest that meets it.
        let met = select(&cells, 0.75, Some(0.25), CELL_ALONE);
        assert_eq!((met.cell, met.choice), (at(0.8, 240.0), Choice::Met));
        // Without a budget and out of reach: the most accurate of all.
        let out_of_reach = select(&cells, 0.99, None, CELL_ALONE);
        assert_eq!(
            (out_of_reach.cell, out_of_reach.choice),
            (at(0.96, 460.0), Choice::MostAccurate)
        );
        // A budget below every cell: the fastest, said so.
        let tight = select(&cells, 0.95, Some(0.05), CELL_ALONE);
        assert_eq!(
            (tight.cell, tight.choice),
            (at(0.6, 100.0), Choice::Fastest)
        );
        assert!(
            tight.describe().contains("decide within 50 ms"),
            "{}",
            tight.describe()
        );
    }

    #[test]
    fn on_a_plateau_a_lone_peak_loses_to_cells_whose_neighbours_hold_up() {
        // `[ratio][sum]`: the time grows along th_s (100, 200, 300 ms, a millisecond a row); a
        // fast peak of 92 % among 70 % and 88-89 %, and a slower column of 90-91 %.
        let accuracy = [[0.70, 0.88, 0.90], [0.92, 0.89, 0.91], [0.70, 0.88, 0.90]];
        let cells: Vec<Vec<CellStats>> = (0..3)
            .map(|r| {
                (0..3)
                    .map(|s| at(accuracy[r][s], 100.0 * (s + 1) as f64 + r as f64))
                    .collect()
            })
            .collect();
        let alone = select(&cells, 0.89, None, CELL_ALONE);
        assert_eq!((alone.cell, alone.choice), (cells[1][0], Choice::Met));
        assert_eq!(alone.plateau_accuracy, 0.92);
        // Within one step the peak's neighbourhood averages 82.8 %; the slow column's first
        // row (0.88, 0.90, 0.89, 0.91) 89.5 %, the fastest mean at 89 %.
        let plateau = select(&cells, 0.89, None, 1);
        assert_eq!((plateau.cell, plateau.choice), (cells[0][2], Choice::Met));
        assert!((plateau.plateau_accuracy - 0.895).abs() < 1e-12);
        assert_eq!(plateau.cell.accuracy, 0.90, "the cell's own figures");
        assert!(
            plateau
                .describe()
                .ends_with("within 1 grid step of it (89.5 % here)"),
            "{}",
            plateau.describe()
        );
        // Wider than the grid: every cell reads as the grid's mean, and the fastest stands for
        // them.
        let everywhere = select(&cells, 0.89, None, usize::MAX);
        assert_eq!(
            (everywhere.cell, everywhere.choice),
            (cells[0][0], Choice::MostAccurate)
        );
        assert!((everywhere.plateau_accuracy - 7.68 / 9.0).abs() < 1e-12);
    }

    #[test]
    fn the_front_area_is_the_mean_best_accuracy_up_to_the_horizon() {
        let cells = vec![vec![at(0.5, 100.0), at(0.8, 300.0), at(0.4, 350.0)]];
        // 0 until 100 ms, 0.5 until 300 ms, 0.8 until 400 ms.
        let area = |horizon_s| front_area(&cells, horizon_s, CELL_ALONE);
        assert!((area(0.4) - (0.5 * 0.2 + 0.8 * 0.1) / 0.4).abs() < 1e-12);
        assert!((area(0.2) - 0.5 * 0.1 / 0.2).abs() < 1e-12);
        assert_eq!(area(0.05), 0.0);
        // On a plateau of one step the cells read 0.65, 0.567 and 0.6: the first holds the front.
        let plateau = front_area(&cells, 0.4, 1);
        assert!((plateau - 0.65 * 0.3 / 0.4).abs() < 1e-12, "{plateau}");
    }

    #[test]
    fn the_best_grid_meets_the_confidence_soonest_else_runs_highest() {
        let candidate = |cells: Vec<CellStats>, budget| {
            let cells = vec![cells];
            let selection = select(&cells, 0.9, budget, CELL_ALONE);
            (cells, selection)
        };
        let rank = |grids: &[(Vec<Vec<CellStats>>, Selection)]| {
            let borrowed: Vec<(&[Vec<CellStats>], Selection)> =
                grids.iter().map(|(c, s)| (c.as_slice(), *s)).collect();
            best_of(&borrowed).map(|(i, _)| i)
        };
        let slow_met = candidate(vec![at(0.99, 300.0)], None);
        let fast_met = candidate(vec![at(0.5, 50.0), at(0.92, 200.0)], None);
        let unmet = candidate(vec![at(0.85, 100.0)], None);
        assert_eq!(rank(&[unmet.clone(), slow_met.clone(), fast_met]), Some(2));
        assert_eq!(
            best_of(&[
                (unmet.0.as_slice(), unmet.1),
                (slow_met.0.as_slice(), slow_met.1)
            ]),
            Some((1, Ranking::Met))
        );
        // Neither meets 90 %: 71 % from 130 ms runs higher up to 340 ms than 76 % from 340 ms,
        // although the latter is the more accurate selection.
        let early = candidate(vec![at(0.71, 130.0)], None);
        let late = candidate(vec![at(0.5, 200.0), at(0.76, 340.0)], None);
        assert_eq!(
            best_of(&[(late.0.as_slice(), late.1), (early.0.as_slice(), early.1)]),
            Some((1, Ranking::FrontUpTo(0.34)))
        );
        // Up to a budget of 250 ms, a grid with nothing within it runs lowest.
        let within = candidate(vec![at(0.6, 240.0)], Some(0.25));
        let beyond = candidate(vec![at(0.85, 400.0)], Some(0.25));
        assert_eq!(beyond.1.choice, Choice::Fastest);
        assert_eq!(rank(&[beyond, within]), Some(1));
        // Equal fronts: the first.
        assert_eq!(rank(&[early.clone(), early]), Some(0));
        assert_eq!(rank(&[]), None);
    }

    #[test]
    fn a_budget_that_is_not_a_positive_time_is_refused() {
        for b in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            let params = RuleParams {
                max_decision_s: Some(b),
                ..RuleParams::default()
            };
            assert!(
                matches!(params.check(), Err(RuleParamsError::Budget(x)) if x.to_bits() == b.to_bits()),
                "{b}"
            );
        }
        let err = RuleParams {
            max_decision_s: Some(-0.25),
            ..RuleParams::default()
        }
        .check()
        .unwrap_err();
        assert!(err.to_string().contains("not -250 ms"), "{err}");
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
                ..Grid::default()
            },
            ..RuleParams::default()
        };
        assert_eq!(
            ratio.check(),
            Err(RuleParamsError::Threshold(RuleError::RatioThreshold(1.2)))
        );
        // A margin in nats may pass 1, not 0.
        let mut margin = ratio.clone();
        margin.grid.accumulation = Accumulation::LogPosteriors;
        assert!(margin.check().is_ok());
        margin.grid.ratios.push(-1.0);
        assert_eq!(
            margin.check(),
            Err(RuleParamsError::Threshold(RuleError::MarginThreshold(-1.0)))
        );
        let sum = RuleParams {
            grid: Grid {
                ratios: vec![0.5],
                sums: vec![10.0, 0.0],
                ..Grid::default()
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
                ..Grid::default()
            },
            folds: 2,
            ..RuleParams::default()
        };
        let mut margins = params.clone();
        margins.grid.accumulation = Accumulation::LogPosteriors;
        let fitted = margins.check().unwrap().fit(&scored, 100.0);
        assert_eq!(
            fitted.rule,
            DecisionRule::of(Accumulation::LogPosteriors, 0.5, 50.0)
        );
        let fitted = params.check().unwrap().fit(&scored, 100.0);
        assert_eq!(fitted.rule, DecisionRule::new(0.5, 50.0));
        assert!(fitted.selection.met());
        assert_eq!(fitted.cells.len(), 2);
        assert_eq!(fitted.cells[0][0], fitted.selection.cell);
        assert!((fitted.selection.cell.time_s - 0.01).abs() < 1e-12);
    }
}
