//! Starts the processes of one launch, restarts one that dies, stops all on request.
//!
//! The launch is one TOML file:
//!
//! ```toml
//! [isolation]                 # optional; default: a prefix and root path of this supervisor's own
//! prefix = "reachcast_"
//! root = "/tmp/reachcast/iceoryx2"
//!
//! [restart]                   # optional
//! initial_backoff_ms = 100    # first restart after this; doubles while a process keeps dying
//! max_backoff_ms = 2000
//!
//! [[process]]
//! name = "predictor"
//! program = "target/release/predictor"   # relative to the config file's folder
//! args = ["--model", "model.json"]
//! restart = true              # default
//! finish = false              # true: the launch ends when this process exits successfully
//! ```
//!
//! Processes start in file order. On stop, each gets SIGTERM, then SIGKILL after 2 s; [`Supervisor::run`]
//! then removes the launch's iceoryx2 files.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use reachcast_shared_types::transport::Isolation;

/// Restart back-off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
pub struct RestartPolicy {
    /// Delay of the first restart, ms.
    pub initial_backoff_ms: u64,
    /// Largest delay, ms.
    pub max_backoff_ms: u64,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        Self {
            initial_backoff_ms: 100,
            max_backoff_ms: 2000,
        }
    }
}

/// One process of the launch.
#[derive(Debug, Clone, PartialEq, Eq, serde::Deserialize)]
pub struct ProcessConfig {
    /// Its name in reports.
    pub name: String,
    /// The executable.
    pub program: PathBuf,
    /// Its arguments.
    #[serde(default)]
    pub args: Vec<String>,
    /// Restart it when it exits.
    #[serde(default = "yes")]
    pub restart: bool,
    /// End the launch when it exits successfully.
    #[serde(default)]
    pub finish: bool,
}

fn yes() -> bool {
    true
}

/// Where the launch's iceoryx2 files go.
#[derive(Debug, Clone, PartialEq, Eq, serde::Deserialize)]
pub struct IsolationConfig {
    /// Shared-memory prefix.
    pub prefix: String,
    /// Root path.
    pub root: String,
}

/// A launch file.
#[derive(Debug, Clone, PartialEq, Eq, serde::Deserialize)]
pub struct LaunchConfig {
    /// Optional isolation.
    pub isolation: Option<IsolationConfig>,
    /// Restart policy.
    #[serde(default)]
    pub restart: RestartPolicy,
    /// The processes.
    pub process: Vec<ProcessConfig>,
}

/// Why a launch failed.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// The launch file could not be read.
    #[error("{path}: {reason}")]
    Config {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A process could not be started.
    #[error("starting {name} ({program}): {source}")]
    Spawn {
        /// The process.
        name: String,
        /// Its program.
        program: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
}

impl LaunchConfig {
    /// Reads a launch file; relative programs are taken relative to its folder.
    pub fn load(path: &Path) -> Result<Self, LaunchError> {
        let error = |reason: String| LaunchError::Config {
            path: path.display().to_string(),
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| error(e.to_string()))?;
        let mut config: LaunchConfig = toml::from_str(&text).map_err(|e| error(e.to_string()))?;
        if config.process.is_empty() {
            return Err(error("no [[process]]".into()));
        }
        let base = path.parent().unwrap_or(Path::new("."));
        for p in &mut config.process {
            if p.program.is_relative() && p.program.components().count() > 1 {
                p.program = base.join(&p.program);
            }
        }
        Ok(config)
    }
}

/// Something that happened to a process.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// It started.
    Started {
        /// The process.
        name: String,
        /// Its pid.
        pid: u32,
        /// How many times it was restarted before.
        restarts: u32,
    },
    /// It exited.
    Exited {
        /// The process.
        name: String,
        /// How.
        status: String,
        /// Whether it will be restarted, and after how long.
        restart_in: Option<Duration>,
    },
}

struct Slot {
    config: ProcessConfig,
    child: Option<Child>,
    restarts: u32,
    backoff: Duration,
    started: Instant,
    due: Option<Instant>,
    done: bool,
}

/// A running launch.
pub struct Supervisor {
    isolation: Isolation,
    policy: RestartPolicy,
    slots: Vec<Slot>,
    finished: bool,
}

/// A process that ran this long before dying gets the initial back-off again.
const STABLE: Duration = Duration::from_secs(10);

impl Supervisor {
    /// Starts every process of `config`, in order.
    pub fn start(
        config: LaunchConfig,
        events: &mut impl FnMut(&Event),
    ) -> Result<Self, LaunchError> {
        let isolation = config.isolation.map_or_else(
            || Isolation::private("launch"),
            |i| Isolation {
                prefix: i.prefix,
                root: i.root,
            },
        );
        let initial = Duration::from_millis(config.restart.initial_backoff_ms);
        let mut sut = Self {
            isolation,
            policy: config.restart,
            slots: config
                .process
                .into_iter()
                .map(|config| Slot {
                    config,
                    child: None,
                    restarts: 0,
                    backoff: initial,
                    started: Instant::now(),
                    due: None,
                    done: false,
                })
                .collect(),
            finished: false,
        };
        for i in 0..sut.slots.len() {
            if let Err(e) = sut.spawn(i, events) {
                sut.stop();
                return Err(e);
            }
        }
        Ok(sut)
    }

    /// The isolation every process of this launch uses.
    pub fn isolation(&self) -> &Isolation {
        &self.isolation
    }

    /// The pid of a running process.
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.slots
            .iter()
            .find(|s| s.config.name == name)
            .and_then(|s| s.child.as_ref().map(Child::id))
    }

    /// Whether a `finish` process has exited successfully.
    pub fn finished(&self) -> bool {
        self.finished
    }

    fn spawn(&mut self, i: usize, events: &mut impl FnMut(&Event)) -> Result<(), LaunchError> {
        let slot = &mut self.slots[i];
        let mut command = Command::new(&slot.config.program);
        command.args(&slot.config.args);
        for (k, v) in self.isolation.env() {
            command.env(k, v);
        }
        let child = command.spawn().map_err(|source| LaunchError::Spawn {
            name: slot.config.name.clone(),
            program: slot.config.program.display().to_string(),
            source,
        })?;
        events(&Event::Started {
            name: slot.config.name.clone(),
            pid: child.id(),
            restarts: slot.restarts,
        });
        slot.child = Some(child);
        slot.started = Instant::now();
        slot.due = None;
        Ok(())
    }

    /// Reaps exited processes, schedules and performs restarts.
    pub fn poll(&mut self, events: &mut impl FnMut(&Event)) -> Result<(), LaunchError> {
        let now = Instant::now();
        for i in 0..self.slots.len() {
            let slot = &mut self.slots[i];
            if let Some(child) = slot.child.as_mut()
                && let Ok(Some(status)) = child.try_wait()
            {
                slot.child = None;
                let success = status.success();
                if slot.config.finish && success {
                    self.finished = true;
                }
                let restart = slot.config.restart && !(slot.config.finish && success);
                if slot.started.elapsed() > STABLE {
                    slot.backoff = Duration::from_millis(self.policy.initial_backoff_ms);
                }
                let restart_in = restart.then_some(slot.backoff);
                events(&Event::Exited {
                    name: slot.config.name.clone(),
                    status: describe(status),
                    restart_in,
                });
                if let Some(delay) = restart_in {
                    slot.due = Some(now + delay);
                    slot.backoff =
                        (slot.backoff * 2).min(Duration::from_millis(self.policy.max_backoff_ms));
                    slot.restarts += 1;
                } else {
                    slot.done = true;
                }
            }
            if self.slots[i].due.is_some_and(|due| due <= now) {
                self.spawn(i, events)?;
            }
        }
        Ok(())
    }

    /// Polls every 20 ms until `stop` is set or a `finish` process is done, then stops everything.
    pub fn run(
        mut self,
        stop: &AtomicBool,
        events: &mut impl FnMut(&Event),
    ) -> Result<(), LaunchError> {
        let result = loop {
            if stop.load(Ordering::Relaxed) || self.finished {
                break Ok(());
            }
            if let Err(e) = self.poll(events) {
                break Err(e);
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        self.stop();
        let _ = self.isolation.remove_files();
        result
    }

    /// SIGTERM to every process and SIGKILL to those still alive after 2 s. The launch's iceoryx2
    /// files stay until whoever owns the launch removes them ([`Isolation::remove_files`]): an
    /// observer in this process may still hold ports.
    pub fn stop(&mut self) {
        for child in self.slots.iter_mut().filter_map(|s| s.child.as_mut()) {
            if let Ok(pid) = i32::try_from(child.id()) {
                let _ = kill(Pid::from_raw(pid), Signal::SIGTERM);
            }
        }
        let deadline = Instant::now() + Duration::from_secs(2);
        for slot in &mut self.slots {
            if let Some(child) = slot.child.as_mut() {
                while Instant::now() < deadline && matches!(child.try_wait(), Ok(None)) {
                    std::thread::sleep(Duration::from_millis(10));
                }
                if matches!(child.try_wait(), Ok(None)) {
                    let _ = child.kill();
                    let _ = child.wait();
                }
            }
            slot.child = None;
            slot.due = None;
        }
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        if self.slots.iter().any(|s| s.child.is_some()) {
            self.stop();
        }
    }
}

fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit code {code}"),
        (None, Some(signal)) => {
            Signal::try_from(signal).map_or_else(|_| format!("signal {signal}"), |s| format!("{s}"))
        }
        _ => "unknown".into(),
    }
}
