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

impl Session {
    /// Per frame, the class of the forward movement it lies in (`None` elsewhere), from the known
    /// trial times.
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
}
