//! Choosing thresholds and FSM counts by cross-validation, and fitting the model.

use nalgebra::DMatrix;
use rayon::prelude::*;
use reachcast_motion::Frame;
use reachcast_motion::cusum::CusumError;
use reachcast_motion::evidence::DecisionRule;
use reachcast_motion::gmm::{DirectionParams, DirectionValidParams, GmmError};
use reachcast_motion::inputs::FeatureSet;
use reachcast_motion::model::{IntentionDetector, IntentionFilterError, IntentionModel, Model};
use reachcast_motion::predictor::DirectionClassifier;
use reachcast_motion::reduce::{ReduceError, ReducerKind, ReducerParams, ReducerValidParams};
use reachcast_motion::training::{Expected, Training};

use crate::curves::EvidenceCurve;
use crate::fit::{
    INTENTION_BAND, TrainingError, TrainingParams, TrainingParamsError, fit_direction, fit_labelled,
};
use crate::folds::Split;
use crate::grid::{
    CellStats, Lookback, Ranking, RuleParams, RuleParamsError, RuleValidParams, Scored, Selection,
    accuracy_at, best_of, front_area,
};
use crate::inputs::SubjectInputs;
use crate::intention::{IntentionScore, ORDERS, choose_order, cross_validate_intention};
use crate::timing::{FsmTimingError, FsmTimingParams, FsmTimingValidParams};
use crate::{EvalError, Subject};

/// The paper's order of the causal intention band-pass.
pub const PAPER_ORDER: usize = 4;

/// The most classes of protocol recordings for which [`IntentionOrder::ByRecordings`] chooses.
pub const CHOSEN_UP_TO: usize = 4;

/// How the intention band-pass's order is set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntentionOrder {
    /// This order.
    Given(usize),
    /// The one of [`ORDERS`] that leave-one-recording-out cross-validation of the intention
    /// detector prefers ([`choose_order`]).
    Chosen,
    /// Chosen, but the paper's for protocol recordings of more than [`CHOSEN_UP_TO`] classes.
    /// Their thresholds come from the segmented onsets, and the choice, made on intention alone,
    /// does not see that an earlier start costs live accuracy when many directions are close
    /// (8 simulated classes: 56 % of a small model's live commands right at order 1, 81 % at 4);
    /// with 4 classes it costs none, and on continuous tasks the paper's order merges movements
    /// across short pauses.
    ByRecordings,
}

/// How to train. Unchecked; see [`TrainOptions::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOptions {
    /// The reducer: its kind when [`Self::reducer_choice`] takes it as given, and its parameters.
    pub reducer: ReducerParams,
    /// Whether the reducer's kind is given or chosen by cross-validation.
    pub reducer_choice: ReducerChoice,
    /// What the reducer reads per frame.
    pub features: FeatureSet,
    /// The per-class GMMs.
    pub direction: DirectionParams,
    /// How the thresholds are chosen: confidence, grid, folds.
    pub rule: RuleParams,
    /// How X and Y follow from the segmentation.
    pub fsm_timing: FsmTimingParams,
    /// Prototype order of the causal intention band-pass. Each order adds group delay: on
    /// simulated held-out 4-class sessions of five subjects the command came 196-249 ms after the
    /// true onset with order 4 and 90-133 ms with 1 at the same accuracy (97.5-100 %); with 8
    /// classes deciding that early costs accuracy (one subject: 98.8 % with 4, 97.5 % with 2,
    /// 92.5 % with 1).
    pub intention_order: IntentionOrder,
    /// What reads REST or MOTION from the filtered speed online (the paper's HMM filter).
    pub intention_detector: IntentionDetector,
}

impl TrainOptions {
    /// The paper's procedure for a reducer: 95 % confidence, the default grid, 5 folds.
    pub fn new(reducer: ReducerParams) -> Self {
        Self {
            reducer,
            reducer_choice: ReducerChoice::Given,
            features: FeatureSet::Paper,
            direction: DirectionParams::default(),
            rule: RuleParams::default(),
            fsm_timing: FsmTimingParams::default(),
            intention_order: IntentionOrder::Given(PAPER_ORDER),
            intention_detector: IntentionDetector::Hmm,
        }
    }

    /// Checks every part before any data is read or fitted.
    pub fn check(&self) -> Result<TrainValidOptions, TrainOptionsError> {
        if let IntentionOrder::Given(order) = self.intention_order {
            IntentionModel::check_order(order)?;
        }
        self.intention_detector.check()?;
        Ok(TrainValidOptions {
            reducer: self.reducer.check()?,
            reducer_choice: self.reducer_choice,
            features: self.features,
            direction: self.direction.check()?,
            rule: self.rule.check()?,
            fsm_timing: self.fsm_timing.check()?,
            intention_order: self.intention_order,
            intention_detector: self.intention_detector,
        })
    }
}

/// How the reducer is set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReducerChoice {
    /// [`TrainOptions::reducer`] as given.
    Given,
    /// Of the [`ReducerKind::COMPARED`] (with the given parameters otherwise), the one whose
    /// cross-validated grid ranks first ([`best_of`]); ties keep the earlier in
    /// [`ReducerKind::COMPARED`].
    Chosen,
    /// Chosen for recordings without a protocol, given otherwise. The paper chose FDA on protocol
    /// recordings, which the simulator makes (and the choice costs four more
    /// cross-validations); on the real continuous-task files the standardised channels rank first
    /// on blocked folds.
    ByRecordings,
}

/// Why [`TrainOptions`] were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainOptionsError {
    /// The reducer's parameters.
    #[error("feature reduction: {0}")]
    Reducer(#[from] ReduceError),
    /// The GMMs' parameters.
    #[error("direction GMMs: {0}")]
    Direction(#[from] GmmError),
    /// How the thresholds are chosen.
    #[error("threshold selection: {0}")]
    Rule(#[from] RuleParamsError),
    /// How X and Y are set.
    #[error("FSM timing: {0}")]
    FsmTiming(#[from] FsmTimingError),
    /// An intention filter order out of range.
    #[error("{0}")]
    IntentionOrder(#[from] IntentionFilterError),
    /// An intention detector that cannot run.
    #[error("intention detector: {0}; give `--cusum-threshold` a positive number of nats")]
    IntentionDetector(#[from] CusumError),
}

/// Checked [`TrainOptions`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrainValidOptions {
    reducer: ReducerValidParams,
    reducer_choice: ReducerChoice,
    features: FeatureSet,
    direction: DirectionValidParams,
    rule: RuleValidParams,
    fsm_timing: FsmTimingValidParams,
    intention_order: IntentionOrder,
    intention_detector: IntentionDetector,
}

/// Stacks the inputs of the given movements with their classes.
fn samples(
    subject: &Subject,
    inputs: &SubjectInputs,
    movements: impl Iterator<Item = usize>,
) -> (DMatrix<f64>, Vec<usize>) {
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for i in movements {
        let m = &subject.movements[i];
        let movement = inputs.movement(m);
        rows.extend_from_slice(movement);
        labels.extend(std::iter::repeat_n(
            m.class,
            movement.len() / inputs.width(),
        ));
    }
    (
        DMatrix::from_row_slice(labels.len(), inputs.width(), &rows),
        labels,
    )
}

/// Cross-validation of motion direction over the folds of `split`, on `subject`'s `inputs`: per
/// fold, the reducer and GMMs are fitted on the other folds' movements and every test movement's
/// evidence curve is computed. Folds run in parallel; `on_fold` is called as each finishes.
pub fn cross_validate(
    subject: &Subject,
    inputs: &SubjectInputs,
    options: &TrainValidOptions,
    split: Split,
    on_fold: &(dyn Fn() + Sync),
) -> Result<Vec<Scored>, EvalError> {
    let split = fold_split(subject, options, split)?;
    let per_fold: Vec<Vec<Scored>> = split
        .par_iter()
        .enumerate()
        .map(|(fold, test)| {
            let train = (0..subject.movements.len()).filter(|i| test.binary_search(i).is_err());
            let (x, labels) = samples(subject, inputs, train);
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
                            inputs.movement(m),
                            options.rule.accumulation(),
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

/// The test movements of each fold of `split`, by index into `subject.movements`.
fn fold_split(
    subject: &Subject,
    options: &TrainValidOptions,
    split: Split,
) -> Result<Vec<Vec<usize>>, EvalError> {
    let classes: Vec<usize> = subject.movements.iter().map(|m| m.class).collect();
    split.folds(
        &classes,
        &subject.classes,
        options.rule.folds(),
        options.rule.seed(),
    )
}

/// The fold each of `subject`'s movements is tested in under `split`, as [`cross_validate`] deals
/// them: what an independent peer needs to test on the same folds.
pub fn movement_folds(
    subject: &Subject,
    options: &TrainValidOptions,
    split: Split,
) -> Result<Vec<usize>, EvalError> {
    let mut fold_of = vec![0; subject.movements.len()];
    for (f, test) in fold_split(subject, options, split)?.iter().enumerate() {
        for &m in test {
            fold_of[m] = f;
        }
    }
    Ok(fold_of)
}

/// Percentages of the movement at which training reports the accumulated prediction's accuracy.
pub const ALONG_PERCENTS: [u32; 5] = [10, 20, 30, 50, 100];

/// What cross-validation over one split found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Validation {
    /// The split.
    pub split: Split,
    /// The thresholds its grid gives.
    pub selection: Selection,
    /// Accuracy of the accumulated prediction at each of [`ALONG_PERCENTS`] of the movement.
    pub accuracy_along: Vec<f64>,
}

impl Validation {
    /// The validation of `selection`, made from the grid of `scored`.
    pub fn of(split: Split, selection: Selection, scored: &[Scored]) -> Self {
        Self {
            split,
            selection,
            accuracy_along: ALONG_PERCENTS
                .iter()
                .map(|&p| accuracy_at(scored, p))
                .collect(),
        }
    }
}

/// What training found.
#[derive(Debug, Clone, PartialEq)]
pub struct Trained {
    /// The model, fitted on every movement.
    pub model: Model,
    /// The cross-validated grid of the split the thresholds come from, `[ratio][sum]`.
    pub cells: Vec<Vec<CellStats>>,
    /// That split's validation, whose selection the model carries.
    pub chosen: Validation,
    /// The same over the other split, for the gap between the two: how much of the score comes
    /// from testing on movements between training ones.
    pub other: Validation,
    /// Labelled movements used.
    pub movements: usize,
    /// When the intention filter's order was chosen: each order tried and how its detector did
    /// on held-out recordings; empty when the order was given.
    pub intention: Vec<(usize, IntentionScore)>,
    /// When the lookback follows the onset delay ([`Lookback::OnsetDelay`]): how the chosen
    /// order's detector did on held-out recordings, whose mean onset delay it is.
    pub lookback_from: Option<IntentionScore>,
    /// When the reducer was chosen: each kind tried, over the split the thresholds come from;
    /// empty when it was given.
    pub reducers: Vec<ReducerTrial>,
    /// What the reducers were ranked by, when they were.
    pub reducer_ranking: Option<Ranking>,
}

/// One reducer tried when the reducer is chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct ReducerTrial {
    /// The reducer.
    pub kind: ReducerKind,
    /// Its validation.
    pub validation: Validation,
    /// Its grid's [`front_area`] up to the ranking's horizon, when the ranking went by it.
    pub front_area: Option<f64>,
}

impl TrainValidOptions {
    /// How the thresholds are chosen.
    pub fn rule(&self) -> &RuleValidParams {
        &self.rule
    }

    /// The whole procedure for one subject: cross-validated grid search and selection of
    /// (th_r, th_s) over the split asked for (or that suits the recordings), for each reducer
    /// tried when the reducer is chosen ([`ReducerChoice`]), the same over the other split for
    /// comparison, X and Y from the segmentation, then the model fitted on all the
    /// subject's recordings. `on_fold` is called as each fold of either split finishes.
    pub fn fit(
        &self,
        subject: &Subject,
        on_fold: &(dyn Fn() + Sync),
    ) -> Result<Trained, EvalError> {
        if subject.movements.is_empty() {
            return Err(EvalError::NoMovement {
                subject: subject.name.clone(),
            });
        }
        // The intention filter at the recordings' rate, before the folds: the cross-validation scores
        // motion direction alone and would not show a filter the predictor cannot use.
        let given = match self.intention_order {
            IntentionOrder::Given(order) => Some(order),
            IntentionOrder::Chosen => None,
            IntentionOrder::ByRecordings => (subject.has_protocol()
                && subject.classes.len() > CHOSEN_UP_TO)
                .then_some(PAPER_ORDER),
        };
        let orders = match given {
            Some(order) => vec![order],
            None => ORDERS.to_vec(),
        };
        for &order in &orders {
            IntentionModel::design(order, INTENTION_BAND, subject.sample_rate_hz())
                .map_err(|e| TrainingError::Params(TrainingParamsError::IntentionFilter(e)))?;
        }
        let base = TrainingParams::demo(*self.reducer.params());
        let score =
            |order| cross_validate_intention(subject, &base, order, self.intention_detector);
        let intention = match given {
            Some(_) => Vec::new(),
            None => orders
                .iter()
                .map(|&order| Ok((order, score(order)?)))
                .collect::<Result<Vec<_>, EvalError>>()?,
        };
        let intention_order = given.unwrap_or_else(|| choose_order(&intention));
        let rate = subject.sample_rate_hz();
        let chosen_score = intention
            .iter()
            .find(|(order, _)| *order == intention_order);
        let lookback_from = match self.rule.lookback() {
            Lookback::Given(_) => None,
            Lookback::OnsetDelay => Some(match chosen_score {
                Some(&(_, chosen)) => chosen,
                None => score(intention_order)?,
            }),
        };
        let onset_delay_ms = lookback_from.and_then(|s| s.onset_delay_ms);
        let lookback = self.rule.lookback().samples(onset_delay_ms, rate);
        let split = self.rule.split_for(subject);
        let inputs = SubjectInputs::of(
            subject,
            self.features,
            &self.intention_of(subject, intention_order)?,
        );
        let mut tried = Vec::new();
        for kind in self.reducers_for(subject) {
            let options = self.with_reducer(kind)?;
            let scored = cross_validate(subject, &inputs, &options, split, on_fold)?;
            let fitted = self.rule.fit(&scored, rate);
            tried.push((options, scored, fitted));
        }
        let grids: Vec<_> = tried
            .iter()
            .map(|(_, _, fitted)| (fitted.cells.as_slice(), fitted.selection))
            .collect();
        let (best, ranking) = best_of(&grids).expect("at least one reducer is tried");
        let reducers = if tried.len() > 1 {
            tried
                .iter()
                .map(|(options, scored, fitted)| ReducerTrial {
                    kind: options.reducer.params().kind,
                    validation: Validation::of(split, fitted.selection, scored),
                    front_area: match ranking {
                        Ranking::Met => None,
                        Ranking::FrontUpTo(horizon_s) => Some(front_area(
                            &fitted.cells,
                            horizon_s,
                            fitted.selection.plateau,
                        )),
                    },
                })
                .collect()
        } else {
            Vec::new()
        };
        let (options, scored, chosen) = tried.swap_remove(best);
        let other_scored = cross_validate(subject, &inputs, &options, split.other(), on_fold)?;
        let other = Validation::of(
            split.other(),
            self.rule.fit(&other_scored, rate).selection,
            &other_scored,
        );
        let mut params = TrainingParams::new(
            *options.reducer.params(),
            DecisionRule {
                lookback,
                ..chosen.rule
            },
            self.fsm_timing.fit(subject),
        );
        params.direction = *self.direction.params();
        params.sample_rate_hz = subject.sample_rate_hz();
        params.intention_order = intention_order;
        params.intention_detector = self.intention_detector;
        params.features = self.features;
        let mut model = fit_labelled(
            &subject.sessions,
            &subject.frame_labels(),
            subject.classes.clone(),
            &params,
        )?;
        let selection = &chosen.selection;
        model.training = Some(Training {
            movements: subject.movements.len(),
            direction: params.direction,
            confidence: selection.confidence,
            max_decision_ms: selection.max_decision_s.map(|s| s * 1e3),
            folds: self.rule.folds(),
            split: split.name().into(),
            plateau: selection.plateau,
            expected: Expected {
                accuracy: selection.cell.accuracy,
                accuracy_std: selection.cell.accuracy_std,
                decision_ms: selection.cell.time_s * 1e3,
                decision_std_ms: selection.cell.time_std_s * 1e3,
                reached_confidence: selection.met(),
            },
        });
        model.validate().map_err(TrainingError::from)?;
        Ok(Trained {
            model,
            chosen: Validation::of(split, chosen.selection, &scored),
            cells: chosen.cells,
            other,
            movements: subject.movements.len(),
            intention,
            lookback_from,
            reducer_ranking: (!reducers.is_empty()).then_some(ranking),
            reducers,
        })
    }

    /// The intention model the model fitted on all of `subject`'s recordings will have, with the
    /// band-pass of order `order`: what derived inputs are computed behind.
    pub fn intention_of(
        &self,
        subject: &Subject,
        order: usize,
    ) -> Result<IntentionModel, EvalError> {
        let mut params = TrainingParams::demo(*self.reducer.params());
        params.sample_rate_hz = subject.sample_rate_hz();
        params.intention_order = order;
        params.intention_detector = self.intention_detector;
        let frames: Vec<&[Frame]> = subject
            .sessions
            .iter()
            .map(|s| s.frames.as_slice())
            .collect();
        Ok(params
            .check()
            .map_err(TrainingError::Params)?
            .fit_intention(&frames)?)
    }

    /// The reducer kinds [`Self::fit`] cross-validates for `subject`: the given one, or the
    /// [`ReducerKind::COMPARED`].
    fn reducers_for(&self, subject: &Subject) -> Vec<ReducerKind> {
        let choose = match self.reducer_choice {
            ReducerChoice::Given => false,
            ReducerChoice::Chosen => true,
            ReducerChoice::ByRecordings => !subject.has_protocol(),
        };
        if choose {
            ReducerKind::COMPARED.to_vec()
        } else {
            vec![self.reducer.params().kind]
        }
    }

    /// The cross-validations [`Self::fit`] runs for `subject`, each of [`RuleValidParams::folds`]
    /// folds: one per reducer tried, and the other split of the one chosen.
    pub fn cross_validations(&self, subject: &Subject) -> usize {
        self.reducers_for(subject).len() + 1
    }

    /// These options with a reducer of another kind and the same parameters.
    fn with_reducer(&self, kind: ReducerKind) -> Result<Self, TrainOptionsError> {
        Ok(Self {
            reducer: ReducerParams {
                kind,
                ..*self.reducer.params()
            }
            .check()?,
            ..self.clone()
        })
    }
}

/// Checks `options` and trains on `subject`; see [`TrainValidOptions::fit`].
pub fn train(
    subject: &Subject,
    options: &TrainOptions,
    on_fold: &(dyn Fn() + Sync),
) -> Result<Trained, EvalError> {
    options.check()?.fit(subject, on_fold)
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachcast_motion::reduce::ReducerKind;

    fn options() -> TrainOptions {
        TrainOptions::new(ReducerParams::new(ReducerKind::Fda))
    }

    #[test]
    fn the_papers_procedure_is_valid() {
        let checked = options().check().unwrap();
        assert_eq!((checked.rule().folds(), checked.rule().seed()), (5, 0));
    }

    #[test]
    fn an_intention_order_of_0_or_above_the_maximum_is_refused_before_any_data() {
        let zero = TrainOptions {
            intention_order: IntentionOrder::Given(0),
            ..options()
        };
        assert_eq!(
            zero.check(),
            Err(TrainOptionsError::IntentionOrder(
                IntentionFilterError::Order(0)
            ))
        );
        let fifty = TrainOptions {
            intention_order: IntentionOrder::Given(50),
            ..options()
        };
        let err = fifty.check().unwrap_err();
        assert_eq!(
            err,
            TrainOptionsError::IntentionOrder(IntentionFilterError::Order(50))
        );
        assert!(
            err.to_string().contains("order 50") && err.to_string().contains("--intention-order"),
            "{err}"
        );
    }

    #[test]
    fn invalid_reducer_params_are_refused() {
        let mut bad = options();
        bad.reducer.fisher_regularisation = f64::NAN;
        assert!(matches!(
            bad.check(),
            Err(TrainOptionsError::Reducer(ReduceError::BadParameter(_)))
        ));
    }

    #[test]
    fn invalid_direction_params_are_refused() {
        let mut bad = options();
        bad.direction.max_components = 0;
        assert!(matches!(
            bad.check(),
            Err(TrainOptionsError::Direction(GmmError::BadParameter(_)))
        ));
    }

    #[test]
    fn invalid_threshold_selection_is_refused() {
        let mut bad = options();
        bad.rule.folds = 1;
        assert_eq!(
            bad.check(),
            Err(TrainOptionsError::Rule(RuleParamsError::Folds(1)))
        );
        let mut bad = options();
        bad.rule.confidence = 1.5;
        assert_eq!(
            bad.check(),
            Err(TrainOptionsError::Rule(RuleParamsError::Confidence(1.5)))
        );
    }

    #[test]
    fn an_invalid_fsm_timing_is_refused() {
        let mut bad = options();
        bad.fsm_timing.y_share_of_motion = 0.0;
        assert_eq!(
            bad.check(),
            Err(TrainOptionsError::FsmTiming(FsmTimingError::Share {
                name: "y_share_of_motion",
                value: 0.0
            }))
        );
    }

    #[test]
    fn a_subject_without_movements_is_refused_before_any_fit() {
        let subject = Subject {
            name: "s7".into(),
            classes: vec!["N".into(), "S".into()],
            sessions: Vec::new(),
            segmentations: Vec::new(),
            movements: Vec::new(),
        };
        let err = train(&subject, &options(), &|| {}).unwrap_err();
        assert!(
            matches!(&err, EvalError::NoMovement { subject } if subject == "s7"),
            "{err}"
        );
        assert!(err.to_string().contains("reachcast plot-session"));
    }
}
