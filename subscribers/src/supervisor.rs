//! Starts the processes of one launch ([`LaunchConfig`]), restarts one that dies, stops all on
//! request.
//!
//! Processes start in the file's order, each with the launch's isolation in its environment. One
//! that exits is restarted after the policy's back-off, which doubles while it keeps dying and starts
//! over once it has run for 10 s; one that exits the same way `max_start_failures` times in a row,
//! each time within 10 s of its start, ends the launch ([`LaunchError::GaveUp`]) instead of being
//! restarted for ever. A `finish` process that exits successfully ends the launch. Stop sends
//! SIGTERM to every process, then SIGKILL to those still alive after 2 s.
//!
//! Children die with the supervisor: each asks the kernel, before it runs its program, for SIGTERM
//! when the supervisor's thread that started it ends (`PR_SET_PDEATHSIG`), so even a SIGKILLed
//! supervisor leaves no process behind. The launch's owner holds the isolation's [`Claim`] around
//! the supervisor: it refuses a second launch of the same isolation, and its release removes what
//! the launch made.

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use reachcast_shared_types::isolation::{Claim, Isolation};

use crate::launch::{LaunchConfig, LaunchError, RestartPolicy};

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
        /// Whether this exit is the launch's end: a `finish` process that exited successfully.
        finished: bool,
    },
}

struct Slot {
    name: String,
    program: PathBuf,
    args: Vec<String>,
    restart: bool,
    finish: bool,
    child: Option<Child>,
    restarts: u32,
    backoff: Duration,
    started: Instant,
    due: Option<Instant>,
    /// Early exits in a row with the same status, and that status.
    failures: (u32, String),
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
    /// Checks the launch's graph and that every program exists, then starts every process, in
    /// order, in the claimed isolation; on any error nothing is left running.
    pub fn start(
        config: &LaunchConfig,
        claim: &Claim,
        events: &mut impl FnMut(&Event),
    ) -> Result<Self, LaunchError> {
        config.check()?;
        let initial = Duration::from_millis(config.restart.initial_backoff_ms);
        let slots = config
            .process
            .iter()
            .map(|p| {
                Ok(Slot {
                    name: p.name.clone(),
                    program: config.program(p),
                    args: config.args(p)?,
                    restart: p.restart,
                    finish: p.finish,
                    child: None,
                    restarts: 0,
                    backoff: initial,
                    started: Instant::now(),
                    due: None,
                    failures: (0, String::new()),
                })
            })
            .collect::<Result<Vec<_>, LaunchError>>()?;
        if let Some(slot) = slots.iter().find(|s| !s.program.is_file()) {
            return Err(LaunchError::MissingProgram {
                name: slot.name.clone(),
                program: slot.program.display().to_string(),
            });
        }
        let mut supervisor = Self {
            isolation: claim.isolation().clone(),
            policy: config.restart,
            slots,
            finished: false,
        };
        for i in 0..supervisor.slots.len() {
            if let Err(e) = supervisor.spawn(i, events) {
                supervisor.stop();
                return Err(e);
            }
        }
        Ok(supervisor)
    }

    /// The isolation every process of this launch uses.
    pub fn isolation(&self) -> &Isolation {
        &self.isolation
    }

    /// The pid of a running process.
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.slots
            .iter()
            .find(|s| s.name == name)
            .and_then(|s| s.child.as_ref().map(Child::id))
    }

    /// Whether a `finish` process has exited successfully.
    pub fn finished(&self) -> bool {
        self.finished
    }

    fn spawn(&mut self, i: usize, events: &mut impl FnMut(&Event)) -> Result<(), LaunchError> {
        let slot = &mut self.slots[i];
        let mut command = Command::new(&slot.program);
        command.args(&slot.args);
        for (k, v) in self.isolation.env() {
            command.env(k, v);
        }
        die_with_parent(&mut command);
        let child = command.spawn().map_err(|source| LaunchError::Spawn {
            name: slot.name.clone(),
            program: slot.program.display().to_string(),
            source,
        })?;
        events(&Event::Started {
            name: slot.name.clone(),
            pid: child.id(),
            restarts: slot.restarts,
        });
        slot.child = Some(child);
        slot.started = Instant::now();
        slot.due = None;
        Ok(())
    }

    /// Reaps exited processes, schedules and performs restarts; fails when a process keeps failing
    /// at its start.
    pub fn poll(&mut self, events: &mut impl FnMut(&Event)) -> Result<(), LaunchError> {
        let now = Instant::now();
        for i in 0..self.slots.len() {
            let slot = &mut self.slots[i];
            if let Some(child) = slot.child.as_mut()
                && let Ok(Some(status)) = child.try_wait()
            {
                slot.child = None;
                let finished = slot.finish && status.success();
                self.finished |= finished;
                let status = describe(status);
                if slot.started.elapsed() > STABLE {
                    slot.backoff = Duration::from_millis(self.policy.initial_backoff_ms);
                    slot.failures = (0, String::new());
                } else if slot.failures.1 == status {
                    slot.failures.0 += 1;
                } else {
                    slot.failures = (1, status.clone());
                }
                let gave_up = slot.failures.0 >= self.policy.max_start_failures;
                let restart = slot.restart && !finished && !gave_up;
                let restart_in = restart.then_some(slot.backoff);
                events(&Event::Exited {
                    name: slot.name.clone(),
                    status: status.clone(),
                    restart_in,
                    finished,
                });
                if gave_up && slot.restart {
                    return Err(LaunchError::GaveUp {
                        name: slot.name.clone(),
                        status,
                        times: slot.failures.0,
                    });
                }
                if let Some(delay) = restart_in {
                    slot.due = Some(now + delay);
                    slot.backoff =
                        (slot.backoff * 2).min(Duration::from_millis(self.policy.max_backoff_ms));
                    slot.restarts += 1;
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
        result
    }

    /// SIGTERM to every process and SIGKILL to those still alive after 2 s. The launch's iceoryx2
    /// files stay until the launch's owner releases its [`Claim`]: an observer in this process may
    /// still hold ports.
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

/// Has the child ask for SIGTERM when the thread that starts it ends (the supervisor's, however it
/// ends), and exit at once if that thread is already gone.
fn die_with_parent(command: &mut Command) {
    use std::os::unix::process::CommandExt;
    let parent = nix::unistd::getpid();
    // SAFETY: the closure runs in the forked child before exec; it only makes the async-signal-safe
    // system calls prctl and getppid, and allocates nothing.
    #[allow(unsafe_code)]
    unsafe {
        command.pre_exec(move || {
            nix::sys::prctl::set_pdeathsig(Signal::SIGTERM)?;
            if nix::unistd::getppid() != parent {
                return Err(std::io::Error::from_raw_os_error(nix::libc::ESRCH));
            }
            Ok(())
        });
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_broken_graph_or_a_missing_program_starts_nothing() {
        let mut events = Vec::new();
        let claim = Isolation::private("supervisorunit").claim().unwrap();
        let mut broken = LaunchConfig::pipeline();
        broken.process.retain(|p| p.name != "predictor");
        let error = Supervisor::start(&broken, &claim, &mut |e| events.push(e.clone()))
            .err()
            .expect("refused");
        assert!(matches!(error, LaunchError::NoPublisher { .. }), "{error}");

        let mut missing = LaunchConfig::pipeline();
        for p in &mut missing.process {
            p.program = Some(format!("/nonexistent/{}", p.name).into());
        }
        let error = Supervisor::start(&missing, &claim, &mut |e| events.push(e.clone()))
            .err()
            .expect("refused");
        assert_eq!(
            error.to_string(),
            "robot-driver: /nonexistent/robot-driver does not exist; build the processes first: \
             cargo build --release --workspace (or ./launch.sh)"
        );
        assert!(events.is_empty(), "started: {events:?}");
        assert_eq!(claim.release().unwrap(), Default::default());
    }
}
