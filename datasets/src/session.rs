//! One recording: frames and protocol.

use reachcast_motion::Frame;
use std::ops::Range;

/// One trial of the protocol: home → target, rest on target, target → home.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Trial {
    /// Class (target) index into the session's class names.
    pub class: usize,
    /// Frames of the forward movement, where known (the simulator knows; real data is segmented).
    pub forward: Option<Range<usize>>,
    /// Frames of the backward movement, where known.
    pub backward: Option<Range<usize>>,
    /// Frames from the cue to reach the target to the cue back home, in a recorded session: the
    /// forward movement lies in it, the operator's reaction time after its start.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cued: Option<Range<usize>>,
}

impl Trial {
    /// The span its forward movement is labelled by: the movement itself where known, else the
    /// cue window it lies in.
    pub fn labelling_span(&self) -> Option<&Range<usize>> {
        self.forward.as_ref().or(self.cued.as_ref())
    }
}

/// A recording at a fixed frame rate.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Session {
    /// Who was recorded (e.g. `s1`).
    pub subject: String,
    /// Which session of that subject (0-based).
    pub session: u32,
    /// Frame rate, Hz.
    pub sample_rate_hz: f64,
    /// Class names in class-index order.
    pub classes: Vec<String>,
    /// The class of every movement in the recording, when it has just one (the real two-Myo files
    /// record one direction per file); `None` when the trials say.
    pub movement_class: Option<usize>,
    /// The frames, in the channel order of `reachcast-shared-types`.
    pub frames: Vec<Frame>,
    /// The trials, in time order.
    pub trials: Vec<Trial>,
}

/// A protocol field of a session that contradicts the rest of it. Every consumer indexes the class
/// names with the classes and the frames with the spans, so a session is refused as a whole.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SessionError {
    /// `movement_class` is not an index into the class names.
    #[error("movement_class: class {class} of {classes} class names")]
    MovementClass {
        /// The class.
        class: usize,
        /// Class names.
        classes: usize,
    },
    /// A trial's class is not an index into the class names.
    #[error("trials[{trial}].class: class {class} of {classes} class names")]
    TrialClass {
        /// The trial.
        trial: usize,
        /// Its class.
        class: usize,
        /// Class names.
        classes: usize,
    },
    /// A span that ends before it starts.
    #[error("trials[{trial}].{field}: {start}..{end} is reversed")]
    Reversed {
        /// The trial.
        trial: usize,
        /// `forward` or `backward`.
        field: &'static str,
        /// First frame.
        start: usize,
        /// One past the last frame.
        end: usize,
    },
    /// A span that reaches past the last frame.
    #[error("trials[{trial}].{field}: {start}..{end} ends after the session's {frames} frames")]
    OutsideSession {
        /// The trial.
        trial: usize,
        /// `forward` or `backward`.
        field: &'static str,
        /// First frame.
        start: usize,
        /// One past the last frame.
        end: usize,
        /// Frames in the session.
        frames: usize,
    },
    /// A trial's movements out of order: the way back starts before the way out ends, or the trial
    /// starts before the previous one ends.
    #[error(
        "trials[{trial}].{field}: starts at frame {start}, before frame {previous_end} where the movement before it ends"
    )]
    OutOfOrder {
        /// The trial.
        trial: usize,
        /// `forward` or `backward`.
        field: &'static str,
        /// Its first frame.
        start: usize,
        /// Where the movement before it ends.
        previous_end: usize,
    },
}

/// Checks that `span`, field `field` of trial `trial`, is in order, inside `frames` frames and not
/// before `previous_end`; returns its end.
fn check_span(
    trial: usize,
    field: &'static str,
    span: &Range<usize>,
    frames: usize,
    previous_end: usize,
) -> Result<usize, SessionError> {
    let (start, end) = (span.start, span.end);
    if start > end {
        return Err(SessionError::Reversed {
            trial,
            field,
            start,
            end,
        });
    }
    if end > frames {
        return Err(SessionError::OutsideSession {
            trial,
            field,
            start,
            end,
            frames,
        });
    }
    if start < previous_end {
        return Err(SessionError::OutOfOrder {
            trial,
            field,
            start,
            previous_end,
        });
    }
    Ok(end)
}

/// Why a part of a session was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PartError {
    /// The trials have no frame span, so none can be placed in a part.
    #[error("its trials have no frame spans to place them in a part; use the whole recording")]
    UnplacedTrials,
    /// No trial lies wholly within the part.
    #[error("no trial of its protocol lies wholly within the part; take a wider part")]
    NoTrial,
}

impl Session {
    /// The part of the session from `from` to `to`, shares of its frames in 0-1 (`0.65, 1.0`: its
    /// last 35 %): those frames, and the trials whose known spans all lie within them, shifted to the
    /// part's first frame. Shares outside 0-1 are clamped, and `to` before `from` gives no frame.
    ///
    /// A protocol session must keep a protocol: a part that is not the whole is refused when the
    /// trials have no known span to place them by, or when none of them lies within it (the
    /// session would pass for a recording without a protocol).
    pub fn part(&self, from: f64, to: f64) -> Result<Session, PartError> {
        let (start, end) = (
            self.frame_at(from),
            self.frame_at(to).max(self.frame_at(from)),
        );
        self.frames_part(start..end)
    }

    /// The frame at which a share `share` (0-1, clamped) of the frames has gone by.
    pub fn frame_at(&self, share: f64) -> usize {
        let n = self.frames.len();
        ((share.clamp(0.0, 1.0) * n as f64).round() as usize).min(n)
    }

    /// [`part`](Self::part) by frames: `frames` (clamped to the session), and the trials within it.
    pub fn frames_part(&self, frames: Range<usize>) -> Result<Session, PartError> {
        let n = self.frames.len();
        let (start, end) = (frames.start.min(n), frames.end.min(n));
        let end = end.max(start);
        let shift = |r: &Option<Range<usize>>| -> Option<Option<Range<usize>>> {
            match r {
                None => Some(None),
                Some(r) if r.start >= start && r.end <= end => {
                    Some(Some(r.start - start..r.end - start))
                }
                Some(_) => None,
            }
        };
        if start == 0 && end == n {
            return Ok(self.clone());
        }
        let placed = |t: &&Trial| t.forward.is_some() || t.backward.is_some() || t.cued.is_some();
        if !self.trials.is_empty() && !self.trials.iter().any(|t| placed(&t)) {
            return Err(PartError::UnplacedTrials);
        }
        let trials: Vec<Trial> = self
            .trials
            .iter()
            .filter(placed)
            .filter_map(|t| {
                Some(Trial {
                    class: t.class,
                    forward: shift(&t.forward)?,
                    backward: shift(&t.backward)?,
                    cued: shift(&t.cued)?,
                })
            })
            .collect();
        if !self.trials.is_empty() && trials.is_empty() {
            return Err(PartError::NoTrial);
        }
        Ok(Session {
            frames: self.frames[start..end].to_vec(),
            trials,
            ..self.clone()
        })
    }

    /// Checks the protocol against the class names and `frames` frames: `movement_class` and every
    /// trial's class are indices into the class names; every span is in order, inside the session,
    /// the way back after the way out and each trial after the one before. Readers of the session
    /// file call it on the header; consumers may then index with these fields.
    pub fn validate_protocol(&self, frames: usize) -> Result<(), SessionError> {
        let classes = self.classes.len();
        if let Some(class) = self.movement_class.filter(|&c| c >= classes) {
            return Err(SessionError::MovementClass { class, classes });
        }
        let (mut movements_end, mut cues_end) = (0, 0);
        for (trial, t) in self.trials.iter().enumerate() {
            if t.class >= classes {
                return Err(SessionError::TrialClass {
                    trial,
                    class: t.class,
                    classes,
                });
            }
            for (field, span) in [("forward", &t.forward), ("backward", &t.backward)] {
                if let Some(span) = span {
                    movements_end = check_span(trial, field, span, frames, movements_end)?;
                }
            }
            // The cue windows hold the forward movements: in order among themselves.
            if let Some(span) = &t.cued {
                cues_end = check_span(trial, "cued", span, frames, cues_end)?;
            }
        }
        Ok(())
    }

    /// [`validate_protocol`](Self::validate_protocol) against the session's own frames.
    pub fn validate(&self) -> Result<(), SessionError> {
        self.validate_protocol(self.frames.len())
    }

    /// Per frame, the class of the forward movement it lies in (`None` elsewhere), from the known
    /// trial times (spans of a [validated](Self::validate) session lie inside it).
    pub fn forward_labels(&self) -> Vec<Option<usize>> {
        let mut labels = vec![None; self.frames.len()];
        for trial in &self.trials {
            if let Some(r) = &trial.forward {
                for l in &mut labels[r.start.min(self.frames.len())..r.end.min(self.frames.len())] {
                    *l = Some(trial.class);
                }
            }
        }
        labels
    }

    /// The session with only the classes named in `keep`, renumbered in that order: a one-class
    /// recording of another class, or a protocol with no trial of them, is `Ok(None)`; of a
    /// protocol, the trials of other classes are dropped (their movements stay in the frames,
    /// unlabelled). A name the session lacks or one given twice, or trials without a known span
    /// (which are labelled by their order, which dropping breaks), are refused.
    pub fn with_classes(&self, keep: &[String]) -> Result<Option<Session>, String> {
        if let Some((i, twice)) = keep
            .iter()
            .enumerate()
            .find(|(i, k)| keep[..*i].contains(k))
        {
            return Err(format!("class {twice:?} given twice (at {i})"));
        }
        let renumber: Vec<Option<usize>> = self
            .classes
            .iter()
            .map(|c| keep.iter().position(|k| k == c))
            .collect();
        if let Some(missing) = keep.iter().find(|k| !self.classes.contains(k)) {
            return Err(format!(
                "no class {missing:?}; its classes are {}",
                self.classes.join(", ")
            ));
        }
        if let Some(class) = self.movement_class {
            return Ok(renumber[class].map(|class| Session {
                classes: keep.to_vec(),
                movement_class: Some(class),
                ..self.clone()
            }));
        }
        if !self.trials.iter().all(|t| t.labelling_span().is_some()) {
            return Err("its trials have no frame spans, so they cannot be left out".into());
        }
        let trials: Vec<Trial> = self
            .trials
            .iter()
            .filter_map(|t| renumber[t.class].map(|class| Trial { class, ..t.clone() }))
            .collect();
        // Without its trials, a protocol session would pass for a recording without one.
        if trials.is_empty() && !self.trials.is_empty() {
            return Ok(None);
        }
        Ok(Some(Session {
            classes: keep.to_vec(),
            trials,
            ..self.clone()
        }))
    }

    /// Duration in seconds.
    pub fn duration_s(&self) -> f64 {
        self.frames.len() as f64 / self.sample_rate_hz
    }
}

/// The class names of the paper's target sets: 4 classes are the cardinal directions N, E, S, W;
/// 8 add the diagonals, clockwise from N. Other counts get evenly spaced names `D0`, `D1`, ….
pub fn class_names(classes: usize) -> Vec<String> {
    let names: &[&str] = match classes {
        4 => &["N", "E", "S", "W"],
        8 => &["N", "NE", "E", "SE", "S", "SW", "W", "NW"],
        _ => return (0..classes).map(|i| format!("D{i}")).collect(),
    };
    names.iter().map(|s| s.to_string()).collect()
}

/// Sessions that cannot be used together: one has another class list than the first.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{subject} session {session} has classes {classes:?}, {first_subject} session {first_session} has {first:?}; use recordings of one class set together"
)]
pub struct ClassListMismatch {
    /// Subject of the odd session.
    pub subject: String,
    /// The odd session.
    pub session: u32,
    /// Its classes.
    pub classes: Vec<String>,
    /// Subject of the first session.
    pub first_subject: String,
    /// The first session.
    pub first_session: u32,
    /// Its classes.
    pub first: Vec<String>,
}

/// Checks that every session has the first one's class list, so that class indices mean the same
/// in all of them.
pub fn check_class_lists(sessions: &[Session]) -> Result<(), ClassListMismatch> {
    let Some(first) = sessions.first() else {
        return Ok(());
    };
    match sessions.iter().find(|s| s.classes != first.classes) {
        Some(other) => Err(ClassListMismatch {
            subject: other.subject.clone(),
            session: other.session,
            classes: other.classes.clone(),
            first_subject: first.subject.clone(),
            first_session: first.session,
            first: first.classes.clone(),
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_part_keeps_its_frames_and_the_trials_within_them_shifted() {
        let trial = |class, a: usize, b: usize| Trial {
            class,
            forward: Some(a..a + 10),
            backward: Some(b..b + 10),
            cued: None,
        };
        let sut = Session {
            subject: "s1".into(),
            session: 0,
            sample_rate_hz: 100.0,
            classes: vec!["N".into(), "S".into()],
            movement_class: None,
            frames: (0..100)
                .map(|i| [i as f64; reachcast_motion::CHANNELS])
                .collect(),
            trials: vec![trial(0, 5, 30), trial(1, 45, 70), trial(0, 60, 85)],
        };
        let later = sut.part(0.5, 1.0).unwrap();
        assert_eq!(later.frames.len(), 50);
        assert_eq!(later.frames[0][0], 50.0);
        // The first trial lies before the part, the second begins before it.
        assert_eq!(later.trials, [trial(0, 10, 35)]);
        assert!(later.validate_protocol(later.frames.len()).is_ok());
        let earlier = sut.part(0.0, 0.5).unwrap();
        assert_eq!(earlier.trials, [trial(0, 5, 30)]);
        assert!(
            sut.part(0.0, 1.0).unwrap() == sut,
            "the whole is the session"
        );
        // A part with none of the trials, or trials with no span to place them by, would pass for a
        // recording without a protocol.
        assert_eq!(sut.part(0.95, 1.0).unwrap_err(), PartError::NoTrial);
        let unplaced = Session {
            trials: vec![Trial {
                class: 0,
                forward: None,
                backward: None,
                cued: None,
            }],
            ..sut.clone()
        };
        assert_eq!(
            unplaced.part(0.0, 0.5).unwrap_err(),
            PartError::UnplacedTrials
        );
        // One class throughout: any part, even an empty one.
        let one_class = Session {
            movement_class: Some(1),
            trials: Vec::new(),
            ..sut
        };
        assert!(one_class.part(0.7, 0.2).unwrap().frames.is_empty());
        assert_eq!(one_class.frames_part(20..35).unwrap().frames[0][0], 20.0);
        assert_eq!(one_class.frames_part(90..500).unwrap().frames.len(), 10);
    }

    #[test]
    fn a_class_subset_renumbers_the_kept_classes_and_leaves_the_rest_out() {
        let trial = |class, a: usize| Trial {
            class,
            forward: Some(a..a + 10),
            backward: None,
            cued: None,
        };
        let mut sut = session("s1", 0, 4);
        sut.trials = vec![trial(0, 5), trial(2, 30), trial(3, 60)];
        let keep = |names: &[&str]| names.iter().map(|n| n.to_string()).collect::<Vec<_>>();
        let kept = sut.with_classes(&keep(&["W", "N"])).unwrap().unwrap();
        assert_eq!(kept.classes, ["W", "N"]);
        assert_eq!(kept.trials, [trial(1, 5), trial(0, 60)]);
        assert_eq!(sut.with_classes(&keep(&["E"])), Ok(None), "no trial of E");
        let err = sut.with_classes(&keep(&["N", "W", "N"])).unwrap_err();
        assert!(err.contains("\"N\" given twice"), "{err}");
        let err = sut.with_classes(&keep(&["N", "up"])).unwrap_err();
        assert!(
            err.contains("no class \"up\"") && err.contains("N, E, S, W"),
            "{err}"
        );
        sut.trials[1].forward = None;
        let err = sut.with_classes(&keep(&["N"])).unwrap_err();
        assert!(err.contains("no frame spans"), "{err}");

        let mut one_class = session("s1", 1, 4);
        one_class.movement_class = Some(2);
        let kept = one_class.with_classes(&keep(&["S", "N"])).unwrap().unwrap();
        assert_eq!((kept.movement_class, kept.classes.len()), (Some(0), 2));
        assert_eq!(one_class.with_classes(&keep(&["N", "E"])), Ok(None));
    }

    fn session(subject: &str, session: u32, classes: usize) -> Session {
        Session {
            subject: subject.into(),
            session,
            sample_rate_hz: 100.0,
            classes: class_names(classes),
            movement_class: None,
            frames: Vec::new(),
            trials: Vec::new(),
        }
    }

    #[test]
    fn sessions_with_another_class_list_than_the_first_are_named() {
        let same = [session("s1", 0, 4), session("s2", 3, 4)];
        assert_eq!(check_class_lists(&same), Ok(()));
        assert_eq!(check_class_lists(&[]), Ok(()));
        let mixed = [
            session("s1", 0, 4),
            session("s1", 1, 4),
            session("s2", 2, 8),
        ];
        let err = check_class_lists(&mixed).unwrap_err();
        assert_eq!((err.subject.as_str(), err.session), ("s2", 2));
        assert_eq!((err.first_subject.as_str(), err.first_session), ("s1", 0));
        assert_eq!(err.classes.len(), 8);
        assert!(err.to_string().contains("use recordings of one class set"));
    }

    #[test]
    fn cue_windows_are_checked_among_themselves_and_not_against_the_movements_inside_them() {
        let trial = |cued: std::ops::Range<usize>| Trial {
            class: 1,
            forward: Some(cued.start + 30..cued.start + 120),
            backward: Some(cued.end + 30..cued.end + 120),
            cued: Some(cued),
        };
        let mut sut = session("me", 0, 4);
        sut.trials = vec![trial(100..400), trial(700..1000)];
        assert_eq!(sut.validate_protocol(1200), Ok(()));
        sut.trials[1].cued = Some(300..600);
        assert_eq!(
            sut.validate_protocol(1200),
            Err(SessionError::OutOfOrder {
                trial: 1,
                field: "cued",
                start: 300,
                previous_end: 400
            })
        );
        sut.trials[1].cued = Some(1000..1300);
        assert!(matches!(
            sut.validate_protocol(1200),
            Err(SessionError::OutsideSession {
                trial: 1,
                field: "cued",
                ..
            })
        ));
    }
}
