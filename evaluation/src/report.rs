//! The paper's offline figures and tables, computed: accuracy along the movement for every reducer,
//! the threshold grid, the per-subject selections and the comparison at several confidences.

use std::time::Instant;

use rayon::prelude::*;
use reachcast_latency::{Latency, Summary};
use reachcast_motion::gmm::DirectionParams;
use reachcast_motion::online::{OnlineChain, Stamp};
use reachcast_motion::reduce::{ReducerKind, ReducerParams};

use crate::grid::{CellStats, Grid, Scored, Selection, evaluate, mean_std, select};
use crate::train::{TrainOptions, cross_validate, train};
use crate::{EvalError, Subject};

/// Percentages of the movement at which accuracy is read for the curves.
pub const CURVE_PERCENTS: [u32; 10] = [10, 20, 30, 40, 50, 60, 70, 80, 90, 100];

/// Percentages of the movement of the comparison table's "correct classifications".
pub const TABLE_PERCENTS: [u32; 3] = [20, 40, 60];

/// One reducer's accuracy along the movement.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AccuracyCurve {
    /// The reducer.
    pub reducer: ReducerKind,
    /// Mean across subjects at each of [`CURVE_PERCENTS`].
    pub mean: Vec<f64>,
    /// Standard deviation across subjects.
    pub std: Vec<f64>,
    /// Per subject, at each percentage.
    pub per_subject: Vec<Vec<f64>>,
}

/// One subject's selected thresholds at each requested confidence.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SubjectSelections {
    /// The subject.
    pub subject: String,
    /// One selection per confidence, in the class set's order.
    pub selections: Vec<Selection>,
}

/// The comparison table's row for one requested confidence (means across subjects).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ComparisonRow {
    /// Requested confidence.
    pub confidence: f64,
    /// Accuracy of the selected thresholds, mean and std across subjects.
    pub accuracy: (f64, f64),
    /// Time to decision, s, mean and std across subjects.
    pub time_s: (f64, f64),
    /// Share of the movement at the decision, mean across subjects.
    pub share_of_movement: f64,
    /// Subjects whose grid reached the confidence.
    pub subjects_met: usize,
}

/// Everything for one class set.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClassSetReport {
    /// E.g. "4 classes".
    pub name: String,
    /// Class names.
    pub classes: Vec<String>,
    /// Subjects, in order.
    pub subjects: Vec<String>,
    /// Accuracy along the movement, per reducer.
    pub curves: Vec<AccuracyCurve>,
    /// The thresholds tried.
    pub grid: Grid,
    /// The FDA grid of the first subject, `[ratio][sum]`.
    pub first_subject_grid: Vec<Vec<CellStats>>,
    /// The requested confidences.
    pub confidences: Vec<f64>,
    /// Per subject, FDA.
    pub selections: Vec<SubjectSelections>,
    /// Per confidence, FDA.
    pub comparison: Vec<ComparisonRow>,
    /// Correct classifications with FDA at [`TABLE_PERCENTS`] of the movement, mean across subjects.
    pub correct_at: Vec<f64>,
    /// Time of one predictor + decision step with the first subject's FDA model, over its sessions.
    pub step_time: StepTime,
}

/// Percentiles of one online step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StepTime {
    /// Steps timed.
    pub steps: u64,
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
}

impl From<Summary> for StepTime {
    fn from(s: Summary) -> Self {
        Self {
            steps: s.count,
            p50_us: s.p50.as_secs_f64() * 1e6,
            p99_us: s.p99.as_secs_f64() * 1e6,
        }
    }
}

/// Share of scored movements whose accumulated prediction at `percent` % is right.
fn accuracy_at(scored: &[Scored], percent: u32) -> f64 {
    let correct = scored
        .iter()
        .filter(|s| s.curve.prediction_at(f64::from(percent) / 100.0) == s.class)
        .count();
    correct as f64 / scored.len().max(1) as f64
}

/// Evaluates one class set. `on_fold` is called after every cross-validation fold of any subject
/// and reducer (5 reducers × subjects × folds in all).
pub fn class_set(
    name: String,
    subjects: &[Subject],
    confidences: &[f64],
    folds: usize,
    direction: DirectionParams,
    on_fold: &(dyn Fn() + Sync),
) -> Result<ClassSetReport, EvalError> {
    let first = subjects
        .first()
        .ok_or_else(|| EvalError::Data("no subject".into()))?;
    let grid = Grid::default();
    let options = |kind| TrainOptions {
        folds,
        direction,
        ..TrainOptions::new(ReducerParams::new(kind))
    };
    let jobs: Vec<(ReducerKind, usize)> = ReducerKind::ALL
        .iter()
        .flat_map(|&k| (0..subjects.len()).map(move |s| (k, s)))
        .collect();
    let scored: Vec<Vec<Scored>> = jobs
        .par_iter()
        .map(|&(kind, s)| cross_validate(&subjects[s], &options(kind), on_fold))
        .collect::<Result<_, _>>()?;
    let scored_of = |kind: ReducerKind, s: usize| {
        let k = ReducerKind::ALL
            .iter()
            .position(|&r| r == kind)
            .expect("listed");
        &scored[k * subjects.len() + s]
    };

    let curves = ReducerKind::ALL
        .iter()
        .map(|&kind| {
            let per_subject: Vec<Vec<f64>> = (0..subjects.len())
                .map(|s| {
                    CURVE_PERCENTS
                        .iter()
                        .map(|&p| accuracy_at(scored_of(kind, s), p))
                        .collect()
                })
                .collect();
            let (mean, std) = (0..CURVE_PERCENTS.len())
                .map(|i| mean_std(&per_subject.iter().map(|v| v[i]).collect::<Vec<_>>()))
                .unzip();
            AccuracyCurve {
                reducer: kind,
                mean,
                std,
                per_subject,
            }
        })
        .collect();

    let rate = first.sample_rate_hz();
    let grids: Vec<Vec<Vec<CellStats>>> = (0..subjects.len())
        .map(|s| evaluate(&grid, scored_of(ReducerKind::Fda, s), folds, rate))
        .collect();
    let selections: Vec<SubjectSelections> = subjects
        .iter()
        .zip(&grids)
        .map(|(subject, cells)| SubjectSelections {
            subject: subject.name.clone(),
            selections: confidences.iter().map(|&c| select(cells, c)).collect(),
        })
        .collect();
    let comparison = confidences
        .iter()
        .enumerate()
        .map(|(i, &confidence)| {
            let chosen: Vec<&Selection> = selections.iter().map(|s| &s.selections[i]).collect();
            let of = |f: fn(&Selection) -> f64| {
                mean_std(&chosen.iter().map(|s| f(s)).collect::<Vec<_>>())
            };
            ComparisonRow {
                confidence,
                accuracy: of(|s| s.cell.accuracy),
                time_s: of(|s| s.cell.time_s),
                share_of_movement: of(|s| s.cell.share_of_movement).0,
                subjects_met: chosen.iter().filter(|s| s.met).count(),
            }
        })
        .collect();
    let correct_at = TABLE_PERCENTS
        .iter()
        .map(|&p| {
            let per: Vec<f64> = (0..subjects.len())
                .map(|s| accuracy_at(scored_of(ReducerKind::Fda, s), p))
                .collect();
            mean_std(&per).0
        })
        .collect();

    let step_time = time_steps(first, &options(ReducerKind::Fda))?;
    Ok(ClassSetReport {
        name,
        classes: first.classes.clone(),
        subjects: subjects.iter().map(|s| s.name.clone()).collect(),
        curves,
        grid,
        first_subject_grid: grids.into_iter().next().expect("one subject at least"),
        confidences: confidences.to_vec(),
        selections,
        comparison,
        correct_at,
        step_time,
    })
}

/// Trains the subject's model and times every step of the online chain (predictor + decision)
/// over its recordings.
fn time_steps(subject: &Subject, options: &TrainOptions) -> Result<StepTime, EvalError> {
    let model = train(subject, options, &|| {})?.model;
    let mut latency = Latency::new();
    for session in &subject.sessions {
        let mut chain = OnlineChain::new(&model);
        for (seq, frame) in session.frames.iter().enumerate() {
            let stamp = Stamp {
                session: 0,
                seq: seq as u64,
            };
            let t = Instant::now();
            let step = chain.step(stamp, frame);
            latency.record(t.elapsed());
            std::hint::black_box(step).ok();
        }
    }
    Ok(latency.summary().into())
}
