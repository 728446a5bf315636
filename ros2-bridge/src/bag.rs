//! A session as a rosbag2 MCAP file, for Foxglove, PlotJuggler, the `mcap` CLI and `ros2 bag`.
//!
//! The frames go out on the topics and in the types this bridge publishes live, converted by the
//! same functions ([`convert`]): what `ros2 bag record` of a running bridge holds. Beside them, the
//! session's protocol as `reachcast_msgs/msg/Trial` and, for a replayed session (a model given),
//! what the live stages make of every frame, run in this process as the processes run them:
//!
//! | topic | type |
//! |---|---|
//! | `/reachcast/upper_arm/imu`, `/reachcast/forearm/imu` | `sensor_msgs/msg/Imu` (rad/s, m/s²) |
//! | `/reachcast/emg` | `reachcast_msgs/msg/Emg` (the frame's envelopes) |
//! | `/reachcast/trial` | `reachcast_msgs/msg/Trial`, one per trial |
//! | `/reachcast/prediction` | `reachcast_msgs/msg/Prediction` (replayed) |
//! | `/reachcast/fsm_status` | `reachcast_msgs/msg/FsmStatus` (replayed) |
//! | `/reachcast/robot_command` | `reachcast_msgs/msg/RobotCommand` (replayed) |
//!
//! A metadata record ahead of the messages holds what frames do not say
//! ([`reachcast_datasets::rosbag::export`], which also reads such a file back). A session keeps
//! no wall-clock time, so stamps count from its first frame: frame `k` is `k / rate` after the
//! epoch, in the header, the log time and the publish time alike.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use byteorder::LittleEndian;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use reachcast_datasets::rosbag::IMU_TYPE;
use reachcast_datasets::rosbag::export::{
    EMG_TOPIC, EMG_TYPE, IMU_TOPICS, SESSION_METADATA, TRIAL_TOPIC, TRIAL_TYPE, metadata,
    span_values,
};
use reachcast_datasets::{RecordingFormat, Session, SessionError};
use reachcast_motion::Armband;
use reachcast_motion::model::{Model, RateMismatch};
use reachcast_motion::online::{OnlineChain, Stamp};
use reachcast_shared_types::messages as wire;
use reachcast_shared_types::seam::{FrameOrigin, WireError};
use serde::Serialize;

use crate::convert::{self, Clock, EMG_FRAME_ID};
use crate::messages::{Header, Trial};

/// The replayed predictions.
pub const PREDICTION_TOPIC: &str = "/reachcast/prediction";
/// The replayed FSM steps, one per predicted frame.
pub const FSM_STATUS_TOPIC: &str = "/reachcast/fsm_status";
/// The replayed robot commands.
pub const ROBOT_COMMAND_TOPIC: &str = "/reachcast/robot_command";

/// The CDR encapsulation header of little-endian plain CDR, ahead of every ROS 2 message.
const CDR_LE: [u8; 4] = [0, 1, 0, 0];

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const QUATERNION: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const IMU: &str = "std_msgs/Header header\n\
geometry_msgs/Quaternion orientation\n\
float64[9] orientation_covariance\n\
geometry_msgs/Vector3 angular_velocity\n\
float64[9] angular_velocity_covariance\n\
geometry_msgs/Vector3 linear_acceleration\n\
float64[9] linear_acceleration_covariance\n";

/// A `ros2msg` schema as rosbag2 embeds it: the type's text, then each type it uses after a line
/// of `=` and `MSG: <type>`.
fn schema(text: &str, uses: &[(&str, &str)]) -> String {
    let mut out = text.to_owned();
    for (name, used) in uses {
        out.push_str(&format!("{}\nMSG: {name}\n{used}", "=".repeat(80)));
    }
    out
}

/// A reachcast message's schema: its `.msg` file, which uses the standard header.
fn ours(text: &str) -> String {
    schema(
        text,
        &[
            ("std_msgs/Header", HEADER),
            ("builtin_interfaces/Time", TIME),
        ],
    )
}

/// Why a session could not be written.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The MCAP writer (or the file under it) failed.
    #[error("writing MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message did not encode.
    #[error("encoding a message of {topic}: {source}")]
    Encode {
        /// Its topic.
        topic: &'static str,
        /// What the encoder said.
        #[source]
        source: cdr_encoding::Error,
    },
    /// The session contradicts itself (its trials and its class names or frames).
    #[error("the session's protocol: {0}")]
    Protocol(#[from] SessionError),
    /// The model is for frames of another rate.
    #[error("the model does not fit the session: {0}")]
    Rate(#[from] RateMismatch),
    /// A stage's output did not convert: the stages and the bridge disagree on a message.
    #[error("converting the replayed {topic}: {source}")]
    Convert {
        /// Its topic.
        topic: &'static str,
        /// What did not fit.
        #[source]
        source: WireError,
    },
}

/// The channels of one file.
struct Channels {
    imu: [u16; 2],
    emg: u16,
    trial: u16,
    /// Prediction, FSM status and robot command, for a replayed session.
    replay: Option<[u16; 3]>,
}

/// An MCAP writer and the buffer every message is encoded into.
struct Bag<W: Write + Seek> {
    writer: Writer<W>,
    data: Vec<u8>,
}

impl<W: Write + Seek> Bag<W> {
    fn channel(&mut self, topic: &str, name: &str, text: &str) -> Result<u16, BagError> {
        let schema = self.writer.add_schema(name, "ros2msg", text.as_bytes())?;
        Ok(self
            .writer
            .add_channel(schema, topic, "cdr", &BTreeMap::new())?)
    }

    /// Writes `message` on `channel` (topic `topic`), numbered `sequence`, at `t_ns`.
    fn put<M: Serialize>(
        &mut self,
        channel: u16,
        topic: &'static str,
        sequence: u64,
        t_ns: u64,
        message: &M,
    ) -> Result<(), BagError> {
        self.data.clear();
        self.data.extend_from_slice(&CDR_LE);
        cdr_encoding::to_writer::<_, LittleEndian, _>(&mut self.data, message)
            .map_err(|source| BagError::Encode { topic, source })?;
        let header = MessageHeader {
            channel_id: channel,
            // MCAP numbers messages in 32 bits; a session of more frames wraps them.
            sequence: sequence as u32,
            log_time: t_ns,
            publish_time: t_ns,
        };
        Ok(self.writer.write_to_known_channel(&header, &self.data)?)
    }

    /// Writes trial `i` of `session` on `channel`, stamped `t_ns`.
    fn put_trial(
        &mut self,
        channel: u16,
        session: &Session,
        i: usize,
        t_ns: u64,
        clock: &Clock,
    ) -> Result<(), BagError> {
        let trial = &session.trials[i];
        let message = Trial {
            header: Header {
                stamp: clock.stamp(t_ns),
                frame_id: EMG_FRAME_ID.into(),
            },
            // A valid session's class indexes its names, of which there are far fewer.
            target: trial.class as u32,
            target_name: session.classes[trial.class].clone(),
            forward: span_values(&trial.forward),
            backward: span_values(&trial.backward),
            cued: span_values(&trial.cued),
        };
        self.put(channel, TRIAL_TOPIC, i as u64, t_ns, &message)
    }
}

/// Writes `session`, read from a folder of `format`, to `out` as an MCAP file; with `model`, the
/// session replayed through its live stages too. Returns `out`, the file complete.
pub fn write_session<W: Write + Seek>(
    out: W,
    session: &Session,
    format: RecordingFormat,
    model: Option<&Model>,
) -> Result<W, BagError> {
    session.validate()?;
    if let Some(model) = model {
        model.check_rate(session.sample_rate_hz)?;
    }
    let options = WriteOptions::new()
        .profile("ros2")
        .library(concat!("reachcast ", env!("CARGO_PKG_VERSION")))
        .compression(Some(Compression::Zstd));
    let mut bag = Bag {
        writer: options.create(out)?,
        data: Vec::new(),
    };
    // Ahead of every schema and message: what tells a reader this is an exported session.
    bag.writer.write_metadata(&Metadata {
        name: SESSION_METADATA.into(),
        metadata: metadata(session, format),
    })?;
    let uses_imu = [
        ("std_msgs/Header", HEADER),
        ("builtin_interfaces/Time", TIME),
        ("geometry_msgs/Quaternion", QUATERNION),
        ("geometry_msgs/Vector3", VECTOR3),
    ];
    let imu_schema = schema(IMU, &uses_imu);
    let channels = Channels {
        imu: [
            bag.channel(IMU_TOPICS[0], IMU_TYPE, &imu_schema)?,
            bag.channel(IMU_TOPICS[1], IMU_TYPE, &imu_schema)?,
        ],
        emg: bag.channel(EMG_TOPIC, EMG_TYPE, &ours(EMG_MSG))?,
        trial: bag.channel(TRIAL_TOPIC, TRIAL_TYPE, &ours(TRIAL_MSG))?,
        replay: match model {
            None => None,
            Some(_) => Some([
                bag.channel(
                    PREDICTION_TOPIC,
                    "reachcast_msgs/msg/Prediction",
                    &ours(PREDICTION_MSG),
                )?,
                bag.channel(
                    FSM_STATUS_TOPIC,
                    "reachcast_msgs/msg/FsmStatus",
                    &ours(FSM_STATUS_MSG),
                )?,
                bag.channel(
                    ROBOT_COMMAND_TOPIC,
                    "reachcast_msgs/msg/RobotCommand",
                    &ours(ROBOT_COMMAND_MSG),
                )?,
            ]),
        },
    };
    let clock = Clock::new(0, 0);
    let t_ns = |k: usize| (k as f64 * 1e9 / session.sample_rate_hz).round() as u64;
    // Each trial is written at its first known frame (the session's first when it knows none), so
    // the file stays in time order.
    let mut trials: Vec<(usize, usize)> = session
        .trials
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let start = [&t.cued, &t.forward, &t.backward]
                .into_iter()
                .flatten()
                .map(|r| r.start)
                .min()
                .unwrap_or(0);
            (start, i)
        })
        .collect();
    trials.sort();
    let mut next_trial = trials.iter().peekable();
    let mut chain = model.map(OnlineChain::new);
    let classes = model.map(|m| m.classes.clone()).unwrap_or_default();
    for (k, values) in session.frames.iter().enumerate() {
        let t = t_ns(k);
        while let Some(&(_, i)) = next_trial.next_if(|(start, _)| *start <= k) {
            bag.put_trial(channels.trial, session, i, t, &clock)?;
        }
        let origin = FrameOrigin {
            stamp: Stamp {
                stream: 0,
                seq: k as u64,
            },
            t_sensor_ns: t,
        };
        let frame = wire::SensorFrame::new(origin, *values);
        for band in Armband::ALL {
            let i = band.index();
            let imu = convert::imu(&frame, band, &clock);
            bag.put(channels.imu[i], IMU_TOPICS[i], k as u64, t, &imu)?;
        }
        bag.put(
            channels.emg,
            EMG_TOPIC,
            k as u64,
            t,
            &convert::emg(&frame, &clock),
        )?;
        let (Some(chain), Some([prediction, fsm_status, robot_command])) =
            (chain.as_mut(), channels.replay)
        else {
            continue;
        };
        // A frame the predictor rejects gets no prediction and no step, as in the processes.
        let Ok(step) = chain.step(origin.stamp, values) else {
            continue;
        };
        let converted = |topic| move |source| BagError::Convert { topic, source };
        let p = wire::Prediction::new(origin, 0, t, &step.prediction);
        let p = convert::prediction(&p, &classes, &clock).map_err(converted(PREDICTION_TOPIC))?;
        bag.put(prediction, PREDICTION_TOPIC, k as u64, t, &p)?;
        let s = wire::FsmStatus::new(origin, t, &step.decision);
        let s = convert::fsm_status(&s, &clock).map_err(converted(FSM_STATUS_TOPIC))?;
        bag.put(fsm_status, FSM_STATUS_TOPIC, k as u64, t, &s)?;
        if let Some(action) = step.decision.fsm.action {
            let c = wire::RobotCommand::new(origin, action);
            let c = convert::robot_command(&c, &clock).map_err(converted(ROBOT_COMMAND_TOPIC))?;
            bag.put(robot_command, ROBOT_COMMAND_TOPIC, k as u64, t, &c)?;
        }
    }
    // Trials that start with no frame left (an empty span at the session's end).
    for &(start, i) in next_trial {
        bag.put_trial(channels.trial, session, i, t_ns(start), &clock)?;
    }
    bag.writer.finish()?;
    Ok(bag.writer.into_inner())
}

// The `.msg` files of the `reachcast_msgs` package: the schemas their messages are written with.
const EMG_MSG: &str = include_str!("../reachcast_msgs/msg/Emg.msg");
const TRIAL_MSG: &str = include_str!("../reachcast_msgs/msg/Trial.msg");
const PREDICTION_MSG: &str = include_str!("../reachcast_msgs/msg/Prediction.msg");
const FSM_STATUS_MSG: &str = include_str!("../reachcast_msgs/msg/FsmStatus.msg");
const ROBOT_COMMAND_MSG: &str = include_str!("../reachcast_msgs/msg/RobotCommand.msg");
