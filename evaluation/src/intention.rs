//! Motion intention held to the offline segmentation on recordings it was not fitted on: how much
//! of the time the online detector agrees with it, whether and how soon it sees each movement
//! start, and how often it sees a start where there is none.
//!
//! The FSM starts accumulating evidence on a switch from REST to MOTION, so a movement whose start
//! the detector does not see as a switch (it still holds MOTION from the one before, across a short
//! pause) gets no command: on continuous tasks, `detected` matters more than `agreement`.

use rayon::prelude::*;
use reachcast_motion::Frame;
use reachcast_motion::features::gyro_speed;
use reachcast_motion::fsm::Intention;
use reachcast_motion::model::{IntentionDetector, IntentionModel};
use reachcast_motion::predictor::IntentionFilter;
use reachcast_motion::segmentation::Segmentation;

use crate::fit::{TrainingError, TrainingParams};
use crate::grid::mean_std;
use crate::{EvalError, Subject};

/// Frames before a segmented onset from which a switch to MOTION still counts as that movement's:
/// a causal detector may see a movement a little before the segmentation's smoothed stage 2 does.
pub const EARLY_FRAMES: usize = 10;

/// The intention detectors `evaluate` compares: the paper's, a lower-delay filter, and a change
/// detector on the paper's signal and on the lower-delay one.
pub const VARIANTS: [IntentionVariant; 5] = [
    IntentionVariant {
        name: "paper: HMM, order-4 band-pass",
        order: 4,
        detector: IntentionDetector::Hmm,
    },
    IntentionVariant {
        name: "HMM, order-2 band-pass",
        order: 2,
        detector: IntentionDetector::Hmm,
    },
    IntentionVariant {
        name: "HMM, order-1 band-pass",
        order: 1,
        detector: IntentionDetector::Hmm,
    },
    IntentionVariant {
        name: "CUSUM h = 4, order-4 band-pass",
        order: 4,
        detector: IntentionDetector::Cusum { threshold: 4.0 },
    },
    IntentionVariant {
        name: "CUSUM h = 4, order-1 band-pass",
        order: 1,
        detector: IntentionDetector::Cusum { threshold: 4.0 },
    },
];

/// One way of detecting motion intention: the band-pass order and the detector on its output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntentionVariant {
    /// What the report calls it.
    pub name: &'static str,
    /// Prototype order of the causal band-pass.
    pub order: usize,
    /// The detector.
    pub detector: IntentionDetector,
}

/// How a detector did on held-out recordings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct IntentionScore {
    /// Share of frames whose online state equals the segmentation's.
    pub agreement: f64,
    /// Share of segmented movements within which (from [`EARLY_FRAMES`] before the onset to the
    /// end) the detector switched from REST to MOTION.
    pub detected: f64,
    /// Mean time from the segmented onset to that switch, ms, over detected movements (negative:
    /// before it); `None` when no movement was detected.
    pub onset_delay_ms: Option<f64>,
    /// Its standard deviation (averaged over subjects by [`compare`]).
    pub onset_delay_std_ms: Option<f64>,
    /// Switches to MOTION that fall in no movement, per minute of recording.
    pub false_onsets_per_min: f64,
    /// Recordings scored.
    pub recordings: usize,
    /// Whether each was held out of the fit (false for a subject with one recording, which is
    /// fitted and scored on itself).
    pub held_out: bool,
}

/// The online REST (false) / MOTION (true) decision for every frame of a recording.
pub fn online_states(intention: &IntentionModel, frames: &[Frame]) -> Vec<bool> {
    let mut filter = IntentionFilter::new(intention);
    frames
        .iter()
        .map(|f| Intention::of(filter.step(gyro_speed(f)).1) == Intention::Motion)
        .collect()
}

/// What one recording contributes to an [`IntentionScore`].
#[derive(Debug, Clone, Default, PartialEq)]
struct Tally {
    agree: usize,
    frames: usize,
    movements: usize,
    /// Frames from each detected movement's onset to its switch (negative: early).
    delays: Vec<i64>,
    false_onsets: usize,
}

impl Tally {
    fn of(online: &[bool], segmentation: &Segmentation) -> Self {
        let movements = segmentation.movements();
        let switches: Vec<usize> = (1..online.len())
            .filter(|&t| online[t] && !online[t - 1])
            .chain(online.first().copied().filter(|&m| m).map(|_| 0))
            .collect();
        // Each movement's window: from EARLY_FRAMES before its onset, but not before the previous
        // movement ended, so one switch never counts for two movements.
        let windows: Vec<std::ops::Range<usize>> = movements
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let floor = if i > 0 { movements[i - 1].end } else { 0 };
                m.start.saturating_sub(EARLY_FRAMES).max(floor)..m.end
            })
            .collect();
        let delays = movements
            .iter()
            .zip(&windows)
            .filter_map(|(m, w)| {
                switches
                    .iter()
                    .filter(|t| w.contains(t))
                    .min()
                    .map(|&t| t as i64 - m.start as i64)
            })
            .collect();
        Self {
            agree: online
                .iter()
                .zip(&segmentation.motion)
                .filter(|(a, b)| a == b)
                .count(),
            frames: online.len(),
            movements: movements.len(),
            delays,
            false_onsets: switches
                .iter()
                .filter(|t| !windows.iter().any(|w| w.contains(t)))
                .count(),
        }
    }
}

/// Leave-one-recording-out: for each of `subject`'s sessions, motion intention is fitted with
/// `params`, at band-pass order `order` with `detector`, on the other sessions, run online over it,
/// and held to its segmentation. A subject with one session is fitted and scored on it.
pub fn cross_validate_intention(
    subject: &Subject,
    params: &TrainingParams,
    order: usize,
    detector: IntentionDetector,
) -> Result<IntentionScore, EvalError> {
    let checked = TrainingParams {
        intention_order: order,
        intention_detector: detector,
        sample_rate_hz: subject.sample_rate_hz(),
        ..params.clone()
    }
    .check()
    .map_err(TrainingError::from)?;
    let sessions = &subject.sessions;
    let held_out = sessions.len() > 1;
    let tallies: Vec<Tally> = (0..sessions.len())
        .into_par_iter()
        .map(|test| {
            let train: Vec<&[Frame]> = (0..sessions.len())
                .filter(|&s| s != test || !held_out)
                .map(|s| &sessions[s].frames[..])
                .collect();
            let intention = checked.fit_intention(&train)?;
            let online = online_states(&intention, &sessions[test].frames);
            Ok(Tally::of(&online, &subject.segmentations[test]))
        })
        .collect::<Result<_, EvalError>>()?;
    let sum = |f: fn(&Tally) -> usize| tallies.iter().map(f).sum::<usize>();
    let delays: Vec<f64> = tallies
        .iter()
        .flat_map(|t| &t.delays)
        .map(|&d| 1e3 * d as f64 / subject.sample_rate_hz())
        .collect();
    let (delay, delay_std) = if delays.is_empty() {
        (None, None)
    } else {
        let (m, s) = mean_std(&delays);
        (Some(m), Some(s))
    };
    let minutes = sum(|t| t.frames) as f64 / subject.sample_rate_hz() / 60.0;
    Ok(IntentionScore {
        agreement: sum(|t| t.agree) as f64 / sum(|t| t.frames).max(1) as f64,
        detected: delays.len() as f64 / sum(|t| t.movements).max(1) as f64,
        onset_delay_ms: delay,
        onset_delay_std_ms: delay_std,
        false_onsets_per_min: sum(|t| t.false_onsets) as f64 / minutes.max(f64::MIN_POSITIVE),
        recordings: sessions.len(),
        held_out,
    })
}

/// The intention filter orders training tries when none is given: the paper's and two of less
/// group delay.
pub const ORDERS: [usize; 3] = [4, 2, 1];

/// Detection may fall this far below the paper's order's, as a share of movements, for another
/// order to be chosen.
const DETECTION_SLACK: f64 = 0.02;

/// False onsets per minute another order may add to the paper's.
const FALSE_ONSET_SLACK: f64 = 1.0;

/// Of orders scored by [`cross_validate_intention`] (the first the reference, as in [`ORDERS`]),
/// the one with the least onset delay among those that detect as many movements as the first
/// (within [`DETECTION_SLACK`]) and see no more false onsets (within [`FALSE_ONSET_SLACK`] a
/// minute); the first when none does better. `scores` must not be empty.
pub fn choose_order(scores: &[(usize, IntentionScore)]) -> usize {
    let (reference, first) = scores[0];
    scores
        .iter()
        .filter(|(_, s)| {
            s.detected >= first.detected - DETECTION_SLACK
                && s.false_onsets_per_min <= first.false_onsets_per_min + FALSE_ONSET_SLACK
        })
        .filter_map(|(order, s)| Some((*order, s.onset_delay_ms?)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(reference, |(order, _)| order)
}

/// Each of [`VARIANTS`], cross-validated per subject ([`cross_validate_intention`]) and averaged
/// over subjects, in the order of [`VARIANTS`].
pub fn compare(
    subjects: &[Subject],
    params: &TrainingParams,
) -> Result<Vec<IntentionScore>, EvalError> {
    VARIANTS
        .iter()
        .map(|variant| {
            let per: Vec<IntentionScore> = subjects
                .iter()
                .map(|s| cross_validate_intention(s, params, variant.order, variant.detector))
                .collect::<Result<_, _>>()?;
            let mean =
                |f: fn(&IntentionScore) -> f64| mean_std(&per.iter().map(f).collect::<Vec<_>>()).0;
            // Over the subjects that detected a movement at all.
            let mean_of_some = |f: fn(&IntentionScore) -> Option<f64>| {
                let some: Vec<f64> = per.iter().filter_map(f).collect();
                (!some.is_empty()).then(|| mean_std(&some).0)
            };
            Ok(IntentionScore {
                agreement: mean(|s| s.agreement),
                detected: mean(|s| s.detected),
                onset_delay_ms: mean_of_some(|s| s.onset_delay_ms),
                onset_delay_std_ms: mean_of_some(|s| s.onset_delay_std_ms),
                false_onsets_per_min: mean(|s| s.false_onsets_per_min),
                recordings: per.iter().map(|s| s.recordings).sum(),
                held_out: per.iter().all(|s| s.held_out),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn segmentation(motion: Vec<bool>) -> Segmentation {
        Segmentation {
            filtered: vec![0.0; motion.len()],
            threshold: 0.0,
            motion_share: vec![0.0; motion.len()],
            motion,
        }
    }

    fn mask(spans: &[(usize, usize)], len: usize) -> Vec<bool> {
        (0..len)
            .map(|t| spans.iter().any(|&(a, b)| (a..b).contains(&t)))
            .collect()
    }

    #[test]
    fn onsets_are_matched_to_movements_and_the_rest_count_as_false() {
        // Movements 20-40, 60-80 and 100-120; the detector switches at 25 (late by 5), holds MOTION
        // across the pause into the second movement (missed), switches at 95 (5 early, within the
        // margin) and once at 150, in no movement.
        let truth = segmentation(mask(&[(20, 40), (60, 80), (100, 120)], 200));
        let online = mask(&[(25, 70), (95, 118), (150, 155)], 200);
        let sut = Tally::of(&online, &truth);
        assert_eq!(sut.movements, 3);
        assert_eq!(sut.delays, [5, -5]);
        assert_eq!(sut.false_onsets, 1);
        let disagree = 5 + 20 + 10 + 5 + 2 + 5;
        assert_eq!((sut.agree, sut.frames), (200 - disagree, 200));
    }

    fn score(detected: f64, delay: f64, false_onsets: f64) -> IntentionScore {
        IntentionScore {
            agreement: 0.8,
            detected,
            onset_delay_ms: Some(delay),
            onset_delay_std_ms: Some(10.0),
            false_onsets_per_min: false_onsets,
            recordings: 4,
            held_out: true,
        }
    }

    #[test]
    fn the_order_chosen_is_the_fastest_that_detects_as_much_with_as_few_false_onsets() {
        let fastest = [
            (4, score(0.9, 300.0, 0.2)),
            (2, score(0.95, 220.0, 0.3)),
            (1, score(0.89, 160.0, 1.1)),
        ];
        assert_eq!(choose_order(&fastest), 1);
        // Order 1 misses more movements; order 2 sees too many false onsets.
        let careful = [
            (4, score(0.9, 300.0, 0.2)),
            (2, score(0.95, 220.0, 1.3)),
            (1, score(0.85, 160.0, 0.2)),
        ];
        assert_eq!(choose_order(&careful), 4);
    }

    #[test]
    fn one_switch_never_counts_for_two_movements() {
        // Movements 20-40 and 45-60, 5 frames apart: the switch at 38 is the first's; the detector
        // holds MOTION across the pause, so the second is missed.
        let truth = segmentation(mask(&[(20, 40), (45, 60)], 80));
        let sut = Tally::of(&mask(&[(38, 60)], 80), &truth);
        assert_eq!((sut.delays.as_slice(), sut.false_onsets), (&[18][..], 0));
    }

    #[test]
    fn motion_from_the_first_frame_is_a_switch() {
        let truth = segmentation(mask(&[(0, 10)], 30));
        let sut = Tally::of(&mask(&[(0, 12)], 30), &truth);
        assert_eq!((sut.delays.as_slice(), sut.false_onsets), (&[0][..], 0));
    }
}
