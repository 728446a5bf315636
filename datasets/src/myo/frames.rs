//! Two Myos' four streams to 100 Hz frames, sample by sample: the one code path from armband
//! samples to frames, whether they come from a recording ([`super::load_task`] pushes its rows
//! through it) or live from the armbands.
//!
//! Per armband: IMU samples (angular velocity in rad/s, acceleration in g) and raw EMG samples.
//! EMG notifications carry two samples 5 ms apart under one stamp, so each sample is held until the
//! next arrives and, when the two share a stamp, moved a period before it; it then goes through
//! the electrode's envelope ([`Envelope`]) at the raw rate. Frames lie on a grid from the first
//! time all four streams cover, every 10 ms, each channel interpolated linearly between the two
//! samples of its stream around the frame's time; a frame is out as soon as every stream has a
//! sample at or after it.

use std::collections::VecDeque;

use reachcast_motion::{Armband, CHANNELS};

use super::{EMG_RATE_HZ, FRAME_RATE_HZ};
use crate::emg::Envelope;

/// A stream's samples from the one before the next frame's time on.
#[derive(Debug, Clone, Default)]
struct Track<const N: usize> {
    samples: VecDeque<(f64, [f64; N])>,
}

impl<const N: usize> Track<N> {
    fn first(&self) -> Option<f64> {
        self.samples.front().map(|s| s.0)
    }

    fn last(&self) -> Option<f64> {
        self.samples.back().map(|s| s.0)
    }

    /// The stream at `t`, from the first pair whose later sample is at or after `t` (or the last
    /// pair); drops the samples before that pair, which no later frame needs.
    fn at(&mut self, t: f64) -> [f64; N] {
        while self.samples.len() > 2 && self.samples[1].0 < t {
            self.samples.pop_front();
        }
        let (t0, v0) = self.samples[0];
        let (t1, v1) = self.samples[1];
        let w = if t1 > t0 {
            ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        core::array::from_fn(|k| v0[k] * (1.0 - w) + v1[k] * w)
    }
}

/// One armband's EMG on its way to its track: the held sample (raw stamp, values), and the
/// electrodes' envelopes.
#[derive(Debug, Clone)]
struct Emg {
    held: Option<(f64, [f64; 8])>,
    envelopes: [Envelope; 8],
    track: Track<8>,
}

impl Emg {
    fn new() -> Self {
        Self {
            held: None,
            envelopes: core::array::from_fn(|_| Envelope::new(EMG_RATE_HZ)),
            track: Track::default(),
        }
    }

    /// Releases the held sample at `t`, through the envelopes.
    fn release(&mut self, t: f64, raw: [f64; 8]) {
        let mut envelope = [0.0; 8];
        for ((out, x), e) in envelope.iter_mut().zip(raw).zip(&mut self.envelopes) {
            *out = e.step(x);
        }
        self.track.samples.push_back((t, envelope));
    }

    fn push(&mut self, t: f64, raw: [f64; 8]) {
        if let Some((held_t, held)) = self.held.replace((t, raw)) {
            // The first of a notification's two samples: a period before the second.
            let period = 1.0 / EMG_RATE_HZ;
            let held_t = if t - held_t < 0.5 * period {
                t - period
            } else {
                held_t
            };
            self.release(held_t, held);
        }
    }

    fn flush(&mut self) {
        if let Some((t, raw)) = self.held.take() {
            self.release(t, raw);
        }
    }
}

/// Frames of two armbands' streams.
#[derive(Debug, Clone)]
pub struct FrameAssembler {
    imu: [Track<6>; 2],
    emg: [Emg; 2],
    start: Option<f64>,
    next: usize,
}

impl Default for FrameAssembler {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameAssembler {
    /// No samples yet.
    pub fn new() -> Self {
        Self {
            imu: [Track::default(), Track::default()],
            emg: [Emg::new(), Emg::new()],
            start: None,
            next: 0,
        }
    }

    /// An IMU sample of `band` at `t` s: angular velocity xyz (rad/s), then acceleration xyz
    /// (g). Each stream's samples come in time order.
    pub fn imu(&mut self, band: Armband, t: f64, values: [f64; 6]) {
        self.imu[band.index()].samples.push_back((t, values));
    }

    /// A raw EMG sample of `band` at `t` s (its notification's stamp).
    pub fn emg(&mut self, band: Armband, t: f64, raw: [f64; 8]) {
        self.emg[band.index()].push(t, raw);
    }

    /// The time of frame `i`, once the grid has a start.
    fn time(&self, i: usize) -> Option<f64> {
        self.start.map(|s| s + i as f64 / FRAME_RATE_HZ)
    }

    fn tracks_first(&self) -> Option<f64> {
        let firsts = [
            self.imu[0].first(),
            self.imu[1].first(),
            self.emg[0].track.first(),
            self.emg[1].track.first(),
        ];
        firsts
            .into_iter()
            .try_fold(f64::MIN, |a, t| t.map(|t| a.max(t)))
    }

    fn tracks_last(&self) -> Option<f64> {
        [
            self.imu[0].last(),
            self.imu[1].last(),
            self.emg[0].track.last(),
            self.emg[1].track.last(),
        ]
        .into_iter()
        .try_fold(f64::MAX, |a, t| t.map(|t| a.min(t)))
    }

    /// The next frame whose time all four streams now cover, if there is one: what a live
    /// source asks after each sample, without allocating.
    pub fn next_frame(&mut self) -> Option<[f64; CHANNELS]> {
        if self.start.is_none() {
            self.start = self.tracks_first();
        }
        let t = self.time(self.next)?;
        (t <= self.tracks_last()? && !self.too_short()).then(|| self.frame(t))
    }

    /// Every frame whose time all four streams now cover, in order.
    pub fn ready(&mut self) -> Vec<[f64; CHANNELS]> {
        core::iter::from_fn(|| self.next_frame()).collect()
    }

    /// The frames still due at the end of a recording: its held samples released, and every
    /// frame up to the last time all four streams cover, counted as a recording's span is.
    pub fn finish(&mut self) -> Vec<[f64; CHANNELS]> {
        for emg in &mut self.emg {
            emg.flush();
        }
        let mut frames = self.ready();
        if let (Some(start), Some(end)) = (self.start, self.tracks_last()) {
            let count = ((end - start) * FRAME_RATE_HZ).floor() as usize + 1;
            while self.next < count && !self.too_short() {
                let t = start + self.next as f64 / FRAME_RATE_HZ;
                frames.push(self.frame(t));
            }
        }
        frames
    }

    /// The grid's start and the last time all four streams cover, once every stream has begun.
    pub fn span(&self) -> Option<(f64, f64)> {
        self.start.zip(self.tracks_last())
    }

    /// Whether a stream has fewer than the two samples an interpolation needs.
    fn too_short(&self) -> bool {
        self.imu.iter().any(|t| t.samples.len() < 2)
            || self.emg.iter().any(|e| e.track.samples.len() < 2)
    }

    fn frame(&mut self, t: f64) -> [f64; CHANNELS] {
        let mut frame = [0.0; CHANNELS];
        for band in Armband::ALL {
            let b = band.index();
            let inertial = self.imu[b].at(t);
            frame[band.gyro()].copy_from_slice(&inertial[..3]);
            frame[band.accel()].copy_from_slice(&inertial[3..]);
            frame[band.emg()].copy_from_slice(&self.emg[b].track.at(t));
        }
        self.next += 1;
        frame
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_notification_s_first_sample_moves_a_period_before_its_second_and_frames_interpolate() {
        let mut sut = FrameAssembler::new();
        for band in Armband::ALL {
            // IMU at 0, 1, 2 s: the gyro x ramps 0, 1, 2.
            for (t, x) in [(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)] {
                sut.imu(band, t, [x, 0.0, 0.0, 0.0, 0.0, 1.0]);
            }
            // Two notifications of two samples each, then the end at 2 s.
            for t in [0.00002, 0.00002, 0.01002, 0.01002, 2.0] {
                sut.emg(band, t, [10.0; 8]);
            }
        }
        let frames = sut.finish();
        let (start, end) = sut.span().unwrap();
        // The first EMG sample moved to 0.00002 − 0.005 s; the IMU starts later, at 0.
        assert_eq!(start, 0.0);
        assert_eq!(end, 2.0);
        assert_eq!(frames.len(), 201);
        for (i, frame) in frames.iter().enumerate() {
            let t = i as f64 / FRAME_RATE_HZ;
            assert!(
                (frame[Armband::Forearm.gyro().start] - t).abs() < 1e-12,
                "{i}"
            );
            assert_eq!(frame[Armband::UpperArm.accel().end - 1], 1.0);
        }
        // A constant |10| through the envelope (started at its first value) stays 10.
        assert!((frames[100][Armband::UpperArm.emg().start] - 10.0).abs() < 1e-9);
    }

    #[test]
    fn live_frames_come_as_soon_as_every_stream_covers_them() {
        let mut sut = FrameAssembler::new();
        for band in Armband::ALL {
            sut.imu(band, 0.0, [0.0; 6]);
            sut.imu(band, 0.02, [0.0; 6]);
        }
        assert!(sut.ready().is_empty(), "no EMG yet");
        for band in Armband::ALL {
            for t in [0.0, 0.005, 0.01, 0.015] {
                sut.emg(band, t, [1.0; 8]);
            }
        }
        // EMG released up to 0.01 s (the last sample is held for its pair): frames at 0 and 10 ms.
        assert_eq!(sut.ready().len(), 2);
        assert!(sut.ready().is_empty());
        for band in Armband::ALL {
            sut.emg(band, 0.02, [1.0; 8]);
        }
        assert!(sut.ready().is_empty(), "EMG released only to 15 ms");
        for band in Armband::ALL {
            sut.emg(band, 0.025, [1.0; 8]);
        }
        assert_eq!(sut.ready().len(), 1, "the frame at 20 ms");
    }
}
