//! The way in, its first step: a frame's three ROS 2 messages — both armbands' `Imu` and the
//! `Emg`, which the way out stamps alike — joined back into the 28 values of a frame.
//!
//! DDS delivers each topic on its own, best effort, so the parts of a frame arrive in any order and
//! some never do. A [`FrameJoiner`] holds the parts of the last [`PENDING`] stamps; a frame is out
//! as soon as its third part arrives, and the incomplete ones stamped before it are dropped then
//! (counted as lost): frames go out in stamp order, and a frame that lost a part never waits
//! behind a later one. A part with a foreign frame id, a value that is not finite, a stamp that is
//! not one (nanoseconds past a second) or a stamp behind the last frame out is refused ([`Refused`]) — unless it is more than [`RESTART_NS`] behind: its
//! sender started over on a clock that was set back, and the joiner starts over with it.

use std::collections::VecDeque;

use reachcast_motion::{Armband, CHANNELS, Frame};

use crate::convert::{EMG_FRAME_ID, STANDARD_GRAVITY, frame_id};
use crate::messages::{Emg, Imu, Time};

/// Stamps whose parts are held at once: 0.64 s of frames at 100 Hz.
pub const PENDING: usize = 64;

/// How far behind the last frame out a part's stamp must be to start the joiner over, ns: further
/// than any part is ever delayed on its way.
pub const RESTART_NS: i128 = 1_000_000_000;

/// A frame whose parts all came: its values, the stamp they shared, and the stream and number its
/// sender gave it (the `Emg` carries them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joined {
    /// When the frame was sampled, by its sender's clock.
    pub stamp: Time,
    /// Its stream at the sender.
    pub stream: u64,
    /// Its number there.
    pub seq: u64,
    /// Its 28 channels.
    pub values: Frame,
}

/// The parts of one frame received so far.
#[derive(Debug, Clone, Default)]
struct Parts {
    imu: [Option<([f64; 3], [f64; 3])>; 2],
    /// The envelopes, and the frame's stream and number.
    emg: Option<([f64; 16], u64, u64)>,
}

impl Parts {
    fn joined(&self, stamp: Time) -> Option<Joined> {
        let [Some(upper), Some(fore)] = self.imu else {
            return None;
        };
        let (envelope, stream, seq) = self.emg?;
        let mut values = [0.0; CHANNELS];
        for (band, (gyro, accel)) in Armband::ALL.into_iter().zip([upper, fore]) {
            values[band.gyro()].copy_from_slice(&gyro);
            values[band.accel()].copy_from_slice(&accel);
        }
        values[Armband::UpperArm.emg()].copy_from_slice(&envelope[..8]);
        values[Armband::Forearm.emg()].copy_from_slice(&envelope[8..]);
        Some(Joined {
            stamp,
            stream,
            seq,
            values,
        })
    }
}

/// Why a part was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    /// Its frame id is none of reachcast's.
    #[error("a frame id that is not one of reachcast's")]
    ForeignFrame,
    /// A value is NaN or infinite.
    #[error("a value that is not finite")]
    NotFinite,
    /// Its stamp is at or before the last frame out.
    #[error("stamped at or before the last frame out")]
    Late,
    /// Its stamp's nanoseconds are a second or more.
    #[error("a stamp whose nanoseconds are a second or more")]
    BadStamp,
}

/// Joins parts into frames; see the module's documentation.
#[derive(Debug, Clone, Default)]
pub struct FrameJoiner {
    pending: VecDeque<(Time, Parts)>,
    last_out: Option<Time>,
    /// Frames dropped for a part that never came.
    pub lost: u64,
    /// Parts refused.
    pub refused: u64,
}

impl FrameJoiner {
    /// Nothing held.
    pub fn new() -> Self {
        Self::default()
    }

    /// An armband's `Imu` (its frame id names the armband): the frame it completes, if it does.
    pub fn imu(&mut self, imu: &Imu) -> Result<Option<Joined>, Refused> {
        let Some(b) = Armband::ALL
            .iter()
            .position(|&band| imu.header.frame_id == frame_id(band))
        else {
            return self.refuse(Refused::ForeignFrame);
        };
        let w = imu.angular_velocity;
        let a = imu.linear_acceleration;
        let gyro = [w.x, w.y, w.z];
        let accel = [a.x, a.y, a.z].map(|v| v / STANDARD_GRAVITY);
        if gyro.iter().chain(&accel).any(|v| !v.is_finite()) {
            return self.refuse(Refused::NotFinite);
        }
        self.part(imu.header.stamp, |parts| parts.imu[b] = Some((gyro, accel)))
    }

    /// The `Emg`: the frame it completes, if it does.
    pub fn emg(&mut self, emg: &Emg) -> Result<Option<Joined>, Refused> {
        if emg.header.frame_id != EMG_FRAME_ID {
            return self.refuse(Refused::ForeignFrame);
        }
        if emg.envelope.iter().any(|v| !v.is_finite()) {
            return self.refuse(Refused::NotFinite);
        }
        let part = (emg.envelope, emg.stream, emg.seq);
        self.part(emg.header.stamp, |parts| parts.emg = Some(part))
    }

    fn refuse(&mut self, why: Refused) -> Result<Option<Joined>, Refused> {
        self.refused += 1;
        Err(why)
    }

    fn part(
        &mut self,
        stamp: Time,
        add: impl FnOnce(&mut Parts),
    ) -> Result<Option<Joined>, Refused> {
        if stamp.nanosec >= 1_000_000_000 {
            return self.refuse(Refused::BadStamp);
        }
        if let Some(last) = self.last_out {
            if last.as_nanos() - stamp.as_nanos() > RESTART_NS {
                self.pending.clear();
                self.last_out = None;
            } else if stamp.as_nanos() <= last.as_nanos() {
                return self.refuse(Refused::Late);
            }
        }
        let at = match self
            .pending
            .iter()
            .position(|(t, _)| t.as_nanos() >= stamp.as_nanos())
        {
            Some(i) if self.pending[i].0 == stamp => i,
            Some(i) => {
                self.pending.insert(i, (stamp, Parts::default()));
                i
            }
            None => {
                self.pending.push_back((stamp, Parts::default()));
                self.pending.len() - 1
            }
        };
        add(&mut self.pending[at].1);
        let Some(joined) = self.pending[at].1.joined(stamp) else {
            if self.pending.len() > PENDING {
                self.pending.pop_front();
                self.lost += 1;
            }
            return Ok(None);
        };
        // Out in stamp order: what is older than this frame lost a part.
        self.lost += at as u64;
        self.pending.drain(..=at);
        self.last_out = Some(stamp);
        Ok(Some(joined))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::{Clock, emg, imu};
    use reachcast_motion::online::Stamp;
    use reachcast_shared_types::messages::SensorFrame;
    use reachcast_shared_types::seam::FrameOrigin;

    fn parts(seq: u64) -> (SensorFrame, Imu, Imu, Emg) {
        let values: [f64; CHANNELS] = std::array::from_fn(|c| (c as f64 - 9.0) * 0.37 + seq as f64);
        let frame = SensorFrame::new(
            FrameOrigin {
                stamp: Stamp { stream: 1, seq },
                t_sensor_ns: 10_000_000 * (seq + 1),
            },
            values,
        );
        let clock = Clock::new(1_700_000_000_000_000_000, 0);
        (
            frame,
            imu(&frame, Armband::UpperArm, &clock),
            imu(&frame, Armband::Forearm, &clock),
            emg(&frame, &clock),
        )
    }

    fn same(a: &Frame, b: &Frame) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn a_frames_three_parts_in_any_order_give_its_values_back() {
        let mut sut = FrameJoiner::new();
        let (frame, upper, fore, e) = parts(0);
        assert_eq!(sut.emg(&e), Ok(None));
        assert_eq!(sut.imu(&fore), Ok(None));
        let Ok(Some(joined)) = sut.imu(&upper) else {
            panic!("the third part completes the frame")
        };
        assert!(same(&joined.values, &frame.values), "{joined:?}");
        assert_eq!(joined.stamp, upper.header.stamp);
        assert_eq!((joined.stream, joined.seq), (1, 0));
        assert_eq!((sut.lost, sut.refused), (0, 0));
    }

    #[test]
    fn a_frame_missing_a_part_is_dropped_when_a_later_one_completes_and_late_parts_are_refused() {
        let mut sut = FrameJoiner::new();
        let (_, upper0, _, e0) = parts(0);
        let (frame1, upper1, fore1, e1) = parts(1);
        assert_eq!(sut.imu(&upper0), Ok(None));
        assert_eq!(sut.emg(&e0), Ok(None));
        assert_eq!(sut.imu(&upper1), Ok(None));
        assert_eq!(sut.emg(&e1), Ok(None));
        let Ok(Some(joined)) = sut.imu(&fore1) else {
            panic!("frame 1 is complete")
        };
        assert!(same(&joined.values, &frame1.values));
        assert_eq!(sut.lost, 1, "frame 0 never got its forearm part");
        let (_, _, fore0, _) = parts(0);
        assert_eq!(
            sut.imu(&fore0),
            Err(Refused::Late),
            "behind the last frame out"
        );

        // A sender whose clock went back by more than RESTART_NS: joined from scratch.
        let (_, mut upper, mut fore, mut e) = parts(0);
        for header in [&mut upper.header, &mut fore.header, &mut e.header] {
            header.stamp.sec -= 2;
        }
        assert_eq!(sut.imu(&upper), Ok(None));
        assert_eq!(sut.imu(&fore), Ok(None));
        assert!(matches!(sut.emg(&e), Ok(Some(_))));
    }

    #[test]
    fn foreign_frames_values_that_are_not_finite_and_too_many_pending_stamps_are_bounded() {
        let mut sut = FrameJoiner::new();
        let (_, mut upper, _, mut e) = parts(0);
        upper.header.frame_id = "camera".into();
        assert_eq!(sut.imu(&upper), Err(Refused::ForeignFrame));
        e.envelope[3] = f64::NAN;
        assert_eq!(sut.emg(&e), Err(Refused::NotFinite));
        let (_, mut upper, _, _) = parts(0);
        upper.header.stamp.nanosec = 1_000_000_000;
        assert_eq!(sut.imu(&upper), Err(Refused::BadStamp));
        assert_eq!(sut.refused, 3);
        for seq in 0..(PENDING as u64 + 10) {
            let (_, upper, _, _) = parts(seq);
            assert_eq!(sut.imu(&upper), Ok(None));
        }
        assert_eq!(sut.pending.len(), PENDING);
        assert_eq!(sut.lost, 10);
    }
}
