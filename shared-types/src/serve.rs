//! The one loop every process runs: its inputs, an interval and a deadline, around a handler that
//! knows nothing of iceoryx2.
//!
//! A process is a [`Handler`]: what it does with each message ([`Receive`]), on each tick of its
//! interval, and when its inputs have been silent for its deadline, writing what it sends to
//! [`Publish`] outputs. [`Serve`] is the only place that waits: one WaitSet (epoll) holds every
//! input's file descriptor — an iceoryx2 listener, or a Unix socket ([`crate::uds`]) — and the
//! interval's timer; every input is drained at every wake-up (in the WaitSet's callback when an
//! input or the timer woke it, right after when the deadline did), and nothing busy-polls unless
//! asked to spin for a bounded time before blocking ([`Serve::spin`]). A unit test drives a handler
//! with messages and made-up times and reads what it published from a `Vec`; a process hands it
//! senders of its transport ([`Wire`](crate::transport::Wire)) and calls [`Serve::run`], with a
//! [`Probe`] when its latencies are measured.
//!
//! Time: the interval is a CLOCK_MONOTONIC timer with absolute expirations (`timerfd`), so ticks
//! keep to the schedule without drift; a tick that comes late is made up at once, never skipped. The
//! deadline is measured from the last message of any input (or the start), and is called again
//! after each further deadline of silence.

use core::time::Duration;
use std::os::fd::{AsFd, AsRawFd};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSetGuard, WaitSetRunResult};

use crate::probe::{Metric, Probe, ProbeError};
use nix::sys::time::TimeSpec;
use nix::sys::timerfd::{ClockId, Expiration, TimerFd, TimerFlags, TimerSetTimeFlags};

use crate::transport::{Receiver, Sender, Stamps, Topic, TransportError, now_ns};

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

/// A [`Publish`] output that knows how many receive what it sends: what a process checks before
/// its first message (history is 0, so a message sent before its receiver exists is lost).
pub trait Outlet<T>: Publish<T> {
    /// Receivers currently subscribed.
    fn receivers(&self) -> usize;
}

/// What a WaitSet can wait on: a listener, a timer, a socket.
pub trait Attachment: SynchronousMultiplexing + core::fmt::Debug {}

impl<A: SynchronousMultiplexing + core::fmt::Debug> Attachment for A {}

/// Where a serve loop's messages of topic `T` come from: an iceoryx2 [`Receiver`] or a Unix
/// socket ([`crate::uds::UdsReceiver`]).
pub trait Source<T> {
    /// What wakes the loop when a message is there.
    fn attachment(&self) -> &dyn Attachment;
    /// Consumes the pending wake-ups (a WaitSet callback must, or the WaitSet spins) and hands
    /// every received message, oldest first, to `each`; returns how many there were.
    fn drain(&self, each: &mut dyn FnMut(&T)) -> Result<usize, TransportError>;
    /// Whether a message is waiting, told without a system call: what a spinning wait checks.
    /// `false` for a source that cannot tell so cheaply (it is then only woken).
    fn ready(&self) -> bool {
        false
    }
    /// Senders currently publishing the topic (0 or 1).
    fn senders(&self) -> usize;
}

impl<S: Service, T: Topic> Outlet<T> for Sender<S, T> {
    fn receivers(&self) -> usize {
        Sender::receivers(self)
    }
}

impl<S: Service, T: Topic> Source<T> for Receiver<S, T>
where
    Listener<S>: SynchronousMultiplexing,
{
    fn attachment(&self) -> &dyn Attachment {
        self.listener()
    }

    fn drain(&self, each: &mut dyn FnMut(&T)) -> Result<usize, TransportError> {
        Receiver::drain(self, each)
    }

    fn ready(&self) -> bool {
        self.has_messages()
    }

    fn senders(&self) -> usize {
        Receiver::senders(self)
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

/// What a [`Probe`] records of each message of an input, under `<topic>.<what>`:
/// - `hop`: from its sender's send to this handler's receive;
/// - `age`: from its frame's sampling to this handler's receive (end to end up to here);
/// - `step`: its sender's step, from the stamps it carries (received or sampled → sent);
/// - `handle`: this handler's receive of it, its step and its publishing.
#[derive(Debug, Clone, Copy)]
struct InputMetrics {
    hop: Metric,
    age: Metric,
    step: Metric,
    handle: Metric,
}

impl InputMetrics {
    fn register(probe: &mut Probe, topic: &str) -> Result<Self, ProbeError> {
        let mut metric = |what: &str| probe.metric(&format!("{topic}.{what}"));
        Ok(Self {
            hop: metric("hop")?,
            age: metric("age")?,
            step: metric("step")?,
            handle: metric("handle")?,
        })
    }

    fn record(&self, probe: &mut Probe, stamps: Stamps, received_ns: u64, handled_ns: u64) {
        probe.record(self.hop, received_ns.saturating_sub(stamps.t_sent_ns));
        if let Some(t) = stamps.t_sensor_ns {
            probe.record(self.age, received_ns.saturating_sub(t));
        }
        if let Some(t) = stamps.t_step_ns {
            probe.record(self.step, stamps.t_sent_ns.saturating_sub(t));
        }
        probe.record(self.handle, handled_ns.saturating_sub(received_ns));
    }
}

/// What one input handed its handler at one wake-up.
struct Delivered {
    count: usize,
    flow: Flow,
    /// When the earliest of the messages was sent: what woke the loop.
    first_sent_ns: Option<u64>,
}

/// The rhythm of a stream of messages, from their send stamps: when the next is due, if the
/// stream keeps its last interval — a sensor's frames, and everything each frame causes
/// downstream, keep the session's frame period.
#[derive(Debug, Clone, Copy, Default)]
struct Cadence {
    last_sent_ns: Option<u64>,
    interval_ns: Option<u64>,
}

impl Cadence {
    fn observe(&mut self, sent_ns: u64) {
        if let Some(last) = self.last_sent_ns
            && sent_ns > last
        {
            self.interval_ns = Some(sent_ns - last);
        }
        self.last_sent_ns = Some(sent_ns);
    }

    fn next_ns(&self) -> Option<u64> {
        Some(self.last_sent_ns?.saturating_add(self.interval_ns?))
    }
}

/// Where a spinning loop stands against the times its inputs' next messages and its next tick are
/// due, each the middle of a window as wide as twice the spin: spin until `open_until` (a window
/// is open now), block at most until `opens` (the next window opens).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Windows {
    open_until: Option<u64>,
    opens: Option<u64>,
}

impl Windows {
    fn around(due: impl IntoIterator<Item = u64>, now_ns: u64, spin_ns: u64) -> Self {
        due.into_iter().fold(Self::default(), |w, next| {
            let (opens, closes) = (next.saturating_sub(spin_ns), next.saturating_add(spin_ns));
            if opens <= now_ns && now_ns < closes {
                Self {
                    open_until: Some(w.open_until.map_or(closes, |t| t.max(closes))),
                    ..w
                }
            } else if opens > now_ns {
                Self {
                    opens: Some(w.opens.map_or(opens, |t| t.min(opens))),
                    ..w
                }
            } else {
                w
            }
        })
    }
}

/// An input of a handler `H`: a source whose messages `H` takes.
trait Input<H> {
    fn topic(&self) -> &'static str;
    fn attachment(&self) -> &dyn Attachment;
    fn ready(&self) -> bool;
    /// When the input's next message is due to be sent, by its cadence so far.
    fn next_ns(&self) -> Option<u64>;
    /// Hands every pending message to the handler, recording each in `probe`.
    fn deliver(
        &self,
        handler: &mut H,
        probe: Option<(&mut Probe, InputMetrics)>,
    ) -> Result<Delivered, TransportError>;
}

/// A [`Source`] of topic `T` as an input.
struct Inbox<'a, T> {
    source: &'a dyn Source<T>,
    cadence: core::cell::Cell<Cadence>,
}

impl<T: Topic, H: Receive<T>> Input<H> for Inbox<'_, T> {
    fn topic(&self) -> &'static str {
        T::NAME
    }

    fn attachment(&self) -> &dyn Attachment {
        self.source.attachment()
    }

    fn ready(&self) -> bool {
        self.source.ready()
    }

    fn next_ns(&self) -> Option<u64> {
        self.cadence.get().next_ns()
    }

    fn deliver(
        &self,
        handler: &mut H,
        mut probe: Option<(&mut Probe, InputMetrics)>,
    ) -> Result<Delivered, TransportError> {
        let mut outcome = Ok(Flow::Continue);
        let mut first_sent_ns: Option<u64> = None;
        let mut cadence = self.cadence.get();
        let count = self.source.drain(&mut |message| {
            if matches!(outcome, Ok(Flow::Continue)) {
                let received = now_ns();
                outcome = handler.receive(message, received);
                let stamps = message.stamps();
                cadence.observe(stamps.t_sent_ns);
                first_sent_ns =
                    Some(first_sent_ns.map_or(stamps.t_sent_ns, |t| t.min(stamps.t_sent_ns)));
                if let Some((probe, metrics)) = probe.as_mut() {
                    metrics.record(probe, stamps, received, now_ns());
                }
            }
        })?;
        self.cadence.set(cadence);
        Ok(Delivered {
            count,
            flow: outcome?,
            first_sent_ns,
        })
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

/// A non-blocking CLOCK_MONOTONIC timer as a WaitSet attachment: what both the interval
/// ([`Ticker`]) and the spin's windows ([`Alarm`]) wait on.
struct Timer {
    timer: TimerFd,
    fd: FileDescriptor,
}

impl Timer {
    fn new() -> Result<Self, TransportError> {
        let timer = TimerFd::new(
            ClockId::CLOCK_MONOTONIC,
            TimerFlags::TFD_NONBLOCK | TimerFlags::TFD_CLOEXEC,
        )
        .map_err(TransportError::Timer)?;
        let fd = FileDescriptor::non_owning_new(timer.as_fd().as_raw_fd())
            .ok_or(TransportError::Timer(nix::Error::EBADF))?;
        Ok(Self { timer, fd })
    }

    /// Sets it to expire at absolute CLOCK_MONOTONIC times.
    fn set(&self, expiration: Expiration) -> Result<(), TransportError> {
        self.timer
            .set(expiration, TimerSetTimeFlags::TFD_TIMER_ABSTIME)
            .map_err(TransportError::Timer)
    }

    /// Expirations since the last read (0 if none): reading them is what re-arms the wake-up.
    fn read(&self) -> Result<u64, TransportError> {
        let mut count = [0u8; 8];
        match nix::unistd::read(self.timer.as_fd(), &mut count) {
            Ok(8) => Ok(u64::from_ne_bytes(count)),
            Ok(_) | Err(nix::Error::EAGAIN) => Ok(0),
            Err(e) => Err(TransportError::Timer(e)),
        }
    }
}

impl core::fmt::Debug for Timer {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Timer").field("timer", &self.timer).finish()
    }
}

impl FileDescriptorBased for Timer {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for Timer {}

/// The interval: a periodic timer that keeps count of its expirations, so it knows when each was
/// and the next is due.
struct Ticker {
    timer: Timer,
    first_ns: u64,
    interval_ns: u64,
    expired: core::cell::Cell<u64>,
}

impl Ticker {
    /// Expires every `interval`, first at once.
    fn every(interval: Duration) -> Result<Self, TransportError> {
        let timer = Timer::new()?;
        let first_ns = now_ns();
        let first = TimeSpec::from_duration(Duration::from_nanos(first_ns));
        timer.set(Expiration::IntervalDelayed(
            first,
            TimeSpec::from_duration(interval),
        ))?;
        Ok(Self {
            timer,
            first_ns,
            interval_ns: u64::try_from(interval.as_nanos()).unwrap_or(u64::MAX),
            expired: core::cell::Cell::new(0),
        })
    }

    /// Expirations since the last call (0 if none).
    fn expirations(&self) -> Result<u64, TransportError> {
        let n = self.timer.read()?;
        self.expired.set(self.expired.get() + n);
        Ok(n)
    }

    /// When the next expiration is due.
    fn next_due_ns(&self) -> u64 {
        self.first_ns
            .saturating_add(self.expired.get().saturating_mul(self.interval_ns))
    }

    /// When the latest expiration was due.
    fn last_due_ns(&self) -> u64 {
        let k = self.expired.get().saturating_sub(1);
        self.first_ns
            .saturating_add(k.saturating_mul(self.interval_ns))
    }
}

/// A one-shot timer that wakes a spinning loop when its next window opens, to the microsecond —
/// a WaitSet's own timeout rounds up to the millisecond.
struct Alarm {
    timer: Timer,
    armed_ns: core::cell::Cell<Option<u64>>,
}

impl Alarm {
    fn new() -> Result<Self, TransportError> {
        Ok(Self {
            timer: Timer::new()?,
            armed_ns: core::cell::Cell::new(None),
        })
    }

    /// Goes off at `at_ns` (replacing an earlier setting); a system call only when it changes.
    fn arm(&self, at_ns: u64) -> Result<(), TransportError> {
        if self.armed_ns.get() != Some(at_ns) {
            let at = TimeSpec::from_duration(Duration::from_nanos(at_ns));
            self.timer.set(Expiration::OneShot(at))?;
            self.armed_ns.set(Some(at_ns));
        }
        Ok(())
    }

    /// Takes a firing, so it no longer wakes the WaitSet.
    fn clear(&self) -> Result<(), TransportError> {
        self.timer.read()?;
        self.armed_ns.set(None);
        Ok(())
    }
}

/// A handler's inputs, interval and deadline; [`run`](Self::run) serves them until the handler
/// stops or a signal comes.
pub struct Serve<'a, H> {
    inputs: Vec<Box<dyn Input<H> + 'a>>,
    interval: Option<Duration>,
    deadline: Option<Duration>,
    spin: Option<Duration>,
    probe: Option<&'a mut Probe>,
}

impl<'a, H: Handler> Default for Serve<'a, H> {
    fn default() -> Self {
        Self::new()
    }
}

/// The longest a [`Serve::spin`] may spin before it blocks: spinning holds a core, and on a
/// two-core machine four spinning processes starve each other.
pub const MAX_SPIN: Duration = Duration::from_millis(1);

impl<'a, H: Handler> Serve<'a, H> {
    /// No input, no interval, no deadline yet.
    pub fn new() -> Self {
        Self {
            inputs: Vec::new(),
            interval: None,
            deadline: None,
            spin: None,
            probe: None,
        }
    }

    /// Messages of `source` go to the handler's [`Receive`] for their type. Inputs are delivered
    /// in the order they are added.
    pub fn input<T: Topic>(mut self, source: &'a dyn Source<T>) -> Self
    where
        H: Receive<T>,
    {
        self.inputs.push(Box::new(Inbox {
            source,
            cadence: core::cell::Cell::default(),
        }));
        self
    }

    /// [`input`](Self::input) `source`, if there is one: an input a process takes only when
    /// asked to.
    pub fn input_if<T: Topic, S: Source<T>>(self, source: Option<&'a S>) -> Self
    where
        H: Receive<T>,
    {
        match source {
            Some(source) => self.input(source),
            None => self,
        }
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

    /// Spins — checks the inputs, yielding the CPU between checks, and takes a message at once —
    /// for up to `spin` (at most [`MAX_SPIN`]) before each blocking wait, and over a window of
    /// ± `spin` around the time each input's next message is due by its cadence (the interval
    /// between its last two sends) and the interval's next tick is due; a one-shot timer wakes the
    /// loop as the next window opens. So a message that follows closely (a chain as fast as
    /// possible) and one that comes on schedule (a paced chain: the sensor's frame every 10 ms and
    /// what each frame causes downstream) find their receiver running, not asleep on a CPU that
    /// must first wake from idle — 20-60 µs a hop on this machine. The cost: a core held for `spin`
    /// after every message and for up to twice `spin` per input and period; a window helps only
    /// when `spin` is wider than a CPU's wake-up. Only inputs that can tell without a system call
    /// ([`Source::ready`]) are checked. `None` (the default) or zero always blocks. Measured in
    /// `BENCHMARKS.md`.
    pub fn spin(mut self, spin: Option<Duration>) -> Self {
        self.spin = spin.filter(|d| !d.is_zero()).map(|d| d.min(MAX_SPIN));
        self
    }

    /// Records every message and wake-up in `probe` (the metrics of [`InputMetrics`], and `wake`:
    /// from what woke the loop — the earliest message's send, or the interval's tick falling due —
    /// to the loop running), and writes its interval every second.
    pub fn probe(mut self, probe: Option<&'a mut Probe>) -> Self {
        self.probe = probe;
        self
    }

    /// Serves until the handler stops, a signal comes, or a transport error. A zero interval or
    /// deadline is refused: one would never tick again, the other would spin.
    pub fn run(mut self, handler: &mut H) -> Result<Ended, TransportError> {
        for (period, what) in [(self.interval, "interval"), (self.deadline, "deadline")] {
            if period == Some(Duration::ZERO) {
                return Err(TransportError::ZeroPeriod(what));
            }
        }
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(TransportError::WaitSet)?;
        let _listening = self
            .inputs
            .iter()
            .map(|input| attach(&waitset, input.attachment(), "an input"))
            .collect::<Result<Vec<_>, _>>()?;
        let ticker = self.interval.map(Ticker::every).transpose()?;
        let ticking = ticker
            .as_ref()
            .map(|t| attach(&waitset, &t.timer, "the interval timer"))
            .transpose()?;
        if waitset.is_empty() {
            // Nothing can wake the loop: nothing to serve.
            return Ok(Ended::Done);
        }
        let alarm = self.spin.map(|_| Alarm::new()).transpose()?;
        let alarming = alarm
            .as_ref()
            .map(|a| attach(&waitset, &a.timer, "the spin alarm"))
            .transpose()?;
        let mut probe = self.probe.take();
        let metrics = match probe.as_deref_mut() {
            Some(p) => Some(Recorded::register(p, &self.inputs)?),
            None => None,
        };

        if handler.start(now_ns())? == Flow::Stop {
            return Ok(Ended::Done);
        }
        let deadline_ns = self
            .deadline
            .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
        let spin_ns = self.spin.map(|d| d.as_nanos() as u64);
        let mut silent_until = deadline_ns.map(|d| now_ns().saturating_add(d));
        loop {
            // Every wake-up delivers every input, once: in the callback when a listener or the timer
            // woke the loop, after it when the deadline did. So a message whose wake-up went out
            // before this process listened (between subscribing and listening) waits for one
            // wake-up at most.
            let mut woke_ns = 0;
            let mut ticked = false;
            let mut outcome: Option<Result<Delivered, TransportError>> = None;
            let deliver =
                |handler: &mut H, probe: Option<&mut Probe>| -> Result<Delivered, TransportError> {
                    let mut probe = probe;
                    let mut all = Delivered {
                        count: 0,
                        flow: Flow::Continue,
                        first_sent_ns: None,
                    };
                    for (i, input) in self.inputs.iter().enumerate() {
                        if all.flow == Flow::Stop {
                            break;
                        }
                        let recording = probe
                            .as_deref_mut()
                            .zip(metrics.as_ref().map(|m| m.inputs[i]));
                        let one = input.deliver(handler, recording)?;
                        all.count += one.count;
                        all.flow = one.flow;
                        all.first_sent_ns = match (all.first_sent_ns, one.first_sent_ns) {
                            (Some(a), Some(b)) => Some(a.min(b)),
                            (a, b) => a.or(b),
                        };
                    }
                    Ok(all)
                };
            let mut ticks = 0;
            let mut opening: Option<u64> = None;
            if let Some(spin) = spin_ns {
                let now = now_ns();
                let due = self
                    .inputs
                    .iter()
                    .filter_map(|input| input.next_ns())
                    .chain(ticker.as_ref().map(Ticker::next_due_ns));
                let windows = Windows::around(due, now, spin);
                opening = windows.opens;
                let until = windows.open_until.map_or(now.saturating_add(spin), |t| {
                    t.max(now.saturating_add(spin))
                });
                loop {
                    let now = now_ns();
                    if now >= until {
                        break;
                    }
                    if self.inputs.iter().any(|i| i.ready()) {
                        woke_ns = now;
                        outcome = Some(deliver(handler, probe.as_deref_mut()));
                        break;
                    }
                    if let Some(ticker) = ticker.as_ref().filter(|t| now >= t.next_due_ns()) {
                        ticks = ticker.expirations()?;
                        if ticks > 0 {
                            woke_ns = now;
                            outcome = Some(deliver(handler, probe.as_deref_mut()));
                            break;
                        }
                    }
                    std::thread::yield_now();
                }
            }
            if outcome.is_none() {
                if let (Some(alarm), Some(opens)) = (&alarm, opening) {
                    alarm.arm(opens)?;
                }
                let timeout = silent_until.map_or(Duration::MAX, |t| {
                    Duration::from_nanos(t.saturating_sub(now_ns()))
                });
                let mut alarmed = false;
                let run = waitset
                    .wait_and_process_once_with_timeout(
                        |id| {
                            // The timer is read only when it fired: a read that finds nothing
                            // is a system call per wake-up for nothing.
                            ticked |= ticking.as_ref().is_some_and(|t| id.has_event_from(t));
                            alarmed |= alarming.as_ref().is_some_and(|a| id.has_event_from(a));
                            if outcome.is_none() {
                                woke_ns = now_ns();
                                outcome = Some(deliver(handler, probe.as_deref_mut()));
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
                if let (Some(alarm), true) = (&alarm, alarmed) {
                    alarm.clear()?;
                }
            }
            let delivered = match outcome {
                Some(delivered) => delivered?,
                None => deliver(handler, probe.as_deref_mut())?,
            };
            if delivered.flow == Flow::Stop {
                return Ok(Ended::Done);
            }
            let mut cause_ns = delivered.first_sent_ns;
            if let Some(ticker) = &ticker {
                if ticked {
                    ticks += ticker.expirations()?;
                }
                if ticks > 0 {
                    let due = ticker.last_due_ns();
                    cause_ns = Some(cause_ns.map_or(due, |t| t.min(due)));
                }
                for _ in 0..ticks {
                    if handler.tick(now_ns())? == Flow::Stop {
                        return Ok(Ended::Done);
                    }
                }
            }
            if let (Some(probe), Some(metrics)) = (probe.as_deref_mut(), metrics.as_ref()) {
                if let (Some(cause), true) = (cause_ns, woke_ns > 0) {
                    probe.record(metrics.wake, woke_ns.saturating_sub(cause));
                }
                probe.tick(now_ns()).map_err(TransportError::Probe)?;
            }
            if let (Some(d), Some(until)) = (deadline_ns, silent_until.as_mut()) {
                let now = now_ns();
                if delivered.count > 0 {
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

/// Attaches `attachment` to `waitset`; an error names `what` it was.
fn attach<'w, 'a>(
    waitset: &'w WaitSet<ipc::Service>,
    attachment: &'a dyn Attachment,
    what: &'static str,
) -> Result<WaitSetGuard<'w, 'a, ipc::Service>, TransportError> {
    waitset
        .attach_notification(attachment)
        .map_err(|source| TransportError::Attach { what, source })
}

/// The metrics a serve loop records in its probe.
struct Recorded {
    inputs: Vec<InputMetrics>,
    wake: Metric,
}

impl Recorded {
    fn register<H>(
        probe: &mut Probe,
        inputs: &[Box<dyn Input<H> + '_>],
    ) -> Result<Self, TransportError> {
        let inputs = inputs
            .iter()
            .map(|i| InputMetrics::register(probe, i.topic()))
            .collect::<Result<_, _>>()
            .map_err(TransportError::Probe)?;
        Ok(Self {
            inputs,
            wake: probe.metric("wake").map_err(TransportError::Probe)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cadence_expects_the_next_message_one_interval_after_the_last() {
        let mut cadence = Cadence::default();
        assert_eq!(cadence.next_ns(), None);
        cadence.observe(1_000);
        assert_eq!(cadence.next_ns(), None, "one message has no interval");
        cadence.observe(11_000);
        assert_eq!(cadence.next_ns(), Some(21_000));
        cadence.observe(20_500);
        assert_eq!(cadence.next_ns(), Some(30_000));
        // A stamp that does not move forward keeps the interval it had.
        cadence.observe(20_500);
        assert_eq!(cadence.next_ns(), Some(30_000));
    }

    #[test]
    fn windows_open_around_each_due_time_and_the_earliest_next_one_is_named() {
        // Due at 1000 and 5000 with a spin of 100: open over [900, 1100) and [4900, 5100).
        let at = |now| Windows::around([5_000, 1_000], now, 100);
        assert_eq!(
            at(0),
            Windows {
                open_until: None,
                opens: Some(900)
            }
        );
        assert_eq!(
            at(950),
            Windows {
                open_until: Some(1_100),
                opens: Some(4_900)
            }
        );
        assert_eq!(
            at(1_100),
            Windows {
                open_until: None,
                opens: Some(4_900)
            }
        );
        assert_eq!(at(6_000), Windows::default(), "every window has passed");
        // Overlapping windows: spin to the later close.
        assert_eq!(
            Windows::around([1_000, 1_150], 1_060, 100).open_until,
            Some(1_250)
        );
    }

    /// Whether anything woke `waitset` within `timeout`.
    fn woken(waitset: &WaitSet<ipc::Service>, timeout: Duration) -> bool {
        let mut woken = false;
        waitset
            .wait_and_process_once_with_timeout(
                |_| {
                    woken = true;
                    CallbackProgression::Continue
                },
                timeout,
            )
            .unwrap();
        woken
    }

    #[test]
    fn an_alarm_wakes_a_waitset_at_its_time_and_a_cleared_one_does_not() {
        let waitset = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
        let alarm = Alarm::new().unwrap();
        let _guard = waitset.attach_notification(&alarm.timer).unwrap();
        let started = now_ns();
        alarm.arm(started + 3_000_000).unwrap();
        assert!(
            woken(&waitset, Duration::from_secs(2)),
            "the alarm did not wake the waitset"
        );
        let woke = now_ns();
        assert!(
            woke >= started + 3_000_000,
            "woke {} ns early",
            started + 3_000_000 - woke
        );
        assert!(
            woke < started + 1_000_000_000,
            "woke only after {} ns",
            woke - started
        );
        // Cleared, it no longer wakes: the next wait runs to its timeout.
        alarm.clear().unwrap();
        assert!(
            !woken(&waitset, Duration::from_millis(20)),
            "a cleared alarm woke the waitset"
        );
    }
}
