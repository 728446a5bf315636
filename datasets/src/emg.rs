//! From raw sEMG to the envelopes that frames carry.
//!
//! The linear envelope: full-wave rectification, then a causal 2nd-order Butterworth low-pass at
//! 5 Hz at the raw rate. Causal, so the sensor process can compute it live with the same result as
//! offline; 5 Hz keeps the rise of a burst within ~50 ms while smoothing the noise-like raw signal.
//! Units stay the armband's raw int8 counts (0-128).

use reachcast_motion::dsp::{FilterBand, SosFilter, butterworth};

/// Low-pass corner of the envelope, Hz.
pub const ENVELOPE_CUTOFF_HZ: f64 = 5.0;

/// Streaming envelope of one electrode.
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    filter: SosFilter,
    started: bool,
}

impl Envelope {
    /// An envelope for raw samples at `raw_rate_hz` (the Myo streams 200 Hz).
    pub fn new(raw_rate_hz: f64) -> Self {
        let sections = butterworth(
            2,
            FilterBand::LowPass {
                cutoff: ENVELOPE_CUTOFF_HZ,
            },
            raw_rate_hz,
        )
        .expect("5 Hz is below Nyquist for any armband rate");
        Self {
            filter: SosFilter::new(sections).expect("designed filters have sections"),
            started: false,
        }
    }

    /// One raw sample in, the envelope out (never negative).
    pub fn step(&mut self, raw: f64) -> f64 {
        let rectified = raw.abs();
        if !self.started {
            self.filter.reset_to(rectified);
            self.started = true;
        }
        self.filter.step(rectified).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_tracks_the_amplitude_of_a_burst() {
        let mut sut = Envelope::new(200.0);
        // Alternating ±40 for 1 s, silence for 1 s.
        let out: Vec<f64> = (0..400)
            .map(|i| {
                sut.step(if i < 200 {
                    if i % 2 == 0 { 40.0 } else { -40.0 }
                } else {
                    0.0
                })
            })
            .collect();
        assert!((out[150] - 40.0).abs() < 1.0);
        assert!(out[399] < 1.0);
        assert!(out.iter().all(|v| *v >= 0.0));
    }
}
