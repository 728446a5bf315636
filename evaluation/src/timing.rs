//! The FSM's X and Y from a subject's offline segmentation.
//!
//! X (consecutive samples of one HMM state before a/ transition) and Y (MOTION samples without a
//! decision before giving up to On Target) are in samples; the paper sets them from its data without
//! saying how. Here they are shares of the subject's own mean REST and MOTION runs, so they follow
//! the subject's pace and the frame rate.

use reachcast_motion::fsm::{FsmMode, FsmParams};

use crate::Subject;

/// How X and Y follow from the segmentation. Unchecked; see [`FsmTimingParams::check`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FsmTimingParams {
    /// X as a share of the mean REST run.
    pub x_share_of_rest: f64,
    /// Y as a share of the mean MOTION run.
    pub y_share_of_motion: f64,
}

impl Default for FsmTimingParams {
    /// X a tenth of a typical rest (a state change is trusted after ~0.2 s of a ~2 s rest); Y one
    /// typical movement: after a movement's length without a decision, give up.
    fn default() -> Self {
        Self {
            x_share_of_rest: 0.1,
            y_share_of_motion: 1.0,
        }
    }
}

/// Why [`FsmTimingParams`] were refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FsmTimingError {
    /// A share that is not a positive number: the count would be 0 samples, or undefined.
    #[error("{name} is {value}; it must be a positive share of the mean run length")]
    Share {
        /// Which share.
        name: &'static str,
        /// Its value.
        value: f64,
    },
}

impl FsmTimingParams {
    /// Checks that both shares are positive and finite.
    pub fn check(&self) -> Result<FsmTimingValidParams, FsmTimingError> {
        for (name, value) in [
            ("x_share_of_rest", self.x_share_of_rest),
            ("y_share_of_motion", self.y_share_of_motion),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(FsmTimingError::Share { name, value });
            }
        }
        Ok(FsmTimingValidParams(*self))
    }
}

/// Checked [`FsmTimingParams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FsmTimingValidParams(FsmTimingParams);

impl FsmTimingValidParams {
    /// X and Y from the subject's segmentation, each at least 1 sample, and the alternation of
    /// its recordings: the paper's out and back for protocol recordings, every movement a reach for
    /// recordings without one (each of whose movements has the recording's class).
    pub fn fit(&self, subject: &Subject) -> FsmParams {
        let (rest, motion) = subject.mean_run_lengths();
        FsmParams {
            x: ((self.0.x_share_of_rest * rest).round() as usize).max(1),
            y: ((self.0.y_share_of_motion * motion).round() as usize).max(1),
            mode: if subject.has_protocol() {
                FsmMode::OutAndBack
            } else {
                FsmMode::EveryMovement
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachcast_datasets::{Session, Trial};
    use reachcast_motion::segmentation::Segmentation;

    #[test]
    fn a_zero_negative_or_infinite_share_is_refused() {
        for value in [0.0, -0.1, f64::INFINITY] {
            let x = FsmTimingParams {
                x_share_of_rest: value,
                ..FsmTimingParams::default()
            };
            assert!(
                matches!(
                    x.check(),
                    Err(FsmTimingError::Share {
                        name: "x_share_of_rest",
                        ..
                    })
                ),
                "{value}"
            );
            let y = FsmTimingParams {
                y_share_of_motion: value,
                ..FsmTimingParams::default()
            };
            assert!(
                matches!(
                    y.check(),
                    Err(FsmTimingError::Share {
                        name: "y_share_of_motion",
                        ..
                    })
                ),
                "{value}"
            );
        }
    }

    /// A subject whose one session is segmented as 200 rest, 80 motion, 150 rest, 100 motion,
    /// 250 rest samples: mean REST run 200, mean MOTION run 90.
    fn subject() -> Subject {
        let mut motion = vec![false; 780];
        motion[200..280].fill(true);
        motion[430..530].fill(true);
        Subject {
            name: "s1".into(),
            classes: vec!["N".into(), "S".into()],
            sessions: vec![Session {
                subject: "s1".into(),
                session: 0,
                sample_rate_hz: 100.0,
                classes: vec!["N".into(), "S".into()],
                movement_class: None,
                frames: vec![[0.0; reachcast_motion::CHANNELS]; 780],
                trials: vec![Trial {
                    class: 0,
                    forward: Some(200..280),
                    backward: Some(430..530),
                    cued: None,
                }],
            }],
            segmentations: vec![Segmentation {
                filtered: Vec::new(),
                threshold: 0.0,
                motion_share: Vec::new(),
                motion,
            }],
            movements: Vec::new(),
        }
    }

    #[test]
    fn x_and_y_are_shares_of_the_mean_rest_and_motion_runs() {
        let subject = subject();
        assert_eq!(subject.mean_run_lengths(), (200.0, 90.0));
        let fsm = FsmTimingParams::default().check().unwrap().fit(&subject);
        assert_eq!(fsm, FsmParams::new(20, 90));
        let tiny = FsmTimingParams {
            x_share_of_rest: 1e-4,
            y_share_of_motion: 0.5,
        };
        assert_eq!(tiny.check().unwrap().fit(&subject), FsmParams::new(1, 45));
    }

    #[test]
    fn a_recording_without_a_protocol_makes_every_movement_a_reach() {
        let mut subject = subject();
        subject.sessions[0].trials.clear();
        subject.sessions[0].movement_class = Some(1);
        let fsm = FsmTimingParams::default().check().unwrap().fit(&subject);
        assert_eq!(
            fsm,
            FsmParams {
                mode: FsmMode::EveryMovement,
                ..FsmParams::new(20, 90)
            }
        );
    }
}
