//! Latency benchmarking of reachcast.
//!
//! The processes record what they receive into HDR interval logs
//! (`reachcast_shared_types::probe`); this crate runs the real chain under the supervisor to make
//! them ([`chain`]), reads them back into the stages a person asks about ([`stages`]), and says
//! what they hold ([`report`], [`plot`]), with or without a [`hog`] on the other core. The
//! `latency` binary is its command line. [`time_online_chain`] times the online path in one
//! process, step by step, for the offline evaluation.

pub mod chain;
pub mod hog;
pub mod plot;
pub mod report;
pub mod stages;

use reachcast_motion::Frame;
use reachcast_motion::model::Model;
use reachcast_motion::online::{OnlineChain, Stamp};
use reachcast_shared_types::probe::Latency;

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
