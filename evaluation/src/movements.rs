//! Labelled movements from sessions and their offline segmentation.

use std::ops::Range;

use reachcast_datasets::{RecordingFormat, Session, check_class_lists};
use reachcast_motion::features::validate_frame;
use reachcast_motion::inputs::BRIDGED_PAUSE_S;
use reachcast_motion::segmentation::{RestReference, Segmentation, SegmentationParams, runs};

use crate::EvalError;

/// The segmentation that gives the movements of recordings of `format`: the paper's for protocol
/// recordings (session files), [`myo_segmentation`] for the two-Myo files, which have no rest at
/// their ends and pauses of only 0.2-0.5 s, [`repetition_segmentation`] for rosbags of a task
/// with rests between repetitions and pauses inside them.
pub fn segmentation_for(format: RecordingFormat) -> SegmentationParams {
    match format {
        RecordingFormat::Sessions => SegmentationParams::default(),
        RecordingFormat::MyoCsv => myo_segmentation(),
        RecordingFormat::Rosbag => repetition_segmentation(),
    }
}

/// The part `from`-`to` of `session` (shares of its frames, as [`Session::part`]) with each cut
/// moved to the middle of the nearest rest between two movements of its segmentation by
/// `params`, so that no movement is cut in two: in a rosbag of two repetitions, `0:0.5` is the
/// first whole and `0.5:1` the second.
pub fn part_at_rest(
    session: &Session,
    from: f64,
    to: f64,
    params: &SegmentationParams,
) -> Result<Session, EvalError> {
    let movements = params.segment(&session.frames)?.movements();
    let cut = |share| rest_cut(&movements, session.frame_at(share));
    Ok(session.frames_part(cut(from)..cut(to))?)
}

/// Where to cut a session near frame `at` so that no movement is cut in two and each side keeps a
/// second of rest at the cut (what a session's segmentation takes its rest level from): between
/// the first and the last of `movements` (in time order), the middle of the nearest rest between
/// two of them; before the first or after the last, `at` itself.
fn rest_cut(movements: &[Range<usize>], at: usize) -> usize {
    match (movements.first(), movements.last()) {
        (Some(first), Some(last)) if first.start < at && at < last.end => movements
            .windows(2)
            .map(|pair| (pair[0].end + pair[1].start) / 2)
            .min_by_key(|middle| middle.abs_diff(at))
            .unwrap_or(at),
        _ => at,
    }
}

/// One movement per repetition of a pick-and-place task (reach to a start, grasp, carry to the
/// target, place, return; a rest between repetitions): the paper's procedure, then every pause
/// shorter than 1.5 s or during which the hand holds (sEMG above 5x the session's quiet level)
/// bridged, so that a repetition is one movement from the onset of its reach to the end of its
/// return, and decision times count from that onset, the first moment a robot could know.
///
/// Without the bridging the paper's segmentation cuts each repetition of the shared rosbags into
/// 2-4 movements (259 in the 54 files' development part of 2 repetitions each), whose parts start
/// mid-repetition and share the file's label whether they carry its direction or not. With it:
/// 108 movements, exactly 2 in 52 of the files and 3 in 2, none merging two repetitions; by time
/// alone no gap separates them (1.5 s: 161 movements; 2.5 s: 106, with 7 files' repetitions
/// merged into one), since the rest between repetitions (2-5.75 s) can be shorter than a hold at
/// the grasp or placement (up to 3 s).
pub fn repetition_segmentation() -> SegmentationParams {
    SegmentationParams {
        merge_gap_s: BRIDGED_PAUSE_S,
        hold_emg_ratio: 5.0,
        ..SegmentationParams::default()
    }
}

/// The segmentation that suits the real two-Myo files: the paper's procedure with other
/// parameters. These recordings move almost all the time (summed gyro speed
/// median 1.2-2.7 rad/s), so a 0.01 Hz high-pass edge leaves a baseline that wanders by several rad/s
/// over the 30 s and one threshold merges whole repetitions; a 0.2 Hz edge tracks it. Rest is the
/// quietest 20 % of the band-passed signal, threshold 1 its mean + 3σ, and the moving average of
/// stage 2 spans 0.2 s (the pauses last 0.2-0.5 s). On the shared files this finds 27-31 movements
/// per task, about 4 per repetition as the protocol has, none longer than 2 s.
pub fn myo_segmentation() -> SegmentationParams {
    SegmentationParams {
        low_hz: 0.2,
        rest_reference: RestReference::Quietest { percentile: 20.0 },
        rest_sigmas: 3.0,
        window_s: 0.2,
        ..SegmentationParams::default()
    }
}

/// Frames two spans share.
pub(crate) fn overlap(a: &Range<usize>, b: &Range<usize>) -> usize {
    a.end.min(b.end).saturating_sub(a.start.max(b.start))
}

/// One forward movement: where it is and where it went.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Movement {
    /// Index of its session in the subject.
    pub session: usize,
    /// Its frames, from the segmentation's onset to its end.
    pub frames: Range<usize>,
    /// Its class.
    pub class: usize,
}

/// One subject's recordings, segmented, with the forward movements labelled.
#[derive(Debug, Clone, PartialEq)]
pub struct Subject {
    /// The subject's name.
    pub name: String,
    /// Class names.
    pub classes: Vec<String>,
    /// The recordings.
    pub sessions: Vec<Session>,
    /// Their segmentations.
    pub segmentations: Vec<Segmentation>,
    /// The labelled forward movements, in session and time order.
    pub movements: Vec<Movement>,
}

/// Labels the MOTION runs of a segmented session.
///
/// - A recording whose every movement has one class (the two-Myo files): every run, that class.
/// - Trials with known times (simulated sessions) or cue windows (recorded sessions, from the go to
///   the call back home): each trial's forward movement is the run that overlaps its true forward
///   span, or else its cue window, most; a trial that no run overlaps is missed.
/// - Trials without times: the runs alternate forward and backward, so there must be exactly two
///   per trial.
pub fn label(
    index: usize,
    session: &Session,
    segmentation: &Segmentation,
) -> Result<Vec<Movement>, EvalError> {
    let found = segmentation.movements();
    if let Some(class) = session.movement_class {
        return Ok(found
            .into_iter()
            .map(|frames| Movement {
                session: index,
                frames,
                class,
            })
            .collect());
    }
    let spans: Option<Vec<Range<usize>>> = session
        .trials
        .iter()
        .map(|t| t.labelling_span().cloned())
        .collect();
    if let Some(spans) = spans {
        let mut used = vec![false; found.len()];
        let mut movements = Vec::new();
        for (trial, truth) in session.trials.iter().zip(spans) {
            let overlap = |r: &Range<usize>| overlap(r, &truth);
            let best = (0..found.len())
                .filter(|&i| !used[i] && overlap(&found[i]) > 0)
                .max_by_key(|&i| overlap(&found[i]));
            if let Some(i) = best {
                used[i] = true;
                movements.push(Movement {
                    session: index,
                    frames: found[i].clone(),
                    class: trial.class,
                });
            }
        }
        movements.sort_by_key(|m| m.frames.start);
        return Ok(movements);
    }
    if found.len() != 2 * session.trials.len() {
        return Err(EvalError::SegmentationMismatch {
            subject: session.subject.clone(),
            session: session.session,
            found: found.len(),
            trials: session.trials.len(),
        });
    }
    Ok(found
        .into_iter()
        .step_by(2)
        .zip(&session.trials)
        .map(|(frames, trial)| Movement {
            session: index,
            frames,
            class: trial.class,
        })
        .collect())
}

impl Subject {
    /// Whether every session follows a protocol of trials (the paper's cued out-and-back), rather
    /// than being a recording of one class throughout.
    pub fn has_protocol(&self) -> bool {
        self.sessions
            .iter()
            .all(|s| s.movement_class.is_none() && !s.trials.is_empty())
    }

    /// Segments and labels one subject's sessions (all with the same class list).
    pub fn new(
        name: String,
        sessions: Vec<Session>,
        params: &SegmentationParams,
    ) -> Result<Self, EvalError> {
        let classes = sessions
            .first()
            .ok_or_else(|| EvalError::NoSession {
                subject: name.clone(),
            })?
            .classes
            .clone();
        check_class_lists(&sessions)?;
        // The protocol indexes the class names and the frames: refused here, every later use
        // (labels, scoring, plots) relies on it. Session files were checked when read; sessions
        // from elsewhere (the simulator, the two-Myo loader, a caller's own) are checked here too.
        let first = &sessions[0];
        for s in &sessions {
            s.validate().map_err(|source| EvalError::Protocol {
                subject: s.subject.clone(),
                session: s.session,
                source,
            })?;
            if s.sample_rate_hz != first.sample_rate_hz {
                return Err(EvalError::MixedRates {
                    subject: name.clone(),
                    session: s.session,
                    rate_hz: s.sample_rate_hz,
                    first_session: first.session,
                    first_rate_hz: first.sample_rate_hz,
                });
            }
        }
        // Offline, a frame no armband can produce is refused here, before the segmentation and the
        // evidence curves take it in; online the same frame is dropped and leaves a gap.
        for s in &sessions {
            for (frame, values) in s.frames.iter().enumerate() {
                validate_frame(values).map_err(|source| EvalError::Frame {
                    subject: s.subject.clone(),
                    session: s.session,
                    frame,
                    source,
                })?;
            }
        }
        let segmentations = sessions
            .iter()
            .map(|s| params.segment(&s.frames))
            .collect::<Result<Vec<_>, _>>()?;
        let mut movements = Vec::new();
        for (i, (s, seg)) in sessions.iter().zip(&segmentations).enumerate() {
            movements.extend(label(i, s, seg)?);
        }
        Ok(Self {
            name,
            classes,
            sessions,
            segmentations,
            movements,
        })
    }

    /// Groups sessions by subject, in order of first appearance, and segments each subject.
    pub fn group(
        sessions: Vec<Session>,
        params: &SegmentationParams,
    ) -> Result<Vec<Self>, EvalError> {
        let mut names: Vec<String> = Vec::new();
        for s in &sessions {
            if !names.contains(&s.subject) {
                names.push(s.subject.clone());
            }
        }
        let mut by_name: Vec<Vec<Session>> = vec![Vec::new(); names.len()];
        for s in sessions {
            let i = names
                .iter()
                .position(|n| *n == s.subject)
                .expect("collected above");
            by_name[i].push(s);
        }
        names
            .into_iter()
            .zip(by_name)
            .map(|(name, sessions)| Self::new(name, sessions, params))
            .collect()
    }

    /// The same subject restricted to the named classes (the paper's 4-class set N, E, S, W out of
    /// the 8 recorded directions), with the classes renumbered in the given order; `None` if a name is
    /// missing.
    pub fn restricted(&self, names: &[&str]) -> Option<Self> {
        let map: Vec<usize> = names
            .iter()
            .map(|n| self.classes.iter().position(|c| c == n))
            .collect::<Option<_>>()?;
        let movements = self
            .movements
            .iter()
            .filter_map(|m| {
                map.iter()
                    .position(|&c| c == m.class)
                    .map(|class| Movement { class, ..m.clone() })
            })
            .collect();
        Some(Self {
            name: self.name.clone(),
            classes: names.iter().map(|s| s.to_string()).collect(),
            sessions: self.sessions.clone(),
            segmentations: self.segmentations.clone(),
            movements,
        })
    }

    /// Per frame of each session, the class of the labelled forward movement it is in.
    pub fn frame_labels(&self) -> Vec<Vec<Option<usize>>> {
        let mut labels: Vec<Vec<Option<usize>>> = self
            .sessions
            .iter()
            .map(|s| vec![None; s.frames.len()])
            .collect();
        for m in &self.movements {
            for l in &mut labels[m.session][m.frames.clone()] {
                *l = Some(m.class);
            }
        }
        labels
    }

    /// Mean length in frames of the REST and of the MOTION runs of the segmentations.
    pub fn mean_run_lengths(&self) -> (f64, f64) {
        let mean = |value: bool| {
            let lengths: Vec<usize> = self
                .segmentations
                .iter()
                .flat_map(|s| runs(&s.motion, value).into_iter().map(|r| r.len()))
                .collect();
            lengths.iter().sum::<usize>() as f64 / lengths.len().max(1) as f64
        };
        (mean(false), mean(true))
    }

    /// Frame rate, Hz, of every session ([`Subject::new`] refuses mixed rates).
    pub fn sample_rate_hz(&self) -> f64 {
        self.sessions[0].sample_rate_hz
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cut_moves_to_the_middle_of_the_nearest_rest_between_movements() {
        let movements = [10..40, 60..100, 140..150];
        assert_eq!(rest_cut(&movements, 90), 120, "nearer the second rest");
        assert_eq!(rest_cut(&movements, 75), 50);
        assert_eq!(rest_cut(&movements, 45), 50, "in a rest, to its middle");
        assert_eq!(rest_cut(&movements, 12), 50, "each side keeps a movement");
        assert_eq!(rest_cut(&movements, 148), 120);
        // Before the first movement or after the last, a cut loses none.
        for at in [0, 10, 150, 199, 200] {
            assert_eq!(rest_cut(&movements, at), at);
        }
        assert_eq!(rest_cut(&[], 45), 45);
        assert_eq!(
            rest_cut(&movements[1..2], 70),
            70,
            "one movement: no rest to move to"
        );
    }
}
