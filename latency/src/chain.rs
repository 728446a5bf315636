//! One benchmark run of the real four-process chain under the supervisor: how it is set up
//! ([`Variant`]), run ([`run`]) and what it leaves ([`Measured`]).
//!
//! The chain is the pipeline's launch graph (`config/pipeline.toml`, compiled in) with a
//! simulated sensor that sends a given number of frames — paced at the session's 100 Hz, or in
//! lock-step with the FSM's status, as fast as the chain takes them — and every process given
//! `--probe <dir>` (and the variant's transport and wait), so each records the latencies of what
//! it receives into its own HDR interval log. The run has an isolation of its own, claimed for
//! its length, so it never meets a launch of the control PC.
//!
//! A run on two hosts splits the chain where `config/two-hosts/` does: the sensor and a
//! `ros2-bridge out` in one isolation, a `ros2-bridge in` (and `out`, as on a robot PC) with the
//! stages in another, so the frames cross on ROS 2 — DDS over loopback here, over the cell's
//! network between two PCs. The robot PC's bridge re-stamps each frame as it arrives, so its
//! stages count from the arrival; the way across is the bridge's `sensor-frame.age` (sampled → in),
//! which on one machine has one clock at both ends.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use reachcast_shared_types::isolation::{Claim, Isolation, IsolationError};
use reachcast_shared_types::probe::{ProbeError, ProbeLog};
use reachcast_shared_types::uds::Uds;
use reachcast_subscribers::launch::{LaunchConfig, LaunchError};
use reachcast_subscribers::pipeline::session_launch;
use reachcast_subscribers::supervisor::{Event, Supervisor};

use crate::hog::{Affinity, Hog, Warm};

/// How the chain's messages travel and wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Wait {
    /// iceoryx2, blocking in the WaitSet for every message.
    Block,
    /// iceoryx2, spinning up to this many µs before blocking.
    Spin(u64),
    /// Unix datagram sockets, blocking.
    Uds,
}

impl Wait {
    /// Its name in reports: `iceoryx2`, `iceoryx2-spin50`, `uds`.
    pub fn name(&self) -> String {
        match self {
            Wait::Block => "iceoryx2".into(),
            Wait::Spin(us) => format!("iceoryx2-spin{us}"),
            Wait::Uds => "uds".into(),
        }
    }

    /// Whether this is the iceoryx2 transport.
    pub fn is_iceoryx2(&self) -> bool {
        !matches!(self, Wait::Uds)
    }

    fn args(&self) -> Vec<String> {
        match self {
            Wait::Block => vec![],
            Wait::Spin(us) => vec!["--spin-us".into(), us.to_string()],
            Wait::Uds => vec!["--transport".into(), "uds".into()],
        }
    }
}

/// How the sensor sends its frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Pacing {
    /// At the session's rate (100 Hz), this many frames.
    Paced(usize),
    /// As fast as the chain takes them (one frame in flight), this many frames.
    AsFastAsPossible(usize),
}

impl Pacing {
    /// `paced` or `afap`.
    pub fn name(&self) -> &'static str {
        match self {
            Pacing::Paced(_) => "paced",
            Pacing::AsFastAsPossible(_) => "afap",
        }
    }

    /// Frames the sensor sends.
    pub fn frames(&self) -> usize {
        match *self {
            Pacing::Paced(n) | Pacing::AsFastAsPossible(n) => n,
        }
    }
}

/// One configuration of the chain to measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Variant {
    /// Transport and wait.
    pub wait: Wait,
    /// How frames are sent.
    pub pacing: Pacing,
    /// Whether a CPU hog loads one core meanwhile.
    pub hog: bool,
    /// Whether the chain's CPUs are kept from idling ([`crate::hog::Warm`]).
    pub warm: bool,
    /// Whether the chain runs as on two hosts, its frames crossing on ROS 2.
    pub two_hosts: bool,
}

impl Variant {
    /// Its name, also its folder: `iceoryx2-paced`, `uds-afap-hog`, `iceoryx2-paced-two-hosts`, …
    pub fn name(&self) -> String {
        format!(
            "{}-{}{}{}{}",
            self.wait.name(),
            self.pacing.name(),
            if self.hog { "-hog" } else { "" },
            if self.warm { "-warm" } else { "" },
            if self.two_hosts { "-two-hosts" } else { "" }
        )
    }
}

/// What a run leaves: every process's interval log, read back.
#[derive(Debug, Clone)]
pub struct Measured {
    /// The variant.
    pub variant: Variant,
    /// How long the chain ran, from the first process's start to the sensor's end.
    pub elapsed: Duration,
    /// Every process's log (a process restarted during the run would have two).
    pub logs: Vec<ProbeLog>,
    /// Where the logs are.
    pub dir: PathBuf,
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The launch could not be built or started.
    #[error(transparent)]
    Launch(#[from] LaunchError),
    /// The run's isolation could not be claimed or released.
    #[error(transparent)]
    Isolation(#[from] IsolationError),
    /// A log could not be read.
    #[error(transparent)]
    Probe(#[from] ProbeError),
    /// The run's folder could not be prepared or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The folder.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A process exited during the run: its measurements are not the chain's.
    #[error(
        "{variant}: {name} exited ({status}) during the run; its measurements would not be the chain's"
    )]
    Exited {
        /// The variant.
        variant: String,
        /// The process.
        name: String,
        /// How.
        status: String,
    },
    /// The sensor did not finish in time.
    #[error("{variant}: the sensor had not sent its {frames} frames after {timeout:?}")]
    Timeout {
        /// The variant.
        variant: String,
        /// Frames it was to send.
        frames: usize,
        /// How long it had.
        timeout: Duration,
    },
    /// SIGINT or SIGTERM ended the run.
    #[error("interrupted")]
    Interrupted,
}

/// How often the run polls the supervisor.
const POLL: Duration = Duration::from_millis(100);

/// How long the chain goes on after the sensor's last frame, so its messages arrive.
const LINGER: Duration = Duration::from_millis(300);

/// Runs `variant` with `model`, writing the processes' logs to `<out>/<variant>/`; `progress` is
/// told the frames the robot driver has logged, every half second; `stop` ends the run early
/// ([`RunError::Interrupted`]).
pub fn run(
    model: &Path,
    variant: Variant,
    out: &Path,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(u64),
) -> Result<Measured, RunError> {
    let dir = out.join(variant.name());
    prepare(&dir)?;
    let isolation = Isolation::private("bench");
    let lock_step = matches!(variant.pacing, Pacing::AsFastAsPossible(_));
    let source = [
        "--source",
        "sim",
        "--seed",
        "1",
        "--classes",
        "4",
        "--repetitions",
        "5",
        "--index",
        "4",
    ]
    .map(String::from)
    .into_iter()
    .chain(["--frames".into(), variant.pacing.frames().to_string()])
    .collect();
    let mut config = session_launch(model, source, lock_step, &isolation)?;
    let mut launches = if variant.two_hosts {
        two_hosts(&mut config)?
    } else {
        vec![config]
    };
    for launch in &mut launches {
        for process in &mut launch.process {
            process
                .args
                .extend(["--probe".into(), dir.display().to_string()]);
            process.args.extend(variant.wait.args());
        }
    }
    let claims = launches
        .iter()
        .map(|l| l.isolation().claim())
        .collect::<Result<Vec<_>, _>>()?;
    let ran = supervise(&launches, &claims, variant, &dir, stop, progress);
    for claim in claims {
        if !variant.wait.is_iceoryx2() {
            Uds::remove(claim.isolation()).map_err(|source| RunError::Io {
                path: Uds::dir(claim.isolation()),
                source,
            })?;
        }
        claim.release()?;
    }
    let elapsed = ran?;
    let logs = read_logs(&dir)?;
    Ok(Measured {
        variant,
        elapsed,
        logs,
        dir,
    })
}

/// The robot PC's and the sensor PC's launches of `config/two-hosts/`, in the order they start,
/// each in an isolation of its own, with `session`'s model and sensor, on a ROS 2 domain of this
/// run's.
fn two_hosts(session: &mut LaunchConfig) -> Result<Vec<LaunchConfig>, RunError> {
    let [mut sensor_pc, mut robot_pc] = LaunchConfig::two_hosts();
    let sensor = session.process_mut("sensor")?.clone();
    let domain = (100 + std::process::id() % 100).to_string();
    for (launch, host) in [
        (&mut sensor_pc, "bench-sensor"),
        (&mut robot_pc, "bench-robot"),
    ] {
        launch.vars.clone_from(&session.vars);
        launch.isolation = Some(Isolation::private(host));
        for p in &mut launch.process {
            if p.args.first().is_some_and(|a| a == "in" || a == "out") {
                p.args.extend(["--domain".into(), domain.clone()]);
            }
        }
    }
    let here = sensor_pc.process_mut("sensor")?;
    here.args = sensor.args;
    here.restart = sensor.restart;
    here.finish = sensor.finish;
    Ok(vec![robot_pc, sensor_pc])
}

/// Creates the run's folder, or empties it of the logs of an earlier run.
fn prepare(dir: &Path) -> Result<(), RunError> {
    let io = |source| RunError::Io {
        path: dir.to_path_buf(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(io)?;
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        if path.extension().is_some_and(|e| e == "hlog") {
            std::fs::remove_file(&path).map_err(io)?;
        }
    }
    Ok(())
}

/// Every interval log in `dir`.
pub fn read_logs(dir: &Path) -> Result<Vec<ProbeLog>, RunError> {
    let io = |source| RunError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "hlog"))
        .collect();
    paths.sort();
    Ok(paths
        .iter()
        .map(|p| ProbeLog::read(p))
        .collect::<Result<_, _>>()?)
}

/// Frames the robot driver has logged so far (its intervals are written every second), read
/// from where the last reading stopped, so a long run costs no more per reading than a short one.
#[derive(Debug, Default)]
struct FramesSeen {
    log: Option<PathBuf>,
    read_to: usize,
    frames: u64,
}

impl FramesSeen {
    fn read(&mut self, dir: &Path) -> u64 {
        if self.log.is_none() {
            self.log = std::fs::read_dir(dir).ok().and_then(|entries| {
                entries.filter_map(|e| e.ok().map(|e| e.path())).find(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("robot-driver-") && n.ends_with(".hlog"))
                })
            });
        }
        let Some(new) = self.log.as_ref().and_then(|log| unread(log, self.read_to)) else {
            return self.frames;
        };
        // Whole lines only: the writer may be half-way through one.
        let Some(end) = new.iter().rposition(|&b| b == b'\n') else {
            return self.frames;
        };
        self.frames += ProbeLog::parse("robot-driver", &new[..=end]).map_or(0, |log| {
            log.intervals
                .iter()
                .filter(|i| i.metric == "fsm-status.hop")
                .map(|i| i.latency.count())
                .sum()
        });
        self.read_to += end + 1;
        self.frames
    }
}

/// The bytes of the file at `path` from `offset` on.
fn unread(path: &Path, offset: usize) -> Option<Vec<u8>> {
    use std::io::{Read, Seek, SeekFrom};
    let mut file = std::fs::File::open(path).ok()?;
    file.seek(SeekFrom::Start(offset as u64)).ok()?;
    let mut new = Vec::new();
    file.read_to_end(&mut new).ok()?;
    Some(new)
}

/// How long a launch that follows another waits for it: the robot PC's ROS 2 bridge has announced
/// itself before the sensor PC's first frame.
const SETTLE: Duration = Duration::from_secs(1);

/// Starts `launches` in order, each in its claim, and polls them until the sensor is done.
fn supervise(
    launches: &[LaunchConfig],
    claims: &[Claim],
    variant: Variant,
    dir: &Path,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(u64),
) -> Result<Duration, RunError> {
    let frames = variant.pacing.frames();
    let timeout = match variant.pacing {
        Pacing::Paced(n) => Duration::from_millis(10 * n as u64) + Duration::from_secs(60),
        // Lock-step runs at thousands of frames a second; one a millisecond is a slow machine.
        Pacing::AsFastAsPossible(n) => Duration::from_millis(n as u64) + Duration::from_secs(60),
    };
    let exited = |name: &str, status: &str| RunError::Exited {
        variant: variant.name(),
        name: name.into(),
        status: status.into(),
    };
    let failure: core::cell::RefCell<Option<RunError>> = core::cell::RefCell::new(None);
    let mut on_event = |e: &Event| {
        if let Event::Exited {
            name,
            status,
            finished: false,
            ..
        } = e
        {
            failure
                .borrow_mut()
                .get_or_insert_with(|| exited(name, status));
        }
    };
    let hog = variant.hog.then(|| Hog::start(timeout));
    let _warm = variant
        .warm
        .then(|| Warm::start(hog.as_ref().and_then(Hog::cpu), timeout));
    // The chain starts away from the hog's CPU (its processes inherit the affinity); this
    // thread, which only polls, then joins the hog.
    let away = hog.as_ref().and_then(Hog::cpu).map(Affinity::away_from);
    let mut supervisors = Vec::new();
    let mut started = Instant::now();
    for (i, (launch, claim)) in launches.iter().zip(claims).enumerate() {
        if i > 0 {
            std::thread::sleep(SETTLE);
        }
        // The chain's time runs from the start of the last launch, whose sensor sends.
        if i + 1 == launches.len() {
            started = Instant::now();
        }
        match Supervisor::start(launch, claim, &mut on_event) {
            Ok(s) => supervisors.push(s),
            Err(e) => {
                supervisors.iter_mut().for_each(Supervisor::stop);
                return Err(e.into());
            }
        }
    }
    drop(away);
    let _polling = hog.as_ref().and_then(Hog::cpu).map(Affinity::only);
    let mut seen = FramesSeen::default();
    let mut polls = 0u64;
    let result = loop {
        if let Some(e) = supervisors
            .iter_mut()
            .find_map(|s| s.poll(&mut on_event).err())
        {
            break Err(e.into());
        }
        if let Some(e) = failure.borrow_mut().take() {
            break Err(e);
        }
        if supervisors.iter().any(Supervisor::finished) {
            let elapsed = started.elapsed();
            std::thread::sleep(LINGER);
            break Ok(elapsed);
        }
        if stop.load(Ordering::Relaxed) {
            break Err(RunError::Interrupted);
        }
        if started.elapsed() > timeout {
            break Err(RunError::Timeout {
                variant: variant.name(),
                frames,
                timeout,
            });
        }
        if polls.is_multiple_of(5) {
            progress(seen.read(dir));
        }
        polls += 1;
        std::thread::sleep(POLL);
    };
    supervisors.iter_mut().for_each(Supervisor::stop);
    drop(hog);
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachcast_shared_types::probe::Probe;

    #[test]
    fn progress_counts_the_robot_drivers_frames_reading_only_what_is_new() {
        let dir = std::env::temp_dir().join(format!("reachcast-progress-{}", std::process::id()));
        let mut probe = Probe::create(&dir, "robot-driver", 0).unwrap();
        let hop = probe.metric("fsm-status.hop").unwrap();
        let mut sut = FramesSeen::default();
        assert_eq!(sut.read(&dir), 0);
        for _ in 0..7 {
            probe.record(hop, 1000);
        }
        probe.tick(1_000_000_000).unwrap();
        for _ in 0..5 {
            probe.record(hop, 1000);
        }
        probe.finish(2_000_000_000).unwrap();
        assert_eq!(sut.read(&dir), 12);
        let read_to = sut.read_to;
        assert_eq!(sut.read(&dir), 12, "nothing new, nothing counted twice");
        assert_eq!(sut.read_to, read_to);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
