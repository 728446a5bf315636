//! The fake controller's RTDE server: one client per connection, the handshake a real controller
//! answers, and the output recipes streamed at their frequency until the client pauses or leaves.

use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, TcpStream};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use super::Series;
use super::robot::{Faults, Robot};
use crate::rtde::{
    Level, PROTOCOL_VERSION, Recipe, Reply, Request, RtdeError, Setup, Slot, TextMessage, split,
};
use crate::variables::output_type;

/// Why a connection ended other than by the client leaving.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The socket failed.
    #[error("RTDE connection: {0}")]
    Io(#[from] std::io::Error),
    /// The client sent what is not RTDE.
    #[error("RTDE connection: {0}")]
    Protocol(#[from] RtdeError),
}

/// An output recipe being streamed.
struct Output {
    recipe: Recipe,
    names: Vec<String>,
    period: Duration,
    next: Instant,
}

/// What the reading half of a connection hands the serving half.
enum Incoming {
    Request(Request),
    Closed,
    Failed(ServeError),
}

/// Reads requests off `stream` until it closes or fails.
fn read_requests(mut stream: TcpStream, to: &mpsc::Sender<Incoming>) {
    let mut inbox = Vec::new();
    let mut chunk = [0u8; 4096];
    let end = loop {
        match stream.read(&mut chunk) {
            Ok(0) => break Incoming::Closed,
            Ok(n) => inbox.extend_from_slice(&chunk[..n]),
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) if e.kind() == ErrorKind::ConnectionReset => break Incoming::Closed,
            Err(e) => break Incoming::Failed(e.into()),
        }
        loop {
            let next = match split(&inbox) {
                Ok(None) => break,
                Ok(Some(package)) => Request::decode(package).map(|r| (package.len, r)),
                Err(e) => Err(e),
            };
            match next {
                Ok((len, request)) => {
                    inbox.drain(..len);
                    if to.send(Incoming::Request(request)).is_err() {
                        return;
                    }
                }
                Err(e) => {
                    let _ = to.send(Incoming::Failed(e.into()));
                    return;
                }
            }
        }
    };
    let _ = to.send(end);
}

/// Serves one client until it leaves or `stop` is set. A thread reads its requests, so the
/// stream keeps its rate to the sleep's precision (a socket's read timeout counts in scheduler
/// ticks, up to 10 ms).
pub fn serve(
    mut stream: TcpStream,
    robot: &Mutex<Robot>,
    series: Series,
    stop: &AtomicBool,
) -> Result<(), ServeError> {
    let (to, incoming) = mpsc::channel();
    let reader = stream.try_clone()?;
    let reading = std::thread::spawn(move || read_requests(reader, &to));
    let ended = stream_outputs(&mut stream, &incoming, robot, series, stop);
    // Wakes the reader, which then sees the stream closed.
    let _ = stream.shutdown(Shutdown::Both);
    let _ = reading.join();
    ended
}

fn stream_outputs(
    stream: &mut TcpStream,
    incoming: &mpsc::Receiver<Incoming>,
    robot: &Mutex<Robot>,
    series: Series,
    stop: &AtomicBool,
) -> Result<(), ServeError> {
    let mut outputs: Vec<Output> = Vec::new();
    let mut streaming = false;
    let mut since: Option<Instant> = None;
    let faults = || {
        robot
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .faults
            .clone()
    };
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        let wait = outputs
            .iter()
            .filter(|_| streaming)
            .map(|o| o.next.saturating_duration_since(now))
            .min()
            .unwrap_or(Duration::from_millis(100));
        match incoming.recv_timeout(wait) {
            Ok(Incoming::Request(request)) => {
                let faults = faults();
                if let Some(reply) = answer(request, &mut outputs, &mut streaming, series, &faults)
                {
                    if let Some(late) = faults.slow {
                        std::thread::sleep(late);
                    }
                    stream.write_all(&reply.encode()?)?;
                }
            }
            Ok(Incoming::Closed) | Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(()),
            Ok(Incoming::Failed(e)) => return Err(e),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        if !streaming {
            since = None;
            continue;
        }
        let started = *since.get_or_insert_with(Instant::now);
        let now = Instant::now();
        // The values are read under the lock, the packages written after it.
        let (packages, late) = {
            let state = robot.lock().unwrap_or_else(|e| e.into_inner());
            if state
                .faults
                .drop_rtde_after
                .is_some_and(|after| now - started >= after)
            {
                // As a cable pulled: the connection ends without a word.
                return Ok(());
            }
            let mut packages = Vec::new();
            for output in outputs.iter_mut().filter(|o| o.next <= now) {
                let values: Vec<_> = output
                    .names
                    .iter()
                    .zip(&output.recipe.types)
                    .map(|(name, &t)| state.value(name, t))
                    .collect();
                packages.push(output.recipe.write(&values)?);
                output.next += output.period;
                if output.next < now {
                    // Fell behind (a slow client or a loaded machine): keep the rate, not the debt.
                    output.next = now + output.period;
                }
            }
            (packages, state.faults.slow)
        };
        for data in packages {
            if let Some(late) = late {
                std::thread::sleep(late);
            }
            stream.write_all(&Reply::Data(data).encode()?)?;
        }
    }
    Ok(())
}

/// The reply to `request`, if it has one.
fn answer(
    request: Request,
    outputs: &mut Vec<Output>,
    streaming: &mut bool,
    series: Series,
    faults: &Faults,
) -> Option<Reply> {
    match request {
        Request::ProtocolVersion(v) => Some(Reply::ProtocolVersion {
            accepted: v == PROTOCOL_VERSION,
        }),
        Request::ControllerVersion => Some(Reply::ControllerVersion(series.version())),
        Request::SetupOutputs { frequency, names } => {
            let slots: Vec<Slot> = names
                .iter()
                .map(|n| {
                    if faults.in_use.contains(n) {
                        Slot::InUse
                    } else if faults.not_found.contains(n) {
                        Slot::NotFound
                    } else {
                        output_type(n).map_or(Slot::NotFound, Slot::Type)
                    }
                })
                .collect();
            let valid = frequency > 0.0 && frequency <= series.max_hz();
            if !valid {
                return Some(Reply::Text(TextMessage {
                    level: Level::Error,
                    message: format!(
                        "output frequency {frequency} Hz is not in (0, {}]",
                        series.max_hz()
                    ),
                    source: "RTDE".into(),
                }));
            }
            let setup = Setup {
                recipe: if slots.iter().all(|s| matches!(s, Slot::Type(_))) {
                    u8::try_from(outputs.len() + 1).unwrap_or(0)
                } else {
                    0
                },
                slots,
            };
            if let Ok(recipe) = Recipe::from_setup(&setup)
                && recipe.id != 0
            {
                outputs.push(Output {
                    recipe,
                    names,
                    period: Duration::from_secs_f64(1.0 / frequency),
                    next: Instant::now(),
                });
            }
            Some(Reply::SetupOutputs(setup))
        }
        // The fake takes no inputs: a driver of this project writes none.
        Request::SetupInputs { names } => Some(Reply::SetupInputs(Setup {
            recipe: 0,
            slots: names.iter().map(|_| Slot::NotFound).collect(),
        })),
        Request::Start => {
            *streaming = !outputs.is_empty();
            let now = Instant::now();
            outputs.iter_mut().for_each(|o| o.next = now);
            Some(Reply::Start {
                accepted: *streaming,
            })
        }
        Request::Pause => {
            *streaming = false;
            Some(Reply::Pause { accepted: true })
        }
        Request::Data(_) | Request::Text(_) => None,
    }
}
