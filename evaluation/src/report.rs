//! The paper's offline figures and tables, computed: accuracy along the movement for every reducer,
//! the threshold grid, the per-subject selections and the comparison at several confidences.

use rayon::prelude::*;
use reachcast_motion::Frame;
use reachcast_motion::gmm::DirectionParams;
use reachcast_motion::model::Model;
use reachcast_motion::reduce::{ReducerKind, ReducerParams};

use crate::folds::Split;
use crate::grid::{
    CELL_ALONE, CellStats, Grid, Ranking, RuleParams, Scored, Selection, accuracy_at, best_of,
    evaluate, front, mean_std, select,
};
use crate::inputs::SubjectInputs;
use crate::train::{
    ALONG_PERCENTS, TrainOptions, TrainValidOptions, Validation, cross_validate, movement_folds,
    train,
};
use crate::{EvalError, Subject};

/// The paper's 4-class set within the 8 recorded directions.
pub const FOUR_CLASSES: [&str; 4] = ["N", "E", "S", "W"];

/// Confidences the paper requests for 4 classes.
const FOUR_CLASS_CONFIDENCES: [f64; 3] = [0.85, 0.90, 0.95];

/// Confidences the paper requests for more classes (its 8).
const MORE_CLASS_CONFIDENCES: [f64; 3] = [0.80, 0.85, 0.90];

/// Subjects evaluated together on one set of classes, and the confidences requested for it.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassSet {
    /// E.g. "4 classes".
    pub name: String,
    /// The subjects, restricted to the set's classes.
    pub subjects: Vec<Subject>,
    /// The confidences the thresholds are selected at.
    pub confidences: Vec<f64>,
}

/// The class sets the paper evaluates on recordings like `subjects`, with the confidences it
/// requests: 85/90/95 % for up to 4 classes and 80/85/90 % for more. With more than 4 classes, the
/// 4-class set N, E, S, W is taken from the same recordings too (as the paper did with its 8
/// directions) when every subject has those four.
pub fn class_sets(subjects: Vec<Subject>) -> Result<Vec<ClassSet>, EvalError> {
    let classes = subjects.first().ok_or(EvalError::NoSubject)?.classes.len();
    let mut sets = Vec::new();
    if classes > FOUR_CLASSES.len() {
        let four: Option<Vec<Subject>> = subjects
            .iter()
            .map(|s| s.restricted(&FOUR_CLASSES))
            .collect();
        if let Some(four) = four {
            sets.push(ClassSet {
                name: format!("{} classes", FOUR_CLASSES.len()),
                subjects: four,
                confidences: FOUR_CLASS_CONFIDENCES.to_vec(),
            });
        }
    }
    let confidences = if classes <= FOUR_CLASSES.len() {
        FOUR_CLASS_CONFIDENCES
    } else {
        MORE_CLASS_CONFIDENCES
    };
    sets.push(ClassSet {
        name: format!("{classes} classes"),
        subjects,
        confidences: confidences.to_vec(),
    });
    Ok(sets)
}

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
    /// Its accuracy-time front, fastest first.
    pub first_subject_front: Vec<CellStats>,
    /// The fold each of the first subject's movements was tested in.
    pub first_subject_folds: Vec<usize>,
    /// FDA over the split of the curves and over the other one, in that order.
    pub splits: Vec<SplitRow>,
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
    /// Per subject, the reducer `train --reducer auto` takes at the top confidence.
    pub reducer_choices: Vec<ReducerChoiceRow>,
}

/// The reducer that ranks first on one subject's grids ([`best_of`]), with every reducer's rule.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReducerChoiceRow {
    /// The subject.
    pub subject: String,
    /// The reducer that ranks first.
    pub reducer: ReducerKind,
    /// What the reducers were ranked by.
    pub ranking: Ranking,
    /// Each reducer, in [`ReducerKind::COMPARED`] order, with the rule its grid gives.
    pub rules: Vec<(ReducerKind, Selection)>,
}

/// How one fold split scores FDA, means across subjects.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SplitRow {
    /// The split.
    pub split: Split,
    /// Accuracy of the accumulated prediction at [`ALONG_PERCENTS`] of the movement.
    pub accuracy_along: Vec<f64>,
    /// Accuracy of the thresholds selected at the top confidence.
    pub rule_accuracy: f64,
    /// Their mean time to decision, s.
    pub rule_time_s: f64,
}

impl SplitRow {
    /// The means of the subjects' validations over `split`.
    fn mean(split: Split, per_subject: &[Validation]) -> Self {
        let mean = |f: &dyn Fn(&Validation) -> f64| {
            mean_std(&per_subject.iter().map(f).collect::<Vec<_>>()).0
        };
        Self {
            split,
            accuracy_along: (0..ALONG_PERCENTS.len())
                .map(|i| mean(&|v| v.accuracy_along[i]))
                .collect(),
            rule_accuracy: mean(&|v| v.selection.cell.accuracy),
            rule_time_s: mean(&|v| v.selection.cell.time_s),
        }
    }
}

/// How a class set is evaluated: the folds, the GMMs, the split and the time budget of the
/// selection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvaluateParams {
    /// Cross-validation folds.
    pub folds: usize,
    /// The per-class GMMs.
    pub direction: DirectionParams,
    /// The split of the curves and selections; `None`: as suits the first subject's recordings.
    pub split: Option<Split>,
    /// The mean time to decision the selected thresholds may take, s.
    pub max_decision_s: Option<f64>,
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

/// How the comparison table's processing time per step is measured: `time_steps(model, frames)`
/// runs the online chain of `model` over each recording and times every step (the latency crate
/// does; evaluation does not time anything itself).
pub type StepTimer<'a> = &'a dyn Fn(&Model, &[&[Frame]]) -> StepTime;

/// Cross-validation folds [`class_set`] runs for `set`: 5 reducers and FDA again over the other
/// split, per subject.
pub fn folds_of(set: &ClassSet, folds: usize) -> usize {
    set.subjects.len() * (ReducerKind::COMPARED.len() + 1) * folds
}

/// Evaluates one class set. `on_fold` is called after every cross-validation fold of any subject
/// and reducer ([`folds_of`] in all); `time_steps` times the FDA model of the first subject over its
/// recordings.
pub fn class_set(
    set: &ClassSet,
    params: &EvaluateParams,
    on_fold: &(dyn Fn() + Sync),
    time_steps: StepTimer<'_>,
) -> Result<ClassSetReport, EvalError> {
    let EvaluateParams {
        folds,
        direction,
        split,
        max_decision_s,
    } = *params;
    let (subjects, confidences) = (&set.subjects, &set.confidences);
    let first = subjects.first().ok_or(EvalError::NoSubject)?;
    let grid = Grid::default();
    let options = |kind| {
        let mut options = TrainOptions::new(ReducerParams::new(kind));
        options.rule.folds = folds;
        options.rule.split = split;
        options.rule.max_decision_s = max_decision_s;
        options.direction = direction;
        options
    };
    let checked: Vec<TrainValidOptions> = ReducerKind::COMPARED
        .iter()
        .map(|&kind| options(kind).check())
        .collect::<Result<_, _>>()?;
    // Each confidence is checked as `train` checks its one, before any fold runs.
    for &confidence in confidences {
        RuleParams {
            confidence,
            folds,
            max_decision_s,
            ..RuleParams::default()
        }
        .check()?;
    }
    let fda = ReducerKind::COMPARED
        .iter()
        .position(|&r| r == ReducerKind::Fda)
        .expect("listed");
    // One split for the whole set, so that its subjects' figures are comparable.
    let split = checked[fda].rule().split_for(first);
    // Every reducer over each subject's split, then FDA over the other one (reducer index COMPARED.len()).
    let jobs: Vec<(usize, usize)> = (0..=ReducerKind::COMPARED.len())
        .flat_map(|k| (0..subjects.len()).map(move |s| (k, s)))
        .collect();
    let inputs: Vec<SubjectInputs> = subjects.iter().map(SubjectInputs::paper).collect();
    let scored: Vec<Vec<Scored>> = jobs
        .par_iter()
        .map(|&(k, s)| match checked.get(k) {
            Some(options) => cross_validate(&subjects[s], &inputs[s], options, split, on_fold),
            None => cross_validate(
                &subjects[s],
                &inputs[s],
                &checked[fda],
                split.other(),
                on_fold,
            ),
        })
        .collect::<Result<_, _>>()?;
    let other_split = &scored[ReducerKind::COMPARED.len() * subjects.len()..];
    let scored_of = |k: usize, s: usize| &scored[k * subjects.len() + s];

    let curves = ReducerKind::COMPARED
        .iter()
        .enumerate()
        .map(|(k, &kind)| {
            let per_subject: Vec<Vec<f64>> = (0..subjects.len())
                .map(|s| {
                    CURVE_PERCENTS
                        .iter()
                        .map(|&p| accuracy_at(scored_of(k, s), p))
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
        .map(|s| evaluate(&grid, scored_of(fda, s), folds, rate))
        .collect();
    let selections: Vec<SubjectSelections> = subjects
        .iter()
        .zip(&grids)
        .map(|(subject, cells)| SubjectSelections {
            subject: subject.name.clone(),
            selections: confidences
                .iter()
                .map(|&c| select(cells, c, max_decision_s, CELL_ALONE))
                .collect(),
        })
        .collect();
    // The split of the curves has its grids and selections already; the other one is scored here.
    let top = *confidences.last().expect("confidences");
    let used: Vec<Validation> = (0..subjects.len())
        .map(|s| {
            let chosen = *selections[s].selections.last().expect("confidences");
            Validation::of(split, chosen, scored_of(fda, s))
        })
        .collect();
    let other: Vec<Validation> = other_split
        .iter()
        .map(|scored| {
            let cells = evaluate(&grid, scored, folds, rate);
            Validation::of(
                split.other(),
                select(&cells, top, max_decision_s, CELL_ALONE),
                scored,
            )
        })
        .collect();
    let splits = vec![
        SplitRow::mean(split, &used),
        SplitRow::mean(split.other(), &other),
    ];
    let first_subject_folds = movement_folds(first, &checked[fda], split)?;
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
                subjects_met: chosen.iter().filter(|s| s.met()).count(),
            }
        })
        .collect();
    let correct_at = TABLE_PERCENTS
        .iter()
        .map(|&p| {
            let per: Vec<f64> = (0..subjects.len())
                .map(|s| accuracy_at(scored_of(fda, s), p))
                .collect();
            mean_std(&per).0
        })
        .collect();

    let reducer_choices = subjects
        .iter()
        .enumerate()
        .map(|(s, subject)| {
            let ranked: Vec<(Vec<Vec<CellStats>>, Selection)> = (0..ReducerKind::COMPARED.len())
                .map(|k| {
                    let cells = evaluate(&grid, scored_of(k, s), folds, rate);
                    let selection = select(&cells, top, max_decision_s, CELL_ALONE);
                    (cells, selection)
                })
                .collect();
            let borrowed: Vec<(&[Vec<CellStats>], Selection)> = ranked
                .iter()
                .map(|(cells, selection)| (cells.as_slice(), *selection))
                .collect();
            let (best, ranking) = best_of(&borrowed).expect("five reducers");
            ReducerChoiceRow {
                subject: subject.name.clone(),
                reducer: ReducerKind::COMPARED[best],
                ranking,
                rules: ReducerKind::COMPARED
                    .iter()
                    .zip(&ranked)
                    .map(|(&kind, (_, selection))| (kind, *selection))
                    .collect(),
            }
        })
        .collect();
    let timed = train(first, &options(ReducerKind::Fda), &|| {})?.model;
    let recordings: Vec<&[Frame]> = first.sessions.iter().map(|s| &s.frames[..]).collect();
    let step_time = time_steps(&timed, &recordings);
    Ok(ClassSetReport {
        name: set.name.clone(),
        classes: first.classes.clone(),
        subjects: subjects.iter().map(|s| s.name.clone()).collect(),
        curves,
        grid,
        first_subject_front: front(&grids[0]),
        first_subject_grid: grids.into_iter().next().expect("one subject at least"),
        first_subject_folds,
        splits,
        confidences: confidences.clone(),
        selections,
        comparison,
        correct_at,
        step_time,
        reducer_choices,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Movement;

    /// A subject with one movement per class and no recordings: all a class set looks at.
    fn subject(name: &str, classes: &[&str]) -> Subject {
        Subject {
            name: name.into(),
            classes: classes.iter().map(|c| c.to_string()).collect(),
            sessions: Vec::new(),
            segmentations: Vec::new(),
            movements: (0..classes.len())
                .map(|class| Movement {
                    session: 0,
                    frames: 10 * class..10 * class + 5,
                    class,
                })
                .collect(),
        }
    }

    const EIGHT: [&str; 8] = ["N", "NE", "E", "SE", "S", "SW", "W", "NW"];

    #[test]
    fn eight_classes_give_the_four_class_subset_and_the_eight_at_the_papers_confidences() {
        let sets = class_sets(vec![subject("s1", &EIGHT), subject("s2", &EIGHT)]).unwrap();
        assert_eq!(sets.len(), 2);
        let (four, eight) = (&sets[0], &sets[1]);
        assert_eq!(four.name, "4 classes");
        assert_eq!(four.confidences, [0.85, 0.90, 0.95]);
        assert_eq!(four.subjects.len(), 2);
        assert_eq!(four.subjects[1].classes, FOUR_CLASSES);
        // N, E, S, W are classes 0, 2, 4, 6 of the eight, renumbered 0-3.
        let kept: Vec<_> = four.subjects[0]
            .movements
            .iter()
            .map(|m| (m.class, m.frames.start))
            .collect();
        assert_eq!(kept, [(0, 0), (1, 20), (2, 40), (3, 60)]);
        assert_eq!(eight.name, "8 classes");
        assert_eq!(eight.confidences, [0.80, 0.85, 0.90]);
        assert_eq!(eight.subjects[0].movements.len(), 8);
    }

    #[test]
    fn four_classes_give_one_set_at_85_90_95() {
        let sets = class_sets(vec![subject("s1", &FOUR_CLASSES)]).unwrap();
        assert_eq!(sets.len(), 1);
        assert_eq!(sets[0].name, "4 classes");
        assert_eq!(sets[0].confidences, [0.85, 0.90, 0.95]);
    }

    #[test]
    fn classes_without_the_cardinal_four_give_only_their_own_set() {
        // The real two-Myo recordings: five directions, no S.
        let sets = class_sets(vec![subject("myo", &["E", "NE", "N", "NW", "W"])]).unwrap();
        assert_eq!(sets.len(), 1);
        assert_eq!(sets[0].name, "5 classes");
        assert_eq!(sets[0].confidences, [0.80, 0.85, 0.90]);
    }

    #[test]
    fn no_subject_is_refused() {
        assert!(matches!(class_sets(Vec::new()), Err(EvalError::NoSubject)));
    }
}
