//! Latency measurement of reachcast's stages.
//!
//! Durations are recorded in nanoseconds into HDR histograms (3 significant digits, 1 ns to 10 s),
//! so a p99.9 over millions of steps costs a few kilobytes and no sorting. [`time_online_chain`]
//! times the online path as the processes run it, step by step.

use std::fmt;
use std::time::Duration;

use hdrhistogram::Histogram;
use reachcast_motion::Frame;
use reachcast_motion::model::Model;
use reachcast_motion::online::{OnlineChain, Stamp};

/// A latency histogram of one stage or hop.
#[derive(Debug, Clone)]
pub struct Latency {
    histogram: Histogram<u64>,
}

impl Default for Latency {
    fn default() -> Self {
        Self::new()
    }
}

impl Latency {
    /// An empty histogram covering 1 ns to 10 s.
    pub fn new() -> Self {
        Self {
            histogram: Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid bounds"),
        }
    }

    /// Records one duration (saturating at 10 s).
    pub fn record(&mut self, d: Duration) {
        let ns = u64::try_from(d.as_nanos())
            .unwrap_or(u64::MAX)
            .clamp(1, self.histogram.high());
        self.histogram.record(ns).expect("clamped into range");
    }

    /// Number of recorded durations.
    pub fn count(&self) -> u64 {
        self.histogram.len()
    }

    /// The duration at quantile `q` (0-1).
    pub fn quantile(&self, q: f64) -> Duration {
        Duration::from_nanos(self.histogram.value_at_quantile(q))
    }

    /// The headline percentiles.
    pub fn summary(&self) -> Summary {
        Summary {
            count: self.count(),
            p50: self.quantile(0.5),
            p90: self.quantile(0.9),
            p99: self.quantile(0.99),
            p999: self.quantile(0.999),
            max: Duration::from_nanos(self.histogram.max()),
        }
    }
}

/// Percentiles of a [`Latency`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Summary {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50: Duration,
    /// 90th percentile.
    pub p90: Duration,
    /// 99th percentile.
    pub p99: Duration,
    /// 99.9th percentile.
    pub p999: Duration,
    /// Largest.
    pub max: Duration,
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let us = |d: Duration| d.as_secs_f64() * 1e6;
        write!(
            f,
            "n={} p50={:.2}µs p90={:.2}µs p99={:.2}µs p99.9={:.2}µs max={:.2}µs",
            self.count,
            us(self.p50),
            us(self.p90),
            us(self.p99),
            us(self.p999),
            us(self.max)
        )
    }
}

/// Runs the online chain of `model` over each recording (a stream of its own) and times every
/// step: stream checks, validation, prediction, evidence, rule T and FSM.
pub fn time_online_chain(model: &Model, recordings: &[&[Frame]]) -> Latency {
    let mut latency = Latency::new();
    for (stream, frames) in recordings.iter().enumerate() {
        let mut chain = OnlineChain::new(model);
        for (seq, frame) in frames.iter().enumerate() {
            let stamp = Stamp {
                stream: stream as u64,
                seq: seq as u64,
            };
            let t = std::time::Instant::now();
            let step = chain.step(stamp, frame);
            latency.record(t.elapsed());
            std::hint::black_box(step).ok();
        }
    }
    latency
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution_are_within_0_1_percent() {
        let mut sut = Latency::new();
        for us in 1..=1000 {
            sut.record(Duration::from_micros(us));
        }
        let s = sut.summary();
        assert_eq!(s.count, 1000);
        // Three significant digits: within 0.1 %.
        assert!((s.p50.as_secs_f64() * 1e6 - 500.0).abs() <= 0.5, "{s}");
        assert!((s.p99.as_secs_f64() * 1e6 - 990.0).abs() <= 1.0, "{s}");
        assert!((s.max.as_secs_f64() * 1e6 - 1000.0).abs() <= 1.0, "{s}");
        sut.record(Duration::from_secs(100));
        assert_eq!(
            sut.summary().max,
            Duration::from_nanos(sut.histogram.high()).max(sut.summary().max)
        );
    }
}
