//! The five-state machine that turns intention and direction into robot commands.
//!
//! ```text
//!            MOTION                    T (decision l)
//!   Home ───────────▶ EvidenceAccumulation ───────────▶ SendCommand ──(next step)──▶ OnTarget
//!    ▲                 │  a(0): REST × X → Home          emits "go to l"               │
//!    │                 └─ b(1): MOTION × Y, no decision ──────────────────────────────▶│
//!    │                                                                                 │ arrived: REST × X,
//!    │  a(0): REST × X                                                                 │ then a(1): MOTION × X
//!    └──────────────────────────── BackMovement ◀───────────────────────────────────────┘ emits "go home"
//! ```
//!
//! That is the paper's protocol ([`FsmMode::OutAndBack`]). In a continuous task
//! ([`FsmMode::EveryMovement`]) every movement goes to a target: On Target, once arrived, goes to
//! Evidence Accumulation on the first MOTION sample, as Home does, and Back Movement is never
//! entered.
//!
//! Counts are of consecutive samples within the current state (every state change restarts them).
//! Two choices where the paper's text is silent:
//! - On Target is entered while the forward movement may still be going on (a command is sent early,
//!   within its first fifth). It only arms a(1) once the subject has arrived, i.e. after X REST samples;
//!   otherwise the tail of the forward movement would read as the start of the way back.
//! - Home → EvidenceAccumulation happens on the first MOTION sample, and that sample's decision is
//!   evaluated in the same step, so evidence from the very first sample can trigger a command.
//!   Within EvidenceAccumulation a decision takes precedence over a(0) and b(1).
//!
//! A command to a target is only ever emitted on leaving EvidenceAccumulation.

/// State of the machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum FsmState {
    /// The subject rests at home; the robot keeps its state.
    Home,
    /// The subject moves towards a target; evidence accumulates.
    EvidenceAccumulation,
    /// A decision was made; the command goes out (lasts one step).
    SendCommand,
    /// The subject is at (or still reaching) the target; the robot keeps its state.
    OnTarget,
    /// The subject moves back home; so does the robot.
    BackMovement,
}

impl FsmState {
    /// All states, in the order of a movement.
    pub const ALL: [FsmState; 5] = [
        FsmState::Home,
        FsmState::EvidenceAccumulation,
        FsmState::SendCommand,
        FsmState::OnTarget,
        FsmState::BackMovement,
    ];
}

/// Output of motion intention for one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Intention {
    /// HMM state REST.
    Rest,
    /// HMM state MOTION.
    Motion,
}

impl Intention {
    /// The more probable state given P(MOTION).
    #[inline]
    pub fn of(p_motion: f64) -> Self {
        if p_motion > 0.5 {
            Intention::Motion
        } else {
            Intention::Rest
        }
    }
}

/// What the robot is told.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Action {
    /// Go to the taught pose of target (class) `target`.
    GoTo {
        /// Class index.
        target: usize,
    },
    /// Go to the home pose.
    GoHome,
}

/// Which movements are reaches to a target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FsmMode {
    /// The paper's protocol: home → target, rest, target → home. After On Target the next
    /// movement is the way back (Back Movement, "go home").
    #[default]
    OutAndBack,
    /// A continuous task (pick, carry, place, …): every movement goes to a target. After On Target
    /// the next movement's first MOTION sample starts a new Evidence Accumulation, as Home's does,
    /// and the robot follows from target to target.
    EveryMovement,
}

impl FsmMode {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            FsmMode::OutAndBack => "out-and-back",
            FsmMode::EveryMovement => "every-movement",
        }
    }
}

/// X and Y of the paper, in samples, and which movements are reaches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct FsmParams {
    /// Consecutive samples of one HMM state that a(0) and a(1) need.
    pub x: usize,
    /// MOTION samples without a decision after which b(1) gives up to On Target.
    pub y: usize,
    /// The task's alternation; model files without one have the paper's.
    #[serde(default)]
    pub mode: FsmMode,
}

/// FSM counts that the machine cannot run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FsmParamsError {
    /// X or Y is zero: a state would be left on no evidence at all.
    #[error("FSM counts must be at least 1 (X = {x}, Y = {y})")]
    ZeroCount {
        /// X as given.
        x: usize,
        /// Y as given.
        y: usize,
    },
}

impl FsmParams {
    /// X and Y for the paper's out-and-back protocol.
    pub const fn new(x: usize, y: usize) -> Self {
        Self {
            x,
            y,
            mode: FsmMode::OutAndBack,
        }
    }

    /// Checks that both counts are at least 1; used on models read from disk too.
    pub fn validate(&self) -> Result<(), FsmParamsError> {
        if self.x == 0 || self.y == 0 {
            return Err(FsmParamsError::ZeroCount {
                x: self.x,
                y: self.y,
            });
        }
        Ok(())
    }
}

/// One step's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FsmStep {
    /// State before the step.
    pub from: FsmState,
    /// State after the step.
    pub to: FsmState,
    /// What the robot is told in this step, if anything.
    pub action: Option<Action>,
}

impl FsmStep {
    /// Whether this step began an Evidence Accumulation, read from its states alone (for those who
    /// see the steps, not the FSM): it left Home, or left On Target for Evidence Accumulation or,
    /// on a first sample that decides, straight for Send Command. Only the step that starts an
    /// accumulation does either.
    pub fn started_accumulation(&self) -> bool {
        match self.from {
            FsmState::Home => self.to != FsmState::Home,
            FsmState::OnTarget => matches!(
                self.to,
                FsmState::EvidenceAccumulation | FsmState::SendCommand
            ),
            _ => false,
        }
    }
}

/// The state machine.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fsm {
    params: FsmParams,
    state: FsmState,
    rest_run: usize,
    motion_run: usize,
    undecided_motion: usize,
    arrived: bool,
}

impl Fsm {
    /// A machine at Home.
    pub fn new(params: FsmParams) -> Self {
        Self {
            params,
            state: FsmState::Home,
            rest_run: 0,
            motion_run: 0,
            undecided_motion: 0,
            arrived: false,
        }
    }

    /// The current state.
    pub fn state(&self) -> FsmState {
        self.state
    }

    /// The parameters.
    pub fn params(&self) -> FsmParams {
        self.params
    }

    /// Back to Home with every count cleared: after a fault, nothing old can lead to a command.
    pub fn reset(&mut self) {
        *self = Self::new(self.params);
    }

    /// Whether a step with this intention accumulates evidence: in EvidenceAccumulation, or entering
    /// it.
    pub fn accumulates(&self, intention: Intention) -> bool {
        self.state == FsmState::EvidenceAccumulation || self.starts_accumulation(intention)
    }

    /// Whether this intention starts an Evidence Accumulation: the first MOTION sample at Home, or
    /// (in [`FsmMode::EveryMovement`]) on target once arrived.
    fn starts_accumulation(&self, intention: Intention) -> bool {
        intention == Intention::Motion
            && match self.state {
                FsmState::Home => true,
                FsmState::OnTarget => self.arrived && self.params.mode == FsmMode::EveryMovement,
                _ => false,
            }
    }

    /// When a step with this intention and no decision leaves Evidence Accumulation — its REST × X
    /// (a(0), to Home) or MOTION × Y (b(1), to On Target): the movement ends undecided — the
    /// MOTION samples the accumulation held, this step's included; `None` while it goes on, and
    /// outside it. [`Self::step`] leaves by this test, so the two cannot disagree.
    pub fn ends_accumulation(&self, intention: Intention) -> Option<usize> {
        let (rest, undecided) = if self.starts_accumulation(intention) {
            (0, 0)
        } else if self.state == FsmState::EvidenceAccumulation {
            (self.rest_run, self.undecided_motion)
        } else {
            return None;
        };
        match intention {
            Intention::Rest => (rest + 1 >= self.params.x).then_some(undecided),
            Intention::Motion => (undecided + 1 >= self.params.y).then_some(undecided + 1),
        }
    }

    fn enter(&mut self, state: FsmState) {
        self.state = state;
        self.rest_run = 0;
        self.motion_run = 0;
        self.undecided_motion = 0;
        self.arrived = false;
    }

    /// One sample: the HMM's intention and, if rule T holds on the evidence accumulated so far, the
    /// decided class (ignored outside evidence accumulation).
    pub fn step(&mut self, intention: Intention, decision: Option<usize>) -> FsmStep {
        let from = self.state;
        let undecided_end = self.ends_accumulation(intention);
        if self.starts_accumulation(intention) {
            self.enter(FsmState::EvidenceAccumulation);
        }
        match intention {
            Intention::Rest => {
                self.rest_run += 1;
                self.motion_run = 0;
            }
            Intention::Motion => {
                self.motion_run += 1;
                self.rest_run = 0;
            }
        }
        let x = self.params.x;
        let mut action = None;
        match self.state {
            FsmState::Home => {}
            FsmState::EvidenceAccumulation => {
                if intention == Intention::Motion {
                    self.undecided_motion += 1;
                }
                if let Some(target) = decision {
                    self.enter(FsmState::SendCommand);
                    action = Some(Action::GoTo { target });
                } else if undecided_end.is_some() {
                    // a(0) on REST × X, b(1) on MOTION × Y.
                    self.enter(match intention {
                        Intention::Rest => FsmState::Home,
                        Intention::Motion => FsmState::OnTarget,
                    });
                }
            }
            FsmState::SendCommand => self.enter(FsmState::OnTarget),
            FsmState::OnTarget => {
                if !self.arrived && self.rest_run >= x {
                    self.arrived = true;
                } else if self.arrived && self.motion_run >= x {
                    self.enter(FsmState::BackMovement);
                    action = Some(Action::GoHome);
                }
            }
            FsmState::BackMovement => {
                if self.rest_run >= x {
                    self.enter(FsmState::Home);
                }
            }
        }
        FsmStep {
            from,
            to: self.state,
            action,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use FsmState::*;
    use Intention::{Motion as M, Rest as R};
    use proptest::prelude::*;

    const PARAMS: FsmParams = FsmParams::new(3, 5);

    type Inputs = Vec<(Intention, Option<usize>)>;
    type Row = (
        &'static str,
        Inputs,
        Intention,
        Option<usize>,
        FsmState,
        Option<Action>,
    );

    /// Drives a fresh machine through `inputs` and returns it.
    fn after(inputs: &[(Intention, Option<usize>)]) -> Fsm {
        let mut sut = Fsm::new(PARAMS);
        for &(i, d) in inputs {
            sut.step(i, d);
        }
        sut
    }

    #[test]
    fn every_transition_of_the_table_happens_on_its_input() {
        let rest = |n| vec![(R, None); n];
        let motion = |n| vec![(M, None); n];
        let cat = |parts: &[Inputs]| parts.concat();
        let on_target = cat(&[motion(1), vec![(M, Some(2))], motion(1)]);
        let arrived = cat(&[on_target.clone(), rest(3)]);
        let back = cat(&[arrived.clone(), motion(3)]);
        // (name, history, input, decision, expected state, expected action)
        #[rustfmt::skip]
        let table: Vec<Row> = vec![
            ("Home stays on REST", vec![], R, None, Home, None),
            ("Home ignores a decision on REST", vec![], R, Some(1), Home, None),
            ("Home → EA on MOTION", vec![], M, None, EvidenceAccumulation, None),
            ("Home → SC when the first sample decides", vec![], M, Some(1), SendCommand, Some(Action::GoTo { target: 1 })),
            ("EA stays while undecided", motion(1), M, None, EvidenceAccumulation, None),
            ("EA → SC on t(r,s)", motion(2), M, Some(3), SendCommand, Some(Action::GoTo { target: 3 })),
            ("EA → SC on t(r,s) even at REST", motion(2), R, Some(0), SendCommand, Some(Action::GoTo { target: 0 })),
            ("EA stays on REST shorter than X", cat(&[motion(1), rest(1)]), R, None, EvidenceAccumulation, None),
            ("EA → Home on a(0)", cat(&[motion(1), rest(2)]), R, None, Home, None),
            ("EA: a MOTION sample restarts a(0)", cat(&[motion(1), rest(2)]), M, None, EvidenceAccumulation, None),
            ("EA stays before Y", motion(3), M, None, EvidenceAccumulation, None),
            ("EA → OT on b(1)", motion(4), M, None, OnTarget, None),
            ("SC → OT unconditionally", cat(&[motion(1), vec![(M, Some(2))]]), R, Some(1), OnTarget, None),
            ("OT ignores decisions and MOTION before arrival", on_target.clone(), M, Some(1), OnTarget, None),
            ("OT: arrived, MOTION shorter than X", cat(&[arrived.clone(), motion(2)]), R, None, OnTarget, None),
            ("OT → BM on a(1) after arrival", cat(&[arrived.clone(), motion(2)]), M, None, BackMovement, Some(Action::GoHome)),
            ("BM stays on MOTION", back.clone(), M, None, BackMovement, None),
            ("BM stays on REST shorter than X", cat(&[back.clone(), rest(2)]), M, None, BackMovement, None),
            ("BM → Home on a(0)", cat(&[back.clone(), rest(2)]), R, Some(1), Home, None),
        ];
        for (name, history, input, decision, state, action) in table {
            let mut sut = after(&history);
            let step = sut.step(input, decision);
            assert_eq!((step.to, step.action), (state, action), "{name}");
            assert_eq!(sut.state(), state, "{name}");
        }
    }

    #[test]
    fn in_a_continuous_task_every_movement_after_arrival_starts_a_new_accumulation() {
        let params = FsmParams {
            mode: FsmMode::EveryMovement,
            ..PARAMS
        };
        let mut sut = Fsm::new(params);
        let mut run = |inputs: &[(Intention, Option<usize>)]| {
            inputs
                .iter()
                .map(|&(i, d)| {
                    let accumulates = sut.accumulates(i);
                    (sut.step(i, d), accumulates)
                })
                .collect::<Vec<_>>()
        };
        // A reach decided on its second sample, then on target: MOTION before arrival is the tail
        // of the reach and starts nothing.
        let first = run(&[(M, None), (M, Some(2)), (M, None), (M, Some(1))]);
        assert_eq!(first[1].0.action, Some(Action::GoTo { target: 2 }));
        assert_eq!((first[3].0.to, first[3].1), (OnTarget, false));
        // Arrived after X = 3 REST samples; the next MOTION sample starts the next reach's evidence
        // and can decide at once.
        let second = run(&[(R, None), (R, None), (R, None), (M, Some(0))]);
        assert!(second[..3].iter().all(|(s, a)| s.to == OnTarget && !a));
        assert_eq!(
            (
                second[3].0.from,
                second[3].0.to,
                second[3].0.action,
                second[3].1
            ),
            (
                OnTarget,
                SendCommand,
                Some(Action::GoTo { target: 0 }),
                true
            )
        );
        // Never a way back: MOTION × X after arrival is the next reach, not Back Movement.
        let third = run(&[
            (M, None),
            (R, None),
            (R, None),
            (R, None),
            (M, None),
            (M, None),
            (M, None),
        ]);
        assert!(
            third
                .iter()
                .all(|(s, _)| s.to != BackMovement && s.action != Some(Action::GoHome))
        );
        assert_eq!(third[4].0.to, EvidenceAccumulation);
    }

    #[test]
    fn reset_returns_home_and_forgets_the_counts() {
        let mut sut = after(&[(M, None), (M, None), (M, None), (M, None)]);
        sut.reset();
        assert_eq!(sut.state(), Home);
        // The undecided count starts over: Y more MOTION samples are needed to give up.
        for _ in 0..4 {
            assert_eq!(sut.step(M, None).to, EvidenceAccumulation);
        }
        assert_eq!(sut.step(M, None).to, OnTarget);
    }

    #[test]
    fn a_zero_x_or_y_is_refused() {
        assert_eq!(
            FsmParams::new(0, 3).validate(),
            Err(FsmParamsError::ZeroCount { x: 0, y: 3 })
        );
        assert_eq!(
            FsmParams::new(2, 0).validate(),
            Err(FsmParamsError::ZeroCount { x: 2, y: 0 })
        );
        assert_eq!(PARAMS.validate(), Ok(()));
    }

    proptest! {
        #[test]
        fn commands_come_only_out_of_evidence_accumulation(
            inputs in prop::collection::vec((any::<bool>(), prop::option::of(0usize..8)), 0..400),
            x in 1usize..6,
            y in 1usize..12,
        ) {
            let mut sut = Fsm::new(FsmParams::new(x, y));
            for (motion, decision) in inputs {
                let intention = if motion { M } else { R };
                let was_accumulating = sut.accumulates(intention);
                let step = sut.step(intention, decision);
                match step.action {
                    Some(Action::GoTo { target }) => {
                        prop_assert!(was_accumulating);
                        prop_assert_eq!(Some(target), decision);
                        prop_assert_eq!(step.to, SendCommand);
                    }
                    Some(Action::GoHome) => prop_assert_eq!((step.from, step.to), (OnTarget, BackMovement)),
                    None => prop_assert!(step.to != SendCommand),
                }
            }
        }

        #[test]
        fn an_accumulation_is_said_to_end_exactly_when_a_step_without_decision_leaves_it(
            inputs in prop::collection::vec((any::<bool>(), prop::option::of(0usize..8)), 0..400),
            x in 1usize..6,
            y in 1usize..12,
            every_movement in any::<bool>(),
        ) {
            let mode = if every_movement { FsmMode::EveryMovement } else { FsmMode::OutAndBack };
            let mut sut = Fsm::new(FsmParams { mode, ..FsmParams::new(x, y) });
            for (motion, decision) in inputs {
                let intention = if motion { M } else { R };
                let mut undecided = sut.clone();
                let step = undecided.step(intention, None);
                let left = sut.accumulates(intention)
                    && matches!(step.to, Home | OnTarget);
                prop_assert_eq!(sut.ends_accumulation(intention).is_some(), left, "{:?} on {:?}", sut, intention);
                sut.step(intention, decision);
            }
        }
    }
}
