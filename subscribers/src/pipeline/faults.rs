//! What went wrong during a run, counted from the supervisor's events and from the `stream`, `seq`
//! and `epoch` the messages carry.
//!
//! The definitions, per stream (one run of the sensor):
//! - **frames sent**: the session's frame count when the sensor sent the whole session
//!   ([`Sent::Session`]); otherwise 1 + the highest `seq` a prediction or an FSM status carries
//!   ([`Sent::AsSeen`]): the sensor numbers its frames from 0 in order, so every frame below one
//!   that was seen was sent (frames sent after the last one seen are not counted).
//! - **a lost frame** was sent but has no FSM status: the predictor never predicted it (it was
//!   down, or it rejected the frame) or its prediction never reached the FSM (the FSM was down).
//! - **a stale command** is a GoTo whose evidence — the `samples` frames up to the command's frame
//!   that its FSM status counts — lacks a prediction or a status of one of those frames, or comes
//!   from more than one predictor epoch: evidence across a gap or a predictor restart, which the
//!   decision stage must never use (`reachcast_motion::online`).
//! - **a clean run**: no process exited or restarted, no frame lost, no stale command.

use std::collections::{BTreeMap, HashMap, HashSet};

use reachcast_motion::decision::DecisionStep;
use reachcast_motion::fsm::Action;

use super::Observation;

/// How many frames the sensor sent, as far as the caller knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sent {
    /// The sensor sent every frame of a session of this many frames, as one stream: it finished.
    Session(u64),
    /// Per stream, the frames up to the highest one a message carries.
    AsSeen,
}

/// The faults of one run (or of several, [`Faults::add`]); `replay-eval --json`'s `faults` block.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Faults {
    /// Per process of the launch, how many times it was restarted.
    pub restarts: BTreeMap<String, u32>,
    /// Every exit that did not end the launch, as `name (how)`.
    pub exits: Vec<String>,
    /// Frames the sensor sent.
    pub frames_sent: u64,
    /// Frames sent that never got an FSM status.
    pub frames_lost: u64,
    /// GoTo commands whose evidence spans a gap or a predictor restart.
    pub stale_commands: u64,
    /// No exit, no restart, no lost frame, no stale command.
    pub clean: bool,
}

impl Faults {
    /// The faults of the run `observation` recorded; see the module's documentation.
    pub fn of(observation: &Observation, sent: Sent) -> Self {
        let reached: HashSet<(u64, u64)> = observation
            .statuses
            .iter()
            .map(|s| (s.stream, s.seq))
            .collect();
        let (frames_sent, frames_lost) = match sent {
            Sent::Session(frames) => {
                let reached = reached
                    .iter()
                    .filter(|(_, seq)| *seq < frames)
                    .map(|(_, seq)| seq)
                    .collect::<HashSet<_>>()
                    .len() as u64;
                (frames, frames - reached)
            }
            Sent::AsSeen => {
                let mut highest: BTreeMap<u64, u64> = BTreeMap::new();
                let predicted = observation.predictions.iter().map(|p| (p.stream, p.seq));
                for (stream, seq) in predicted.chain(reached.iter().copied()) {
                    let top = highest.entry(stream).or_insert(seq);
                    *top = (*top).max(seq);
                }
                let sent: u64 = highest.values().map(|top| top + 1).sum();
                (sent, sent - reached.len() as u64)
            }
        };
        Self {
            restarts: observation.restarts.clone(),
            exits: observation.exits.clone(),
            frames_sent,
            frames_lost,
            stale_commands: stale_commands(observation, &reached),
            clean: false,
        }
        .judged()
    }

    /// Adds the faults of another run: `replay-eval`'s sessions, each a launch of its own.
    pub fn add(&mut self, other: &Faults) {
        for (name, restarts) in &other.restarts {
            *self.restarts.entry(name.clone()).or_default() += restarts;
        }
        self.exits.extend(other.exits.iter().cloned());
        self.frames_sent += other.frames_sent;
        self.frames_lost += other.frames_lost;
        self.stale_commands += other.stale_commands;
        self.clean = self.is_clean();
    }

    /// Total restarts of every process.
    pub fn restarted(&self) -> u32 {
        self.restarts.values().sum()
    }

    fn is_clean(&self) -> bool {
        self.restarted() == 0
            && self.exits.is_empty()
            && self.frames_lost == 0
            && self.stale_commands == 0
    }

    fn judged(mut self) -> Self {
        self.clean = self.is_clean();
        self
    }
}

impl Default for Faults {
    /// No run yet: nothing went wrong.
    fn default() -> Self {
        Self {
            restarts: BTreeMap::new(),
            exits: Vec::new(),
            frames_sent: 0,
            frames_lost: 0,
            stale_commands: 0,
            clean: true,
        }
    }
}

impl std::fmt::Display for Faults {
    /// One line: `faults: none; 0 of 6969 frames lost` or what went wrong.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let restarted: Vec<String> = self
            .restarts
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(name, n)| format!("{name} restarted {n}×"))
            .collect();
        let what = if restarted.is_empty() {
            "none".to_string()
        } else {
            restarted.join(", ")
        };
        write!(f, "faults: {what}")?;
        if !self.exits.is_empty() {
            write!(f, " (exits: {})", self.exits.join(", "))?;
        }
        write!(
            f,
            "; {} of {} frames lost; {} commands from stale evidence",
            self.frames_lost, self.frames_sent, self.stale_commands
        )
    }
}

/// GoTo commands (read from the FSM statuses that announce them) whose evidence is not whole; see
/// the module's documentation.
fn stale_commands(observation: &Observation, reached: &HashSet<(u64, u64)>) -> u64 {
    // The predictor epoch of each frame's prediction; `None` where two epochs predicted one frame.
    let mut epochs: HashMap<(u64, u64), Option<u64>> = HashMap::new();
    for p in &observation.predictions {
        epochs
            .entry((p.stream, p.seq))
            .and_modify(|e| {
                if *e != Some(p.epoch) {
                    *e = None;
                }
            })
            .or_insert(Some(p.epoch));
    }
    let mut stale = 0;
    for status in &observation.statuses {
        let Ok(step) = DecisionStep::try_from(status) else {
            continue;
        };
        if !matches!(step.fsm.action, Some(Action::GoTo { .. })) {
            continue;
        }
        let samples = step.samples as u64;
        let epoch = epochs.get(&(status.stream, status.seq)).copied().flatten();
        let whole = epoch.is_some()
            && (1..=status.seq + 1).contains(&samples)
            && (status.seq + 1 - samples..=status.seq).all(|seq| {
                let frame = (status.stream, seq);
                reached.contains(&frame) && epochs.get(&frame) == Some(&epoch)
            });
        if !whole {
            stale += 1;
        }
    }
    stale
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachcast_motion::MAX_CLASSES;
    use reachcast_motion::fsm::{FsmState, FsmStep, Intention};
    use reachcast_motion::online::Stamp;
    use reachcast_motion::predictor::FramePrediction;
    use reachcast_shared_types::messages::{FsmStatus, Prediction};
    use reachcast_shared_types::seam::FrameOrigin;

    fn origin(stream: u64, seq: u64) -> FrameOrigin {
        FrameOrigin {
            stamp: Stamp { stream, seq },
            t_sensor_ns: seq,
        }
    }

    fn prediction(stream: u64, seq: u64, epoch: u64) -> Prediction {
        let p = FramePrediction {
            p_motion: 0.9,
            intention: Intention::Motion,
            intention_feature: 0.1,
            classes: 4,
            posteriors: [0.25; MAX_CLASSES],
            log_likelihood_total: 0.0,
        };
        Prediction::new(origin(stream, seq), epoch, seq, &p)
    }

    /// An FSM status of frame `seq`: a GoTo after `samples` samples of evidence if `samples > 0`,
    /// a resting step otherwise.
    fn status(stream: u64, seq: u64, samples: usize) -> FsmStatus {
        let step = DecisionStep {
            fsm: FsmStep {
                from: FsmState::EvidenceAccumulation,
                to: if samples > 0 {
                    FsmState::SendCommand
                } else {
                    FsmState::EvidenceAccumulation
                },
                action: (samples > 0).then_some(Action::GoTo { target: 1 }),
            },
            samples,
            prediction: 1,
            ratio: 0.5,
        };
        FsmStatus::new(origin(stream, seq), seq, &step)
    }

    /// Frames `seqs` of `stream` predicted by `epoch` and decided, with no command.
    fn chain(observation: &mut Observation, stream: u64, seqs: std::ops::Range<u64>, epoch: u64) {
        for seq in seqs {
            observation.predictions.push(prediction(stream, seq, epoch));
            observation.statuses.push(status(stream, seq, 0));
        }
    }

    #[test]
    fn a_whole_run_is_clean_and_counts_every_frame_sent() {
        let mut run = Observation {
            restarts: [("predictor".to_string(), 0)].into(),
            ..Observation::default()
        };
        chain(&mut run, 7, 0..100, 1);
        let faults = Faults::of(&run, Sent::Session(100));
        assert_eq!((faults.frames_sent, faults.frames_lost), (100, 0));
        assert!(faults.clean, "{faults:?}");
        assert_eq!(
            faults.to_string(),
            "faults: none; 0 of 100 frames lost; 0 commands from stale evidence"
        );
    }

    #[test]
    fn frames_without_a_status_are_lost_and_a_restart_makes_the_run_unclean() {
        let mut run = Observation {
            restarts: [("predictor".to_string(), 1), ("fsm".to_string(), 0)].into(),
            exits: vec!["predictor (SIGKILL)".into()],
            ..Observation::default()
        };
        chain(&mut run, 7, 0..40, 1);
        // Frames 40..45 never predicted; 45 predicted but its status lost.
        run.predictions.push(prediction(7, 45, 2));
        chain(&mut run, 7, 46..90, 2);
        let faults = Faults::of(&run, Sent::Session(100));
        assert_eq!((faults.frames_sent, faults.frames_lost), (100, 6 + 10));
        assert!(!faults.clean);
        assert_eq!(
            faults.to_string(),
            "faults: predictor restarted 1× (exits: predictor (SIGKILL)); 16 of 100 frames lost; \
             0 commands from stale evidence"
        );
        // As seen: up to frame 89 of the stream, so the 10 unseen frames at the end are not counted.
        let seen = Faults::of(&run, Sent::AsSeen);
        assert_eq!((seen.frames_sent, seen.frames_lost), (90, 6));
    }

    #[test]
    fn frames_as_seen_are_counted_per_stream() {
        let mut run = Observation::default();
        chain(&mut run, 1, 0..30, 1);
        chain(&mut run, 2, 5..20, 1);
        let faults = Faults::of(&run, Sent::AsSeen);
        assert_eq!((faults.frames_sent, faults.frames_lost), (30 + 20, 5));
    }

    #[test]
    fn a_command_from_evidence_across_a_gap_or_a_predictor_restart_is_stale() {
        let mut run = Observation::default();
        // Stream 1: a command at frame 20 after 10 samples, all predicted by epoch 1: whole.
        chain(&mut run, 1, 0..20, 1);
        run.predictions.push(prediction(1, 20, 1));
        run.statuses.push(status(1, 20, 10));
        // Stream 2: a command at 20 after 10 samples, but frame 15 has no status (a gap).
        chain(&mut run, 2, 0..15, 1);
        chain(&mut run, 2, 16..20, 1);
        run.predictions.push(prediction(2, 20, 1));
        run.statuses.push(status(2, 20, 10));
        // Stream 3: a command at 20 after 10 samples, the last 3 from a restarted predictor.
        chain(&mut run, 3, 0..18, 1);
        chain(&mut run, 3, 18..20, 2);
        run.predictions.push(prediction(3, 20, 2));
        run.statuses.push(status(3, 20, 10));
        // Stream 4: a command at frame 5 claiming 10 samples: more than the stream has.
        chain(&mut run, 4, 0..5, 1);
        run.predictions.push(prediction(4, 5, 1));
        run.statuses.push(status(4, 5, 10));
        let faults = Faults::of(&run, Sent::AsSeen);
        assert_eq!(faults.stale_commands, 3);
        assert!(!faults.clean);
    }

    #[test]
    fn the_faults_of_several_runs_add_up() {
        let clean = Faults::of(
            &Observation {
                restarts: [("predictor".to_string(), 0)].into(),
                ..Observation::default()
            },
            Sent::Session(0),
        );
        let mut total = Faults::default();
        total.add(&clean);
        assert!(total.clean);
        let mut killed = clean.clone();
        killed.restarts.insert("predictor".into(), 2);
        killed.frames_sent = 50;
        killed.frames_lost = 3;
        total.add(&killed);
        total.add(&killed);
        assert_eq!(total.restarts["predictor"], 4);
        assert_eq!((total.frames_sent, total.frames_lost), (100, 6));
        assert!(!total.clean);
    }
}
