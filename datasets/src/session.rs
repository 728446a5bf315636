//! One recording: frames and protocol.

use reachcast_motion::Frame;
use reachcast_motion::model::Model;
use reachcast_motion::training::{LabelledRecording, TrainingError, TrainingParams, fit_model};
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

/// Fits a model on sessions whose trial times are known (simulated ones), labelling each frame of a
/// forward movement with its trial's class. All sessions must share one class list.
pub fn fit_on_sessions(
    sessions: &[Session],
    params: &TrainingParams,
) -> Result<Model, TrainingError> {
    let classes = sessions
        .first()
        .ok_or_else(|| TrainingError::Data("no session".into()))?
        .classes
        .clone();
    if let Some(other) = sessions.iter().find(|s| s.classes != classes) {
        return Err(TrainingError::Data(format!(
            "session {} of {} has classes {:?}, the first has {classes:?}",
            other.session, other.subject, other.classes
        )));
    }
    let labels: Vec<Vec<Option<usize>>> = sessions.iter().map(Session::forward_labels).collect();
    fit_labelled(sessions, &labels, classes, params)
}

/// Fits a model with class names `classes` on sessions with, per session and frame, the class of the
/// forward movement the frame belongs to (`None` elsewhere).
pub fn fit_labelled(
    sessions: &[Session],
    labels: &[Vec<Option<usize>>],
    classes: Vec<String>,
    params: &TrainingParams,
) -> Result<Model, TrainingError> {
    if labels.len() != sessions.len() {
        return Err(TrainingError::Data(format!(
            "{} label sequences for {} sessions",
            labels.len(),
            sessions.len()
        )));
    }
    let recordings: Vec<LabelledRecording<'_>> = sessions
        .iter()
        .zip(labels)
        .map(|(s, l)| LabelledRecording {
            frames: &s.frames,
            labels: l,
        })
        .collect();
    fit_model(&recordings, classes, params)
}
