//! The bridge's in direction: from ROS 2 into the local pipeline, so that the sensor runs on one
//! host and the stages on another.
//!
//! | ROS 2 topic | type | QoS | into |
//! |---|---|---|---|
//! | `/reachcast/upper_arm/imu`, `/reachcast/forearm/imu`, `/reachcast/emg` | as out | best effort, keep last 10 | `sensor-frame` |
//! | `/reachcast/command` | `reachcast_msgs/msg/Command` | reliable, keep last 10 | `operator-command` |
//!
//! A frame's three messages are joined by their stamp ([`crate::join`]) into a [`SensorFrame`] of
//! a stream of this host's ([`Restamp`]). As it enters the serve loop it carries its sender's
//! stamp in this host's monotonic time, so the bridge's probe measures the way from the other host
//! (`sensor-frame.age`: sampled there → here) — a figure only hosts whose clocks agree can read
//! (two namespaces of one machine, or hosts under PTP). It goes out stamped with its arrival
//! instead ([`InHandler`]): the stages' ages and the robot driver's deadline then count from a
//! time of this host's clock, whatever the other host's clock says.
//!
//! The stages see what was lost on the way as they would on one host. A frame's number follows
//! its sender's (the `Emg` carries it), so a frame lost on the way — or dropped by the joiner for a
//! lost part — is a hole in the numbers, which sends the decision stage home. A frame held up on
//! the way (a sender that stalled, then let a queue go) is dropped: one that took more than
//! [`GAP_NS`] longer than the fastest frame so far is no longer the present, whatever the
//! clocks say (the difference of two of its trips needs no common clock). And a new stream
//! starts, so the stages drop what they had accumulated and start over, when the sender's stream
//! changes (a restarted sensor), when the stamps of consecutive frames are more than [`GAP_NS`]
//! apart (a link that was down) or go back (a sender whose clock was set back).
//!
//! Each topic's parts are taken from one writer at a time: while it sends, another writer on the
//! same topic — a second cell on the same ROS 2 domain — is refused and reported (a cell needs a
//! domain of its own); a writer silent for [`GAP_NS`] gives way to the next (a restarted bridge).
//!
//! A command is checked ([`convert::command`]: a class of the model, stamped within a second of this
//! host's wall clock, read as it arrives) and goes to the FSM as an [`OperatorCommand`], which the FSM checks as its own.
//!
//! The subscriptions wake the serve loop through one file descriptor: they are registered with a
//! mio `Poll` (epoll), and the loop's WaitSet waits on the `Poll`'s descriptor like on any input.

use core::cell::{Cell, RefCell};
use std::os::fd::AsRawFd;
use std::time::Duration;

use iceoryx2::prelude::*;
use reachcast_motion::online::Stamp;
use reachcast_shared_types::messages::{OperatorCommand, SensorFrame};
use reachcast_shared_types::process::Throttle;
use reachcast_shared_types::seam::FrameOrigin;
use reachcast_shared_types::serve::{Attachment, Flow, Handler, Ports, Publish, Receive, Source};
use reachcast_shared_types::transport::{Topic, TransportError, now_ns};
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::{Gid, Node, Subscription};
use serde::de::DeserializeOwned;

use crate::convert::{self, Clock};
use crate::join::{FrameJoiner, Joined, Refused};
use crate::messages::{Command, Emg, Imu, Time};
use crate::out::{TopicError, command_qos, sensor_qos, topic};

/// The longest gap between the stamps of two consecutive frames within one stream, and the most
/// a frame may be held up on the way beyond the fastest of its stream: ten frames.
pub const GAP_NS: i128 = 100_000_000;

/// Numbers joined frames into streams of this host; see the module's documentation.
#[derive(Debug, Clone)]
pub struct Restamp {
    stream: u64,
    last: Option<Sent>,
    /// The least arrival-minus-stamp so far: the sender's clock's offset from ours plus the
    /// fastest way across (measured anew when the sender's clock is set back).
    fastest: Option<i128>,
    /// Streams started after a gap, a step back or a restarted sensor.
    pub gaps: u64,
    /// Frames dropped for being held up on the way.
    pub late: u64,
}

/// The last frame out: its sender's stamp, stream and number, and its number here.
#[derive(Debug, Clone, Copy)]
struct Sent {
    stamp: Time,
    stream: u64,
    seq: u64,
    ours: u64,
}

impl Restamp {
    /// Frames from stream `first`; each new stream takes the next number.
    pub fn new(first: u64) -> Self {
        Self {
            stream: first,
            last: None,
            fastest: None,
            gaps: 0,
            late: 0,
        }
    }

    /// The frame of `joined`, which arrived at wall-clock time `arrived`, stamped `t_sensor_ns`;
    /// `None` for one held up on the way.
    pub fn frame(
        &mut self,
        joined: &Joined,
        arrived: Time,
        t_sensor_ns: u64,
    ) -> Option<SensorFrame> {
        let trip = arrived.as_nanos() - joined.stamp.as_nanos();
        let step = self
            .last
            .map(|last| joined.stamp.as_nanos() - last.stamp.as_nanos());
        if step.is_some_and(|step| step <= 0) {
            // The sender's clock was set back: its trips are measured anew.
            self.fastest = None;
        }
        if self.fastest.is_some_and(|fastest| trip - fastest > GAP_NS) {
            self.late += 1;
            return None;
        }
        let seq = match (self.last, step) {
            (Some(last), Some(step))
                if last.stream == joined.stream
                    && joined.seq > last.seq
                    && (1..=GAP_NS).contains(&step) =>
            {
                last.ours + (joined.seq - last.seq)
            }
            (Some(_), _) => {
                self.stream = self.stream.wrapping_add(1);
                self.gaps += 1;
                0
            }
            (None, _) => 0,
        };
        self.fastest = Some(self.fastest.map_or(trip, |f| f.min(trip)));
        self.last = Some(Sent {
            stamp: joined.stamp,
            stream: joined.stream,
            seq: joined.seq,
            ours: seq,
        });
        let origin = FrameOrigin {
            stamp: Stamp {
                stream: self.stream,
                seq,
            },
            t_sensor_ns,
        };
        let mut frame = SensorFrame::new(origin, joined.values);
        frame.t_sent_ns = t_sensor_ns;
        Some(frame)
    }
}

/// The one writer a topic's messages are taken from; see the module's documentation.
#[derive(Debug, Clone, Copy, Default)]
struct Writer {
    gid: Option<Gid>,
    last_ns: u64,
}

impl Writer {
    /// Whether a message of writer `gid`, arrived at `now_ns`, is taken.
    fn admits(&mut self, gid: Gid, now_ns: u64) -> bool {
        let silent = i128::from(now_ns.saturating_sub(self.last_ns)) > GAP_NS;
        if self.gid.is_none_or(|g| g == gid) || silent {
            self.gid = Some(gid);
            self.last_ns = now_ns;
            true
        } else {
            false
        }
    }
}

/// Subscriptions' readiness as one file descriptor; see the module's documentation.
struct Readiness {
    poll: RefCell<Poll>,
    events: RefCell<Events>,
    fd: FileDescriptor,
}

fn outside(what: &'static str) -> impl FnOnce(std::io::Error) -> TransportError {
    move |source| TransportError::Outside { what, source }
}

impl Readiness {
    fn new() -> Result<Self, TransportError> {
        let poll = Poll::new().map_err(outside("creating the ROS 2 subscriptions' poll"))?;
        let fd = FileDescriptor::non_owning_new(poll.as_raw_fd()).ok_or_else(|| {
            outside("the ROS 2 subscriptions' poll")(std::io::Error::other("no descriptor"))
        })?;
        Ok(Self {
            poll: RefCell::new(poll),
            events: RefCell::new(Events::with_capacity(16)),
            fd,
        })
    }

    fn register<M: 'static + DeserializeOwned>(
        &self,
        subscription: &mut Subscription<M>,
        token: usize,
    ) -> Result<(), TransportError> {
        self.poll
            .borrow()
            .registry()
            .register(subscription, Token(token), Interest::READABLE)
            .map_err(outside("registering a ROS 2 subscription"))
    }

    /// Takes the wake-ups, so the descriptor is quiet until a message comes after them; the
    /// subscriptions are then read to the end.
    fn clear(&self) -> Result<(), TransportError> {
        self.poll
            .borrow_mut()
            .poll(&mut self.events.borrow_mut(), Some(Duration::ZERO))
            .map_err(outside("polling the ROS 2 subscriptions"))
    }
}

impl core::fmt::Debug for Readiness {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Readiness")
            .field("fd", &self.poll.borrow().as_raw_fd())
            .finish()
    }
}

impl FileDescriptorBased for Readiness {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for Readiness {}

fn subscription<M: 'static + DeserializeOwned>(
    node: &mut Node,
    (namespace, name): (&str, &str),
    type_name: (&str, &str),
    qos: &ros2_client::QosProfile,
) -> Result<Subscription<M>, TopicError> {
    let topic = topic(node, namespace, name, type_name, qos)?;
    node.create_subscription::<M>(&topic, Some(qos.clone()))
        .map_err(|e| TopicError::new(namespace, name, format!("{e:?}")))
}

/// Every message `subscription` holds, in order, with its writer; one that does not decode is
/// counted.
fn take_all<M: 'static + DeserializeOwned>(
    subscription: &Subscription<M>,
    undecodable: &Cell<u64>,
    mut each: impl FnMut(M, Gid),
) {
    loop {
        match subscription.take() {
            Ok(Some((message, info))) => each(message, info.publisher_gid()),
            Ok(None) => return,
            Err(_) => undecodable.set(undecodable.get() + 1),
        }
    }
}

/// One part of a frame, as taken.
enum Part {
    Imu(Imu),
    Emg(Emg),
}

impl Part {
    fn stamp(&self) -> Time {
        match self {
            Part::Imu(m) => m.header.stamp,
            Part::Emg(m) => m.header.stamp,
        }
    }
}

/// What the frames' way in counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameCounts {
    /// Frames out.
    pub frames: u64,
    /// Frames that lost a part on the way.
    pub lost: u64,
    /// Parts refused (foreign, not finite, late).
    pub refused: u64,
    /// Messages that did not decode.
    pub undecodable: u64,
    /// Messages of a second writer on a topic.
    pub other_writers: u64,
    /// New streams after a gap, a step back or a restarted sensor.
    pub gaps: u64,
    /// Frames dropped for being held up on the way.
    pub late: u64,
}

/// The frames from ROS 2, as a serve loop's input of `sensor-frame`.
pub struct FrameSource {
    readiness: Readiness,
    imu: [Subscription<Imu>; 2],
    emg: Subscription<Emg>,
    joiner: RefCell<FrameJoiner>,
    restamp: RefCell<Restamp>,
    writers: RefCell<[Writer; 3]>,
    clock: Clock,
    frames: Cell<u64>,
    undecodable: Cell<u64>,
    other_writers: RefCell<Throttle>,
    last_ns: Cell<Option<u64>>,
    /// A drain's parts and frames, kept so a drain does not allocate them anew.
    parts: RefCell<Vec<Part>>,
    joined: RefCell<Vec<Joined>>,
}

impl FrameSource {
    /// Subscribes on `node`; frames go out from stream `first_stream`, their stamps read with
    /// `clock`.
    pub fn new(node: &mut Node, first_stream: u64, clock: Clock) -> Result<Self, TopicError> {
        let qos = sensor_qos();
        let readiness = Readiness::new().map_err(|e| {
            TopicError::new("/reachcast", "{upper_arm,forearm}/imu, emg", e.to_string())
        })?;
        let imu = ("sensor_msgs", "Imu");
        let mut this = Self {
            readiness,
            imu: [
                subscription(node, ("/reachcast/upper_arm", "imu"), imu, &qos)?,
                subscription(node, ("/reachcast/forearm", "imu"), imu, &qos)?,
            ],
            emg: subscription(node, ("/reachcast", "emg"), ("reachcast_msgs", "Emg"), &qos)?,
            joiner: RefCell::new(FrameJoiner::new()),
            restamp: RefCell::new(Restamp::new(first_stream)),
            writers: RefCell::default(),
            clock,
            frames: Cell::new(0),
            undecodable: Cell::new(0),
            other_writers: RefCell::new(Throttle::default()),
            last_ns: Cell::new(None),
            parts: RefCell::default(),
            joined: RefCell::default(),
        };
        let registered = |this: &mut Self| -> Result<(), TransportError> {
            let [upper, fore] = &mut this.imu;
            this.readiness.register(upper, 0)?;
            this.readiness.register(fore, 1)?;
            this.readiness.register(&mut this.emg, 2)
        };
        registered(&mut this).map_err(|e| {
            TopicError::new("/reachcast", "{upper_arm,forearm}/imu, emg", e.to_string())
        })?;
        Ok(this)
    }

    /// What it counted so far.
    pub fn counts(&self) -> FrameCounts {
        let joiner = self.joiner.borrow();
        FrameCounts {
            frames: self.frames.get(),
            lost: joiner.lost,
            refused: joiner.refused,
            undecodable: self.undecodable.get(),
            other_writers: self.other_writers.borrow().occurrences(),
            gaps: self.restamp.borrow().gaps,
            late: self.restamp.borrow().late,
        }
    }
}

impl Source<SensorFrame> for FrameSource {
    fn attachment(&self) -> &dyn Attachment {
        &self.readiness
    }

    fn drain(&self, each: &mut dyn FnMut(&SensorFrame)) -> Result<usize, TransportError> {
        self.readiness.clear()?;
        let now = now_ns();
        let mut parts = self.parts.borrow_mut();
        let mut joined = self.joined.borrow_mut();
        parts.clear();
        joined.clear();
        {
            let mut writers = self.writers.borrow_mut();
            let mut other = self.other_writers.borrow_mut();
            let mut admitted = |topic: usize, gid: Gid| {
                let admits = writers[topic].admits(gid, now);
                if !admits {
                    other.warn(|| {
                        "ros2-bridge: a second writer publishes the armbands' topics on this \
                         domain (another cell?): its messages are refused; give each cell a \
                         ROS_DOMAIN_ID of its own"
                            .into()
                    });
                }
                admits
            };
            for (topic, subscription) in self.imu.iter().enumerate() {
                take_all(subscription, &self.undecodable, |m, gid| {
                    if admitted(topic, gid) {
                        parts.push(Part::Imu(m));
                    }
                });
            }
            take_all(&self.emg, &self.undecodable, |m, gid| {
                if admitted(2, gid) {
                    parts.push(Part::Emg(m));
                }
            });
        }
        // Joined in stamp order across the three topics, so no frame completes before an older
        // one whose last part is among them.
        parts.sort_by_key(|p| p.stamp().as_nanos());
        {
            let mut joiner = self.joiner.borrow_mut();
            for part in parts.iter() {
                let done: Result<Option<Joined>, Refused> = match part {
                    Part::Imu(m) => joiner.imu(m),
                    Part::Emg(m) => joiner.emg(m),
                };
                if let Ok(Some(j)) = done {
                    joined.push(j);
                }
            }
        }
        let arrived = convert::wall_now();
        let mut restamp = self.restamp.borrow_mut();
        let mut count = 0;
        for j in joined.iter() {
            if let Some(frame) = restamp.frame(j, arrived, self.clock.monotonic(j.stamp)) {
                each(&frame);
                count += 1;
            }
        }
        if count > 0 {
            self.frames.set(self.frames.get() + count as u64);
            self.last_ns.set(Some(now));
        }
        Ok(count)
    }

    /// 1 while frames came within the last [`GAP_NS`].
    fn senders(&self) -> usize {
        let recent = self
            .last_ns
            .get()
            .is_some_and(|t| i128::from(now_ns().saturating_sub(t)) <= GAP_NS);
        usize::from(recent)
    }
}

/// The commands from ROS 2, as a serve loop's input of `operator-command`.
pub struct CommandSource {
    readiness: Readiness,
    commands: Subscription<Command>,
    classes: Vec<String>,
    seq: Cell<u64>,
    undecodable: Cell<u64>,
    refused: RefCell<Throttle>,
}

impl CommandSource {
    /// Subscribes on `node`; targets are named by `classes`.
    pub fn new(node: &mut Node, classes: Vec<String>) -> Result<Self, TopicError> {
        let readiness = Readiness::new()
            .map_err(|e| TopicError::new("/reachcast", "command", e.to_string()))?;
        let mut commands = subscription(
            node,
            ("/reachcast", "command"),
            ("reachcast_msgs", "Command"),
            &command_qos(),
        )?;
        readiness
            .register(&mut commands, 0)
            .map_err(|e| TopicError::new("/reachcast", "command", e.to_string()))?;
        Ok(Self {
            readiness,
            commands,
            classes,
            seq: Cell::new(0),
            undecodable: Cell::new(0),
            refused: RefCell::new(Throttle::default()),
        })
    }

    /// Commands refused so far (they did not decode or did not pass [`convert::command`]).
    pub fn refused(&self) -> u64 {
        self.refused.borrow().occurrences() + self.undecodable.get()
    }
}

impl Source<OperatorCommand> for CommandSource {
    fn attachment(&self) -> &dyn Attachment {
        &self.readiness
    }

    fn drain(&self, each: &mut dyn FnMut(&OperatorCommand)) -> Result<usize, TransportError> {
        self.readiness.clear()?;
        let mut count = 0;
        take_all(&self.commands, &self.undecodable, |m, _| {
            let now = now_ns();
            match convert::command(&m, &self.classes, convert::wall_now()) {
                Ok(action) => {
                    let seq = self.seq.get();
                    self.seq.set(seq + 1);
                    eprintln!("ros2-bridge: command {seq}: {} {}", m.kind, m.target);
                    let mut asked = OperatorCommand::new(seq, now, action);
                    // What the serve loop's probe reads as its send: its arrival.
                    asked.t_sent_ns = now;
                    each(&asked);
                    count += 1;
                }
                Err(why) => self
                    .refused
                    .borrow_mut()
                    .warn(|| format!("ros2-bridge: a command refused: {why}")),
            }
        });
        Ok(count)
    }

    fn senders(&self) -> usize {
        0
    }
}

/// Hands what comes from ROS 2 to the local pipeline: `frames`, stamped with their arrival, and
/// `commands`, each if the bridge brings that topic in.
pub struct InHandler<F, C> {
    frames: Option<F>,
    commands: Option<C>,
}

impl<F: Publish<SensorFrame>, C: Publish<OperatorCommand>> InHandler<F, C> {
    /// Publishes frames on `frames` and commands on `commands`.
    pub fn new(frames: Option<F>, commands: Option<C>) -> Self {
        Self { frames, commands }
    }

    /// Where the frames went.
    pub fn frames(&self) -> Option<&F> {
        self.frames.as_ref()
    }

    /// Where the commands went.
    pub fn commands(&self) -> Option<&C> {
        self.commands.as_ref()
    }
}

impl<F, C> Ports for InHandler<F, C> {
    const PUBLISHES: &'static [&'static str] = &[SensorFrame::NAME, OperatorCommand::NAME];
    const SUBSCRIBES: &'static [&'static str] = &[];
}

impl<F, C> Handler for InHandler<F, C> {}

impl<F: Publish<SensorFrame>, C> Receive<SensorFrame> for InHandler<F, C> {
    fn receive(&mut self, frame: &SensorFrame, now_ns: u64) -> Result<Flow, TransportError> {
        if let Some(out) = &mut self.frames {
            out.publish(SensorFrame {
                t_sensor_ns: now_ns,
                ..*frame
            })?;
        }
        Ok(Flow::Continue)
    }
}

impl<F, C: Publish<OperatorCommand>> Receive<OperatorCommand> for InHandler<F, C> {
    fn receive(&mut self, c: &OperatorCommand, _now_ns: u64) -> Result<Flow, TransportError> {
        if let Some(out) = &mut self.commands {
            out.publish(*c)?;
        }
        Ok(Flow::Continue)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(ms: i64) -> Time {
        let ns = 1_700_000_000_000_000_000i128 + i128::from(ms) * 1_000_000;
        Time {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Frame `seq` of sender stream `stream`, stamped `ms`.
    fn joined(stream: u64, seq: u64, ms: i64) -> Joined {
        Joined {
            stamp: at(ms),
            stream,
            seq,
            values: [ms as f64; reachcast_motion::CHANNELS],
        }
    }

    /// What `sut` makes of frames (sender stream, seq, stamp ms, arrival ms): (stream, seq, value).
    fn restamped(sut: &mut Restamp, frames: &[(u64, u64, i64, i64)]) -> Vec<(u64, u64, f64)> {
        frames
            .iter()
            .filter_map(|&(stream, seq, ms, arrived)| {
                sut.frame(&joined(stream, seq, ms), at(arrived), 0)
            })
            .map(|f| (f.stream, f.seq, f.values[0]))
            .collect()
    }

    #[test]
    fn frames_keep_their_senders_numbering_and_a_gap_step_back_or_new_sensor_starts_a_stream() {
        let mut sut = Restamp::new(40);
        let out = restamped(
            &mut sut,
            &[
                (7, 100, 0, 1),
                (7, 101, 10, 11),
                // Frames 102 and 103 lost on the way: a hole, as on one host.
                (7, 104, 40, 41),
                (7, 114, 140, 141),
                // 101 ms after the last: a gap.
                (7, 115, 241, 242),
                // The stamp goes back: the sender's clock was set back.
                (7, 116, 31, 500),
                // Another run of the sensor.
                (8, 0, 41, 510),
            ],
        );
        assert_eq!(
            out,
            [
                (40, 0, 0.0),
                (40, 1, 10.0),
                (40, 4, 40.0),
                (40, 14, 140.0),
                (41, 0, 241.0),
                (42, 0, 31.0),
                (43, 0, 41.0),
            ]
        );
        assert_eq!((sut.gaps, sut.late), (3, 0));
    }

    #[test]
    fn a_frame_held_up_on_the_way_is_dropped_and_the_fresh_ones_after_it_start_over() {
        let mut sut = Restamp::new(1);
        let out = restamped(
            &mut sut,
            &[
                (7, 0, 0, 2),
                (7, 1, 10, 12),
                // A stalled sender lets three frames go at once, 300 ms late.
                (7, 2, 20, 320),
                (7, 3, 30, 321),
                (7, 4, 40, 322),
                // 101 ms late and 100 ms late: the first is dropped, the second taken.
                (7, 5, 50, 153),
                (7, 6, 60, 162),
            ],
        );
        assert_eq!(out, [(1, 0, 0.0), (1, 1, 10.0), (1, 6, 60.0)]);
        assert_eq!(sut.late, 4);
    }

    #[test]
    fn frames_go_out_stamped_with_their_arrival_and_commands_as_they_came() {
        let mut sut = InHandler::new(Some(Vec::new()), Some(Vec::new()));
        let frame = Restamp::new(3)
            .frame(&joined(5, 0, 0), at(1), 1_000)
            .unwrap();
        assert_eq!((frame.t_sensor_ns, frame.t_sent_ns), (1_000, 1_000));
        sut.receive(&frame, 7_000).unwrap();
        let asked = OperatorCommand::new(0, 6_500, reachcast_motion::fsm::Action::GoHome);
        sut.receive(&asked, 7_000).unwrap();
        let out = &sut.frames().unwrap()[0];
        assert_eq!((out.stream, out.seq, out.t_sensor_ns), (3, 0, 7_000));
        assert_eq!(out.values, frame.values);
        assert_eq!(sut.commands().unwrap(), &[asked]);
    }
}
