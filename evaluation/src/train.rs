//! Choosing thresholds and FSM counts by cross-validation, and fitting the model.

use nalgebra::DMatrix;
use rayon::prelude::*;
use reachcast_datasets::fit_labelled;
use reachcast_motion::CHANNELS;
use reachcast_motion::evidence::DecisionRule;
use reachcast_motion::fsm::FsmParams;
use reachcast_motion::gmm::DirectionParams;
use reachcast_motion::model::Model;
use reachcast_motion::predictor::DirectionClassifier;
use reachcast_motion::reduce::ReducerParams;
use reachcast_motion::training::{TrainingParams, fit_direction};

use crate::curves::EvidenceCurve;
use crate::grid::{CellStats, Grid, Scored, Selection, evaluate, select};
use crate::{EvalError, Subject, folds};

/// X as a share of the mean REST run, Y as a share of the mean MOTION run of the segmentation.
pub const X_SHARE_OF_REST: f64 = 0.1;
/// See [`X_SHARE_OF_REST`]: after a typical movement's length without a decision, give up.
pub const Y_SHARE_OF_MOTION: f64 = 1.0;

/// How to train.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOptions {
    /// The reducer.
    pub reducer: ReducerParams,
    /// The per-class GMMs.
    pub direction: DirectionParams,
    /// The accuracy the selected thresholds must reach in cross-validation.
    pub confidence: f64,
    /// The thresholds tried.
    pub grid: Grid,
    /// Cross-validation folds.
    pub folds: usize,
    /// Seed of the fold split.
    pub seed: u64,
    /// Prototype order of the causal intention band-pass (the paper's 4). Each order adds group delay:
    /// on simulated held-out 4-class sessions the command came 270 ms after the true onset with
    /// order 4, 190 ms with 2 and 150 ms with 1 at the same accuracy (97.5-100 %); with 8 classes
    /// deciding that early costs accuracy (one subject: 98.8 % with 4, 97.5 % with 2, 92.5 % with 1).
    pub intention_order: usize,
}

impl TrainOptions {
    /// The paper's procedure for a reducer: 95 % confidence, the default grid, 5 folds.
    pub fn new(reducer: ReducerParams) -> Self {
        Self {
            reducer,
            direction: DirectionParams::default(),
            confidence: 0.95,
            grid: Grid::default(),
            folds: 5,
            seed: 0,
            intention_order: 4,
        }
    }
}

/// Stacks the frames of the given movements with their classes.
fn samples(
    subject: &Subject,
    movements: impl Iterator<Item = usize>,
) -> (DMatrix<f64>, Vec<usize>) {
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for i in movements {
        let m = &subject.movements[i];
        for frame in &subject.sessions[m.session].frames[m.frames.clone()] {
            rows.extend_from_slice(frame);
            labels.push(m.class);
        }
    }
    (
        DMatrix::from_row_slice(labels.len(), CHANNELS, &rows),
        labels,
    )
}

/// Stratified cross-validation of motion direction: per fold, the reducer and GMMs are fitted on the
/// other folds' movements and every test movement's evidence curve is computed. Folds run in
/// parallel; `on_fold` is called as each finishes.
pub fn cross_validate(
    subject: &Subject,
    options: &TrainOptions,
    on_fold: &(dyn Fn() + Sync),
) -> Result<Vec<Scored>, EvalError> {
    let classes: Vec<usize> = subject.movements.iter().map(|m| m.class).collect();
    let split = folds::stratified(&classes, &subject.classes, options.folds, options.seed)?;
    let per_fold: Vec<Vec<Scored>> = split
        .par_iter()
        .enumerate()
        .map(|(fold, test)| {
            let train = (0..subject.movements.len()).filter(|i| test.binary_search(i).is_err());
            let (x, labels) = samples(subject, train);
            let (reducer, direction) = fit_direction(
                &x,
                &labels,
                subject.classes.len(),
                &options.reducer,
                &options.direction,
            )?;
            let classifier = DirectionClassifier::new(reducer, direction);
            let scored = test
                .iter()
                .map(|&i| {
                    let m = &subject.movements[i];
                    Scored {
                        fold,
                        class: m.class,
                        curve: EvidenceCurve::of(
                            &classifier,
                            &subject.sessions[m.session].frames[m.frames.clone()],
                        ),
                    }
                })
                .collect();
            on_fold();
            Ok(scored)
        })
        .collect::<Result<_, EvalError>>()?;
    Ok(per_fold.into_iter().flatten().collect())
}

/// What training found.
#[derive(Debug, Clone, PartialEq)]
pub struct Trained {
    /// The model, fitted on every movement.
    pub model: Model,
    /// The cross-validated grid, `[ratio][sum]`.
    pub cells: Vec<Vec<CellStats>>,
    /// The thresholds chosen from it.
    pub selection: Selection,
    /// Labelled movements used.
    pub movements: usize,
}

/// X and Y from a subject's segmentation.
pub fn fsm_counts(subject: &Subject) -> FsmParams {
    let (rest, motion) = subject.mean_run_lengths();
    FsmParams {
        x: ((X_SHARE_OF_REST * rest).round() as usize).max(1),
        y: ((Y_SHARE_OF_MOTION * motion).round() as usize).max(1),
    }
}

/// The whole procedure for one subject: cross-validated grid search and selection of (th_r, th_s),
/// X and Y from the segmentation, then the model fitted on all the subject's recordings.
pub fn train(
    subject: &Subject,
    options: &TrainOptions,
    on_fold: &(dyn Fn() + Sync),
) -> Result<Trained, EvalError> {
    if subject.movements.is_empty() {
        return Err(EvalError::Data(format!(
            "subject {}: no movement found",
            subject.name
        )));
    }
    let scored = cross_validate(subject, options, on_fold)?;
    let cells = evaluate(
        &options.grid,
        &scored,
        options.folds,
        subject.sample_rate_hz(),
    );
    let selection = select(&cells, options.confidence);
    let rule = DecisionRule::new(selection.cell.ratio_threshold, selection.cell.sum_threshold);
    let mut params = TrainingParams::new(options.reducer, rule, fsm_counts(subject));
    params.direction = options.direction;
    params.sample_rate_hz = subject.sample_rate_hz();
    params.intention_order = options.intention_order;
    let model = fit_labelled(
        &subject.sessions,
        &subject.frame_labels(),
        subject.classes.clone(),
        &params,
    )?;
    Ok(Trained {
        model,
        cells,
        selection,
        movements: subject.movements.len(),
    })
}
