//! The one loop every process runs: its inputs, an interval and a deadline, around a handler that
//! knows nothing of iceoryx2.
//!
//! A process is a [`Handler`]: what it does with each message ([`Receive`]), on each tick of its
//! interval, and when its inputs have been silent for its deadline, writing what it sends to
//! [`Publish`] outputs. [`Serve`] is the only place that waits: one WaitSet holds every input's
//! listener and the interval's timer; every input is drained at every wake-up (in the WaitSet's
//! callback when a listener or the timer woke it, right after when the deadline did), and nothing
//! busy-polls. A unit test drives a handler with messages and made-up times and reads what it
//! published from a `Vec`; a process hands it iceoryx2 senders and calls [`Serve::run`].
//!
//! Time: the interval is a CLOCK_MONOTONIC timer with absolute expirations (`timerfd`), so ticks
//! keep to the schedule without drift; a tick that comes late is made up at once, never skipped. The
//! deadline is measured from the last message of any input (or the start), and is called again
//! after each further deadline of silence.

use core::time::Duration;
use std::os::fd::{AsFd, AsRawFd};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use nix::sys::time::TimeSpec;
use nix::sys::timerfd::{ClockId, Expiration, TimerFd, TimerFlags, TimerSetTimeFlags};

use crate::transport::{Receiver, Sender, Topic, TransportError, now_ns};

/// Whether serving goes on after a call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep serving.
    Continue,
    /// The handler is done: [`Serve::run`] returns.
    Stop,
}

/// What a process does with time: its start, its interval's ticks and its inputs' silences. Times
/// are CLOCK_MONOTONIC nanoseconds, as in the messages.
pub trait Handler {
    /// Serving begins (the process's ports are all open).
    fn start(&mut self, _now_ns: u64) -> Result<Flow, TransportError> {
        Ok(Flow::Continue)
    }

    /// One tick of the interval.
    fn tick(&mut self, _now_ns: u64) -> Result<Flow, TransportError> {
        Ok(Flow::Continue)
    }

    /// No input message arrived for the deadline.
    fn silence(&mut self, _now_ns: u64) -> Result<Flow, TransportError> {
        Ok(Flow::Continue)
    }
}

/// What a process does with each message of topic `T`.
pub trait Receive<T>: Handler {
    /// One message, received at `now_ns`.
    fn receive(&mut self, message: &T, now_ns: u64) -> Result<Flow, TransportError>;
}

/// Where a handler's messages of type `T` go: an iceoryx2 [`Sender`] in a process, a `Vec` in a
/// test.
pub trait Publish<T> {
    /// Sends one message.
    fn publish(&mut self, message: T) -> Result<(), TransportError>;
}

impl<S: Service, T: Topic> Publish<T> for Sender<S, T> {
    fn publish(&mut self, message: T) -> Result<(), TransportError> {
        self.send(message)
    }
}

impl<T> Publish<T> for Vec<T> {
    fn publish(&mut self, message: T) -> Result<(), TransportError> {
        self.push(message);
        Ok(())
    }
}

/// The topics a handler publishes and subscribes, by name: what its process's entry in a launch
/// file must say.
pub trait Ports {
    /// Topics it publishes.
    const PUBLISHES: &'static [&'static str];
    /// Topics it subscribes to.
    const SUBSCRIBES: &'static [&'static str];
}

/// An input of a handler `H`: a receiver whose messages `H` takes.
trait Input<S: Service, H> {
    fn listener(&self) -> &Listener<S>;
    /// Hands every pending message to the handler; returns how many, and whether to go on.
    fn deliver(&self, handler: &mut H) -> Result<(usize, Flow), TransportError>;
}

impl<S: Service, T: Topic, H: Receive<T>> Input<S, H> for Receiver<S, T> {
    fn listener(&self) -> &Listener<S> {
        Receiver::listener(self)
    }

    fn deliver(&self, handler: &mut H) -> Result<(usize, Flow), TransportError> {
        let mut outcome = Ok(Flow::Continue);
        let count = self.drain(|message| {
            if matches!(outcome, Ok(Flow::Continue)) {
                outcome = handler.receive(message, now_ns());
            }
        })?;
        Ok((count, outcome?))
    }
}

/// How a serve loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// The handler said [`Flow::Stop`].
    Done,
    /// SIGINT or SIGTERM.
    Signal,
}

/// A periodic CLOCK_MONOTONIC timer as a WaitSet attachment.
struct Ticker {
    timer: TimerFd,
    fd: FileDescriptor,
}

impl Ticker {
    /// Expires every `interval`, first at once.
    fn every(interval: Duration) -> Result<Self, TransportError> {
        let timer = TimerFd::new(
            ClockId::CLOCK_MONOTONIC,
            TimerFlags::TFD_NONBLOCK | TimerFlags::TFD_CLOEXEC,
        )
        .map_err(TransportError::Timer)?;
        let first = TimeSpec::from_duration(Duration::from_nanos(now_ns()));
        timer
            .set(
                Expiration::IntervalDelayed(first, TimeSpec::from_duration(interval)),
                TimerSetTimeFlags::TFD_TIMER_ABSTIME,
            )
            .map_err(TransportError::Timer)?;
        let fd = FileDescriptor::non_owning_new(timer.as_fd().as_raw_fd())
            .ok_or(TransportError::Timer(nix::Error::EBADF))?;
        Ok(Self { timer, fd })
    }

    /// Expirations since the last call (0 if none): reading them is what re-arms the wake-up.
    fn expirations(&self) -> Result<u64, TransportError> {
        let mut count = [0u8; 8];
        match nix::unistd::read(self.timer.as_fd(), &mut count) {
            Ok(8) => Ok(u64::from_ne_bytes(count)),
            Ok(_) | Err(nix::Error::EAGAIN) => Ok(0),
            Err(e) => Err(TransportError::Timer(e)),
        }
    }
}

impl core::fmt::Debug for Ticker {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Ticker")
            .field("timer", &self.timer)
            .finish()
    }
}

impl FileDescriptorBased for Ticker {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for Ticker {}

/// A handler's inputs, interval and deadline; [`run`](Self::run) serves them until the handler
/// stops or a signal comes.
pub struct Serve<'a, S: Service, H> {
    inputs: Vec<&'a dyn Input<S, H>>,
    interval: Option<Duration>,
    deadline: Option<Duration>,
}

impl<'a, S: Service, H: Handler> Default for Serve<'a, S, H>
where
    Listener<S>: SynchronousMultiplexing,
{
    fn default() -> Self {
        Self::new()
    }
}

impl<'a, S: Service, H: Handler> Serve<'a, S, H>
where
    Listener<S>: SynchronousMultiplexing,
{
    /// No input, no interval, no deadline yet.
    pub fn new() -> Self {
        Self {
            inputs: Vec::new(),
            interval: None,
            deadline: None,
        }
    }

    /// Messages of `receiver` go to the handler's [`Receive`] for their type. Inputs are delivered
    /// in the order they are added.
    pub fn input<T: Topic>(mut self, receiver: &'a Receiver<S, T>) -> Self
    where
        H: Receive<T>,
    {
        self.inputs.push(receiver);
        self
    }

    /// Calls [`Handler::tick`] every `interval`.
    pub fn interval(mut self, interval: Duration) -> Self {
        self.interval = Some(interval);
        self
    }

    /// Calls [`Handler::silence`] after every `deadline` without a message on any input.
    pub fn deadline(mut self, deadline: Duration) -> Self {
        self.deadline = Some(deadline);
        self
    }

    /// Serves until the handler stops, a signal comes, or a transport error. A zero interval or
    /// deadline is refused: one would never tick again, the other would spin.
    pub fn run(self, handler: &mut H) -> Result<Ended, TransportError> {
        for (period, what) in [(self.interval, "interval"), (self.deadline, "deadline")] {
            if period == Some(Duration::ZERO) {
                return Err(TransportError::ZeroPeriod(what));
            }
        }
        let waitset = WaitSetBuilder::new()
            .create::<S>()
            .map_err(TransportError::WaitSet)?;
        let _listening = self
            .inputs
            .iter()
            .map(|input| {
                waitset
                    .attach_notification(input.listener())
                    .map_err(|source| TransportError::Attach {
                        what: "a listener",
                        source,
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let ticker = self.interval.map(Ticker::every).transpose()?;
        let _ticking = ticker
            .as_ref()
            .map(|t| {
                waitset
                    .attach_notification(t)
                    .map_err(|source| TransportError::Attach {
                        what: "the interval timer",
                        source,
                    })
            })
            .transpose()?;
        if waitset.is_empty() {
            // Nothing can wake the loop: nothing to serve.
            return Ok(Ended::Done);
        }

        if handler.start(now_ns())? == Flow::Stop {
            return Ok(Ended::Done);
        }
        let deadline_ns = self
            .deadline
            .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
        let mut silent_until = deadline_ns.map(|d| now_ns().saturating_add(d));
        loop {
            let timeout = silent_until.map_or(Duration::MAX, |t| {
                Duration::from_nanos(t.saturating_sub(now_ns()))
            });
            // Every wake-up delivers every input, once: in the callback when a listener or the timer
            // woke the loop, after it when the deadline did. So a message whose wake-up went out
            // before this process listened (between subscribing and listening) waits for one
            // wake-up at most.
            let mut outcome: Option<Result<(usize, Flow), TransportError>> = None;
            let deliver = |handler: &mut H| {
                let mut result = Ok((0, Flow::Continue));
                for input in &self.inputs {
                    if let Ok((received, Flow::Continue)) = result {
                        result = input.deliver(handler).map(|(n, flow)| (received + n, flow));
                    }
                }
                result
            };
            let run = waitset
                .wait_and_process_once_with_timeout(
                    |_| {
                        if outcome.is_none() {
                            outcome = Some(deliver(handler));
                        }
                        CallbackProgression::Continue
                    },
                    timeout,
                )
                .map_err(TransportError::Wait)?;
            if matches!(
                run,
                WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest
            ) {
                return Ok(Ended::Signal);
            }
            let (received, flow) = match outcome {
                Some(delivered) => delivered?,
                None => deliver(handler)?,
            };
            if flow == Flow::Stop {
                return Ok(Ended::Done);
            }
            if let Some(ticker) = &ticker {
                for _ in 0..ticker.expirations()? {
                    if handler.tick(now_ns())? == Flow::Stop {
                        return Ok(Ended::Done);
                    }
                }
            }
            if let (Some(d), Some(until)) = (deadline_ns, silent_until.as_mut()) {
                let now = now_ns();
                if received > 0 {
                    *until = now.saturating_add(d);
                } else if now >= *until {
                    *until = now.saturating_add(d);
                    if handler.silence(now)? == Flow::Stop {
                        return Ok(Ended::Done);
                    }
                }
            }
        }
    }
}
