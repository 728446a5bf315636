//! The rosbag2 (MCAP) reader: on small files written and read back by the PyPI packages `mcap` and
//! `mcap-ros2-support` (tools/reference/generate_rosbag.py), in each chunk compression, with a
//! topic to skip and one with the wrong schema; on truncated and corrupted copies of them; and on
//! the shared real recordings (skipped, with a message, when they are not there).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use reachcast_datasets::myo::{Stream, assemble};
use reachcast_datasets::rosbag::ros2msg::MessageDefinition;
use reachcast_datasets::rosbag::{
    BagTopics, IMU_FIELDS, ImuUnits, RosbagError, bag_classes, find_bags, load_bag, read_streams,
};
use reachcast_datasets::{OpenError, RecordingFormat, open};
use reachcast_motion::Armband;
use serde_json::Value;

const FILES: [&str; 3] = [
    "synthetic_deg45_zstd.mcap",
    "synthetic_deg90_lz4.mcap",
    "synthetic_deg135_plain.mcap",
];

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/reference/fixtures/rosbag")
}

fn expected() -> Value {
    let text = std::fs::read_to_string(fixtures().join("expected.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn bytes(name: &str) -> Vec<u8> {
    std::fs::read(fixtures().join(name)).unwrap()
}

/// `value` at the dotted `path` of a message's decoded fields.
fn at<'a>(fields: &'a Value, path: &str) -> &'a Value {
    path.split('.').fold(fields, |v, part| &v[part])
}

/// The reference's samples of one topic, in log-time order: (s, values at `paths`).
fn reference(file: &Value, topic: &str, paths: &[&str]) -> Vec<(f64, Vec<f64>)> {
    let mut samples: Vec<(u64, Vec<f64>)> = file["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["topic"] == topic)
        .map(|m| {
            let values = paths
                .iter()
                .flat_map(|p| match at(&m["fields"], p) {
                    Value::Array(a) => a.iter().map(|x| x.as_f64().unwrap()).collect(),
                    x => vec![x.as_f64().unwrap()],
                })
                .collect();
            (m["log_time"].as_u64().unwrap(), values)
        })
        .collect();
    samples.sort_by_key(|s| s.0);
    samples
        .into_iter()
        .map(|(t, v)| (t as f64 * 1e-9, v))
        .collect()
}

/// The reference's four streams of a file in the frames' units (the driver's deg/s to rad/s).
fn reference_streams(file: &Value, topics: &BagTopics) -> ([Stream<6>; 2], [Stream<8>; 2]) {
    let imu = |topic: &str| {
        let samples = reference(file, topic, &IMU_FIELDS);
        Stream {
            t: samples.iter().map(|s| s.0).collect(),
            values: samples
                .iter()
                .map(|s| core::array::from_fn(|i| if i < 3 { s.1[i].to_radians() } else { s.1[i] }))
                .collect(),
        }
    };
    let emg = |topic: &str| {
        let samples = reference(file, topic, &["data"]);
        Stream {
            t: samples.iter().map(|s| s.0).collect(),
            values: samples
                .iter()
                .map(|s| s.1.as_slice().try_into().unwrap())
                .collect(),
        }
    };
    (
        [imu(&topics.imu[0]), imu(&topics.imu[1])],
        [emg(&topics.emg[0]), emg(&topics.emg[1])],
    )
}

#[test]
fn every_compression_decodes_as_the_reference_reads_it() {
    let expected = expected();
    let topics = BagTopics::default();
    let mut compressions = Vec::new();
    for name in FILES {
        let file = &expected["files"][name];
        compressions.push(file["compression"].as_str().unwrap().to_owned());
        let sut = read_streams(&bytes(name), name, &topics).unwrap();
        let (imu, emg) = reference_streams(file, &topics);
        for band in 0..2 {
            let counts = &file["message_counts"];
            assert_eq!(
                sut.imu[band].t.len() as u64,
                counts[&topics.imu[band]].as_u64().unwrap(),
                "{name}: {}",
                topics.imu[band]
            );
            assert_eq!(
                sut.emg[band].t.len() as u64,
                counts[&topics.emg[band]].as_u64().unwrap(),
                "{name}: {}",
                topics.emg[band]
            );
        }
        // Times from the same integers, values from the same bytes: equal, not close.
        assert_eq!(sut.imu, imu, "{name}");
        assert_eq!(sut.emg, emg, "{name}");
    }
    assert_eq!(compressions, ["zstd", "lz4", ""]);
}

#[test]
fn si_units_are_converted_to_the_frames_units() {
    let name = FILES[0];
    let myo = read_streams(&bytes(name), name, &BagTopics::default()).unwrap();
    let si_topics = BagTopics {
        imu_units: ImuUnits::Si,
        ..BagTopics::default()
    };
    let si = read_streams(&bytes(name), name, &si_topics).unwrap();
    let (first_myo, first_si) = (myo.imu[0].values[10], si.imu[0].values[10]);
    for i in 0..3 {
        // Angular velocity: deg/s were turned into rad/s; SI rad/s are kept.
        assert!((first_si[i].to_radians() - first_myo[i]).abs() < 1e-15);
        // Acceleration: g are kept; SI m/s² are divided by standard gravity.
        assert!((first_si[i + 3] * 9.806_65 - first_myo[i + 3]).abs() < 1e-12);
    }
    assert_eq!(myo.emg, si.emg);
}

#[test]
fn the_session_is_the_shared_assembler_over_the_reference_samples() {
    let expected = expected();
    let topics = BagTopics::default();
    for (k, name) in FILES.into_iter().enumerate() {
        let classes = vec!["45".to_owned(), "90".to_owned(), "135".to_owned()];
        let sut = load_bag(&bytes(name), name, &topics, "H", 7, classes.clone(), k).unwrap();
        let (imu, emg) = reference_streams(&expected["files"][name], &topics);
        let frames = assemble(&imu, &emg).unwrap();
        assert_eq!(sut.frames, frames, "{name}");
        assert_eq!(sut.classes, classes);
        assert_eq!(sut.movement_class, Some(k));
        assert_eq!((sut.subject.as_str(), sut.session), ("H", 7));
        // 2 s of recording (1 s uncompressed) less the ends the four streams do not share.
        let seconds = if k == 2 { 1.0 } else { 2.0 };
        let n = sut.frames.len() as f64;
        assert!(
            (seconds * 100.0 - 5.0..=seconds * 100.0).contains(&n),
            "{name}: {n} frames"
        );
    }
}

/// Every message of every topic (the skipped /rosout included) decoded by the generic reader from
/// the schema the file embeds, against the reference's decoding: the walk over strings, nested
/// headers and sequences lands on the same bytes the reference reads.
#[test]
fn the_cdr_decoder_reads_every_topic_as_the_reference() {
    let expected = expected();
    let paths: HashMap<&str, Vec<&str>> = HashMap::from([
        (
            "sensor_msgs/msg/Imu",
            [
                "header.stamp.sec",
                "header.stamp.nanosec",
                "orientation.x",
                "orientation.y",
                "orientation.z",
                "orientation.w",
            ]
            .into_iter()
            .chain(IMU_FIELDS)
            .collect(),
        ),
        ("ros_myo_interfaces/msg/EmgArray", vec!["data"]),
        (
            "rcl_interfaces/msg/Log",
            vec!["stamp.sec", "stamp.nanosec", "level", "line"],
        ),
    ]);
    let mut decoded: HashMap<String, usize> = HashMap::new();
    for name in FILES {
        let file = &expected["files"][name];
        let bytes = bytes(name);
        let mut reference_messages = file["messages"].as_array().unwrap().iter();
        for message in mcap::MessageStream::new(&bytes).unwrap() {
            let message = message.unwrap();
            let schema = message.channel.schema.as_ref().unwrap();
            let definition =
                MessageDefinition::parse(&schema.name, std::str::from_utf8(&schema.data).unwrap())
                    .unwrap();
            let wanted = &paths[schema.name.as_str()];
            let values = definition
                .reader(wanted)
                .unwrap()
                .read(&message.data)
                .unwrap();
            let reference = reference_messages.next().unwrap();
            assert_eq!(reference["topic"], message.channel.topic.as_str());
            assert_eq!(reference["log_time"], message.log_time);
            for (path, got) in wanted.iter().zip(&values) {
                let want: Vec<f64> = match at(&reference["fields"], path) {
                    Value::Array(a) => a.iter().map(|x| x.as_f64().unwrap()).collect(),
                    x => vec![x.as_f64().unwrap()],
                };
                assert_eq!(got, &want, "{name}: {} {path}", message.channel.topic);
            }
            *decoded.entry(schema.name.clone()).or_default() += 1;
        }
        assert!(reference_messages.next().is_none(), "{name}");
    }
    assert_eq!(decoded["rcl_interfaces/msg/Log"], 3);
    assert_eq!(decoded["sensor_msgs/msg/Imu"], 500);
    assert_eq!(decoded["ros_myo_interfaces/msg/EmgArray"], 2000);
}

#[test]
fn a_topic_with_the_wrong_schema_is_an_error_naming_it() {
    let err = read_streams(
        &bytes("wrong_schema.mcap"),
        "wrong_schema.mcap",
        &BagTopics::default(),
    )
    .unwrap_err();
    let RosbagError::UnexpectedType { topic, found, .. } = &err else {
        panic!("{err}");
    };
    assert_eq!(topic, "/RU_myo/imu");
    assert!(found.contains("std_msgs/msg/String"), "{found}");
    let message = err.to_string();
    assert!(
        message.starts_with("wrong_schema.mcap: topic /RU_myo/imu:"),
        "{message}"
    );
}

#[test]
fn a_topic_that_is_not_in_the_file_is_an_error_naming_it() {
    let topics = BagTopics {
        emg: ["/RU_myo/emg".into(), "/forearm/emg".into()],
        ..BagTopics::default()
    };
    let err = read_streams(&bytes(FILES[0]), FILES[0], &topics).unwrap_err();
    assert!(
        matches!(&err, RosbagError::MissingTopic { topic, .. } if topic == "/forearm/emg"),
        "{err}"
    );
}

#[test]
fn swapped_topics_swap_the_armbands() {
    let name = FILES[1];
    let default = read_streams(&bytes(name), name, &BagTopics::default()).unwrap();
    let swapped = read_streams(
        &bytes(name),
        name,
        &BagTopics {
            imu: ["/RL_myo/imu".into(), "/RU_myo/imu".into()],
            emg: ["/RL_myo/emg".into(), "/RU_myo/emg".into()],
            imu_units: ImuUnits::Myo,
        },
    )
    .unwrap();
    assert_eq!(swapped.imu[0], default.imu[1]);
    assert_eq!(swapped.emg[1], default.emg[0]);
}

/// A file cut anywhere is an error naming the file and an offset inside what is left, never a
/// panic and never a session made of part of it.
#[test]
fn a_truncated_file_is_damaged_at_an_offset_inside_it() {
    for name in FILES {
        let whole = bytes(name);
        let cuts = (0..whole.len()).step_by(whole.len() / 97).chain([
            7,
            8,
            9,
            16,
            whole.len() - 9,
            whole.len() - 1,
        ]);
        for cut in cuts {
            let err = read_streams(&whole[..cut], name, &BagTopics::default()).unwrap_err();
            let RosbagError::Damaged { offset, path, .. } = &err else {
                panic!("{name} cut at {cut}: {err}");
            };
            assert_eq!(path, name);
            assert!(*offset as usize <= cut, "{name} cut at {cut}: {err}");
        }
    }
}

/// The top-level records of an MCAP file: (offset, opcode, body range).
fn records(bytes: &[u8]) -> Vec<(usize, u8, std::ops::Range<usize>)> {
    let mut out = Vec::new();
    let mut offset = 8;
    while offset + 9 <= bytes.len() - 8 {
        let length = u64::from_le_bytes(bytes[offset + 1..offset + 9].try_into().unwrap()) as usize;
        out.push((offset, bytes[offset], offset + 9..offset + 9 + length));
        offset += 9 + length;
    }
    out
}

/// A byte changed inside a chunk breaks its decompression or its CRC: an error at the chunk's
/// offset, before any of its records is used. A changed byte elsewhere (a message index, the
/// summary) may go unnoticed, since the reader does not need those records; it must never panic.
#[test]
fn a_corrupted_byte_in_a_chunk_is_damage_at_the_chunk() {
    const CHUNK: u8 = 0x06;
    for name in FILES {
        let whole = bytes(name);
        let chunks: Vec<_> = records(&whole)
            .into_iter()
            .filter(|r| r.1 == CHUNK)
            .collect();
        assert!(chunks.len() >= 4, "{name}");
        let mut in_chunks = 0;
        for position in (8..whole.len() - 8).step_by(whole.len() / 211) {
            let mut copy = whole.clone();
            copy[position] ^= 0x5a;
            let result = read_streams(&copy, name, &BagTopics::default());
            // The chunk's records, past its header's 3 u64, u32 CRC, compression string and u64 length.
            let Some((offset, _, body)) = chunks.iter().find(|c| c.2.contains(&position)) else {
                continue;
            };
            let compression_len =
                u32::from_le_bytes(whole[body.start + 28..body.start + 32].try_into().unwrap());
            if position < body.start + 40 + compression_len as usize {
                continue;
            }
            in_chunks += 1;
            match result {
                Err(RosbagError::Damaged { offset: at, .. }) => {
                    assert_eq!(at as usize, *offset, "{name}: flip at {position}")
                }
                other => panic!("{name}: flip at {position}: {other:?}"),
            }
        }
        assert!(in_chunks > 50, "{name}: {in_chunks} flips in chunks");
    }
}

/// Records the reader does not need are stepped over unparsed: an attachment too short for its
/// CRC (which the `mcap` crate's parser would slice out of bounds on) changes nothing.
#[test]
fn a_damaged_record_the_reader_does_not_need_is_stepped_over() {
    let whole = bytes(FILES[2]);
    let (_, _, header) = records(&whole)[0].clone();
    // log_time, create_time, empty name and media type, data_len 0, and no CRC.
    let body = [0u8; 8 + 8 + 4 + 4 + 8];
    let mut attachment = vec![0x09];
    attachment.extend_from_slice(&(body.len() as u64).to_le_bytes());
    attachment.extend_from_slice(&body);
    let mut copy = whole[..header.end].to_vec();
    copy.extend_from_slice(&attachment);
    copy.extend_from_slice(&whole[header.end..]);
    let topics = BagTopics::default();
    assert_eq!(
        read_streams(&copy, FILES[2], &topics).unwrap(),
        read_streams(&whole, FILES[2], &topics).unwrap()
    );
}

/// A chunk header claiming an absurd uncompressed size is damage, not an allocation of that size.
#[test]
fn a_chunk_claiming_a_huge_size_is_damage_not_an_allocation() {
    for name in FILES {
        let mut copy = bytes(name);
        let (offset, _, body) = records(&copy).into_iter().find(|r| r.1 == 0x06).unwrap();
        // uncompressed_size is the third u64 of the chunk header.
        copy[body.start + 16 + 7] = 0x40;
        let err = read_streams(&copy, name, &BagTopics::default()).unwrap_err();
        assert!(
            matches!(err, RosbagError::Damaged { offset: at, .. } if at as usize == offset),
            "{name}: {err}"
        );
    }
}

#[test]
fn a_file_and_a_folder_open_as_rosbag_sessions() {
    let one = open(fixtures().join(FILES[1])).unwrap();
    assert_eq!(one.format, RecordingFormat::Rosbag);
    assert_eq!(one.sessions.len(), 1);
    assert_eq!(one.sessions[0].classes, ["90"]);

    let dir = tempdir("folder");
    for name in FILES {
        std::fs::copy(fixtures().join(name), dir.join(name)).unwrap();
    }
    let all = open(&dir).unwrap();
    assert_eq!(all.format, RecordingFormat::Rosbag);
    let classes: Vec<Option<usize>> = all.sessions.iter().map(|s| s.movement_class).collect();
    // Sessions in file-name order (deg135, deg45, deg90), classes in numeric order.
    assert_eq!(all.sessions[0].classes, ["45", "90", "135"]);
    assert_eq!(classes, [Some(2), Some(0), Some(1)]);
    let folder = dir.file_name().unwrap().to_str().unwrap();
    assert!(all.sessions.iter().all(|s| s.subject == folder));

    std::fs::copy(
        fixtures().join("wrong_schema.mcap"),
        dir.join("wrong_deg0.mcap"),
    )
    .unwrap();
    let err = open(&dir).unwrap_err();
    assert!(matches!(err, OpenError::Rosbag(_)), "{err}");
    assert!(err.to_string().contains("wrong_deg0.mcap"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bag_whose_name_gives_no_class_is_refused_with_the_pattern() {
    let (classes, index) = bag_classes(&[
        PathBuf::from("a/H_r1deg180h0.mcap"),
        PathBuf::from("a/H_r1deg22h1.mcap"),
        PathBuf::from("a/H_r2deg180h0.mcap"),
    ])
    .unwrap();
    assert_eq!(classes, ["22", "180"]);
    assert_eq!(index, [1, 0, 1]);
    let err = bag_classes(&[PathBuf::from("a/reach.mcap")]).unwrap_err();
    assert!(err.to_string().contains("deg<angle>"), "{err}");
}

fn tempdir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "reachcast-rosbag-{tag}-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn real_franka_recordings_load_with_classes_and_rates() {
    let Some(dir) = reachcast_tests::shared_data("myo-franka-9dir") else {
        return;
    };
    let bags = find_bags(&dir).unwrap();
    assert_eq!(bags.len(), 54);
    let (classes, _) = bag_classes(&bags).unwrap();
    assert_eq!(
        classes,
        ["0", "22", "45", "67", "90", "112", "135", "157", "180"]
    );
    let topics = BagTopics::default();
    for bag in bags.iter().step_by(9) {
        let name = bag.display().to_string();
        let whole = std::fs::read(bag).unwrap();
        let streams = read_streams(&whole, &name, &topics).unwrap();
        let rate = |t: &[f64]| (t.len() - 1) as f64 / (t[t.len() - 1] - t[0]);
        for band in 0..2 {
            let (imu, emg) = (rate(&streams.imu[band].t), rate(&streams.emg[band].t));
            assert!((45.0..55.0).contains(&imu), "{name}: IMU at {imu} Hz");
            assert!((190.0..210.0).contains(&emg), "{name}: EMG at {emg} Hz");
        }
        let session = load_bag(&whole, &name, &topics, "H", 0, classes.clone(), 0).unwrap();
        for band in Armband::ALL {
            let mut g: Vec<f64> = session
                .frames
                .iter()
                .map(|f| f[band.accel()].iter().map(|a| a * a).sum::<f64>().sqrt())
                .collect();
            g.sort_by(f64::total_cmp);
            let median = g[g.len() / 2];
            assert!(
                (0.9..1.1).contains(&median),
                "{name}: |a| median {median} g"
            );
        }
    }
}
