//! The stages a report names, and where in the processes' logs each is measured.
//!
//! Every process records what it receives (`<topic>.hop`, `.age`, `.step`, `.handle`) and its
//! wake-ups (`wake`); a stage is one such metric of one process. A step is read from the stamps
//! its own message carries (received → sent), by the process that receives the message, so no
//! process times itself; a hop is from the sender's send to the receiver's receive, wake-up delay
//! included.

use std::collections::BTreeMap;

use reachcast_shared_types::probe::{Latency, ProbeLog, ProcessTimes};

/// What a stage measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Processing of one frame: the per-step budget applies.
    Step,
    /// From one process to the next.
    Hop,
    /// From the frame's sampling to a process.
    EndToEnd,
    /// From what woke a process to it running.
    Wake,
}

/// A stage of the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stage {
    /// Its name in tables and plots.
    pub name: &'static str,
    /// What it is.
    pub kind: Kind,
    /// The process whose log holds it.
    pub process: &'static str,
    /// The metric in that log.
    pub metric: &'static str,
}

const fn stage(
    name: &'static str,
    kind: Kind,
    process: &'static str,
    metric: &'static str,
) -> Stage {
    Stage {
        name,
        kind,
        process,
        metric,
    }
}

/// Every stage, in pipeline order. In a run on two hosts ([`crate::chain`]) the robot PC's
/// stages count from the frame's arrival there: `sensor → predictor` is then from the bridge, and
/// the way across is `sensor → bridge-in (ROS 2)`.
pub const STAGES: [Stage; 16] = [
    stage("predictor step", Kind::Step, "fsm", "prediction.step"),
    stage(
        "predictor step + publish",
        Kind::Step,
        "predictor",
        "sensor-frame.handle",
    ),
    stage("fsm step", Kind::Step, "robot-driver", "fsm-status.step"),
    stage("fsm step + publish", Kind::Step, "fsm", "prediction.handle"),
    stage(
        "sensor → bridge-out",
        Kind::Hop,
        "bridge-out",
        "sensor-frame.hop",
    ),
    stage(
        "sensor → bridge-in (ROS 2)",
        Kind::Hop,
        "bridge-in",
        "sensor-frame.age",
    ),
    stage(
        "sensor → predictor",
        Kind::Hop,
        "predictor",
        "sensor-frame.hop",
    ),
    stage(
        "sampled → predictor",
        Kind::EndToEnd,
        "predictor",
        "sensor-frame.age",
    ),
    stage("predictor → fsm", Kind::Hop, "fsm", "prediction.hop"),
    stage(
        "fsm → robot-driver",
        Kind::Hop,
        "robot-driver",
        "fsm-status.hop",
    ),
    stage("sensor → fsm", Kind::EndToEnd, "fsm", "prediction.age"),
    stage(
        "sensor → robot-driver",
        Kind::EndToEnd,
        "robot-driver",
        "fsm-status.age",
    ),
    stage("wake-up: sensor", Kind::Wake, "sensor", "wake"),
    stage("wake-up: predictor", Kind::Wake, "predictor", "wake"),
    stage("wake-up: fsm", Kind::Wake, "fsm", "wake"),
    stage("wake-up: robot-driver", Kind::Wake, "robot-driver", "wake"),
];

/// The end-to-end stage the headline numbers are about.
pub const END_TO_END: &str = "sensor → robot-driver";

/// Each stage's histogram over a run's logs (all intervals, all instances of its process), for
/// the stages that recorded anything.
pub fn stage_latencies(logs: &[ProbeLog]) -> Vec<(Stage, Latency)> {
    let mut totals: BTreeMap<(&str, String), Latency> = BTreeMap::new();
    for log in logs {
        for (metric, latency) in log.totals() {
            totals
                .entry((log.process.as_str(), metric))
                .or_default()
                .add(&latency);
        }
    }
    STAGES
        .iter()
        .filter_map(|s| {
            totals
                .get(&(s.process, s.metric.to_string()))
                .filter(|l| l.count() > 0)
                .map(|l| (*s, l.clone()))
        })
        .collect()
}

/// Each process's CPU time, added over its instances.
pub fn process_times(logs: &[ProbeLog]) -> BTreeMap<String, ProcessTimes> {
    let mut times: BTreeMap<String, ProcessTimes> = BTreeMap::new();
    for log in logs {
        if let Some(t) = log.times {
            *times.entry(log.process.clone()).or_default() += t;
        }
    }
    times
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachcast_shared_types::probe::Probe;

    #[test]
    fn stages_are_read_from_the_log_of_the_process_that_receives() {
        let dir = std::env::temp_dir().join(format!("reachcast-stages-{}", std::process::id()));
        let mut logs = Vec::new();
        for (process, metric, ns) in [
            ("fsm", "prediction.step", 900),
            ("fsm", "prediction.hop", 20_000),
            ("robot-driver", "fsm-status.age", 60_000),
            ("predictor", "prediction.step", 1),
        ] {
            let mut probe = Probe::create(&dir.join(process), process, 0).unwrap();
            let m = probe.metric(metric).unwrap();
            for _ in 0..10 {
                probe.record(m, ns);
            }
            logs.push(ProbeLog::read(&probe.finish(1).unwrap()).unwrap());
        }
        let stages = stage_latencies(&logs);
        let names: Vec<_> = stages.iter().map(|(s, _)| s.name).collect();
        assert_eq!(names, ["predictor step", "predictor → fsm", END_TO_END]);
        let step = &stages[0].1;
        assert_eq!(step.count(), 10, "the predictor's own record is no stage");
        assert_eq!(step.quantile(0.5).as_nanos(), 900);
        assert!(process_times(&logs)["fsm"].on_cpu_ns > 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
