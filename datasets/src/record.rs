//! Recording a training session: the protocol's cues, and the frames and cue times they leave.
//!
//! The paper's protocol, per trial: from home, a cued target, about 2 s on it, back home, rest;
//! every target `repetitions` times, in shuffled order. A [`Schedule`] lays the cues out in frames
//! of the recording — a countdown naming the next target, the go, the call back home — between a
//! rest at each end (the offline segmentation takes its threshold from the first and last second,
//! where the subject is known to rest). A [`Recorder`] takes the frames as they come, says which
//! cue is due after each, and makes the [`Session`] at the end: its trials carry the class and the
//! frames from the go to the call back, which is where the labelling of the evaluation looks for
//! each trial's forward movement.
//!
//! Cues fall due by frames received, not by a clock: if frames stop (an armband lost), the
//! protocol waits, and a cue's place in the recording is exactly where the operator saw it.
//!

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_xoshiro::Xoshiro256PlusPlus;
use reachcast_motion::Frame;

use crate::session::{Session, Trial, class_names};

/// How long each part of a trial lasts, s.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Timing {
    /// Rest before the first trial and after the last.
    pub rest_s: f64,
    /// The countdown to each go, in whole seconds (`3` cues "3", "2", "1", then go).
    pub countdown_s: u32,
    /// From the go to the call back home: the movement out and about 2 s on the target.
    pub on_target_s: f64,
    /// From the call back home to the next countdown: the movement back and a rest at home.
    pub at_home_s: f64,
}

impl Default for Timing {
    /// The paper's pace: about 2 s on the target once there.
    fn default() -> Self {
        Self {
            rest_s: 3.0,
            countdown_s: 2,
            on_target_s: 3.0,
            at_home_s: 2.5,
        }
    }
}

/// What a session records.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProtocolParams {
    /// Targets: 4 (N, E, S, W) or 8 (with the diagonals).
    pub classes: usize,
    /// Trials of each target.
    pub repetitions: usize,
    /// Seed of the order of the trials.
    pub seed: u64,
    /// The pace.
    pub timing: Timing,
}

/// A protocol that cannot be recorded.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    /// Only the paper's target sets are named.
    #[error("the protocol has 4 or 8 targets, not {0}")]
    Classes(usize),
    /// Nothing to record.
    #[error("repetitions must be at least 1")]
    NoRepetitions,
    /// A part of the trial too short to cue apart from the next, too long, or not a number.
    #[error(
        "timing.{0} must be from 0.5 to 60 s (the countdown from 1 to 10 s): shorter parts cannot be told apart"
    )]
    Timing(&'static str),
    /// A frame rate too low to cue each part apart, or not one.
    #[error(
        "a frame rate of {0} Hz: the protocol is laid out at 10 Hz to 10 kHz (the pipeline's frames come at 100 Hz)"
    )]
    Rate(f64),
}

/// What the operator is told.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prompt {
    /// The next target, and the seconds left until the go.
    Ready {
        /// Class of the target.
        target: usize,
        /// Whole seconds to the go.
        seconds: u32,
    },
    /// Reach to the target now.
    Go {
        /// Class of the target.
        target: usize,
    },
    /// Go back home now, and rest.
    Home,
    /// The session is over.
    Done,
}

/// A prompt and where it falls.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Scheduled {
    /// Due once this many frames are recorded.
    pub frame: usize,
    /// The trial it belongs to, 0-based (the last trial's for [`Prompt::Done`]).
    pub trial: usize,
    /// What to say.
    pub prompt: Prompt,
}

/// A session's cues, in order; see the module's documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    classes: usize,
    order: Vec<usize>,
    cues: Vec<Scheduled>,
}

impl Schedule {
    /// Lays the protocol out in frames at `rate_hz`.
    pub fn new(params: &ProtocolParams, rate_hz: f64) -> Result<Self, ProtocolError> {
        if params.classes != 4 && params.classes != 8 {
            return Err(ProtocolError::Classes(params.classes));
        }
        if params.repetitions == 0 {
            return Err(ProtocolError::NoRepetitions);
        }
        if !(10.0..=10_000.0).contains(&rate_hz) {
            return Err(ProtocolError::Rate(rate_hz));
        }
        let t = params.timing;
        for (value, name) in [
            (t.rest_s, "rest_s"),
            (t.on_target_s, "on_target_s"),
            (t.at_home_s, "at_home_s"),
        ] {
            // `contains` is false for NaN too.
            if !(0.5..=60.0).contains(&value) {
                return Err(ProtocolError::Timing(name));
            }
        }
        if !(1..=10).contains(&t.countdown_s) {
            return Err(ProtocolError::Timing("countdown_s"));
        }
        let mut order: Vec<usize> = (0..params.classes)
            .flat_map(|c| std::iter::repeat_n(c, params.repetitions))
            .collect();
        order.shuffle(&mut Xoshiro256PlusPlus::seed_from_u64(params.seed));
        let frames = |s: f64| (s * rate_hz).round() as usize;
        let mut cues = Vec::new();
        let mut at = frames(t.rest_s);
        for (trial, &target) in order.iter().enumerate() {
            for seconds in (1..=t.countdown_s).rev() {
                cues.push(Scheduled {
                    frame: at,
                    trial,
                    prompt: Prompt::Ready { target, seconds },
                });
                at += frames(1.0);
            }
            cues.push(Scheduled {
                frame: at,
                trial,
                prompt: Prompt::Go { target },
            });
            at += frames(t.on_target_s);
            cues.push(Scheduled {
                frame: at,
                trial,
                prompt: Prompt::Home,
            });
            at += frames(t.at_home_s);
        }
        // The last call home, then the movement back and the closing rest.
        cues.push(Scheduled {
            frame: at + frames(t.rest_s),
            trial: order.len() - 1,
            prompt: Prompt::Done,
        });
        Ok(Self {
            classes: params.classes,
            order,
            cues,
        })
    }

    /// The cues, in order.
    pub fn cues(&self) -> &[Scheduled] {
        &self.cues
    }

    /// Targets of the protocol.
    pub fn classes(&self) -> usize {
        self.classes
    }

    /// The class of each trial, in order.
    pub fn order(&self) -> &[usize] {
        &self.order
    }

    /// The frames of the whole session: where [`Prompt::Done`] falls.
    pub fn frames(&self) -> usize {
        self.cues.last().map_or(0, |c| c.frame)
    }
}

/// A session being recorded; see the module's documentation.
#[derive(Debug, Clone)]
pub struct Recorder {
    schedule: Schedule,
    rate_hz: f64,
    next: usize,
    frames: Vec<Frame>,
    /// The frame of each trial's go, once cued.
    go: Vec<usize>,
    /// The frame of each trial's call back home, once cued.
    home: Vec<usize>,
}

impl Recorder {
    /// A recording of `schedule` at `rate_hz`.
    pub fn new(schedule: Schedule, rate_hz: f64) -> Self {
        let trials = schedule.order.len();
        Self {
            frames: Vec::with_capacity(schedule.frames()),
            go: Vec::with_capacity(trials),
            home: Vec::with_capacity(trials),
            schedule,
            rate_hz,
            next: 0,
        }
    }

    /// The cue due before any frame (none, as the protocol opens with a rest), then after each
    /// [`push`](Self::push): at most one cue falls due per frame.
    pub fn due(&mut self) -> Option<Scheduled> {
        let cue = *self.schedule.cues.get(self.next)?;
        if self.frames.len() < cue.frame {
            return None;
        }
        self.next += 1;
        match cue.prompt {
            Prompt::Go { .. } => self.go.push(self.frames.len()),
            Prompt::Home => self.home.push(self.frames.len()),
            Prompt::Ready { .. } | Prompt::Done => {}
        }
        Some(cue)
    }

    /// Records one frame; returns the cue that falls due with it. Frames after the end are not
    /// recorded.
    pub fn push(&mut self, frame: Frame) -> Option<Scheduled> {
        if !self.is_done() {
            self.frames.push(frame);
        }
        self.due()
    }

    /// Whether [`Prompt::Done`] was cued.
    pub fn is_done(&self) -> bool {
        self.next == self.schedule.cues.len()
    }

    /// Frames recorded so far.
    pub fn frames(&self) -> usize {
        self.frames.len()
    }

    /// The schedule being recorded.
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// The session so far: every trial that was cued back home, with its class and the frames from
    /// its go to its call back home.
    pub fn session(&self, subject: &str, session: u32) -> Session {
        let trials = self
            .schedule
            .order
            .iter()
            .zip(self.go.iter().zip(&self.home))
            .map(|(&class, (&go, &home))| Trial {
                class,
                forward: None,
                backward: None,
                cued: Some(go..home),
            })
            .collect();
        Session {
            subject: subject.into(),
            session,
            sample_rate_hz: self.rate_hz,
            classes: class_names(self.schedule.classes),
            movement_class: None,
            frames: self.frames.clone(),
            trials,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(classes: usize, repetitions: usize) -> ProtocolParams {
        ProtocolParams {
            classes,
            repetitions,
            seed: 4,
            timing: Timing::default(),
        }
    }

    #[test]
    fn every_target_comes_repetitions_times_in_a_shuffled_order_with_its_cues_in_sequence() {
        let sut = Schedule::new(&params(8, 3), 100.0).unwrap();
        let mut counts = [0; 8];
        for &c in sut.order() {
            counts[c] += 1;
        }
        assert_eq!(counts, [3; 8]);
        let sorted: Vec<usize> = (0..8).flat_map(|c| [c; 3]).collect();
        assert_ne!(sut.order(), sorted, "the order is shuffled");
        assert_ne!(
            sut.order(),
            Schedule::new(
                &ProtocolParams {
                    seed: 5,
                    ..params(8, 3)
                },
                100.0
            )
            .unwrap()
            .order(),
            "by the seed"
        );
        // Per trial (7.5 s): ready 2, ready 1, go, home, due 1 s, 1 s, 3 s, 2.5 s apart; then done.
        let cues = sut.cues();
        assert_eq!(cues.len(), 24 * 4 + 1);
        assert_eq!(cues[0].frame, 300);
        let trial: Vec<(usize, Prompt)> = cues[4..8].iter().map(|c| (c.frame, c.prompt)).collect();
        let target = sut.order()[1];
        let start = 300 + 750;
        assert_eq!(
            trial,
            [
                (start, Prompt::Ready { target, seconds: 2 }),
                (start + 100, Prompt::Ready { target, seconds: 1 }),
                (start + 200, Prompt::Go { target }),
                (start + 500, Prompt::Home),
            ]
        );
        assert_eq!(sut.frames(), 300 + 24 * 750 + 300);
        assert_eq!(cues.last().unwrap().prompt, Prompt::Done);
    }

    #[test]
    fn refuses_what_cannot_be_recorded() {
        assert_eq!(
            Schedule::new(&params(5, 1), 100.0),
            Err(ProtocolError::Classes(5))
        );
        assert_eq!(
            Schedule::new(&params(4, 0), 100.0),
            Err(ProtocolError::NoRepetitions)
        );
        let mut p = params(4, 1);
        p.timing.on_target_s = f64::NAN;
        assert_eq!(
            Schedule::new(&p, 100.0),
            Err(ProtocolError::Timing("on_target_s"))
        );
        p.timing = Timing {
            countdown_s: 0,
            ..Timing::default()
        };
        assert_eq!(
            Schedule::new(&p, 100.0),
            Err(ProtocolError::Timing("countdown_s"))
        );
        assert_eq!(
            Schedule::new(&params(4, 1), 0.0),
            Err(ProtocolError::Rate(0.0))
        );
    }

    #[test]
    fn the_recorder_cues_by_frames_received_and_its_session_holds_each_trials_cue_window() {
        let schedule = Schedule::new(&params(4, 1), 100.0).unwrap();
        let order = schedule.order().to_vec();
        let total = schedule.frames();
        let mut sut = Recorder::new(schedule, 100.0);
        assert_eq!(sut.due(), None);
        let mut cued = Vec::new();
        let mut n = 0;
        while !sut.is_done() {
            n += 1;
            let mut frame = [0.0; reachcast_motion::CHANNELS];
            frame[0] = n as f64;
            if let Some(cue) = sut.push(frame) {
                assert_eq!(cue.frame, sut.frames(), "due with the frame it falls on");
                cued.push(cue.prompt);
            }
        }
        assert_eq!(n, total);
        assert_eq!(cued.len(), 4 * 4 + 1);
        assert_eq!(sut.push([0.0; reachcast_motion::CHANNELS]), None);
        assert_eq!(sut.frames(), total, "nothing recorded after the end");
        let session = sut.session("me", 2);
        session.validate().unwrap();
        assert_eq!(session.frames[0][0], 1.0);
        assert_eq!(
            session.trials.iter().map(|t| t.class).collect::<Vec<_>>(),
            order
        );
        let first = session.trials[0].cued.clone().unwrap();
        assert_eq!(first, 500..800);
        assert!(
            session
                .trials
                .windows(2)
                .all(|w| w[0].cued.as_ref().unwrap().end < w[1].cued.as_ref().unwrap().start)
        );
    }
}
