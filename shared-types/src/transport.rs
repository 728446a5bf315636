//! The services of the pipeline and the one way every process opens them.
//!
//! Each message type has a publish-subscribe service and an event service of the same name: a
//! sender publishes then notifies, a receiver's listener wakes a WaitSet. Every setting is fixed
//! here, so all processes open every service identically (a mismatch would fail at open time):
//! one publisher per service (a second sender is refused), history 0 (a process that joins late or
//! restarts never receives an old command), and a subscriber buffer large enough for a replay that
//! runs as fast as the chain allows.
//!
//! Every node is created in an [`Isolation`] (a shared-memory prefix and a root path), so a launch,
//! a test or a benchmark never meets another's services.

use core::fmt::Debug;

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::{Listener, ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::service_name::ServiceNameError;
use iceoryx2::waitset::{WaitSetAttachmentError, WaitSetCreateError, WaitSetRunError};

use crate::isolation::{Isolation, IsolationError};
use crate::messages::{
    Cue, FsmStatus, OperatorCommand, Prediction, RobotCommand, RobotStatus, SensorFrame,
};

/// Publishers per service.
pub const MAX_PUBLISHERS: usize = 1;
/// Subscribers per service.
pub const MAX_SUBSCRIBERS: usize = 8;
/// Samples a subscriber holds before the oldest is overwritten: in a lock-step replay the chain
/// runs at ~3 kHz, and an observer descheduled for up to ~0.3 s must not lose what it watches.
pub const SUBSCRIBER_BUFFER: usize = 1024;
/// Nodes per service.
pub const MAX_NODES: usize = 32;
/// The largest event id of an event service: the pipeline notifies with the default id 0 only.
/// A listener's every wake-up resets a counter per possible id, one atomic swap each — 256 with
/// iceoryx2's default of 255, about 2 µs per wake-up on this machine, more than a hop's system
/// calls; with one id it is one swap.
pub const MAX_EVENT_ID: usize = 0;
/// Listeners and notifiers per event service.
pub const MAX_EVENT_PORTS: usize = 16;

/// Which service a message type travels on.
pub trait Topic: Debug + Copy + ZeroCopySend + bytemuck::Pod + 'static {
    /// The topic's name in launch files (`sensor-frame`, …).
    const NAME: &'static str;
    /// The iceoryx2 service name: `reachcast/` and the topic's name.
    const SERVICE: &'static str;
    /// Stamps the time the message goes out: the sender does it, so a handler never reads a clock
    /// to fill a message in.
    fn stamp_sent(&mut self, t_sent_ns: u64);
    /// The times the message carries, for a receiver's [`Probe`](crate::probe::Probe).
    fn stamps(&self) -> Stamps;
}

/// The CLOCK_MONOTONIC times a message carries: when its frame was sampled, when its sender began
/// the step that made it, and when it went out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamps {
    /// Its frame's `t_sensor_ns`, for a message about a frame.
    pub t_sensor_ns: Option<u64>,
    /// When its sender's step began: the sensor sampled the frame (`t_sensor_ns`), a stage
    /// received its input (`t_received_ns`); none for a message without a step.
    pub t_step_ns: Option<u64>,
    /// When it went out.
    pub t_sent_ns: u64,
}

/// Ties a message type to its topic, naming the fields its [`Stamps`] come from.
macro_rules! topic {
    ($message:ty, $name:literal, sensor: $sensor:expr, step: $step:expr) => {
        impl Topic for $message {
            const NAME: &'static str = $name;
            const SERVICE: &'static str = concat!("reachcast/", $name);
            fn stamp_sent(&mut self, t_sent_ns: u64) {
                self.t_sent_ns = t_sent_ns;
            }
            fn stamps(&self) -> Stamps {
                let (sensor, step): (fn(&Self) -> Option<u64>, fn(&Self) -> Option<u64>) =
                    ($sensor, $step);
                Stamps {
                    t_sensor_ns: sensor(self),
                    t_step_ns: step(self),
                    t_sent_ns: self.t_sent_ns,
                }
            }
        }
    };
}

topic!(SensorFrame, "sensor-frame", sensor: |m| Some(m.t_sensor_ns), step: |m| Some(m.t_sensor_ns));
topic!(Prediction, "prediction", sensor: |m| Some(m.t_sensor_ns), step: |m| Some(m.t_received_ns));
topic!(FsmStatus, "fsm-status", sensor: |m| Some(m.t_sensor_ns), step: |m| Some(m.t_received_ns));
topic!(RobotCommand, "robot-command", sensor: |m| Some(m.t_sensor_ns), step: |_| None);
topic!(RobotStatus, "robot-status", sensor: |_| None, step: |_| None);
topic!(Cue, "cue", sensor: |_| None, step: |_| None);
topic!(OperatorCommand, "operator-command", sensor: |_| None, step: |m| Some(m.t_received_ns));

/// Every topic's name, in pipeline order, then the recorder's cues.
pub const TOPICS: [&str; 7] = [
    SensorFrame::NAME,
    Prediction::NAME,
    FsmStatus::NAME,
    RobotCommand::NAME,
    RobotStatus::NAME,
    Cue::NAME,
    OperatorCommand::NAME,
];

/// Why a transport operation failed: what was being done, on which service, with iceoryx2's own
/// error kept as the source.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The isolation is not valid.
    #[error(transparent)]
    Isolation(#[from] IsolationError),
    /// The node name is not valid.
    #[error("node name {name:?}: {source}")]
    NodeName {
        /// The name.
        name: String,
        /// What iceoryx2 said.
        #[source]
        source: SemanticStringError,
    },
    /// The node could not be created.
    #[error("creating node {name}: {source}")]
    Node {
        /// The node's name.
        name: String,
        /// What iceoryx2 said.
        #[source]
        source: NodeCreationFailure,
    },
    /// A service name is not valid.
    #[error("service name {service}: {source}")]
    ServiceName {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: ServiceNameError,
    },
    /// The publish-subscribe service could not be opened or created.
    #[error("opening service {service}: {source}")]
    Service {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// The event service could not be opened or created.
    #[error("opening event service {service}: {source}")]
    EventService {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: EventOpenOrCreateError,
    },
    /// No publisher: typically another process publishes the service already.
    #[error("publishing on {service}: {source}{}", publisher_hint(source))]
    Publisher {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: PublisherCreateError,
    },
    /// No notifier.
    #[error("notifying on {service}: {source}")]
    Notifier {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: NotifierCreateError,
    },
    /// No subscriber.
    #[error("subscribing to {service}: {source}")]
    Subscriber {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: SubscriberCreateError,
    },
    /// No listener.
    #[error("listening on {service}: {source}")]
    Listener {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: ListenerCreateError,
    },
    /// No sample to write into.
    #[error("loaning a sample on {service}: {source}")]
    Loan {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: LoanError,
    },
    /// A sample could not be sent.
    #[error("sending on {service}: {source}")]
    Send {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: SendError,
    },
    /// The receivers could not be woken.
    #[error("waking the receivers of {service}: {source}")]
    Notify {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: NotifierNotifyError,
    },
    /// A sample could not be received.
    #[error("receiving on {service}: {source}")]
    Receive {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: ReceiveError,
    },
    /// The wake-ups could not be consumed.
    #[error("consuming the wake-ups of {service}: {source}")]
    Wake {
        /// The service.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: ListenerWaitError,
    },
    /// A WaitSet could not be created.
    #[error("creating a waitset: {0}")]
    WaitSet(#[source] WaitSetCreateError),
    /// Something could not be attached to the WaitSet.
    #[error("attaching {what} to the waitset: {source}")]
    Attach {
        /// What.
        what: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: WaitSetAttachmentError,
    },
    /// Waiting failed.
    #[error("waiting on the waitset: {0}")]
    Wait(#[source] WaitSetRunError),
    /// The interval timer failed.
    #[error("interval timer: {0}")]
    Timer(#[source] nix::Error),
    /// The latency probe could not write its log.
    #[error(transparent)]
    Probe(#[from] crate::probe::ProbeError),
    /// A Unix socket of the [`uds`](crate::uds) transport failed.
    #[error("{what} {}: {source}", path.display())]
    Socket {
        /// What was being done.
        what: &'static str,
        /// The socket or folder.
        path: std::path::PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// Another live process publishes this topic over Unix sockets.
    #[error(
        "publishing on {service} over Unix sockets: process {pid} publishes it already (each topic has one publisher)"
    )]
    SocketPublisher {
        /// The service.
        service: &'static str,
        /// The other publisher.
        pid: i32,
    },
    /// An input from outside the pipeline's transports (the ROS 2 bridge's DDS) failed.
    #[error("{what}: {source}")]
    Outside {
        /// What was being done.
        what: &'static str,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A serve loop was given a zero interval or deadline.
    #[error("a serve loop's {0} must be longer than zero")]
    ZeroPeriod(&'static str),
}

fn publisher_hint(source: &PublisherCreateError) -> &'static str {
    if *source == PublisherCreateError::ExceedsMaxSupportedPublishers {
        " (another process publishes it already; each service has one publisher)"
    } else {
        ""
    }
}

/// A node of the pipeline named `name`, in `isolation`, whose root folder is made private first:
/// created with mode 0700, or refused when another user's or wider.
pub fn node<S: Service>(name: &str, isolation: &Isolation) -> Result<Node<S>, TransportError> {
    let config = isolation.config()?;
    isolation.private_root()?;
    let node_name = NodeName::new(name).map_err(|source| TransportError::NodeName {
        name: name.into(),
        source,
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .create::<S>()
        .map_err(|source| TransportError::Node {
            name: name.into(),
            source,
        })
}

/// The publishing end of a topic.
pub struct Sender<S: Service, T: Topic> {
    service: PortFactoryPubSub<S, T>,
    publisher: Publisher<S, T, ()>,
    notifier: Notifier<S>,
}

/// The receiving end of a topic.
pub struct Receiver<S: Service, T: Topic> {
    service: PortFactoryPubSub<S, T>,
    subscriber: Subscriber<S, T, ()>,
    listener: Listener<S>,
}

/// Opens (or creates) a topic's two services with the pipeline's settings.
fn open<S: Service, T: Topic>(
    node: &Node<S>,
) -> Result<(PortFactoryPubSub<S, T>, PortFactoryEvent<S>), TransportError> {
    let service = T::SERVICE;
    let name = ServiceName::new(service)
        .map_err(|source| TransportError::ServiceName { service, source })?;
    let data = node
        .service_builder(&name)
        .publish_subscribe::<T>()
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .history_size(0)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|source| TransportError::Service { service, source })?;
    let event = node
        .service_builder(&name)
        .event()
        .event_id_max_value(MAX_EVENT_ID)
        .max_nodes(MAX_NODES)
        .max_listeners(MAX_EVENT_PORTS)
        .max_notifiers(MAX_EVENT_PORTS)
        .open_or_create()
        .map_err(|source| TransportError::EventService { service, source })?;
    Ok((data, event))
}

type PortFactoryPubSub<S, T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>;
type PortFactoryEvent<S> = iceoryx2::service::port_factory::event::PortFactory<S>;

/// The sender of topic `T`; fails if the topic already has its publisher.
pub fn sender<S: Service, T: Topic>(node: &Node<S>) -> Result<Sender<S, T>, TransportError> {
    let (data, event) = open::<S, T>(node)?;
    let service = T::SERVICE;
    Ok(Sender {
        publisher: data
            .publisher_builder()
            .create()
            .map_err(|source| TransportError::Publisher { service, source })?,
        notifier: event
            .notifier_builder()
            .create()
            .map_err(|source| TransportError::Notifier { service, source })?,
        service: data,
    })
}

/// A receiver of topic `T`.
pub fn receiver<S: Service, T: Topic>(node: &Node<S>) -> Result<Receiver<S, T>, TransportError> {
    let (data, event) = open::<S, T>(node)?;
    let service = T::SERVICE;
    Ok(Receiver {
        subscriber: data
            .subscriber_builder()
            .create()
            .map_err(|source| TransportError::Subscriber { service, source })?,
        listener: event
            .listener_builder()
            .create()
            .map_err(|source| TransportError::Listener { service, source })?,
        service: data,
    })
}

/// A subscriber without a listener: an observer that reads a topic on its own schedule (the
/// monitor, a few times a second). It wakes nobody and no sender notifies it, so attaching one adds
/// no system call or wake-up to the chain; it holds up to [`SUBSCRIBER_BUFFER`] messages between
/// reads, and the oldest are overwritten beyond that.
pub struct Watcher<S: Service, T: Topic> {
    service: PortFactoryPubSub<S, T>,
    subscriber: Subscriber<S, T, ()>,
}

/// A [`Watcher`] of topic `T`.
pub fn watcher<S: Service, T: Topic>(node: &Node<S>) -> Result<Watcher<S, T>, TransportError> {
    let (data, _event) = open::<S, T>(node)?;
    let service = T::SERVICE;
    Ok(Watcher {
        subscriber: data
            .subscriber_builder()
            .create()
            .map_err(|source| TransportError::Subscriber { service, source })?,
        service: data,
    })
}

impl<S: Service, T: Topic> Watcher<S, T> {
    /// Hands every message received since the last read, oldest first, to `each`; returns how
    /// many there were.
    pub fn read(&self, each: impl FnMut(&T)) -> Result<usize, TransportError> {
        receive_all(&self.subscriber, each)
    }

    /// Senders currently publishing the topic (0 or 1).
    pub fn senders(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }
}

/// Who receives topic `T`: its subscribers, and its listeners (the receivers a send wakes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Audience {
    /// Subscribers of its data.
    pub subscribers: usize,
    /// Listeners of its events.
    pub listeners: usize,
}

/// Who receives topic `T` now.
pub fn audience<S: Service, T: Topic>(node: &Node<S>) -> Result<Audience, TransportError> {
    let (data, event) = open::<S, T>(node)?;
    Ok(Audience {
        subscribers: data.dynamic_config().number_of_subscribers(),
        listeners: event.dynamic_config().number_of_listeners(),
    })
}

impl<S: Service, T: Topic> Sender<S, T> {
    /// Receivers currently subscribed to the topic.
    pub fn receivers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Stamps the message's `t_sent_ns`, publishes it and wakes the receivers.
    pub fn send(&self, mut message: T) -> Result<(), TransportError> {
        let service = T::SERVICE;
        message.stamp_sent(now_ns());
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|source| TransportError::Loan { service, source })?;
        sample
            .write_payload(message)
            .send()
            .map_err(|source| TransportError::Send { service, source })?;
        self.notifier
            .notify()
            .map_err(|source| TransportError::Notify { service, source })?;
        Ok(())
    }
}

impl<S: Service, T: Topic> Receiver<S, T> {
    /// Senders currently publishing the topic (0 or 1).
    pub fn senders(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// The listener to attach to a WaitSet.
    pub fn listener(&self) -> &Listener<S> {
        &self.listener
    }

    /// Whether a message waits, told from shared memory alone.
    pub fn has_messages(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(false)
    }

    /// Consumes the pending wake-ups (a WaitSet callback must, or the WaitSet spins) and hands every
    /// received message, oldest first, to `each`; returns how many there were.
    pub fn drain(&self, each: impl FnMut(&T)) -> Result<usize, TransportError> {
        let service = T::SERVICE;
        self.listener
            .try_wait(|_| {})
            .map_err(|source| TransportError::Wake { service, source })?;
        receive_all(&self.subscriber, each)
    }
}

/// Hands every message `subscriber` holds, oldest first, to `each`; returns how many there were.
fn receive_all<S: Service, T: Topic>(
    subscriber: &Subscriber<S, T, ()>,
    mut each: impl FnMut(&T),
) -> Result<usize, TransportError> {
    let service = T::SERVICE;
    let mut count = 0;
    while let Some(sample) = subscriber
        .receive()
        .map_err(|source| TransportError::Receive { service, source })?
    {
        each(&sample);
        count += 1;
    }
    Ok(count)
}

/// How [`wait_until`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Waited {
    /// The condition held.
    Ready,
    /// SIGINT or SIGTERM came first.
    Signal,
    /// The time ran out.
    TimedOut,
}

/// Checks `ready` every 10 ms until it holds, SIGINT or SIGTERM comes or `timeout` passes: how a
/// process waits for its peers to come up (history is 0, so a message sent before its receiver
/// exists is lost).
pub fn wait_until(timeout: core::time::Duration, ready: impl Fn() -> bool) -> Waited {
    use iceoryx2_bb_posix::signal::SignalHandler;
    let start = std::time::Instant::now();
    while !ready() {
        if start.elapsed() > timeout {
            return Waited::TimedOut;
        }
        std::thread::sleep(core::time::Duration::from_millis(10));
        if SignalHandler::termination_requested() {
            return Waited::Signal;
        }
    }
    Waited::Ready
}

/// The ports of a transport, so a process opens its inputs and outputs the same way on either:
/// iceoryx2 (a [`Node`]) or Unix sockets ([`crate::uds::Uds`]).
pub trait Wire {
    /// A receiver of topic `T`.
    type Receiver<T: Topic>: crate::serve::Source<T>;
    /// A sender of topic `T`.
    type Sender<T: Topic>: crate::serve::Outlet<T>;
    /// Opens a receiver of `T`.
    fn receiver<T: Topic>(&self) -> Result<Self::Receiver<T>, TransportError>;
    /// Opens the sender of `T`; fails if the topic already has its publisher.
    fn sender<T: Topic>(&self) -> Result<Self::Sender<T>, TransportError>;
}

impl<S: Service> Wire for Node<S>
where
    Listener<S>: SynchronousMultiplexing,
{
    type Receiver<T: Topic> = Receiver<S, T>;
    type Sender<T: Topic> = Sender<S, T>;

    fn receiver<T: Topic>(&self) -> Result<Receiver<S, T>, TransportError> {
        receiver(self)
    }

    fn sender<T: Topic>(&self) -> Result<Sender<S, T>, TransportError> {
        sender(self)
    }
}

/// CLOCK_MONOTONIC now, in nanoseconds: the same clock in every process of the machine.
pub fn now_ns() -> u64 {
    use iceoryx2_bb_posix::clock::{ClockType, Time};
    Time::now_with_clock(ClockType::Monotonic)
        .map(|t| t.as_duration().as_nanos() as u64)
        .unwrap_or(0)
}
