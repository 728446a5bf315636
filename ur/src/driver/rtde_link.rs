//! The driver's RTDE connection: the handshake, every reply awaited against a deadline, and the
//! thread that keeps the newest state of the arm as the controller streams it.

use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::{DriverError, State};
use crate::rtde::{
    ControllerVersion, Level, PROTOCOL_VERSION, Recipe, Reply, Request, Slot, Value, split,
};
use crate::variables::output_type;

/// The newest state the controller sent, or how the stream ended.
#[derive(Debug, Default)]
pub(super) struct Latest {
    /// The state and when it arrived.
    pub state: Option<(State, Instant)>,
    /// Why the stream ended, once it has.
    pub ended: Option<String>,
}

/// One RTDE connection, package by package.
pub(super) struct Link {
    stream: TcpStream,
    inbox: Vec<u8>,
}

impl Link {
    /// Connects to `address` within `timeout`.
    pub fn connect(address: SocketAddr, timeout: Duration) -> Result<Self, DriverError> {
        let stream = TcpStream::connect_timeout(&address, timeout)
            .map_err(|e| DriverError::connect("RTDE", address, e))?;
        stream.set_nodelay(true)?;
        stream.set_write_timeout(Some(timeout))?;
        Ok(Self {
            stream,
            inbox: Vec::new(),
        })
    }

    fn send(&mut self, request: &Request) -> Result<(), DriverError> {
        self.stream.write_all(&request.encode()?)?;
        Ok(())
    }

    /// The next package, if one arrives before `deadline`.
    fn receive(&mut self, deadline: Instant) -> Result<Option<Reply>, DriverError> {
        let mut chunk = [0u8; 4096];
        loop {
            if let Some(package) = split(&self.inbox)? {
                let (len, reply) = (package.len, Reply::decode(package)?);
                self.inbox.drain(..len);
                return Ok(Some(reply));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            self.stream.set_read_timeout(Some(left))?;
            match self.stream.read(&mut chunk) {
                Ok(0) => return Err(DriverError::Closed("RTDE")),
                Ok(n) => self.inbox.extend_from_slice(&chunk[..n]),
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
        }
    }

    /// Sends `request` and waits up to `timeout` for its reply, which `pick` recognises; text
    /// messages on the way are the controller's word on the request: an error is the answer.
    fn ask<T>(
        &mut self,
        request: Request,
        what: &'static str,
        timeout: Duration,
        mut pick: impl FnMut(Reply) -> Option<T>,
    ) -> Result<T, DriverError> {
        self.send(&request)?;
        let deadline = Instant::now() + timeout;
        loop {
            match self.receive(deadline)? {
                None => return Err(DriverError::NoReply { what, timeout }),
                Some(Reply::Text(text))
                    if matches!(text.level, Level::Error | Level::Exception) =>
                {
                    return Err(DriverError::Controller(text.message));
                }
                Some(Reply::Text(text)) => eprintln!("robot-driver: controller: {}", text.message),
                Some(reply) => {
                    if let Some(answer) = pick(reply) {
                        return Ok(answer);
                    }
                }
            }
        }
    }

    /// The handshake: protocol 2, the controller's version, the outputs at `frequency_hz`, start.
    pub fn handshake(
        &mut self,
        names: &[String],
        frequency_hz: f64,
        timeout: Duration,
    ) -> Result<(ControllerVersion, Recipe), DriverError> {
        let accepted = self.ask(
            Request::ProtocolVersion(PROTOCOL_VERSION),
            "protocol version",
            timeout,
            |r| match r {
                Reply::ProtocolVersion { accepted } => Some(accepted),
                _ => None,
            },
        )?;
        if !accepted {
            return Err(DriverError::Controller(format!(
                "the controller does not speak RTDE protocol {PROTOCOL_VERSION}"
            )));
        }
        let version = self.ask(
            Request::ControllerVersion,
            "controller version",
            timeout,
            |r| match r {
                Reply::ControllerVersion(v) => Some(v),
                _ => None,
            },
        )?;
        let setup = self.ask(
            Request::SetupOutputs {
                frequency: frequency_hz,
                names: names.to_vec(),
            },
            "output setup",
            timeout,
            |r| match r {
                Reply::SetupOutputs(setup) => Some(setup),
                _ => None,
            },
        )?;
        if setup.slots.len() != names.len() {
            return Err(DriverError::Controller(format!(
                "the output setup answered {} variables for {}",
                setup.slots.len(),
                names.len()
            )));
        }
        let refused: Vec<String> = names
            .iter()
            .zip(&setup.slots)
            .filter(|(_, slot)| !matches!(slot, Slot::Type(_)))
            .map(|(name, slot)| format!("{name} is {slot}"))
            .collect();
        if !refused.is_empty() {
            return Err(DriverError::Refused(refused.join(", ")));
        }
        let recipe = Recipe::from_setup(&setup)?;
        for (name, &got) in names.iter().zip(&recipe.types) {
            if output_type(name) != Some(got) {
                return Err(DriverError::Controller(format!(
                    "the controller types {name} as {got}, not as the RTDE guide does"
                )));
            }
        }
        let started = self.ask(Request::Start, "start", timeout, |r| match r {
            Reply::Start { accepted } => Some(accepted),
            _ => None,
        })?;
        if !started {
            return Err(DriverError::Controller("RTDE refused to start".into()));
        }
        Ok((version, recipe))
    }

    /// The first state the controller streams, within `timeout`.
    pub fn first_state(
        &mut self,
        recipe: &Recipe,
        timeout: Duration,
    ) -> Result<State, DriverError> {
        let deadline = Instant::now() + timeout;
        loop {
            match self.receive(deadline)? {
                None => {
                    return Err(DriverError::NoReply {
                        what: "first data package",
                        timeout,
                    });
                }
                Some(Reply::Data(data)) => return State::read(&recipe.read(&data)?),
                Some(_) => {}
            }
        }
    }

    /// Hands the connection to a thread that keeps the newest state in `latest` until the stream
    /// ends or `stop` is set.
    pub fn stream(
        mut self,
        recipe: Recipe,
        latest: Arc<Mutex<Latest>>,
        stop: Arc<AtomicBool>,
    ) -> Result<(TcpStream, JoinHandle<()>), DriverError> {
        let handle = self.stream.try_clone()?;
        let thread = std::thread::spawn(move || {
            let ended = loop {
                if stop.load(Ordering::Relaxed) {
                    break "the driver closed it".to_string();
                }
                // Wakes every 100 ms to see `stop`: staleness is judged by the reader of `latest`.
                match self.receive(Instant::now() + Duration::from_millis(100)) {
                    Ok(None) => {}
                    Ok(Some(Reply::Data(data))) => {
                        match recipe
                            .read(&data)
                            .map_err(DriverError::from)
                            .and_then(|v| State::read(&v))
                        {
                            Ok(state) => {
                                lock(&latest).state = Some((state, Instant::now()));
                            }
                            Err(e) => break e.to_string(),
                        }
                    }
                    Ok(Some(Reply::Text(text))) => {
                        eprintln!("robot-driver: controller: {}", text.message);
                    }
                    Ok(Some(_)) => {}
                    Err(e) => break e.to_string(),
                }
            };
            lock(&latest).ended = Some(ended);
        });
        Ok((handle, thread))
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        let _ = self.stream.shutdown(Shutdown::Both);
    }
}

pub(super) fn lock<T>(mutex: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(|e| e.into_inner())
}

impl State {
    /// The state in a data package of [`super::outputs`]' recipe.
    fn read(values: &[Value]) -> Result<Self, DriverError> {
        match *values {
            [
                Value::Double(timestamp),
                Value::Vector6d(q),
                Value::Vector6d(tcp),
                Value::Uint32(runtime_state),
                Value::Int32(robot_mode),
                Value::Int32(safety_mode),
                Value::Int32(register),
            ] => Ok(Self {
                timestamp,
                q,
                tcp,
                runtime_state,
                robot_mode,
                safety_mode,
                register,
            }),
            _ => Err(DriverError::Controller(
                "a data package that does not hold the outputs set up".into(),
            )),
        }
    }
}
