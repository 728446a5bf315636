//! Sessions as MCAP files of reachcast's own topics, read back frame for frame.
//!
//! `reachcast export --format mcap` writes a session with the topics and types the ROS 2 bridge
//! publishes live (`sensor_msgs/msg/Imu` per armband in SI units, `reachcast_msgs/msg/Emg` with
//! the frame's envelopes), its protocol as `reachcast_msgs/msg/Trial` messages, and what frames
//! cannot say (subject, session, rate, class names, one-class recordings, the format it came from)
//! in a metadata record named [`SESSION_METADATA`], written ahead of every message. Such a file
//! is read here without the re-timing and envelopes of a raw recording: its messages already are
//! frames, so a session written and read back is the session again (accelerations to within the
//! rounding of one multiplication by g, which a second round trip no longer changes).

use std::collections::{BTreeMap, HashMap, HashSet};
use std::ops::Range;

use mcap::records::Record;
use reachcast_motion::{Armband, CHANNELS, Frame};

use super::records::walk;
use super::ros2msg::{FieldReader, MessageDefinition};
use super::{
    Expected, IMU_FIELDS, IMU_TYPE, ImuUnits, RosbagError, Schemas, decode, field_reader, walked,
};
use crate::folder::RecordingFormat;
use crate::session::{Session, Trial};

/// The metadata record's name.
pub const SESSION_METADATA: &str = "reachcast_session";

/// The armbands' IMU topics, upper arm first.
pub const IMU_TOPICS: [&str; 2] = ["/reachcast/upper_arm/imu", "/reachcast/forearm/imu"];

/// The frames' sEMG envelopes.
pub const EMG_TOPIC: &str = "/reachcast/emg";

/// Its type.
pub const EMG_TYPE: &str = "reachcast_msgs/msg/Emg";

/// The protocol: one message per trial.
pub const TRIAL_TOPIC: &str = "/reachcast/trial";

/// Its type.
pub const TRIAL_TYPE: &str = "reachcast_msgs/msg/Trial";

/// The fields of an Emg message read, in the order they are used.
const EMG_FIELDS: [&str; 4] = [
    "header.stamp.sec",
    "header.stamp.nanosec",
    "seq",
    "envelope",
];

/// The fields of a Trial message read.
const TRIAL_FIELDS: [&str; 4] = ["target", "forward", "backward", "cued"];

/// The metadata record of `session`, which was read from a folder of `format`.
pub fn metadata(session: &Session, format: RecordingFormat) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("subject".into(), session.subject.clone()),
        ("session".into(), session.session.to_string()),
        ("sample_rate_hz".into(), session.sample_rate_hz.to_string()),
        (
            "classes".into(),
            serde_json::to_string(&session.classes).expect("strings serialise"),
        ),
        (
            "movement_class".into(),
            session
                .movement_class
                .map_or_else(String::new, |c| c.to_string()),
        ),
        ("format".into(), format.name().to_owned()),
        ("frames".into(), session.frames.len().to_string()),
        ("trials".into(), session.trials.len().to_string()),
    ])
}

/// The session metadata of an MCAP file, when a [`SESSION_METADATA`] record precedes its first
/// schema, channel and message (as the writer puts it); `None` for any other file, damaged ones
/// included (their reader says what is wrong).
pub fn session_metadata(bytes: &[u8]) -> Option<BTreeMap<String, String>> {
    let mut found = None;
    let _ = walk(bytes, |_, record| match record {
        Record::Metadata(m) if m.name == SESSION_METADATA => {
            found = Some(m.metadata);
            Err(())
        }
        Record::Schema { .. } | Record::Channel(_) | Record::Message { .. } => Err(()),
        _ => Ok(()),
    });
    found
}

/// How many frames and trials an export's metadata says it holds: a file that lost messages on
/// the way (a tool that filtered topics, a cut) is refused rather than read as another session.
struct Counts {
    frames: usize,
    trials: usize,
}

/// The session fields of a metadata record, frames and trials empty.
fn session_of(
    metadata: &BTreeMap<String, String>,
) -> Result<(Session, RecordingFormat, Counts), String> {
    let field = |key: &str| {
        metadata
            .get(key)
            .ok_or_else(|| format!("its {SESSION_METADATA} metadata has no `{key}`"))
    };
    let bad = |key: &str, value: &str| format!("{SESSION_METADATA} metadata: `{key}` is {value:?}");
    let number = |key: &str| -> Result<usize, String> {
        let v = field(key)?;
        v.parse().map_err(|_| bad(key, v))
    };
    let classes = field("classes")?;
    let classes: Vec<String> =
        serde_json::from_str(classes).map_err(|_| bad("classes", classes))?;
    let rate = field("sample_rate_hz")?;
    let sample_rate_hz = rate
        .parse::<f64>()
        .ok()
        .filter(|r| r.is_finite() && *r > 0.0)
        .ok_or_else(|| bad("sample_rate_hz", rate))?;
    let movement_class = match field("movement_class")?.as_str() {
        "" => None,
        _ => Some(number("movement_class")?),
    };
    let format = field("format")?;
    let format = format.parse().map_err(|_| bad("format", format))?;
    let session = Session {
        subject: field("subject")?.clone(),
        session: u32::try_from(number("session")?).map_err(|_| bad("session", "too large"))?,
        sample_rate_hz,
        classes,
        movement_class,
        frames: Vec::new(),
        trials: Vec::new(),
    };
    let counts = Counts {
        frames: number("frames")?,
        trials: number("trials")?,
    };
    Ok((session, format, counts))
}

/// `x` as a whole number from 0 to `max`, or why it is not one: what the writer puts in an
/// unsigned integer field, whatever type a file's schema declares for it.
fn whole(x: f64, max: u64, what: &str) -> Result<u64, String> {
    if x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x <= max as f64 {
        Ok(x as u64)
    } else {
        Err(format!(
            "{what} is {x:?}, not a whole number from 0 to {max}"
        ))
    }
}

/// The largest frame number taken: beyond it, `f64` no longer holds every whole number.
const MAX_FRAME: u64 = 1 << 53;

/// One of the topics read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Topic {
    Imu(usize),
    Emg,
    Trial,
}

/// A message's header stamp, ns: the key its frame's three messages are joined by (the values are
/// a stamp's `int32` and `uint32`, which `f64` holds exactly).
fn stamp_ns(sec: f64, nanosec: f64) -> i128 {
    sec as i128 * 1_000_000_000 + nanosec as i128
}

/// Reads the session `bytes` hold (`path` names it in errors) if reachcast exported it
/// ([`session_metadata`]): the metadata record, the three topics of the frames joined by their
/// stamps, and the trials; `Ok(None)` for any other MCAP file.
pub fn read_export(
    bytes: &[u8],
    path: &str,
) -> Result<Option<(Session, RecordingFormat)>, RosbagError> {
    let refused = |reason: String| RosbagError::Export {
        path: path.into(),
        reason,
    };
    let Some(metadata) = session_metadata(bytes) else {
        return Ok(None);
    };
    let (mut session, format, counts) = session_of(&metadata).map_err(refused)?;
    let mut schemas: Schemas = HashMap::new();
    let mut definitions: HashMap<u16, MessageDefinition> = HashMap::new();
    let mut channels: HashMap<u16, (Topic, FieldReader)> = HashMap::new();
    // Per armband, (stamp, offset, gyro and acceleration in the frames' units).
    let mut imu: [Vec<(i128, u64, [f64; 6])>; 2] = Default::default();
    // (seq, stamp, offset, envelopes).
    let mut emg: Vec<(u64, i128, u64, [f64; 16])> = Vec::new();
    let mut trials: Vec<(u64, Trial)> = Vec::new();
    let result = walk(bytes, |offset, record| {
        match record {
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(channel) if !channels.contains_key(&channel.id) => {
                let (topic, expected) = match channel.topic.as_str() {
                    t if t == IMU_TOPICS[0] || t == IMU_TOPICS[1] => (
                        Topic::Imu(usize::from(t == IMU_TOPICS[1])),
                        Expected::named(IMU_TYPE, &IMU_STAMPED),
                    ),
                    EMG_TOPIC => (Topic::Emg, Expected::named(EMG_TYPE, &EMG_FIELDS)),
                    TRIAL_TOPIC => (Topic::Trial, Expected::named(TRIAL_TYPE, &TRIAL_FIELDS)),
                    _ => return Ok(()),
                };
                let reader = field_reader(path, &channel, &schemas, &mut definitions, &expected)?;
                channels.insert(channel.id, (topic, reader));
            }
            Record::Message { header, data } => {
                let Some((topic, reader)) = channels.get(&header.channel_id) else {
                    return Ok(());
                };
                let name = topic_name(*topic);
                let v = decode(reader, &data, path, offset, name)?;
                let value_error = |reason: String| RosbagError::Value {
                    path: path.into(),
                    offset,
                    topic: name.into(),
                    reason,
                };
                let first = |i: usize| v[i].first().copied().unwrap_or(f64::NAN);
                let whole = |x, max, what: &str| whole(x, max, what).map_err(value_error);
                match *topic {
                    Topic::Imu(band) => {
                        let raw: [f64; 6] = core::array::from_fn(|i| first(i + 2));
                        let values = ImuUnits::Si.checked_frame(raw).map_err(value_error)?;
                        imu[band].push((stamp_ns(first(0), first(1)), offset, values));
                    }
                    Topic::Emg => {
                        let envelope: [f64; 16] = v[3]
                            .as_slice()
                            .try_into()
                            .map_err(|_| value_error(format!("{} envelopes", v[3].len())))?;
                        if let Some(x) = envelope.iter().find(|x| !x.is_finite() || **x < 0.0) {
                            return Err(value_error(format!("an envelope of {x}")));
                        }
                        let seq = whole(first(2), MAX_FRAME, "seq")?;
                        emg.push((seq, stamp_ns(first(0), first(1)), offset, envelope));
                    }
                    Topic::Trial => {
                        let class = whole(first(0), u64::from(u32::MAX), "target")? as usize;
                        let span = |i: usize, field: &str| match v[i].as_slice() {
                            [] => Ok(None),
                            [start, end] => {
                                let start = whole(*start, MAX_FRAME, field)? as usize;
                                Ok(Some(start..whole(*end, MAX_FRAME, field)? as usize))
                            }
                            other => Err(value_error(format!(
                                "{field} has {} values; a span has 2, or none when unknown",
                                other.len()
                            ))),
                        };
                        let trial = Trial {
                            class,
                            forward: span(1, "forward")?,
                            backward: span(2, "backward")?,
                            cued: span(3, "cued")?,
                        };
                        trials.push((header.sequence.into(), trial));
                    }
                }
            }
            _ => {}
        }
        Ok(())
    });
    walked(result, path)?;
    session.frames = join(path, imu, emg)?;
    for (what, held, said) in [
        ("frames", session.frames.len(), counts.frames),
        ("trials", trials.len(), counts.trials),
    ] {
        if held != said {
            return Err(refused(format!(
                "{held} {what}, but its metadata says {said}"
            )));
        }
    }
    trials.sort_by_key(|(sequence, _)| *sequence);
    session.trials = trials.into_iter().map(|(_, t)| t).collect();
    session
        .validate()
        .map_err(|e| refused(format!("its protocol: {e}")))?;
    Ok(Some((session, format)))
}

/// The IMU fields read from an exported file: the stamp, then [`IMU_FIELDS`].
const IMU_STAMPED: [&str; 8] = [
    "header.stamp.sec",
    "header.stamp.nanosec",
    IMU_FIELDS[0],
    IMU_FIELDS[1],
    IMU_FIELDS[2],
    IMU_FIELDS[3],
    IMU_FIELDS[4],
    IMU_FIELDS[5],
];

fn topic_name(topic: Topic) -> &'static str {
    match topic {
        Topic::Imu(band) => IMU_TOPICS[band],
        Topic::Emg => EMG_TOPIC,
        Topic::Trial => TRIAL_TOPIC,
    }
}

/// The frames: the Emg messages in frame order (numbered 0, 1, 2, … without a gap), each joined
/// with the two IMU messages of its stamp.
fn join(
    path: &str,
    imu: [Vec<(i128, u64, [f64; 6])>; 2],
    mut emg: Vec<(u64, i128, u64, [f64; 16])>,
) -> Result<Vec<Frame>, RosbagError> {
    let value_error = |topic: &str, offset: u64, reason: String| RosbagError::Value {
        path: path.into(),
        offset,
        topic: topic.into(),
        reason,
    };
    emg.sort_by_key(|e| e.0);
    if let Some((k, e)) = emg.iter().enumerate().find(|(k, e)| e.0 != *k as u64) {
        return Err(value_error(
            EMG_TOPIC,
            e.2,
            format!(
                "frame {} where frame {k} belongs: frames are lost or repeated",
                e.0
            ),
        ));
    }
    let by_stamp = |samples: Vec<(i128, u64, [f64; 6])>, topic: &str| {
        let mut map: HashMap<i128, [f64; 6]> = HashMap::with_capacity(samples.len());
        for (stamp, offset, values) in samples {
            if map.insert(stamp, values).is_some() {
                return Err(value_error(
                    topic,
                    offset,
                    format!("a second message stamped {stamp} ns"),
                ));
            }
        }
        Ok(map)
    };
    for (band, samples) in imu.iter().enumerate() {
        if samples.len() != emg.len() {
            let offset = samples.last().map_or(0, |s| s.1);
            return Err(value_error(
                IMU_TOPICS[band],
                offset,
                format!("{} messages for {} frames", samples.len(), emg.len()),
            ));
        }
    }
    let mut stamps = HashSet::with_capacity(emg.len());
    if let Some(e) = emg.iter().find(|e| !stamps.insert(e.1)) {
        return Err(value_error(
            EMG_TOPIC,
            e.2,
            format!("frame {} has the stamp of another, {} ns", e.0, e.1),
        ));
    }
    let [upper, forearm] = imu;
    let imu = [
        by_stamp(upper, IMU_TOPICS[0])?,
        by_stamp(forearm, IMU_TOPICS[1])?,
    ];
    emg.iter()
        .map(|&(seq, stamp, offset, envelope)| {
            let mut frame = [0.0; CHANNELS];
            for band in Armband::ALL {
                let i = band.index();
                let values = imu[i].get(&stamp).ok_or_else(|| {
                    value_error(
                        IMU_TOPICS[i],
                        offset,
                        format!("no message stamped {stamp} ns, the stamp of frame {seq}"),
                    )
                })?;
                frame[band.gyro()].copy_from_slice(&values[..3]);
                frame[band.accel()].copy_from_slice(&values[3..]);
                frame[band.emg()].copy_from_slice(&envelope[8 * i..8 * (i + 1)]);
            }
            Ok(frame)
        })
        .collect()
}

/// A trial's spans as a Trial message carries them: `[start, end]`, or nothing when unknown.
pub fn span_values(span: &Option<Range<usize>>) -> Vec<u64> {
    span.as_ref()
        .map_or_else(Vec::new, |r| vec![r.start as u64, r.end as u64])
}
