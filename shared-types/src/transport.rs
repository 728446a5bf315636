//! The services of the pipeline and the one way every process opens them.
//!
//! Each message type has a publish-subscribe service and an event service of the same name: a
//! sender publishes then notifies, a receiver's listener wakes a WaitSet. Every setting is fixed
//! here, so all processes open every service identically (a mismatch would fail at open time):
//! one publisher per service (a second sender is refused), history 0 (a process that joins late or
//! restarts never receives an old command), and a subscriber buffer large enough for a replay that
//! runs as fast as the chain allows.
//!
//! [`Isolation`]: the shared-memory prefix and the root path, passed to child processes through
//! `REACHCAST_IOX_PREFIX` and `REACHCAST_IOX_ROOT`, so a launch, a test or a benchmark never meets
//! another's services.

use core::fmt;
use core::fmt::Debug;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::messages::{FsmStatus, Prediction, RobotCommand, RobotStatus, SensorFrame};

/// Service of the frames.
pub const SENSOR_FRAME: &str = "reachcast/sensor-frame";
/// Service of the predictions.
pub const PREDICTION: &str = "reachcast/prediction";
/// Service of the FSM statuses.
pub const FSM_STATUS: &str = "reachcast/fsm-status";
/// Service of the robot commands.
pub const ROBOT_COMMAND: &str = "reachcast/robot-command";
/// Service of the robot statuses.
pub const ROBOT_STATUS: &str = "reachcast/robot-status";

/// Publishers per service.
pub const MAX_PUBLISHERS: usize = 1;
/// Subscribers per service.
pub const MAX_SUBSCRIBERS: usize = 8;
/// Samples a subscriber holds before the oldest is overwritten.
pub const SUBSCRIBER_BUFFER: usize = 256;
/// Nodes per service.
pub const MAX_NODES: usize = 32;
/// Listeners and notifiers per event service.
pub const MAX_EVENT_PORTS: usize = 16;

/// Environment variable naming the shared-memory prefix.
pub const PREFIX_VAR: &str = "REACHCAST_IOX_PREFIX";
/// Environment variable naming the root path of iceoryx2's files.
pub const ROOT_VAR: &str = "REACHCAST_IOX_ROOT";

/// Which service a message type travels on.
pub trait Topic: Debug + Copy + ZeroCopySend + 'static {
    /// The service name.
    const SERVICE: &'static str;
}

impl Topic for SensorFrame {
    const SERVICE: &'static str = SENSOR_FRAME;
}
impl Topic for Prediction {
    const SERVICE: &'static str = PREDICTION;
}
impl Topic for FsmStatus {
    const SERVICE: &'static str = FSM_STATUS;
}
impl Topic for RobotCommand {
    const SERVICE: &'static str = ROBOT_COMMAND;
}
impl Topic for RobotStatus {
    const SERVICE: &'static str = ROBOT_STATUS;
}

/// A transport failure, with what was being done.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TransportError {
    /// What was being done.
    pub doing: String,
    /// What iceoryx2 said.
    pub detail: String,
}

impl fmt::Display for TransportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.doing, self.detail)
    }
}

impl core::error::Error for TransportError {}

fn failed(doing: impl Into<String>) -> impl FnOnce(&dyn Debug) -> TransportError {
    let doing = doing.into();
    move |e| TransportError {
        doing,
        detail: format!("{e:?}"),
    }
}

/// Where a launch's iceoryx2 files live: the shared-memory prefix and the root path. Two launches
/// (or tests) with different isolations never see each other's services.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Isolation {
    /// Prefix of the shared-memory segments in `/dev/shm`.
    pub prefix: String,
    /// Folder of iceoryx2's node, service and event files.
    pub root: String,
}

impl Isolation {
    /// From `REACHCAST_IOX_PREFIX` and `REACHCAST_IOX_ROOT`, defaulting to `reachcast_` and
    /// `/tmp/reachcast/iceoryx2/`.
    pub fn from_env() -> Self {
        Self {
            prefix: std::env::var(PREFIX_VAR).unwrap_or_else(|_| "reachcast_".into()),
            root: std::env::var(ROOT_VAR).unwrap_or_else(|_| "/tmp/reachcast/iceoryx2/".into()),
        }
    }

    /// An isolation of this process's own, for a launch, a replay or a test: prefix
    /// `rc{tag}{pid}_`, root `{temp}/reachcast-{tag}-{pid}`.
    pub fn private(tag: &str) -> Self {
        let id = std::process::id();
        Self {
            prefix: format!("rc{tag}{id}_"),
            root: std::env::temp_dir()
                .join(format!("reachcast-{tag}-{id}"))
                .display()
                .to_string(),
        }
    }

    /// The iceoryx2 configuration: defaults with this prefix and root path.
    pub fn config(&self) -> Result<Config, TransportError> {
        let mut config = Config::default();
        config.global.prefix = FileName::new(self.prefix.as_bytes())
            .map_err(|e| failed(format!("prefix {:?}", self.prefix))(&e))?;
        let root = if self.root.ends_with('/') {
            self.root.clone()
        } else {
            format!("{}/", self.root)
        };
        let path =
            Path::new(root.as_bytes()).map_err(|e| failed(format!("root path {root:?}"))(&e))?;
        config.global.set_root_path(&path);
        Ok(config)
    }

    /// Removes every file of this isolation, in `/dev/shm` and under the root path: what a launch
    /// does once all its processes have stopped. Returns how many shared-memory files it removed.
    pub fn remove_files(&self) -> std::io::Result<usize> {
        let mut removed = 0;
        if let Ok(entries) = std::fs::read_dir("/dev/shm") {
            for entry in entries.flatten() {
                if entry
                    .file_name()
                    .to_string_lossy()
                    .starts_with(&self.prefix)
                {
                    std::fs::remove_file(entry.path())?;
                    removed += 1;
                }
            }
        }
        match std::fs::remove_dir_all(&self.root) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
            _ => Ok(removed),
        }
    }

    /// The environment that gives a child process this isolation.
    pub fn env(&self) -> [(&'static str, &str); 2] {
        [(PREFIX_VAR, &self.prefix), (ROOT_VAR, &self.root)]
    }
}

/// A node of the pipeline named `name`.
pub fn node<S: Service>(name: &str, isolation: &Isolation) -> Result<Node<S>, TransportError> {
    let config = isolation.config()?;
    let node_name = NodeName::new(name).map_err(|e| failed(format!("node name {name}"))(&e))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .create::<S>()
        .map_err(|e| failed(format!("creating node {name}"))(&e))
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
    let name = ServiceName::new(T::SERVICE).map_err(|e| failed(T::SERVICE)(&e))?;
    let data = node
        .service_builder(&name)
        .publish_subscribe::<T>()
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .history_size(0)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| failed(format!("opening service {}", T::SERVICE))(&e))?;
    let event = node
        .service_builder(&name)
        .event()
        .max_nodes(MAX_NODES)
        .max_listeners(MAX_EVENT_PORTS)
        .max_notifiers(MAX_EVENT_PORTS)
        .open_or_create()
        .map_err(|e| failed(format!("opening event service {}", T::SERVICE))(&e))?;
    Ok((data, event))
}

type PortFactoryPubSub<S, T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>;
type PortFactoryEvent<S> = iceoryx2::service::port_factory::event::PortFactory<S>;

/// The sender of topic `T`; fails if the topic already has its publisher.
pub fn sender<S: Service, T: Topic>(node: &Node<S>) -> Result<Sender<S, T>, TransportError> {
    let (data, event) = open::<S, T>(node)?;
    Ok(Sender {
        publisher: data.publisher_builder().create().map_err(|e| {
            failed(format!(
                "publishing on {} (another process may publish it already)",
                T::SERVICE
            ))(&e)
        })?,
        notifier: event
            .notifier_builder()
            .create()
            .map_err(|e| failed(format!("notifying on {}", T::SERVICE))(&e))?,
        service: data,
    })
}

/// A receiver of topic `T`.
pub fn receiver<S: Service, T: Topic>(node: &Node<S>) -> Result<Receiver<S, T>, TransportError> {
    let (data, event) = open::<S, T>(node)?;
    Ok(Receiver {
        subscriber: data
            .subscriber_builder()
            .create()
            .map_err(|e| failed(format!("subscribing to {}", T::SERVICE))(&e))?,
        listener: event
            .listener_builder()
            .create()
            .map_err(|e| failed(format!("listening on {}", T::SERVICE))(&e))?,
        service: data,
    })
}

impl<S: Service, T: Topic> Sender<S, T> {
    /// Receivers currently subscribed to the topic.
    pub fn receivers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Publishes a message and wakes the receivers.
    pub fn send(&self, message: T) -> Result<(), TransportError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| failed(format!("loaning on {}", T::SERVICE))(&e))?;
        sample
            .write_payload(message)
            .send()
            .map_err(|e| failed(format!("sending on {}", T::SERVICE))(&e))?;
        self.notifier
            .notify()
            .map_err(|e| failed(format!("notifying on {}", T::SERVICE))(&e))?;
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

    /// Consumes the pending wake-ups (a WaitSet callback must, or the WaitSet spins) and hands every
    /// received message, oldest first, to `each`; returns how many there were.
    pub fn drain(&self, mut each: impl FnMut(&T)) -> Result<usize, TransportError> {
        self.listener
            .try_wait(|_| {})
            .map_err(|e| failed(format!("listening on {}", T::SERVICE))(&e))?;
        let mut count = 0;
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| failed(format!("receiving on {}", T::SERVICE))(&e))?
        {
            each(&sample);
            count += 1;
        }
        Ok(count)
    }
}

/// CLOCK_MONOTONIC now, in nanoseconds: the same clock in every process of the machine.
pub fn now_ns() -> u64 {
    use iceoryx2_bb_posix::clock::{ClockType, Time};
    Time::now_with_clock(ClockType::Monotonic)
        .map(|t| t.as_duration().as_nanos() as u64)
        .unwrap_or(0)
}
