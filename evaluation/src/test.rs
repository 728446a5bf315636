//! Holding a trained model to other recordings: offline per movement, and through the live stages.

use std::collections::BTreeMap;
use std::ops::Range;

use reachcast_motion::decision::DecisionStep;
use reachcast_motion::fsm::{Action, FsmState, Intention};
use reachcast_motion::model::Model;
use reachcast_motion::online::{OnlineChain, Stamp};
use reachcast_motion::predictor::{DirectionClassifier, FramePrediction};
use reachcast_motion::segmentation::runs;

use crate::curves::EvidenceCurve;
use crate::grid::{
    CellStats, Grid, RuleParams, Scored, Selection, cell, evaluate, mean_std, select,
};
use crate::inputs::SubjectInputs;
use crate::movements::overlap;
use crate::{EvalError, Subject};

/// The fractions of the movement at which `accuracy_at_pct` is read.
pub const PERCENTS: [u32; 5] = [10, 20, 30, 50, 100];

/// A class's share of the score.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ClassScore {
    /// Movements (segmented) or decisions (live) of this true class.
    pub count: usize,
    /// Share of them that were right.
    pub accuracy: f64,
}

/// Offline: evidence from each segmented onset, stopped by the model's rule.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SegmentedReport {
    /// Labelled movements scored.
    pub movements: usize,
    /// Share decided correctly (undecided ones count as wrong).
    pub accuracy: f64,
    /// Mean time from onset to decision over decided movements, ms.
    pub mean_decision_ms: f64,
    /// Its standard deviation, ms.
    pub std_decision_ms: f64,
    /// Movements the rule never decided.
    pub undecided: usize,
    /// Accuracy of the accumulated prediction at 10, 20, 30, 50 and 100 % of each movement.
    pub accuracy_at_pct: BTreeMap<String, f64>,
    /// Per true class.
    pub per_class: BTreeMap<String, ClassScore>,
    /// The model's rule scored as the grid scores a cell (a movement left undecided counts with
    /// its whole duration), as `hindsight` and the training record's figures are.
    pub rule: CellStats,
    /// The rule the model's selection takes with these movements as its one fold: the grid
    /// `train` searches for the model's evidence and decision at a movement's end, and the
    /// confidence and budget of its training record (the paper's 95 % and none for a model without
    /// one). Beside `rule` it tells a rule that did not carry over from recordings on which no
    /// rule of the grid does better.
    pub hindsight: Selection,
}

/// Online: the recordings run, frame by frame, through the predictor and the decision FSM.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LiveReport {
    /// Commands to a target.
    pub decisions: usize,
    /// Share of them that fell in a labelled forward movement of that class.
    pub accuracy: f64,
    /// Mean time from the offline onset to the command, over correct decisions, ms.
    pub mean_decision_ms: f64,
    /// Its standard deviation, ms.
    pub std_decision_ms: f64,
    /// Mean time from the true onset to the command, over correct decisions, ms: for recordings
    /// that know when each forward movement began (simulated ones); `None` otherwise.
    pub mean_from_true_onset_ms: Option<f64>,
    /// Its standard deviation, ms.
    pub std_from_true_onset_ms: Option<f64>,
    /// Movements whose first command was right ([`CommandScore::first_right`]).
    pub first_right: usize,
    /// Mean time from the offline onset to each of those first commands, ms.
    pub mean_first_right_ms: f64,
    /// Its median, ms.
    pub median_first_right_ms: f64,
    /// Commands that fell outside every labelled forward movement.
    pub outside_movements: usize,
    /// Labelled forward movements that got no command at all.
    pub missed_movements: usize,
    /// Frames that got no prediction (rejected as NaN or out of range, or lost): the decision
    /// stage went Home at each.
    pub unpredicted_frames: usize,
    /// Share of frames where the HMM state equals the offline segmentation.
    pub hmm_agreement: f64,
    /// FSM transitions made.
    pub transitions: usize,
    /// Share of them that do not match the phase of the offline segmentation at that frame.
    pub wrong_transitions: f64,
    /// Per true class of the movement a decision fell in.
    pub per_class: BTreeMap<String, ClassScore>,
}

/// Refuses recordings of another rate than the model's: every place a model meets recordings
/// (`test-model`, `evaluate`, `replay-eval`) scores through here.
fn check_rates(model: &Model, subjects: &[Subject]) -> Result<(), EvalError> {
    for subject in subjects {
        model
            .check_rate(subject.sample_rate_hz())
            .map_err(|source| EvalError::Rate {
                subject: subject.name.clone(),
                source,
            })?;
    }
    Ok(())
}

/// Maps the data's class indices to the model's, by name: one entry per class name of the subject,
/// so any movement's class (an index into those names, as [`Subject::new`] checked) indexes it.
fn class_map(model: &Model, subject: &Subject) -> Result<Vec<usize>, EvalError> {
    subject
        .classes
        .iter()
        .map(|name| {
            model
                .classes
                .iter()
                .position(|c| c == name)
                .ok_or_else(|| EvalError::ClassNotInModel {
                    class: name.clone(),
                    known: model.classes.clone(),
                })
        })
        .collect()
}

fn scores(model: &Model, tally: &[(usize, usize)]) -> BTreeMap<String, ClassScore> {
    model
        .classes
        .iter()
        .enumerate()
        .filter_map(|(c, name)| {
            let (count, correct) = tally[c];
            (count > 0).then(|| {
                (
                    name.clone(),
                    ClassScore {
                        count,
                        accuracy: correct as f64 / count as f64,
                    },
                )
            })
        })
        .collect()
}

/// The offline block.
pub fn segmented(model: &Model, subjects: &[Subject]) -> Result<SegmentedReport, EvalError> {
    if !EvidenceCurve::reads(&model.rule) {
        return Err(EvalError::LikelihoodMassRule);
    }
    check_rates(model, subjects)?;
    let classifier = DirectionClassifier::new(model.reducer.clone(), model.direction.clone());
    let mut tally = vec![(0usize, 0usize); model.classes.len()];
    let mut at_pct = [0usize; PERCENTS.len()];
    let mut scored = Vec::new();
    let (mut movements, mut correct, mut undecided, mut delays) = (0, 0, 0, Vec::new());
    for subject in subjects {
        let map = class_map(model, subject)?;
        let rate = subject.sample_rate_hz();
        let inputs = SubjectInputs::of(subject, model.features, &model.intention);
        for m in &subject.movements {
            let class = map[m.class];
            let curve = EvidenceCurve::of(&classifier, inputs.movement(m), model.rule.accumulation);
            if curve.is_empty() {
                continue;
            }
            movements += 1;
            tally[class].0 += 1;
            match curve.decide(&model.rule, rate) {
                Some((t, decided)) => {
                    delays.push(t as f64 / rate * 1e3);
                    if decided == class {
                        correct += 1;
                        tally[class].1 += 1;
                    }
                }
                None => undecided += 1,
            }
            for (n, p) in at_pct.iter_mut().zip(PERCENTS) {
                *n += usize::from(curve.prediction_at(f64::from(p) / 100.0) == class);
            }
            scored.push(Scored {
                fold: 0,
                class,
                curve,
            });
        }
    }
    if movements == 0 {
        return Err(EvalError::NoLabelledMovement);
    }
    let (mean, std) = mean_std(&delays);
    let (confidence, max_decision_s, plateau) = model.training.as_ref().map_or_else(
        || {
            let paper = RuleParams::default();
            (paper.confidence, paper.max_decision_s, paper.plateau)
        },
        |t| {
            (
                t.confidence,
                t.max_decision_ms.map(|ms| ms / 1e3),
                t.plateau,
            )
        },
    );
    let grid = Grid {
        at_end: model.rule.at_end,
        ..Grid::of(model.rule.accumulation)
    };
    let cells = evaluate(&grid, &scored, 1, model.sample_rate_hz);
    Ok(SegmentedReport {
        movements,
        accuracy: correct as f64 / movements as f64,
        mean_decision_ms: mean,
        std_decision_ms: std,
        undecided,
        accuracy_at_pct: PERCENTS
            .iter()
            .zip(at_pct)
            .map(|(p, n)| (p.to_string(), n as f64 / movements as f64))
            .collect(),
        per_class: scores(model, &tally),
        rule: cell(&scored, 1, &model.rule, model.sample_rate_hz),
        hindsight: select(&cells, confidence, max_decision_s, plateau),
    })
}

/// Where the subject is in the protocol at a frame, by the offline segmentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Home,
    Forward,
    OnTarget,
    Back,
}

/// The phase of every frame of a session: labelled forward movements, the rest after each, the other
/// MOTION runs (on the way back), and the remaining rest (at home).
fn phases(subject: &Subject, session: usize) -> Vec<Phase> {
    let seg = &subject.segmentations[session];
    let mut phase = vec![Phase::Home; seg.motion.len()];
    for r in runs(&seg.motion, true) {
        phase[r].fill(Phase::Back);
    }
    for m in subject.movements.iter().filter(|m| m.session == session) {
        phase[m.frames.clone()].fill(Phase::Forward);
        let after = m.frames.end;
        let rest_end = (after..seg.motion.len())
            .find(|&i| seg.motion[i])
            .unwrap_or(seg.motion.len());
        phase[after..rest_end].fill(Phase::OnTarget);
    }
    phase
}

/// Whether an FSM transition fits the phase of the protocol at its frame.
fn transition_fits(from: FsmState, to: FsmState, phase: Phase) -> bool {
    use FsmState::*;
    match (from, to) {
        (Home, _) => phase == Phase::Forward,
        (EvidenceAccumulation, SendCommand | OnTarget) => {
            matches!(phase, Phase::Forward | Phase::OnTarget)
        }
        (EvidenceAccumulation, Home) => phase != Phase::Forward,
        (SendCommand, _) => true,
        (OnTarget, BackMovement) => matches!(phase, Phase::Back | Phase::Forward),
        // On a continuous task the next movement starts from On Target, and a decision on its
        // first sample enters Send Command in the same step.
        (OnTarget, EvidenceAccumulation | SendCommand) => phase == Phase::Forward,
        (BackMovement, Home) => matches!(phase, Phase::Home | Phase::Back),
        _ => false,
    }
}

/// What the live stages did over one session, frame by frame: built by the same calls from the
/// stages in this process ([`record_live`]) and from the pipeline's messages (`replay-eval`), so
/// both are scored by the same code and agree by construction.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct LiveRecord {
    /// Per frame, the HMM's intention; `None` for a frame that got no prediction.
    pub intention: Vec<Option<Intention>>,
    /// FSM transitions: frame, from, to.
    pub transitions: Vec<(usize, FsmState, FsmState)>,
    /// Commands to a target: frame, target class.
    pub commands: Vec<(usize, usize)>,
}

impl LiveRecord {
    /// An empty record of a session of `frames` frames.
    pub fn new(frames: usize) -> Self {
        Self {
            intention: vec![None; frames],
            ..Self::default()
        }
    }

    /// The record of a session of `frames` frames from what the stages said about them: the
    /// predictor's outputs and the decision stage's steps, each with its frame.
    pub fn from_steps(
        frames: usize,
        predictions: impl IntoIterator<Item = (usize, FramePrediction)>,
        steps: impl IntoIterator<Item = (usize, DecisionStep)>,
    ) -> Self {
        let mut record = Self::new(frames);
        for (frame, prediction) in predictions {
            record.record_prediction(frame, &prediction);
        }
        for (frame, step) in steps {
            record.record_decision(frame, &step);
        }
        record
    }

    /// The predictor's output for frame `frame` (ignored beyond the session's end).
    pub fn record_prediction(&mut self, frame: usize, prediction: &FramePrediction) {
        if let Some(intention) = self.intention.get_mut(frame) {
            *intention = Some(prediction.intention);
        }
    }

    /// The decision stage's step at frame `frame` (ignored beyond the session's end).
    pub fn record_decision(&mut self, frame: usize, step: &DecisionStep) {
        if frame >= self.intention.len() {
            return;
        }
        if step.fsm.from != step.fsm.to {
            self.transitions.push((frame, step.fsm.from, step.fsm.to));
        }
        if let Some(Action::GoTo { target }) = step.fsm.action {
            self.commands.push((frame, target));
        }
    }

    /// Frames that got no prediction: rejected (NaN or out of range) or lost.
    pub fn unpredicted(&self) -> usize {
        self.intention.iter().filter(|i| i.is_none()).count()
    }
}

/// Runs one session through [`OnlineChain`] in this process. A frame the predictor rejects gets no
/// prediction, and the decision stage sees the gap, exactly as in the processes.
pub fn record_live(model: &Model, session: &reachcast_datasets::Session) -> LiveRecord {
    let mut record = LiveRecord::new(session.frames.len());
    let mut chain = OnlineChain::new(model);
    for (i, frame) in session.frames.iter().enumerate() {
        let stamp = Stamp {
            stream: 0,
            seq: i as u64,
        };
        if let Ok(step) = chain.step(stamp, frame) {
            record.record_prediction(i, &step.prediction);
            record.record_decision(i, &step.decision);
        }
    }
    record
}

/// The live block, running the stages in this process.
pub fn live(model: &Model, subjects: &[Subject]) -> Result<LiveReport, EvalError> {
    check_rates(model, subjects)?;
    let records: Vec<Vec<LiveRecord>> = subjects
        .iter()
        .map(|s| {
            s.sessions
                .iter()
                .map(|session| record_live(model, session))
                .collect()
        })
        .collect();
    score_live(model, subjects, &records)
}

/// Where a command to a target falls among the labelled movements of its session, and whether it
/// was right: the one rule by which `test-model`, `replay-eval` and the demo score commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Inside movement `movement`, towards its class, `after` frames after its onset.
    Right {
        /// Index of the movement.
        movement: usize,
        /// Frames from its onset to the command.
        after: usize,
    },
    /// Inside movement `movement`, which went to `class`.
    Wrong {
        /// Index of the movement.
        movement: usize,
        /// The class it went to.
        class: usize,
    },
    /// Outside every movement.
    Outside,
}

/// Judges a command to `target` at `frame` against `movements` (frames and class of each, in time
/// order).
pub fn judge(movements: &[(Range<usize>, usize)], frame: usize, target: usize) -> Verdict {
    match movements
        .iter()
        .position(|(frames, _)| frames.contains(&frame))
    {
        Some(movement) if movements[movement].1 == target => Verdict::Right {
            movement,
            after: frame - movements[movement].0.start,
        },
        Some(movement) => Verdict::Wrong {
            movement,
            class: movements[movement].1,
        },
        None => Verdict::Outside,
    }
}

/// The commands of one session against its labelled movements.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct CommandScore {
    /// Commands to a target.
    pub decisions: usize,
    /// Those that were right.
    pub correct: usize,
    /// Those outside every movement.
    pub outside: usize,
    /// Movements that got no command at all.
    pub missed: usize,
    /// Per right command, frames from the movement's onset.
    pub delays: Vec<usize>,
    /// Per movement whose first command was right, frames from its onset to that command: how
    /// long the movement waited for the robot to be sent its way. A segmented movement that
    /// spans two of the operator's (merged across a short pause) can take a second right command,
    /// which [`Self::delays`] counts from the first one's onset.
    pub first_right: Vec<usize>,
    /// Per right command, the movement it fell in and its frame.
    pub right: Vec<(usize, usize)>,
    /// Per class: commands that fell in a movement of that class, and the right ones.
    pub per_class: Vec<(usize, usize)>,
}

impl CommandScore {
    /// Scores `commands` (frame, target) against `movements` (frames, class) of `classes` classes.
    pub fn of(
        movements: &[(Range<usize>, usize)],
        commands: &[(usize, usize)],
        classes: usize,
    ) -> Self {
        let mut score = Self {
            per_class: vec![(0, 0); classes],
            ..Self::default()
        };
        let mut commanded = vec![false; movements.len()];
        for &(frame, target) in commands {
            score.decisions += 1;
            match judge(movements, frame, target) {
                Verdict::Right { movement, after } => {
                    if !commanded[movement] {
                        score.first_right.push(after);
                    }
                    commanded[movement] = true;
                    score.correct += 1;
                    score.delays.push(after);
                    score.right.push((movement, frame));
                    score.per_class[target].0 += 1;
                    score.per_class[target].1 += 1;
                }
                Verdict::Wrong { movement, class } => {
                    commanded[movement] = true;
                    score.per_class[class].0 += 1;
                }
                Verdict::Outside => score.outside += 1,
            }
        }
        score.missed = commanded.iter().filter(|c| !**c).count();
        score
    }
}

/// The frame at which the true forward movement that a segmented movement spans began: the
/// `forward` span of the session's trial that overlaps it most, where trials know it.
fn true_onset(session: &reachcast_datasets::Session, movement: &Range<usize>) -> Option<usize> {
    session
        .trials
        .iter()
        .filter_map(|t| t.forward.clone())
        .map(|f| (overlap(&f, movement), f.start))
        .filter(|&(overlap, _)| overlap > 0)
        .max_by_key(|&(overlap, _)| overlap)
        .map(|(_, start)| start)
}

/// The median of `v` (0 when empty), the mean of the two middle values for an even count.
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The live block from records, one per session of each subject.
pub fn score_live(
    model: &Model,
    subjects: &[Subject],
    records: &[Vec<LiveRecord>],
) -> Result<LiveReport, EvalError> {
    check_rates(model, subjects)?;
    let mut tally = vec![(0usize, 0usize); model.classes.len()];
    let (mut decisions, mut correct, mut outside, mut missed) = (0, 0, 0, 0);
    let (mut agree, mut frames, mut transitions, mut wrong) = (0usize, 0usize, 0usize, 0usize);
    let mut unpredicted = 0;
    let mut delays = Vec::new();
    let mut first_right = Vec::new();
    let mut true_delays: Vec<Option<f64>> = Vec::new();
    for (subject, records) in subjects.iter().zip(records) {
        let map = class_map(model, subject)?;
        let rate = subject.sample_rate_hz();
        for (index, record) in records.iter().enumerate() {
            let segmentation = &subject.segmentations[index];
            if record.intention.len() != segmentation.motion.len() {
                return Err(EvalError::RecordLength {
                    subject: subject.name.clone(),
                    session: subject.sessions[index].session,
                    recorded: record.intention.len(),
                    segmented: segmentation.motion.len(),
                });
            }
            let phase = phases(subject, index);
            frames += record.intention.len();
            unpredicted += record.unpredicted();
            // A frame with no prediction counts as REST.
            agree += record
                .intention
                .iter()
                .zip(&segmentation.motion)
                .filter(|&(i, &m)| (*i == Some(Intention::Motion)) == m)
                .count();
            transitions += record.transitions.len();
            wrong += record
                .transitions
                .iter()
                .filter(|&&(i, from, to)| !transition_fits(from, to, phase[i]))
                .count();
            let movements: Vec<(Range<usize>, usize)> = subject
                .movements
                .iter()
                .filter(|m| m.session == index)
                .map(|m| (m.frames.clone(), map[m.class]))
                .collect();
            let score = CommandScore::of(&movements, &record.commands, model.classes.len());
            decisions += score.decisions;
            correct += score.correct;
            outside += score.outside;
            missed += score.missed;
            delays.extend(score.delays.iter().map(|&d| d as f64 / rate * 1e3));
            first_right.extend(score.first_right.iter().map(|&d| d as f64 / rate * 1e3));
            true_delays.extend(score.right.iter().map(|&(m, frame)| {
                true_onset(&subject.sessions[index], &movements[m].0)
                    .map(|onset| (frame as f64 - onset as f64) / rate * 1e3)
            }));
            for (t, s) in tally.iter_mut().zip(&score.per_class) {
                t.0 += s.0;
                t.1 += s.1;
            }
        }
    }
    let (mean, std) = mean_std(&delays);
    let from_true: Option<Vec<f64>> = true_delays.into_iter().collect();
    let (true_mean, true_std) = match from_true {
        Some(d) if !d.is_empty() => {
            let (m, s) = mean_std(&d);
            (Some(m), Some(s))
        }
        _ => (None, None),
    };
    Ok(LiveReport {
        decisions,
        accuracy: if decisions > 0 {
            correct as f64 / decisions as f64
        } else {
            0.0
        },
        mean_decision_ms: mean,
        std_decision_ms: std,
        mean_from_true_onset_ms: true_mean,
        std_from_true_onset_ms: true_std,
        first_right: first_right.len(),
        mean_first_right_ms: mean_std(&first_right).0,
        median_first_right_ms: median(&mut first_right),
        outside_movements: outside,
        missed_movements: missed,
        unpredicted_frames: unpredicted,
        hmm_agreement: agree as f64 / frames.max(1) as f64,
        transitions,
        wrong_transitions: if transitions > 0 {
            wrong as f64 / transitions as f64
        } else {
            0.0
        },
        per_class: scores(model, &tally),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_movement_s_wait_is_its_first_command_s_when_that_is_right() {
        // Movement 0 (class 1): right at frame 12, right again at 60 (a second movement merged
        // into it); movement 1 (class 0): wrong at 105, then right at 110; movement 2: none.
        let movements = [(0..100, 1), (100..150, 0), (200..250, 2)];
        let commands = [(12, 1), (60, 1), (105, 1), (110, 0), (170, 2)];
        let sut = CommandScore::of(&movements, &commands, 3);
        assert_eq!(sut.delays, [12, 60, 10]);
        assert_eq!(sut.first_right, [12]);
        assert_eq!(
            (sut.decisions, sut.correct, sut.outside, sut.missed),
            (5, 3, 1, 1)
        );
        assert_eq!(sut.per_class, [(2, 1), (2, 2), (0, 0)]);
    }

    #[test]
    fn a_movement_started_from_on_target_fits_only_a_forward_phase() {
        use FsmState::*;
        for to in [EvidenceAccumulation, SendCommand] {
            assert!(transition_fits(OnTarget, to, Phase::Forward), "{to:?}");
            for phase in [Phase::Home, Phase::OnTarget, Phase::Back] {
                assert!(!transition_fits(OnTarget, to, phase), "{to:?} in {phase:?}");
            }
        }
        assert!(transition_fits(Home, SendCommand, Phase::Forward));
        assert!(!transition_fits(Home, SendCommand, Phase::Home));
    }

    #[test]
    fn the_median_takes_the_middle_or_the_mean_of_the_two_middle_values() {
        assert_eq!(median(&mut []), 0.0);
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
    }
}
