//! rosbag2 recordings: two Myo armbands recorded with `ros2 bag` into MCAP files, read into
//! sessions through the same code path as the two-Myo CSV files.
//!
//! An MCAP file of profile `ros2` holds CDR messages with their `ros2msg` schema texts embedded;
//! the messages are decoded from those schemas ([`ros2msg`]), so a field that moves in another
//! version of a message type is still found by name. Four topics are read, the IMU and the EMG of
//! each armband ([`BagTopics`], the `ros_myo` driver's names by default); every other topic is
//! skipped, and one of the four carrying an unexpected type is an error naming it. Samples are
//! timed by their `log_time` (the recorder's receive time, the clock both armbands share), each
//! stream sorted by it, checked for gaps as the CSV loader checks its rows, then assembled into
//! 100 Hz frames by [`crate::myo`]'s one assembler.
//!
//! The class of a recording comes from its file name ([`class_of_file`]): the number after `deg`,
//! `H_r2deg45h1.mcap` being a reach towards 45°.
//!
//! A file that reachcast wrote itself (`reachcast export --format mcap`) already holds frames and
//! says so in a metadata record; [`export`] reads it back as the session it was.

pub mod export;
mod records;
pub mod ros2msg;

use std::collections::HashMap;
use std::collections::hash_map::Entry;
use std::path::{Path, PathBuf};

use mcap::records::Record;

use reachcast_motion::{Frame, STANDARD_GRAVITY};

use crate::myo::{Stream, assemble, one_class_session, step_problem};
use crate::session::Session;
use records::{WalkError, walk};
use ros2msg::{CdrError, FieldReader, MessageDefinition, SchemaError};

/// File name ending of rosbag2 MCAP files.
pub const MCAP_EXTENSION: &str = ".mcap";

/// The IMU message type both IMU topics must carry.
pub const IMU_TYPE: &str = "sensor_msgs/msg/Imu";

/// The IMU fields read, in frame order: angular velocity, then linear acceleration.
pub const IMU_FIELDS: [&str; 6] = [
    "angular_velocity.x",
    "angular_velocity.y",
    "angular_velocity.z",
    "linear_acceleration.x",
    "linear_acceleration.y",
    "linear_acceleration.z",
];

/// The EMG field read: the eight electrodes' raw samples.
const EMG_FIELD: &str = "data";

/// The units of a bag's `sensor_msgs/msg/Imu` messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ImuUnits {
    /// What the `ros_myo` driver publishes, the armband's own units: deg/s and g.
    #[default]
    Myo,
    /// The `sensor_msgs` convention: rad/s and m/s².
    Si,
}

impl ImuUnits {
    /// A message's angular velocity and acceleration in the frames' units, rad/s and g.
    fn to_frame(self, v: [f64; 6]) -> [f64; 6] {
        core::array::from_fn(|i| match (self, i < 3) {
            (Self::Myo, true) => v[i].to_radians(),
            (Self::Si, false) => v[i] / STANDARD_GRAVITY,
            _ => v[i],
        })
    }

    /// [`IMU_FIELDS`]' values of a message in the frames' units, or which of them is not finite.
    fn checked_frame(self, v: [f64; 6]) -> Result<[f64; 6], String> {
        match v.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(format!("{} is {}", IMU_FIELDS[i], v[i])),
            None => Ok(self.to_frame(v)),
        }
    }
}

/// The `ros_myo` driver's topics, as [`BagTopics`] reads them from a command line.
pub const DEFAULT_TOPICS: &str = "/RU_myo/imu,/RL_myo/imu,/RU_myo/emg,/RL_myo/emg";

/// Which topics carry the two armbands' streams, upper arm first, and the IMU's units.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BagTopics {
    /// `sensor_msgs/msg/Imu` topics of the upper-arm and forearm armbands.
    pub imu: [String; 2],
    /// EMG topics of the upper-arm and forearm armbands: a message type with a numeric `data`
    /// array of the eight electrodes' raw int8 samples (`ros_myo_interfaces/msg/EmgArray`).
    pub emg: [String; 2],
    /// The units the IMU messages are in.
    pub imu_units: ImuUnits,
}

impl Default for BagTopics {
    /// The `ros_myo` driver's topics: `/RU_myo/…` on the upper arm, `/RL_myo/…` on the forearm,
    /// in the armband's units.
    fn default() -> Self {
        Self {
            imu: ["/RU_myo/imu".into(), "/RL_myo/imu".into()],
            emg: ["/RU_myo/emg".into(), "/RL_myo/emg".into()],
            imu_units: ImuUnits::Myo,
        }
    }
}

impl std::str::FromStr for ImuUnits {
    type Err = String;

    /// `myo` or `si`.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "myo" => Ok(Self::Myo),
            "si" => Ok(Self::Si),
            _ => Err(format!(
                "'{text}' is not IMU units: `myo` (deg/s and g, the ros_myo driver's) or `si` (rad/s and m/s²)"
            )),
        }
    }
}

impl std::str::FromStr for BagTopics {
    type Err = String;

    /// Four topics, comma-separated: the upper arm's and the forearm's IMU, then their EMG
    /// (`/RU_myo/imu,/RL_myo/imu,/RU_myo/emg,/RL_myo/emg`), in the armband's units.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let topics: Vec<&str> = text.split(',').map(str::trim).collect();
        match topics.as_slice() {
            [upper_imu, forearm_imu, upper_emg, forearm_emg]
                if topics.iter().all(|t| t.starts_with('/') && t.len() > 1)
                    && topics
                        .iter()
                        .enumerate()
                        .all(|(i, t)| !topics[..i].contains(t)) =>
            {
                Ok(Self {
                    imu: [(*upper_imu).into(), (*forearm_imu).into()],
                    emg: [(*upper_emg).into(), (*forearm_emg).into()],
                    imu_units: ImuUnits::Myo,
                })
            }
            _ => Err(format!(
                "'{text}' is not four different topics UPPER_IMU,FOREARM_IMU,UPPER_EMG,FOREARM_EMG, each starting with / (e.g. {DEFAULT_TOPICS})"
            )),
        }
    }
}

/// Why a rosbag could not be loaded. Offsets are bytes from the file's start: of the record, or
/// of the chunk that holds it.
#[derive(Debug, thiserror::Error)]
pub enum RosbagError {
    /// The OS refused.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a whole MCAP file.
    #[error("{path}: offset {offset}: {reason}")]
    Damaged {
        /// The file.
        path: String,
        /// Where.
        offset: u64,
        /// What is wrong there.
        reason: String,
    },
    /// One of the armbands' topics carries a type or encoding this reader does not take.
    #[error("{path}: topic {topic}: {found}; expected {expected}")]
    UnexpectedType {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
        /// What it carries.
        found: String,
        /// What it should carry.
        expected: String,
    },
    /// A topic's schema text does not define the fields needed.
    #[error("{path}: topic {topic}: schema {schema}: {source}")]
    Schema {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
        /// The schema's name.
        schema: String,
        /// What is wrong.
        #[source]
        source: Box<SchemaError>,
    },
    /// A message does not decode with its schema.
    #[error("{path}: offset {offset}: topic {topic}: {source}")]
    Message {
        /// The file.
        path: String,
        /// The message's record, or its chunk.
        offset: u64,
        /// The topic.
        topic: String,
        /// What is wrong.
        #[source]
        source: Box<CdrError>,
    },
    /// A message decodes to values a frame cannot hold.
    #[error("{path}: offset {offset}: topic {topic}: {reason}")]
    Value {
        /// The file.
        path: String,
        /// The message's record, or its chunk.
        offset: u64,
        /// The topic.
        topic: String,
        /// What is wrong.
        reason: String,
    },
    /// A stream's times jump.
    #[error("{path}: offset {offset}: topic {topic}: {reason}")]
    Timing {
        /// The file.
        path: String,
        /// The record after the gap, or its chunk.
        offset: u64,
        /// The topic.
        topic: String,
        /// What is wrong.
        reason: String,
    },
    /// One of the four topics has no messages.
    #[error("{path}: no messages on topic {topic} (choose the topics with --bag-topics)")]
    MissingTopic {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
    },
    /// The four streams do not make frames.
    #[error("{path}: {reason}")]
    NoOverlap {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// An exported session (see [`export`]) that contradicts itself.
    #[error("{path}: {reason}")]
    Export {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The file name does not say the class.
    #[error(
        "{path}: the file name does not give the class; name rosbags after the direction as `…deg<angle>…{MCAP_EXTENSION}` (e.g. H_r1deg45h0{MCAP_EXTENSION})"
    )]
    NoClass {
        /// The file.
        path: String,
    },
}

/// The class a rosbag's file name gives: the digits after the last `deg` of its stem
/// (`H_r2deg45h1.mcap` → `45`), or `None`.
pub fn class_of_file(path: &Path) -> Option<String> {
    let stem = path.file_name()?.to_str()?.strip_suffix(MCAP_EXTENSION)?;
    let (_, after) = stem.rsplit_once("deg")?;
    let digits: String = after.chars().take_while(char::is_ascii_digit).collect();
    // As a number, so that `deg045` and `deg45` are one class.
    digits.parse::<u32>().ok().map(|angle| angle.to_string())
}

/// Whether `path` is a rosbag2 file: a file whose name ends in [`MCAP_EXTENSION`].
pub fn is_bag(path: &Path) -> bool {
    path.is_file() && path.to_str().is_some_and(|s| s.ends_with(MCAP_EXTENSION))
}

/// The `.mcap` files in `dir`, in file-name order.
pub fn find_bags(dir: &Path) -> Result<Vec<PathBuf>, RosbagError> {
    let entries = std::fs::read_dir(dir).map_err(|source| RosbagError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    let mut bags: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| is_bag(p))
        .collect();
    bags.sort();
    Ok(bags)
}

/// The class names of `bags` ([`class_of_file`]), each once, in numeric order, and every bag's
/// index into them.
pub fn bag_classes(bags: &[PathBuf]) -> Result<(Vec<String>, Vec<usize>), RosbagError> {
    let of: Vec<String> = bags
        .iter()
        .map(|p| {
            class_of_file(p).ok_or_else(|| RosbagError::NoClass {
                path: p.display().to_string(),
            })
        })
        .collect::<Result<_, _>>()?;
    let mut classes = of.clone();
    classes.sort_by_key(|c| (c.len(), c.clone()));
    classes.dedup();
    let index = of
        .iter()
        .map(|c| classes.iter().position(|k| k == c).expect("listed"))
        .collect();
    Ok((classes, index))
}

/// The two armbands' four streams of one bag, upper arm first, in the frames' units.
#[derive(Debug, Clone, PartialEq)]
pub struct BagStreams {
    /// IMU streams: angular velocity (rad/s), then acceleration (g).
    pub imu: [Stream<6>; 2],
    /// Raw EMG streams.
    pub emg: [Stream<8>; 2],
}

/// Which of the four streams a channel feeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Feed {
    Imu(usize),
    Emg(usize),
}

/// A channel of one of the four topics, ready to decode.
struct Reading {
    feed: Feed,
    topic: String,
    fields: FieldReader,
}

/// Samples as read, before sorting: log time (s), file offset, values.
type Samples<const N: usize> = Vec<(f64, u64, [f64; N])>;

/// Reads the four streams of the bag `bytes` (`path` names it in errors).
pub fn read_streams(
    bytes: &[u8],
    path: &str,
    topics: &BagTopics,
) -> Result<BagStreams, RosbagError> {
    let feed_of = |topic: &str| {
        let find = |list: &[String; 2]| list.iter().position(|t| t == topic);
        find(&topics.imu)
            .map(Feed::Imu)
            .or_else(|| find(&topics.emg).map(Feed::Emg))
    };
    let mut schemas: Schemas = HashMap::new();
    let mut definitions: HashMap<u16, MessageDefinition> = HashMap::new();
    let mut channels: HashMap<u16, Reading> = HashMap::new();
    let mut imu: [Samples<6>; 2] = Default::default();
    let mut emg: [Samples<8>; 2] = Default::default();
    let result = walk(bytes, |offset, record| {
        match record {
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(channel) => {
                if let Some(feed) = feed_of(&channel.topic)
                    && !channels.contains_key(&channel.id)
                {
                    let reading = reading(path, feed, &channel, &schemas, &mut definitions)?;
                    channels.insert(channel.id, reading);
                }
            }
            Record::Message { header, data } => {
                let Some(reading) = channels.get(&header.channel_id) else {
                    return Ok(());
                };
                let t = header.log_time as f64 * 1e-9;
                let values = decode(&reading.fields, &data, path, offset, &reading.topic)?;
                let value_error = |reason: String| RosbagError::Value {
                    path: path.into(),
                    offset,
                    topic: reading.topic.clone(),
                    reason,
                };
                match reading.feed {
                    Feed::Imu(band) => {
                        let v: [f64; 6] = core::array::from_fn(|i| {
                            values[i].first().copied().unwrap_or(f64::NAN)
                        });
                        let v = topics.imu_units.checked_frame(v).map_err(value_error)?;
                        imu[band].push((t, offset, v));
                    }
                    Feed::Emg(band) => {
                        let raw = &values[0];
                        let samples: [f64; 8] = raw.as_slice().try_into().map_err(|_| {
                            value_error(format!("{} EMG values; the armband has 8", raw.len()))
                        })?;
                        if let Some(x) = samples
                            .iter()
                            .find(|x| x.fract() != 0.0 || !(-128.0..=127.0).contains(*x))
                        {
                            return Err(value_error(format!(
                                "EMG value {x} is outside the armband's int8 samples"
                            )));
                        }
                        emg[band].push((t, offset, samples));
                    }
                }
            }
            _ => {}
        }
        Ok(())
    });
    walked(result, path)?;
    let [upper_imu, forearm_imu] = imu;
    let [upper_emg, forearm_emg] = emg;
    Ok(BagStreams {
        imu: [
            stream(path, &topics.imu[0], upper_imu)?,
            stream(path, &topics.imu[1], forearm_imu)?,
        ],
        emg: [
            stream(path, &topics.emg[0], upper_emg)?,
            stream(path, &topics.emg[1], forearm_emg)?,
        ],
    })
}

/// A walk's end as a loading error: damage is the file and the offset.
fn walked(result: Result<(), WalkError<RosbagError>>, path: &str) -> Result<(), RosbagError> {
    match result {
        Ok(()) => Ok(()),
        Err(WalkError::Damage(d)) => Err(RosbagError::Damaged {
            path: path.into(),
            offset: d.offset,
            reason: d.reason,
        }),
        Err(WalkError::Visit(e)) => Err(e),
    }
}

/// What a topic must carry: its type (by name, or any type with the fields), and the fields read.
struct Expected<'a> {
    /// The type's name, when only it will do.
    type_name: Option<&'a str>,
    /// The type in words, for errors.
    description: &'a str,
    /// The fields read, as paths for [`MessageDefinition::reader`].
    fields: &'a [&'a str],
}

impl<'a> Expected<'a> {
    /// Only the type `type_name` will do.
    const fn named(type_name: &'a str, fields: &'a [&'a str]) -> Self {
        Self {
            type_name: Some(type_name),
            description: type_name,
            fields,
        }
    }
}

/// Schema records by id: name, encoding, text.
type Schemas = HashMap<u16, (String, String, Vec<u8>)>;

/// Checks a channel against what it must carry and prepares its decoding from the schema it
/// names (each schema parsed once, however many channels name it).
fn field_reader(
    path: &str,
    channel: &mcap::records::Channel,
    schemas: &Schemas,
    definitions: &mut HashMap<u16, MessageDefinition>,
    expected: &Expected<'_>,
) -> Result<FieldReader, RosbagError> {
    let topic = &channel.topic;
    let unexpected = |found: String, expected: &str| RosbagError::UnexpectedType {
        path: path.into(),
        topic: topic.clone(),
        found,
        expected: expected.into(),
    };
    if channel.message_encoding != "cdr" {
        return Err(unexpected(
            format!("message encoding {:?}", channel.message_encoding),
            "cdr (ROS 2)",
        ));
    }
    let Some((name, encoding, text)) = schemas.get(&channel.schema_id) else {
        return Err(unexpected(
            format!(
                "schema id {} with no schema record before it",
                channel.schema_id
            ),
            "a ros2msg schema",
        ));
    };
    if encoding != "ros2msg" {
        return Err(unexpected(
            format!("schema {name} in encoding {encoding:?}"),
            "ros2msg",
        ));
    }
    if expected.type_name.is_some_and(|t| t != name) {
        return Err(unexpected(format!("type {name}"), expected.description));
    }
    let schema_error = |source| RosbagError::Schema {
        path: path.into(),
        topic: topic.clone(),
        schema: name.clone(),
        source: Box::new(source),
    };
    let definition = match definitions.entry(channel.schema_id) {
        Entry::Occupied(parsed) => parsed.into_mut(),
        Entry::Vacant(slot) => {
            let text = std::str::from_utf8(text).map_err(|_| {
                unexpected(
                    format!("schema {name} whose text is not UTF-8"),
                    expected.description,
                )
            })?;
            slot.insert(MessageDefinition::parse(name, text).map_err(schema_error)?)
        }
    };
    // A type taken for its fields that lacks them is another type; a named type that lacks them
    // has a broken schema.
    definition
        .reader(expected.fields)
        .map_err(|source| match expected.type_name {
            None => unexpected(format!("type {name}"), expected.description),
            Some(_) => schema_error(source),
        })
}

/// Decodes one message of `topic` at `offset`, an error naming both when it does not decode.
fn decode(
    fields: &FieldReader,
    data: &[u8],
    path: &str,
    offset: u64,
    topic: &str,
) -> Result<Vec<Vec<f64>>, RosbagError> {
    fields.read(data).map_err(|source| RosbagError::Message {
        path: path.into(),
        offset,
        topic: topic.into(),
        source: Box::new(source),
    })
}

/// Checks a channel of one of the four topics against what it must carry and prepares its
/// decoding.
fn reading(
    path: &str,
    feed: Feed,
    channel: &mcap::records::Channel,
    schemas: &Schemas,
    definitions: &mut HashMap<u16, MessageDefinition>,
) -> Result<Reading, RosbagError> {
    let expected = match feed {
        Feed::Imu(_) => Expected::named(IMU_TYPE, &IMU_FIELDS),
        Feed::Emg(_) => Expected {
            type_name: None,
            description: "an EMG type with a numeric `data` array (ros_myo_interfaces/msg/EmgArray)",
            fields: &[EMG_FIELD],
        },
    };
    Ok(Reading {
        feed,
        topic: channel.topic.clone(),
        fields: field_reader(path, channel, schemas, definitions, &expected)?,
    })
}

/// One topic's samples as a stream: sorted by time (MCAP does not promise order), with the
/// CSV loader's checks of every step.
fn stream<const N: usize>(
    path: &str,
    topic: &str,
    mut samples: Samples<N>,
) -> Result<Stream<N>, RosbagError> {
    if samples.is_empty() {
        return Err(RosbagError::MissingTopic {
            path: path.into(),
            topic: topic.into(),
        });
    }
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    for pair in samples.windows(2) {
        if let Some(reason) = step_problem(pair[0].0, pair[1].0) {
            return Err(RosbagError::Timing {
                path: path.into(),
                offset: pair[1].1,
                topic: topic.into(),
                reason,
            });
        }
    }
    Ok(Stream {
        t: samples.iter().map(|s| s.0).collect(),
        values: samples.iter().map(|s| s.2).collect(),
    })
}

/// The bytes of the bag at `path`.
pub fn read_bag(path: &Path) -> Result<Vec<u8>, RosbagError> {
    std::fs::read(path).map_err(|source| RosbagError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// The 100 Hz frames of the bag `bytes` (`path` names it in errors).
pub fn bag_frames(bytes: &[u8], path: &str, topics: &BagTopics) -> Result<Vec<Frame>, RosbagError> {
    let streams = read_streams(bytes, path, topics)?;
    assemble(&streams.imu, &streams.emg).map_err(|reason| RosbagError::NoOverlap {
        path: path.into(),
        reason: reason.into(),
    })
}

/// Loads the bag `bytes` (`path` names it in errors) as a session at 100 Hz whose every movement
/// has class `class`.
pub fn load_bag(
    bytes: &[u8],
    path: &str,
    topics: &BagTopics,
    subject: &str,
    session: u32,
    classes: Vec<String>,
    class: usize,
) -> Result<Session, RosbagError> {
    let frames = bag_frames(bytes, path, topics)?;
    Ok(one_class_session(subject, session, classes, class, frames))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_class_is_the_number_after_deg_in_the_file_name() {
        let class = |name: &str| class_of_file(Path::new(name));
        assert_eq!(class("data/H_r2deg45h1.mcap").as_deref(), Some("45"));
        assert_eq!(class("H_r1deg0h0.mcap").as_deref(), Some("0"));
        assert_eq!(class("reach_deg180.mcap").as_deref(), Some("180"));
        assert_eq!(class("reach_deg045.mcap").as_deref(), Some("45"));
        assert_eq!(class("H_r2deg45h1.db3"), None);
        assert_eq!(class("degree.mcap"), None);
        let bags: Vec<PathBuf> = ["H_r1deg90h0.mcap", "H_r1deg112h0.mcap", "H_r2deg90h1.mcap"]
            .map(PathBuf::from)
            .to_vec();
        let (classes, index) = bag_classes(&bags).unwrap();
        assert_eq!(classes, ["90", "112"]);
        assert_eq!(index, [0, 1, 0]);
        let err = bag_classes(&[PathBuf::from("session.mcap")]).unwrap_err();
        assert!(
            err.to_string().starts_with("session.mcap: the file name"),
            "{err}"
        );
    }

    #[test]
    fn topics_and_units_are_read_as_a_command_line_gives_them() {
        let topics: BagTopics = DEFAULT_TOPICS.parse().unwrap();
        assert_eq!(topics, BagTopics::default());
        let swapped: BagTopics = "/b/imu, /a/imu, /b/emg, /a/emg".parse().unwrap();
        assert_eq!(swapped.imu, ["/b/imu", "/a/imu"]);
        assert_eq!(swapped.emg[1], "/a/emg");
        for bad in [
            "/a,/b,/c",
            "/a,/b,/c,/d,/e",
            "/a,b,/c,/d",
            "/a,/b,/c,",
            "/a,/a,/b,/c",
        ] {
            let err = bad.parse::<BagTopics>().unwrap_err();
            assert!(err.contains("UPPER_IMU,FOREARM_IMU"), "{bad}: {err}");
        }
        assert_eq!("si".parse::<ImuUnits>(), Ok(ImuUnits::Si));
        assert!("SI".parse::<ImuUnits>().unwrap_err().contains("`myo`"));
    }

    #[test]
    fn myo_units_become_radians_and_si_accelerations_become_g() {
        let v = [180.0, 0.0, -90.0, 0.5, 0.0, 1.0];
        let myo = ImuUnits::Myo.to_frame(v);
        assert_eq!(
            myo,
            [
                std::f64::consts::PI,
                0.0,
                -std::f64::consts::FRAC_PI_2,
                0.5,
                0.0,
                1.0
            ]
        );
        let si = ImuUnits::Si.to_frame([1.0, 2.0, 3.0, 0.0, 0.0, STANDARD_GRAVITY]);
        assert_eq!(si, [1.0, 2.0, 3.0, 0.0, 0.0, 1.0]);
    }
}
