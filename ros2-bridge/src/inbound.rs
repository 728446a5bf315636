//! The bridge's in direction: from ROS 2 into the local pipeline, so that the sensor runs on one
//! host and the stages on another.
//!
//! | ROS 2 topic | type | QoS | into |
//! |---|---|---|---|
//! | `/reachcast/upper_arm/imu`, `/reachcast/forearm/imu`, `/reachcast/emg` | as out | best effort, keep last 10 | `sensor-frame` |
//! | `/reachcast/command` | `reachcast_msgs/msg/Command` | reliable, keep last 10 | `operator-command` |
//!
//! A frame's three messages are joined by their stamp ([`crate::join`]) into a [`SensorFrame`] of
//! a stream of this host's ([`Restamp`]), numbered from 0. As it enters the serve loop it carries
//! its sender's stamp in this host's monotonic time, so the bridge's probe measures the way from
//! the other host (`sensor-frame.age`: sampled there → here) — a figure only hosts whose clocks
//! agree can read (two namespaces of one machine, or hosts under PTP). It goes out stamped with
//! its arrival instead ([`InHandler`]): the stages' ages and the robot driver's deadline then
//! count from a time of this host's clock, whatever the other host's clock says.
//!
//! A gap of more than [`GAP_NS`] between the stamps of consecutive frames — frames lost on the
//! way, a link that was down, a sensor that restarted — or a stamp that goes back starts a new
//! stream: the stages drop what
//! they had accumulated and start over, so no decision mixes evidence from before the gap with
//! evidence after it.
//!
//! A command is checked ([`convert::command`]: a class of the model, stamped within a second of this
//! host's clock) and goes to the FSM as an [`OperatorCommand`], which the FSM checks as its own.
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
use ros2_client::{Node, Subscription};
use serde::de::DeserializeOwned;

use crate::convert::{self, Clock};
use crate::join::{FrameJoiner, Joined};
use crate::messages::{Command, Emg, Imu, Time};
use crate::out::{TopicError, command_qos, sensor_qos, topic};

/// The longest gap between the stamps of two consecutive frames within one stream: ten frames.
pub const GAP_NS: i128 = 100_000_000;

/// Numbers joined frames into streams of this host; see the module's documentation.
#[derive(Debug, Clone)]
pub struct Restamp {
    stream: u64,
    seq: u64,
    last: Option<Time>,
    /// Streams started after a gap or a step back.
    pub gaps: u64,
}

impl Restamp {
    /// Frames from stream `first`; each gap starts the next number.
    pub fn new(first: u64) -> Self {
        Self {
            stream: first,
            seq: 0,
            last: None,
            gaps: 0,
        }
    }

    /// The frame of `joined`, stamped `t_sensor_ns`.
    pub fn frame(&mut self, joined: &Joined, t_sensor_ns: u64) -> SensorFrame {
        // Joined frames come in stamp order, unless their sender started over (crate::join).
        let step = self
            .last
            .map(|last| joined.stamp.as_nanos() - last.as_nanos());
        if step.is_some_and(|step| step > GAP_NS || step <= 0) {
            self.stream = self.stream.wrapping_add(1);
            self.seq = 0;
            self.gaps += 1;
        }
        self.last = Some(joined.stamp);
        let origin = FrameOrigin {
            stamp: Stamp {
                stream: self.stream,
                seq: self.seq,
            },
            t_sensor_ns,
        };
        self.seq += 1;
        let mut frame = SensorFrame::new(origin, joined.values);
        frame.t_sent_ns = t_sensor_ns;
        frame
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

/// Every message `subscription` holds, in order; one that does not decode is counted.
fn take_all<M: 'static + DeserializeOwned>(
    subscription: &Subscription<M>,
    undecodable: &Cell<u64>,
    mut each: impl FnMut(M),
) {
    loop {
        match subscription.take() {
            Ok(Some((message, _))) => each(message),
            Ok(None) => return,
            Err(_) => undecodable.set(undecodable.get() + 1),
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
    /// New streams after a gap or a step back.
    pub gaps: u64,
}

/// The frames from ROS 2, as a serve loop's input of `sensor-frame`.
pub struct FrameSource {
    readiness: Readiness,
    imu: [Subscription<Imu>; 2],
    emg: Subscription<Emg>,
    joiner: RefCell<FrameJoiner>,
    restamp: RefCell<Restamp>,
    clock: Clock,
    frames: Cell<u64>,
    undecodable: Cell<u64>,
    last_ns: Cell<Option<u64>>,
}

impl FrameSource {
    /// Subscribes on `node`; frames go out from stream `first_stream`, their stamps read with
    /// `clock`.
    pub fn new(node: &mut Node, first_stream: u64, clock: Clock) -> Result<Self, TopicError> {
        let qos = sensor_qos();
        let readiness = Readiness::new().map_err(|e| TopicError::new("", "poll", e.to_string()))?;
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
            clock,
            frames: Cell::new(0),
            undecodable: Cell::new(0),
            last_ns: Cell::new(None),
        };
        let registered = |this: &mut Self| -> Result<(), TransportError> {
            let [upper, fore] = &mut this.imu;
            this.readiness.register(upper, 0)?;
            this.readiness.register(fore, 1)?;
            this.readiness.register(&mut this.emg, 2)
        };
        registered(&mut this).map_err(|e| TopicError::new("/reachcast", "imu", e.to_string()))?;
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
            gaps: self.restamp.borrow().gaps,
        }
    }
}

impl Source<SensorFrame> for FrameSource {
    fn attachment(&self) -> &dyn Attachment {
        &self.readiness
    }

    fn drain(&self, each: &mut dyn FnMut(&SensorFrame)) -> Result<usize, TransportError> {
        self.readiness.clear()?;
        let mut joined = Vec::new();
        {
            let mut joiner = self.joiner.borrow_mut();
            // Each armband's topic is told apart by its messages' frame ids, not by the topic.
            for subscription in &self.imu {
                take_all(subscription, &self.undecodable, |m| {
                    if let Ok(Some(j)) = joiner.imu(&m) {
                        joined.push(j);
                    }
                });
            }
            take_all(&self.emg, &self.undecodable, |m| {
                if let Ok(Some(j)) = joiner.emg(&m) {
                    joined.push(j);
                }
            });
        }
        // Parts of one topic are taken before the next's, so frames complete out of stamp order
        // only across topics: put them back in it.
        joined.sort_by_key(|j| j.stamp.as_nanos());
        let mut restamp = self.restamp.borrow_mut();
        for j in &joined {
            each(&restamp.frame(j, self.clock.monotonic(j.stamp)));
        }
        if !joined.is_empty() {
            self.frames.set(self.frames.get() + joined.len() as u64);
            self.last_ns.set(Some(now_ns()));
        }
        Ok(joined.len())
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
    clock: Clock,
    seq: Cell<u64>,
    undecodable: Cell<u64>,
    refused: RefCell<Throttle>,
}

impl CommandSource {
    /// Subscribes on `node`; targets are named by `classes`, stamps compared with `clock`.
    pub fn new(node: &mut Node, classes: Vec<String>, clock: Clock) -> Result<Self, TopicError> {
        let readiness = Readiness::new().map_err(|e| TopicError::new("", "poll", e.to_string()))?;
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
            clock,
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
        take_all(&self.commands, &self.undecodable, |m| {
            let now = now_ns();
            match convert::command(&m, &self.classes, self.clock.stamp(now)) {
                Ok(action) => {
                    let seq = self.seq.get();
                    self.seq.set(seq + 1);
                    eprintln!("ros2-bridge: command {seq}: {} {}", m.kind, m.target);
                    each(&OperatorCommand::new(seq, now, action));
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

    fn joined(ms: i64) -> Joined {
        let ns = 1_700_000_000_000_000_000i128 + i128::from(ms) * 1_000_000;
        Joined {
            stamp: Time {
                sec: (ns / 1_000_000_000) as i32,
                nanosec: (ns % 1_000_000_000) as u32,
            },
            values: [ms as f64; reachcast_motion::CHANNELS],
        }
    }

    #[test]
    fn frames_are_numbered_on_arrival_and_a_gap_starts_the_next_stream() {
        let mut sut = Restamp::new(40);
        let out: Vec<_> = [0, 10, 20, 120, 221, 231, 31]
            .into_iter()
            .enumerate()
            .map(|(i, ms)| sut.frame(&joined(ms), 5_000 + i as u64))
            .map(|f| (f.stream, f.seq, f.t_sensor_ns, f.values[0]))
            .collect();
        assert_eq!(
            out,
            [
                (40, 0, 5_000, 0.0),
                (40, 1, 5_001, 10.0),
                (40, 2, 5_002, 20.0),
                (40, 3, 5_003, 120.0),
                (41, 0, 5_004, 221.0),
                (41, 1, 5_005, 231.0),
                (42, 0, 5_006, 31.0),
            ],
            "100 ms between stamps is one stream, 101 ms is a gap, and so is a step back"
        );
        assert_eq!(sut.gaps, 2);
    }

    #[test]
    fn frames_go_out_stamped_with_their_arrival_and_commands_as_they_came() {
        let mut sut = InHandler::new(Some(Vec::new()), Some(Vec::new()));
        let frame = Restamp::new(3).frame(&joined(0), 1_000);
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
