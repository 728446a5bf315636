//! What the monitor shows, folded from the messages it reads: no drawing here, so it is tested with
//! messages built in the test.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use reachcast_motion::decision::{DecisionStep, RestTail};
use reachcast_motion::evidence::{DecisionRule, EvidenceAccumulator, SumCriterion};
use reachcast_motion::fsm::FsmState;
use reachcast_motion::predictor::FramePrediction;
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotStatus};
use reachcast_shared_types::seam::{Pose, RobotFault, RobotState};

/// Transitions the history keeps.
pub const HISTORY: usize = 12;

/// The window the frame rate and the latency percentiles are taken over.
pub const WINDOW: Duration = Duration::from_secs(10);

/// Predictions held while their FSM status has not been read: a lock-step replay sends ~3000 a
/// second, and the monitor reads ten times a second.
const PENDING: usize = 1024;

/// A stage whose latency is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// The predictor's step: frame received → prediction sent.
    PredictorStep,
    /// The FSM's step: prediction received → status sent.
    FsmStep,
    /// Frame sampled → prediction received by the FSM.
    SensorToFsm,
    /// Frame sampled → the robot driver took the command it triggered.
    SensorToRobot,
}

impl Stage {
    /// Every stage, in chain order.
    pub const ALL: [Stage; 4] = [
        Stage::PredictorStep,
        Stage::FsmStep,
        Stage::SensorToFsm,
        Stage::SensorToRobot,
    ];

    /// Its place in [`Self::ALL`].
    fn index(self) -> usize {
        self as usize
    }

    /// Its name on the screen.
    pub fn name(self) -> &'static str {
        match self {
            Stage::PredictorStep => "predictor step",
            Stage::FsmStep => "fsm step",
            Stage::SensorToFsm => "sensor → fsm",
            Stage::SensorToRobot => "sensor → robot command",
        }
    }
}

/// Latencies of the last [`WINDOW`], in two halves: the current one fills while the older is
/// still shown, and the older is dropped when the current one is half a window old.
#[derive(Debug, Clone)]
struct Window {
    halves: [Histogram<u64>; 2],
    started: Instant,
}

impl Window {
    fn new(now: Instant) -> Self {
        let histogram = || Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid bounds");
        Self {
            halves: [histogram(), histogram()],
            started: now,
        }
    }

    /// Drops what is older than the window: the older half once the current one is half a
    /// window old, both after a whole window.
    fn expire(&mut self, now: Instant) {
        let age = now.duration_since(self.started);
        if age > WINDOW / 2 {
            if age > WINDOW {
                self.halves[1].reset();
            }
            self.halves.swap(0, 1);
            self.halves[1].reset();
            self.started = now;
        }
    }

    fn record(&mut self, ns: u64, now: Instant) {
        self.expire(now);
        self.halves[1].saturating_record(ns.max(1));
    }

    /// `(count, p50, p99, p99.9)` in ns over both halves.
    fn percentiles(&self) -> Option<(u64, u64, u64, u64)> {
        let mut all = self.halves[0].clone();
        all.add(&self.halves[1]).ok()?;
        (!all.is_empty()).then(|| {
            (
                all.len(),
                all.value_at_quantile(0.5),
                all.value_at_quantile(0.99),
                all.value_at_quantile(0.999),
            )
        })
    }
}

/// A transition of the FSM and when the monitor read it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// The frame it happened at.
    pub seq: u64,
    /// From.
    pub from: FsmState,
    /// To.
    pub to: FsmState,
    /// The class commanded with it, if a command went out.
    pub target: Option<usize>,
    /// When the monitor read it.
    pub read: Instant,
}

/// What the robot driver last said.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Robot {
    /// Its state.
    pub state: RobotState,
    /// The pose it is at or moving to.
    pub pose: Pose,
    /// Why it is faulted.
    pub fault: Option<RobotFault>,
}

/// Everything on the screen; see the module's documentation.
#[derive(Debug, Clone)]
pub struct Board {
    /// The model's class names.
    pub classes: Vec<String>,
    /// The model's stopping rule: the two thresholds.
    pub rule: DecisionRule,
    /// The FSM's state, once a status came.
    pub state: Option<FsmState>,
    /// The last transitions, newest first.
    pub history: VecDeque<Transition>,
    /// The last prediction: P(MOTION), the HMM's state and `ρ̃`.
    pub prediction: Option<FramePrediction>,
    /// `α̃` of the current (or last) accumulation.
    pub evidence: Vec<f64>,
    /// `C_r` of it, as the FSM computed it.
    pub ratio: f64,
    /// `C_s` of it under the model's criterion.
    pub sum: f64,
    /// Whether every sample of the accumulation was seen (the monitor may miss messages).
    pub evidence_whole: bool,
    /// What the robot driver last said.
    pub robot: Option<Robot>,
    /// Messages that did not decode.
    pub undecodable: u64,
    /// Predictions for another number of classes than the model's: the monitor was given another
    /// model than the launch runs.
    pub other_model: u64,
    accumulator: EvidenceAccumulator,
    /// The REST predictions the FSM's next accumulation will start with, as its own.
    tail: RestTail,
    pending: VecDeque<(u64, u64, FramePrediction)>,
    stages: [Window; 4],
    /// The `t_sensor_ns` of the statuses of the last [`WINDOW`]: the frame rate as the sensor sent.
    statuses: VecDeque<u64>,
    last_command_seq: Option<u64>,
    last_read: Option<Instant>,
}

impl Board {
    /// An empty board for a launch of a model of these classes and stopping rule.
    pub fn new(classes: Vec<String>, rule: DecisionRule, now: Instant) -> Self {
        let n = classes.len();
        Self {
            classes,
            rule,
            state: None,
            history: VecDeque::with_capacity(HISTORY),
            prediction: None,
            evidence: vec![1.0 / n as f64; n],
            ratio: 0.0,
            sum: 0.0,
            evidence_whole: true,
            robot: None,
            undecodable: 0,
            other_model: 0,
            accumulator: rule.accumulator(n),
            tail: RestTail::new(rule.lookback),
            pending: VecDeque::with_capacity(PENDING),
            stages: std::array::from_fn(|_| Window::new(now)),
            statuses: VecDeque::new(),
            last_command_seq: None,
            last_read: None,
        }
    }

    fn record(&mut self, stage: Stage, from_ns: u64, to_ns: u64, now: Instant) {
        if let Some(ns) = to_ns.checked_sub(from_ns) {
            self.stages[stage.index()].record(ns, now);
        }
    }

    /// A prediction read at `now`.
    pub fn prediction(&mut self, message: &Prediction, now: Instant) {
        self.last_read = Some(now);
        let Ok(prediction) = FramePrediction::try_from(message) else {
            self.undecodable += 1;
            return;
        };
        if prediction.classes != self.classes.len() {
            self.other_model += 1;
            return;
        }
        self.record(
            Stage::PredictorStep,
            message.t_received_ns,
            message.t_sent_ns,
            now,
        );
        if self.pending.len() == PENDING {
            self.pending.pop_front();
        }
        self.pending
            .push_back((message.stream, message.seq, prediction));
        self.prediction = Some(prediction);
    }

    /// An FSM status read at `now`: its state, its transition, and the evidence of the prediction
    /// it stepped on.
    pub fn status(&mut self, message: &FsmStatus, now: Instant) {
        self.last_read = Some(now);
        let Ok(step) = DecisionStep::try_from(message) else {
            self.undecodable += 1;
            return;
        };
        self.record(
            Stage::FsmStep,
            message.t_received_ns,
            message.t_sent_ns,
            now,
        );
        self.record(
            Stage::SensorToFsm,
            message.t_sensor_ns,
            message.t_received_ns,
            now,
        );
        let window = WINDOW.as_nanos() as u64;
        self.statuses.push_back(message.t_sensor_ns);
        while self.statuses.front().is_some_and(|&t| {
            message.t_sensor_ns.saturating_sub(t) > window || t > message.t_sensor_ns
        }) {
            self.statuses.pop_front();
        }
        while self
            .pending
            .front()
            .is_some_and(|&(stream, seq, _)| stream != message.stream || seq < message.seq)
        {
            self.pending.pop_front();
        }
        let stepped_on = self
            .pending
            .front()
            .filter(|&&(_, seq, _)| seq == message.seq)
            .map(|&(_, _, p)| p);
        self.accumulate(&step, stepped_on);
        self.state = Some(step.fsm.to);
        if step.fsm.from != step.fsm.to {
            if self.history.len() == HISTORY {
                self.history.pop_back();
            }
            self.history.push_front(Transition {
                seq: message.seq,
                from: step.fsm.from,
                to: step.fsm.to,
                target: match step.fsm.action {
                    Some(reachcast_motion::fsm::Action::GoTo { target }) => Some(target),
                    _ => None,
                },
                read: now,
            });
        }
    }

    /// Follows the FSM's accumulation with the predictions it stepped on.
    fn accumulate(&mut self, step: &DecisionStep, prediction: Option<FramePrediction>) {
        // As `Fsm::accumulates`: the FSM starts its evidence over on the step that starts an
        // accumulation, on the REST just before it (the rule's lookback), and adds to it in
        // EvidenceAccumulation; other steps repeat the last count. A prediction missed outside
        // an accumulation leaves the next one's start unknown, and its count then disagrees.
        let starts = step.fsm.started_accumulation();
        if !(starts || step.fsm.from == FsmState::EvidenceAccumulation) {
            match prediction {
                Some(p) => self.tail.observe(&p),
                None => self.tail.clear(),
            }
            return;
        }
        if starts {
            self.accumulator.reset();
            self.tail.drain_into(&mut self.accumulator);
            self.evidence_whole = true;
        }
        match prediction {
            Some(p) if step.samples == self.accumulator.samples() + 1 => {
                self.accumulator
                    .push(&p.posteriors[..p.classes], p.log_likelihood_total);
            }
            _ => self.evidence_whole = false,
        }
        self.accumulator.normalised(&mut self.evidence);
        self.ratio = step.ratio;
        self.sum = match (self.evidence_whole, self.rule.sum_criterion) {
            (true, criterion) => self.accumulator.sum(criterion),
            (false, SumCriterion::SampleCount) => step.samples as f64,
            // The likelihood mass of the samples missed is not known.
            (false, SumCriterion::LikelihoodMass) => f64::NAN,
        };
    }

    /// What the robot driver said, read at `now`.
    pub fn robot(&mut self, message: &RobotStatus, now: Instant) {
        self.last_read = Some(now);
        let (Ok(state), Ok(pose), Ok(fault)) = (message.state(), message.pose(), message.fault())
        else {
            self.undecodable += 1;
            return;
        };
        self.robot = Some(Robot { state, pose, fault });
        if let Some(taken) = message.last_command()
            && self.last_command_seq != Some(taken.seq)
        {
            self.last_command_seq = Some(taken.seq);
            self.record(
                Stage::SensorToRobot,
                taken.t_sensor_ns,
                taken.t_received_ns,
                now,
            );
        }
    }

    /// Frames a second over the last [`WINDOW`] of frames (one FSM status per frame, timed by
    /// when each frame was sampled), once two came.
    pub fn frames_per_second(&self) -> Option<f64> {
        let (first, last) = (self.statuses.front()?, self.statuses.back()?);
        let span = last.saturating_sub(*first) as f64 / 1e9;
        (self.statuses.len() > 1 && span > 0.0).then(|| (self.statuses.len() - 1) as f64 / span)
    }

    /// `(count, p50, p99, p99.9)` of a stage over the last [`WINDOW`], ns.
    pub fn latency(&self, stage: Stage) -> Option<(u64, u64, u64, u64)> {
        self.stages[stage.index()].percentiles()
    }

    /// Forgets latencies older than [`WINDOW`] at `now`, and the frame rate after a [`WINDOW`]
    /// of silence: what a stopped launch leaves is not shown as current.
    pub fn expire(&mut self, now: Instant) {
        for window in &mut self.stages {
            window.expire(now);
        }
        if self.silent_for(now).is_some_and(|d| d > WINDOW) {
            self.statuses.clear();
        }
    }

    /// How long since the last message, at `now`: the launch may have stopped.
    pub fn silent_for(&self, now: Instant) -> Option<Duration> {
        self.last_read.map(|t| now.duration_since(t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachcast_motion::MAX_CLASSES;
    use reachcast_motion::fsm::{Action, FsmStep, Intention};
    use reachcast_motion::online::Stamp;
    use reachcast_shared_types::seam::FrameOrigin;

    /// Frames 10 ms apart, as the sensor sends them.
    const TEN_MS: u64 = 10_000_000;

    fn origin(seq: u64) -> FrameOrigin {
        FrameOrigin {
            stamp: Stamp { stream: 1, seq },
            t_sensor_ns: TEN_MS * seq,
        }
    }

    fn prediction(seq: u64, posteriors: [f64; 4]) -> Prediction {
        prediction_of(seq, Intention::Motion, posteriors)
    }

    fn prediction_of(seq: u64, intention: Intention, posteriors: [f64; 4]) -> Prediction {
        let mut all = [0.0; MAX_CLASSES];
        all[..4].copy_from_slice(&posteriors);
        let mut p = Prediction::new(
            origin(seq),
            1,
            TEN_MS * seq + 100,
            &FramePrediction {
                p_motion: 0.9,
                intention,
                intention_feature: 0.2,
                classes: 4,
                posteriors: all,
                log_likelihood_total: 0.0,
            },
        );
        p.t_sent_ns = TEN_MS * seq + 150;
        p
    }

    fn status(
        seq: u64,
        from: FsmState,
        to: FsmState,
        samples: usize,
        action: Option<Action>,
    ) -> FsmStatus {
        let mut s = FsmStatus::new(
            origin(seq),
            TEN_MS * seq + 200,
            &DecisionStep {
                fsm: FsmStep { from, to, action },
                samples,
                prediction: 0,
                ratio: 0.5,
            },
        );
        s.t_sent_ns = TEN_MS * seq + 230;
        s
    }

    #[test]
    fn follows_the_fsm_its_accumulated_evidence_and_the_latency_of_each_stage() {
        let start = Instant::now();
        let mut sut = Board::new(
            reachcast_datasets::class_names(4),
            DecisionRule::new(0.8, 40.0),
            start,
        );
        let at = |ms: u64| start + Duration::from_millis(ms);
        use FsmState::*;
        sut.prediction(&prediction(0, [0.7, 0.1, 0.1, 0.1]), at(0));
        sut.prediction(&prediction(1, [0.1, 0.7, 0.1, 0.1]), at(0));
        sut.prediction(&prediction(2, [0.1, 0.7, 0.1, 0.1]), at(0));
        sut.status(&status(0, Home, EvidenceAccumulation, 1, None), at(10));
        sut.status(
            &status(1, EvidenceAccumulation, EvidenceAccumulation, 2, None),
            at(20),
        );
        sut.status(
            &status(
                2,
                EvidenceAccumulation,
                SendCommand,
                3,
                Some(Action::GoTo { target: 1 }),
            ),
            at(30),
        );
        assert_eq!(sut.state, Some(SendCommand));
        assert!(sut.evidence_whole);
        let expected = [0.9 / 3.0, 1.5 / 3.0, 0.3 / 3.0, 0.3 / 3.0];
        for (e, x) in sut.evidence.iter().zip(expected) {
            assert!((e - x).abs() < 1e-12, "{:?}", sut.evidence);
        }
        assert_eq!(sut.sum, 3.0, "the paper's C_s counts the samples");
        let history: Vec<(FsmState, FsmState, Option<usize>)> = sut
            .history
            .iter()
            .map(|t| (t.from, t.to, t.target))
            .collect();
        assert_eq!(
            history,
            [
                (EvidenceAccumulation, SendCommand, Some(1)),
                (Home, EvidenceAccumulation, None)
            ]
        );
        assert_eq!(sut.latency(Stage::PredictorStep).unwrap().1, 50);
        assert_eq!(sut.latency(Stage::FsmStep).unwrap().1, 30);
        let (count, p50, ..) = sut.latency(Stage::SensorToFsm).unwrap();
        assert_eq!((count, p50), (3, 200));
        assert!(sut.latency(Stage::SensorToRobot).is_none());
        let fps = sut.frames_per_second().unwrap();
        assert!((fps - 100.0).abs() < 1e-9, "{fps}");

        // A status whose prediction the monitor missed: the evidence is marked partial.
        sut.status(&status(5, Home, EvidenceAccumulation, 1, None), at(40));
        assert!(!sut.evidence_whole);
        sut.robot(
            &RobotStatus::new(None, RobotState::Moving, Pose::Target(1)),
            at(50),
        );
        assert_eq!(
            sut.robot,
            Some(Robot {
                state: RobotState::Moving,
                pose: Pose::Target(1),
                fault: None
            })
        );
        assert_eq!(sut.silent_for(at(1050)), Some(Duration::from_secs(1)));
        sut.expire(at(50) + WINDOW * 2);
        assert!(
            sut.latency(Stage::FsmStep).is_none(),
            "a window later, nothing is current"
        );
        assert!(sut.frames_per_second().is_none());
    }

    #[test]
    fn an_accumulation_starts_on_the_rest_the_rules_lookback_holds_as_the_fsms_does() {
        use FsmState::*;
        let start = Instant::now();
        let rule = DecisionRule {
            lookback: 2,
            ..DecisionRule::new(0.8, 40.0)
        };
        let mut sut = Board::new(reachcast_datasets::class_names(4), rule, start);
        let rest = [
            [0.1, 0.7, 0.1, 0.1],
            [0.7, 0.1, 0.1, 0.1],
            [0.7, 0.1, 0.1, 0.1],
        ];
        for (seq, posteriors) in (0..).zip(rest) {
            sut.prediction(&prediction_of(seq, Intention::Rest, posteriors), start);
            sut.status(&status(seq, Home, Home, 0, None), start);
        }
        // The newest two REST samples and the onset's.
        sut.prediction(&prediction(3, [0.1, 0.1, 0.1, 0.7]), start);
        sut.status(&status(3, Home, EvidenceAccumulation, 3, None), start);
        assert!(sut.evidence_whole);
        for (e, x) in sut.evidence.iter().zip([1.5, 0.3, 0.3, 0.9]) {
            assert!((e - x / 3.0).abs() < 1e-12, "{:?}", sut.evidence);
        }
        // A REST prediction missed (6) among those the next onset looks back on: the FSM starts
        // on 6 and 7, which the board cannot, so it says the evidence is partial rather than
        // start on 5 and 7.
        let steps = [
            (4, EvidenceAccumulation, Home),
            (5, Home, Home),
            (7, Home, Home),
        ];
        for (seq, from, to) in steps {
            sut.prediction(&prediction_of(seq, Intention::Rest, rest[0]), start);
            sut.status(&status(seq, from, to, 4, None), start);
            if seq == 5 {
                sut.status(&status(6, Home, Home, 4, None), start);
            }
        }
        sut.prediction(&prediction(8, [0.1, 0.1, 0.1, 0.7]), start);
        sut.status(&status(8, Home, EvidenceAccumulation, 3, None), start);
        assert!(!sut.evidence_whole);
    }

    #[test]
    fn each_accumulation_starts_over_even_after_one_of_a_single_sample_or_from_on_target() {
        use FsmState::*;
        let start = Instant::now();
        let mut sut = Board::new(
            reachcast_datasets::class_names(4),
            DecisionRule::new(0.8, 40.0),
            start,
        );
        let go = Some(Action::GoTo { target: 0 });
        sut.prediction(&prediction(0, [0.7, 0.1, 0.1, 0.1]), start);
        sut.status(&status(0, Home, SendCommand, 1, go), start);
        // On target, back and home: the statuses repeat the last accumulation's count.
        sut.status(&status(1, SendCommand, OnTarget, 1, None), start);
        sut.status(&status(2, OnTarget, BackMovement, 1, None), start);
        sut.status(&status(3, BackMovement, Home, 1, None), start);
        sut.prediction(&prediction(4, [0.1, 0.1, 0.1, 0.7]), start);
        sut.status(&status(4, Home, EvidenceAccumulation, 1, None), start);
        assert!((sut.evidence[3] - 0.7).abs() < 1e-12, "{:?}", sut.evidence);
        assert!(sut.evidence_whole);
        // A continuous task's next movement starts from On Target, and starts over too.
        sut.status(&status(5, EvidenceAccumulation, SendCommand, 1, go), start);
        sut.status(&status(6, SendCommand, OnTarget, 1, None), start);
        sut.prediction(&prediction(7, [0.1, 0.7, 0.1, 0.1]), start);
        sut.status(&status(7, OnTarget, EvidenceAccumulation, 1, None), start);
        assert!((sut.evidence[1] - 0.7).abs() < 1e-12, "{:?}", sut.evidence);
        assert!(sut.evidence_whole);
        // A prediction of another model's classes is not taken.
        let other = Prediction::new(
            origin(5),
            1,
            0,
            &FramePrediction {
                p_motion: 0.9,
                intention: Intention::Motion,
                intention_feature: 0.2,
                classes: 8,
                posteriors: [0.125; MAX_CLASSES],
                log_likelihood_total: 0.0,
            },
        );
        sut.prediction(&other, start);
        assert_eq!(sut.other_model, 1);
    }
}
