//! The bridge's out direction: what the local pipeline publishes, republished on ROS 2.
//!
//! | ROS 2 topic | type | QoS |
//! |---|---|---|
//! | `/reachcast/upper_arm/imu`, `/reachcast/forearm/imu` | `sensor_msgs/msg/Imu` | best effort, keep last 10 |
//! | `/reachcast/emg` | `reachcast_msgs/msg/Emg` | best effort, keep last 10 |
//! | `/reachcast/prediction` | `reachcast_msgs/msg/Prediction` | best effort, keep last 10 |
//! | `/reachcast/fsm_status` | `reachcast_msgs/msg/FsmStatus` | best effort, keep last 10 |
//! | `/reachcast/robot_command` | `reachcast_msgs/msg/RobotCommand` | reliable, keep last 10 |
//!
//! Sensor data, like ROS 2's own sensor-data profile, is best effort: a late sample is worth less
//! than the next one. Commands are reliable. A message that does not decode is counted and not
//! republished; a write DDS refuses is counted, and the loop goes on.

use reachcast_motion::Armband;
use reachcast_shared_types::messages as wire;
use reachcast_shared_types::seam::WireError;
use reachcast_shared_types::serve::{Flow, Handler, Ports, Receive};
use reachcast_shared_types::transport::{Topic, TransportError};
use ros2_client::qos::{History, WhenFull};
use ros2_client::{MessageTypeName, Name, Node, Publisher, QosProfile};
use serde::Serialize;

use crate::convert::{self, Clock};
use crate::messages::{Emg, FsmStatus, Imu, Prediction, RobotCommand};

/// The QoS of sensor data, predictions and statuses.
pub fn sensor_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_best_effort()
        .history(History::KeepLast { depth: 10 })
}

/// The QoS of commands.
pub fn command_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .history(History::KeepLast { depth: 10 })
}

/// Why a ROS 2 topic could not be opened.
#[derive(Debug, thiserror::Error)]
#[error("opening the ROS 2 topic {topic}: {reason}")]
pub struct TopicError {
    topic: String,
    reason: String,
}

impl TopicError {
    /// `namespace/name` could not be opened, for `reason`.
    pub fn new(namespace: &str, name: &str, reason: String) -> Self {
        Self {
            topic: format!("{namespace}/{name}"),
            reason,
        }
    }
}

/// The topic `namespace/name` of type `(package, type_name)`.
pub(crate) fn topic(
    node: &mut Node,
    namespace: &str,
    name: &str,
    (package, type_name): (&str, &str),
    qos: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic, TopicError> {
    let failed = |reason: String| TopicError::new(namespace, name, reason);
    let topic_name = Name::new(namespace, name).map_err(|e| failed(format!("{e:?}")))?;
    node.create_topic(&topic_name, MessageTypeName::new(package, type_name), qos)
        .map_err(|e| failed(format!("{e:?}")))
}

fn publisher<M: Serialize>(
    node: &mut Node,
    namespace: &str,
    name: &str,
    type_name: (&str, &str),
    qos: &QosProfile,
) -> Result<Publisher<M>, TopicError> {
    let topic = topic(node, namespace, name, type_name, qos)?;
    node.create_publisher::<M>(&topic, Some(qos.clone()))
        .map_err(|e| TopicError::new(namespace, name, format!("{e:?}")))
}

/// The ROS 2 publishers of the out direction.
pub struct Publishers {
    imu: [Publisher<Imu>; 2],
    emg: Publisher<Emg>,
    prediction: Publisher<Prediction>,
    fsm_status: Publisher<FsmStatus>,
    robot_command: Publisher<RobotCommand>,
}

impl Publishers {
    /// Creates them on `node`.
    pub fn new(node: &mut Node) -> Result<Self, TopicError> {
        let sensor = sensor_qos();
        let ours = |name| ("reachcast_msgs", name);
        Ok(Self {
            imu: [
                publisher(
                    node,
                    "/reachcast/upper_arm",
                    "imu",
                    ("sensor_msgs", "Imu"),
                    &sensor,
                )?,
                publisher(
                    node,
                    "/reachcast/forearm",
                    "imu",
                    ("sensor_msgs", "Imu"),
                    &sensor,
                )?,
            ],
            emg: publisher(node, "/reachcast", "emg", ours("Emg"), &sensor)?,
            prediction: publisher(
                node,
                "/reachcast",
                "prediction",
                ours("Prediction"),
                &sensor,
            )?,
            fsm_status: publisher(node, "/reachcast", "fsm_status", ours("FsmStatus"), &sensor)?,
            robot_command: publisher(
                node,
                "/reachcast",
                "robot_command",
                ours("RobotCommand"),
                &command_qos(),
            )?,
        })
    }
}

/// Republishes the pipeline's messages; see the module's documentation.
pub struct OutHandler {
    ros: Publishers,
    clock: Clock,
    classes: Vec<String>,
    /// Messages that did not decode.
    pub undecodable: u64,
    /// Writes DDS refused.
    pub refused: u64,
}

impl OutHandler {
    /// Republishes on `ros`, stamping with `clock`, naming the classes `classes`.
    pub fn new(ros: Publishers, clock: Clock, classes: Vec<String>) -> Self {
        Self {
            ros,
            clock,
            classes,
            undecodable: 0,
            refused: 0,
        }
    }

    fn sent<E>(&mut self, result: Result<(), E>) {
        if result.is_err() {
            self.refused += 1;
        }
    }

    /// Publishes a converted message on the publisher `on` picks, or counts it as undecodable.
    fn republish<M: Serialize>(
        &mut self,
        on: impl Fn(&Publishers) -> &Publisher<M>,
        message: Result<M, WireError>,
    ) {
        match message {
            Ok(message) => {
                let sent = on(&self.ros).publish(message);
                self.sent(sent);
            }
            Err(_) => self.undecodable += 1,
        }
    }
}

impl Ports for OutHandler {
    const PUBLISHES: &'static [&'static str] = &[];
    const SUBSCRIBES: &'static [&'static str] = &[
        wire::SensorFrame::NAME,
        wire::Prediction::NAME,
        wire::FsmStatus::NAME,
        wire::RobotCommand::NAME,
    ];
}

impl Handler for OutHandler {}

impl Receive<wire::SensorFrame> for OutHandler {
    fn receive(&mut self, frame: &wire::SensorFrame, _now_ns: u64) -> Result<Flow, TransportError> {
        for (i, band) in Armband::ALL.into_iter().enumerate() {
            let sent = self.ros.imu[i].publish(convert::imu(frame, band, &self.clock));
            self.sent(sent);
        }
        let sent = self.ros.emg.publish(convert::emg(frame, &self.clock));
        self.sent(sent);
        Ok(Flow::Continue)
    }
}

impl Receive<wire::Prediction> for OutHandler {
    fn receive(&mut self, p: &wire::Prediction, _now_ns: u64) -> Result<Flow, TransportError> {
        let message = convert::prediction(p, &self.classes, &self.clock);
        self.republish(|ros| &ros.prediction, message);
        Ok(Flow::Continue)
    }
}

impl Receive<wire::FsmStatus> for OutHandler {
    fn receive(&mut self, s: &wire::FsmStatus, _now_ns: u64) -> Result<Flow, TransportError> {
        let message = convert::fsm_status(s, &self.clock);
        self.republish(|ros| &ros.fsm_status, message);
        Ok(Flow::Continue)
    }
}

impl Receive<wire::RobotCommand> for OutHandler {
    fn receive(&mut self, c: &wire::RobotCommand, _now_ns: u64) -> Result<Flow, TransportError> {
        let message = convert::robot_command(c, &self.clock);
        self.republish(|ros| &ros.robot_command, message);
        Ok(Flow::Continue)
    }
}
