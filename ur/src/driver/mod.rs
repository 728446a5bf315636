//! The driver's side of a UR controller, over its three interfaces: the dashboard server asked at
//! bring-up whether the robot is ready, RTDE streaming the arm's state, the secondary interface
//! taking the programs of [`crate::urscript`]. [`Ur::connect`] reads the robot's state before it
//! sends anything; from then on [`Ur::observe`] says what the arm does or why it must not move,
//! and nothing is ever retried: a fault ends the driver's use of the robot until a person has
//! looked at the cell.

mod bring_up;
mod rtde_link;

use std::io::{ErrorKind, Read, Write};
use std::net::{IpAddr, Shutdown, SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::cell::Cell;
use crate::dashboard::NotReady;
use crate::kinematics::Joints;
use crate::modes::{robot_mode, runtime_state, safety_mode};
use crate::poses::Which;
use crate::rtde::{ControllerVersion, RtdeError};
use crate::urscript::{ScriptError, goto, goto_id, stop};
use rtde_link::{Latest, Link, lock};

/// How long the driver waits for a connection or a reply at bring-up.
pub const BRING_UP_TIMEOUT: Duration = Duration::from_secs(2);

/// The RTDE outputs the driver reads, in order; the last is the programs' register.
pub fn outputs(register: u8) -> Vec<String> {
    [
        "timestamp",
        "actual_q",
        "actual_TCP_pose",
        "runtime_state",
        "robot_mode",
        "safety_mode",
    ]
    .iter()
    .map(|n| n.to_string())
    .chain([format!("output_int_register_{register}")])
    .collect()
}

/// The arm, as one RTDE package has it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// The controller's time since it started, s.
    pub timestamp: f64,
    /// Joint positions, rad.
    pub q: Joints,
    /// The tool's pose: position (m) and rotation vector (rad).
    pub tcp: [f64; 6],
    /// See [`runtime_state`].
    pub runtime_state: u32,
    /// See [`robot_mode`].
    pub robot_mode: i32,
    /// See [`safety_mode`].
    pub safety_mode: i32,
    /// The programs' output integer register.
    pub register: i32,
}

/// Why the arm must not move: each reaches the robot's status, and none is retried.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Fault {
    /// A protective stop (a collision, a limit).
    #[error("protective stop")]
    ProtectiveStop,
    /// An emergency stop, of the cell or of the pendant.
    #[error("emergency stop ({0})")]
    EmergencyStop(&'static str),
    /// Another safety mode than normal or reduced.
    #[error("safety mode {0}")]
    Safety(&'static str),
    /// The arm lost power or its brakes engaged.
    #[error("robot mode {0}")]
    Power(&'static str),
    /// A connection to the controller ended.
    #[error("connection lost: {0}")]
    Disconnected(String),
    /// The controller stopped streaming.
    #[error("no RTDE package for {0} ms")]
    Timeout(u64),
}

impl Fault {
    /// The fault `state` shows, if any.
    pub fn of(state: &State) -> Option<Self> {
        match state.safety_mode {
            safety_mode::NORMAL | safety_mode::REDUCED => {}
            safety_mode::PROTECTIVE_STOP => return Some(Self::ProtectiveStop),
            m @ (safety_mode::SYSTEM_EMERGENCY_STOP | safety_mode::ROBOT_EMERGENCY_STOP) => {
                return Some(Self::EmergencyStop(safety_mode::name(m)));
            }
            m => return Some(Self::Safety(safety_mode::name(m))),
        }
        (state.robot_mode != robot_mode::RUNNING)
            .then(|| Self::Power(robot_mode::name(state.robot_mode)))
    }
}

/// Why the driver cannot use the robot.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// A connection could not be made.
    #[error("cannot reach the controller's {what} at {address}: {source}")]
    Connect {
        /// Which interface.
        what: &'static str,
        /// Where.
        address: SocketAddr,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The robot is not ready to be driven.
    #[error("the robot is not ready: {0}")]
    NotReady(#[from] NotReady),
    /// No reply in time.
    #[error("the controller did not answer the {what} within {} ms", timeout.as_millis())]
    NoReply {
        /// What was asked.
        what: &'static str,
        /// How long the driver waited.
        timeout: Duration,
    },
    /// The controller said no.
    #[error("the controller: {0}")]
    Controller(String),
    /// Outputs the controller does not give (`NOT_FOUND`, `IN_USE`).
    #[error("the controller refused RTDE outputs: {0}")]
    Refused(String),
    /// The controller closed a connection.
    #[error("the controller closed the {0} connection")]
    Closed(&'static str),
    /// Bytes that are not RTDE.
    #[error("RTDE: {0}")]
    Rtde(#[from] RtdeError),
    /// A program that cannot be made.
    #[error(transparent)]
    Script(#[from] ScriptError),
    /// The robot has a fault.
    #[error("{0}")]
    Fault(#[from] Fault),
    /// A socket failed.
    #[error("controller connection: {0}")]
    Io(#[from] std::io::Error),
}

impl DriverError {
    fn connect(what: &'static str, address: SocketAddr, source: std::io::Error) -> Self {
        Self::Connect {
            what,
            address,
            source,
        }
    }
}

/// A robot the driver has brought up.
#[derive(Debug)]
pub struct Ur {
    cell: Cell,
    host: IpAddr,
    version: ControllerVersion,
    latest: Arc<Mutex<Latest>>,
    stop: Arc<AtomicBool>,
    rtde: TcpStream,
    streaming: Option<JoinHandle<()>>,
    /// `None` once a write failed: a program cut short must never be followed by more text,
    /// which the controller would read as one broken program.
    script: Option<TcpStream>,
    script_closed: Arc<AtomicBool>,
    draining: Option<JoinHandle<()>>,
    next_id: i32,
    sent: bool,
}

/// What the driver found at bring-up.
#[derive(Debug, Clone, PartialEq)]
pub struct BroughtUp {
    /// The controller's software version.
    pub version: ControllerVersion,
    /// The arm's first streamed state.
    pub state: State,
    /// A program of a previous driver that was still running, and that this one stopped.
    pub stopped_orphan: Option<String>,
}

impl Ur {
    /// Brings up the robot of `cell` at `host`: asks the dashboard whether it is ready, sets up
    /// and starts RTDE and reads the arm's first state, connects the secondary interface, and
    /// stops a program a previous driver left running. Nothing else is sent.
    pub fn connect(host: IpAddr, cell: Cell) -> Result<(Self, BroughtUp), DriverError> {
        let ports = cell.ports;
        let readiness = bring_up::ask(SocketAddr::new(host, ports.dashboard), BRING_UP_TIMEOUT)?;
        let mut link = Link::connect(SocketAddr::new(host, ports.rtde), BRING_UP_TIMEOUT)?;
        let (version, recipe) =
            link.handshake(&outputs(cell.register), cell.frequency_hz, BRING_UP_TIMEOUT)?;
        let state = link.first_state(&recipe, BRING_UP_TIMEOUT.max(cell.timeout()))?;
        if let Some(fault) = Fault::of(&state) {
            return Err(fault.into());
        }
        let latest = Arc::new(Mutex::new(Latest {
            state: Some((state, Instant::now())),
            ended: None,
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let (rtde, streaming) = link.stream(recipe, Arc::clone(&latest), Arc::clone(&stop))?;
        // From here on, an error drops `ur`, which ends its threads and connections.
        let mut ur = Self {
            cell,
            host,
            version,
            latest,
            stop,
            rtde,
            streaming: Some(streaming),
            script: None,
            script_closed: Arc::new(AtomicBool::new(false)),
            draining: None,
            // Ids follow what the register holds and what an orphan was sent as, so no arrival
            // of an earlier driver's command is ever taken for one of this driver's.
            next_id: readiness
                .orphan
                .as_deref()
                .and_then(goto_id)
                .map_or(state.register, |id| (id as i32).max(state.register))
                .checked_add(1)
                .unwrap_or(1)
                .max(1),
            sent: false,
        };
        let address = SocketAddr::new(host, ports.secondary);
        let script = TcpStream::connect_timeout(&address, BRING_UP_TIMEOUT)
            .map_err(|e| DriverError::connect("secondary interface", address, e))?;
        script.set_nodelay(true)?;
        script.set_write_timeout(Some(ur.cell.timeout()))?;
        ur.draining = Some(drain(script.try_clone()?, Arc::clone(&ur.script_closed)));
        ur.script = Some(script);
        let stopped_orphan = match readiness.orphan {
            Some(name) => {
                ur.stop()?;
                Some(name)
            }
            // Playing, pausing, paused or resuming: the driver's first program would abort it.
            None if state.runtime_state != runtime_state::STOPPED => {
                return Err(NotReady::Busy("<unnamed>".into()).into());
            }
            None => None,
        };
        Ok((
            ur,
            BroughtUp {
                version,
                state,
                stopped_orphan,
            },
        ))
    }

    /// The controller's software version.
    pub fn version(&self) -> ControllerVersion {
        self.version
    }

    /// The cell it drives.
    pub fn cell(&self) -> &Cell {
        &self.cell
    }

    /// The newest state of the arm, or why it must not move: a safety stop or loss of power it
    /// shows, a connection that ended, or no package within the cell's timeout.
    pub fn observe(&self) -> Result<State, Fault> {
        if self.script_closed.load(Ordering::Relaxed) {
            return Err(Fault::Disconnected("the secondary interface closed".into()));
        }
        let latest = lock(&self.latest);
        if let Some(why) = &latest.ended {
            return Err(Fault::Disconnected(format!("RTDE: {why}")));
        }
        let Some((state, at)) = latest.state else {
            return Err(Fault::Disconnected("RTDE sent nothing".into()));
        };
        let age = at.elapsed();
        if age > self.cell.timeout() {
            return Err(Fault::Timeout(age.as_millis() as u64));
        }
        Fault::of(&state).map_or(Ok(state), Err)
    }

    /// Sends the program that takes the arm to `pose`, replacing any running one; returns the id
    /// its arrival will write to the register.
    pub fn go(&mut self, pose: Which) -> Result<i32, DriverError> {
        self.observe()?;
        let id = self.next_id;
        let program = goto(&self.cell.poses, pose, id as u32, self.cell.register)?;
        self.send(&program)?;
        self.next_id = id.checked_add(1).unwrap_or(1);
        Ok(id)
    }

    /// Stops the arm (`stopj`, [`crate::urscript::stop`]), replacing any running program; when
    /// the secondary interface cannot take it, the dashboard's `stop` ends the program instead.
    pub fn stop(&mut self) -> Result<(), DriverError> {
        let program = stop(&self.cell.poses);
        self.send(&program).or_else(|script| {
            let dashboard = SocketAddr::new(self.host, self.cell.ports.dashboard);
            bring_up::stop(dashboard, BRING_UP_TIMEOUT).map_err(|e| {
                DriverError::Controller(format!(
                    "the stop reached neither the secondary interface ({script}) nor the dashboard ({e})"
                ))
            })
        })
    }

    /// Whether the command `id` to `pose` has arrived in `state`: its program wrote `id` and
    /// ended, and every joint is within the cell's tolerance of the pose.
    pub fn arrived(&self, state: &State, pose: Which, id: i32) -> bool {
        state.register == id
            && state.runtime_state == runtime_state::STOPPED
            && self.cell.is_at(pose, &state.q)
    }

    fn send(&mut self, program: &str) -> Result<(), DriverError> {
        if self.script_closed.load(Ordering::Relaxed)
            && let Some(script) = self.script.take()
        {
            let _ = script.shutdown(Shutdown::Both);
        }
        let script = self
            .script
            .as_mut()
            .ok_or(DriverError::Closed("secondary interface"))?;
        self.sent = true;
        if let Err(e) = script.write_all(program.as_bytes()) {
            // Part of the program may be out: nothing more goes on this connection.
            let _ = script.shutdown(Shutdown::Both);
            self.script = None;
            return Err(e.into());
        }
        Ok(())
    }

    /// Waits, up to `within`, while RTDE shows a program running.
    fn await_stopped(&self, within: Duration) {
        let deadline = Instant::now() + within;
        while Instant::now() < deadline
            && matches!(self.observe(), Ok(s) if s.runtime_state != runtime_state::STOPPED)
        {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Ur {
    /// Stops the arm if this driver moved it, and waits for RTDE to show it stopped (a close
    /// could otherwise reset the connection before the controller read the stop), then closes
    /// every connection.
    fn drop(&mut self) {
        if self.sent && self.stop().is_ok() {
            self.await_stopped(BRING_UP_TIMEOUT);
        }
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.rtde.shutdown(Shutdown::Both);
        if let Some(script) = &self.script {
            let _ = script.shutdown(Shutdown::Both);
        }
        for thread in [self.streaming.take(), self.draining.take()]
            .into_iter()
            .flatten()
        {
            let _ = thread.join();
        }
    }
}

/// Reads and drops what the controller sends on the secondary interface (its state messages, at
/// 10 Hz on a real controller), so its buffers never fill; marks `closed` when the connection
/// ends.
fn drain(mut stream: TcpStream, closed: Arc<AtomicBool>) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut chunk = [0u8; 4096];
        loop {
            match stream.read(&mut chunk) {
                Ok(0) => break,
                Ok(_) => {}
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => break,
            }
        }
        closed.store(true, Ordering::Relaxed);
    })
}
