//! Sessions written as MCAP files: read back by reachcast's reader as the session they were, the
//! same file when written again, the replayed stages' messages as the stages made them, and every
//! message as the PyPI `mcap` reader and its ROS 2 decoder (`tools/reference/read_mcap.py`) decode
//! it. That last test is skipped with a message when `REACHCAST_MCAP_PYTHON` does not name a
//! Python with `mcap` and `mcap-ros2-support` (`.ci/run` sets it).

use std::io::Cursor;
use std::process::Command;

use byteorder::LittleEndian;
use proptest::prelude::*;
use reachcast_datasets::rosbag::RosbagError;
use reachcast_datasets::rosbag::export::{SESSION_METADATA, metadata, read_export};
use reachcast_datasets::{RecordingFormat, Session, Trial, class_names};
use reachcast_evaluation::test::record_live;
use reachcast_motion::fsm::{Action, FsmState};
use reachcast_motion::model::Model;
use reachcast_motion::online::{OnlineChain, Stamp};
use reachcast_motion::reduce::ReducerKind;
use reachcast_motion::{Armband, CHANNELS, Frame};
use reachcast_ros2_bridge::bag::{
    FSM_STATUS_TOPIC, PREDICTION_TOPIC, ROBOT_COMMAND_TOPIC, write_session,
};
use reachcast_ros2_bridge::convert::{STANDARD_GRAVITY, state_name};
use reachcast_ros2_bridge::messages::{Emg, FsmStatus, Header, Prediction, RobotCommand};
use reachcast_tests::{shared_data, trained_on_simulation};
use serde::de::DeserializeOwned;
use serde_json::Value;

fn written(session: &Session, format: RecordingFormat, model: Option<&Model>) -> Vec<u8> {
    write_session(Cursor::new(Vec::new()), session, format, model)
        .unwrap()
        .into_inner()
}

/// Frames equal but for accelerations, which may differ by the rounding of one multiplication
/// and division by g: the last bit.
fn assert_frames_match(read: &[Frame], written: &[Frame]) {
    assert_eq!(read.len(), written.len());
    for (k, (a, b)) in read.iter().zip(written).enumerate() {
        for band in Armband::ALL {
            assert_eq!(a[band.gyro()], b[band.gyro()], "frame {k}");
            assert_eq!(a[band.emg()], b[band.emg()], "frame {k}");
            for (x, y) in a[band.accel()].iter().zip(&b[band.accel()]) {
                assert!(
                    (x - y).abs() <= f64::EPSILON * y.abs(),
                    "frame {k}: {x} vs {y}"
                );
            }
        }
    }
}

/// Reads `bytes` back, checks it is `session`, and that writing what was read gives `bytes` again.
fn assert_round_trip(session: &Session, format: RecordingFormat, bytes: &[u8]) {
    let (read, read_format) = read_export(bytes, "written.mcap").unwrap().unwrap();
    assert_eq!(read_format, format);
    assert_eq!(read.subject, session.subject);
    assert_eq!(read.session, session.session);
    assert_eq!(read.sample_rate_hz, session.sample_rate_hz);
    assert_eq!(read.classes, session.classes);
    assert_eq!(read.movement_class, session.movement_class);
    assert_eq!(read.trials, session.trials);
    assert_frames_match(&read.frames, &session.frames);
    // MCAP → session → MCAP: the same bytes, and the session read from them is the same exactly.
    let again = written(&read, read_format, None);
    assert!(again == bytes, "a second export differs from the first");
    assert_eq!(read_export(&again, "again.mcap").unwrap().unwrap().0, read);
}

#[test]
fn a_simulated_session_reads_back_as_itself_and_writes_again_to_the_same_bytes() {
    let (_, session) = trained_on_simulation(4, ReducerKind::Fda, 5);
    assert!(session.trials.iter().all(|t| t.forward.is_some()));
    let bytes = written(&session, RecordingFormat::Sessions, None);
    assert_round_trip(&session, RecordingFormat::Sessions, &bytes);

    // A recorded session's cue windows, a trial whose parts are unknown and a one-class recording.
    let mut odd = session.clone();
    odd.trials[0].cued = odd.trials[0]
        .forward
        .clone()
        .map(|r| r.start - 20..r.end + 5);
    odd.trials[1].forward = None;
    odd.trials[1].backward = None;
    odd.movement_class = Some(2);
    let bytes = written(&odd, RecordingFormat::MyoCsv, None);
    assert_round_trip(&odd, RecordingFormat::MyoCsv, &bytes);
}

/// Every message of `topic` in `bytes`, decoded into `M` by the `mcap` crate's reader and the CDR
/// decoder the bridge receives with, in file order.
fn messages<M: DeserializeOwned>(bytes: &[u8], topic: &str) -> Vec<M> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == topic)
        .map(|m| {
            assert_eq!(m.data[..4], [0, 1, 0, 0], "little-endian CDR");
            cdr_encoding::from_bytes::<M, LittleEndian>(&m.data[4..])
                .unwrap()
                .0
        })
        .collect()
}

#[test]
fn a_replayed_session_carries_what_the_live_stages_made_of_every_frame() {
    let (model, mut session) = trained_on_simulation(4, ReducerKind::Fda, 6);
    // A frame the predictor refuses: no prediction, no step for it, as in the processes.
    session.frames[40][3] = f64::NAN;
    let bytes = written(&session, RecordingFormat::Sessions, Some(&model));
    let live = record_live(&model, &session);
    assert!(live.commands.len() >= 8, "{} commands", live.commands.len());
    assert_eq!(live.unpredicted(), 1);

    let predictions: Vec<Prediction> = messages(&bytes, PREDICTION_TOPIC);
    assert_eq!(predictions.len(), session.frames.len() - 1);
    assert!(predictions.iter().all(|p| p.seq != 40));
    let mut chain = OnlineChain::new(&model);
    let mut expected = Vec::new();
    for (k, frame) in session.frames.iter().enumerate() {
        let stamp = Stamp {
            stream: 0,
            seq: k as u64,
        };
        if let Ok(step) = chain.step(stamp, frame) {
            expected.push((k as u64, step));
        }
    }
    for (p, (k, step)) in predictions.iter().zip(&expected) {
        assert_eq!(p.seq, *k);
        assert_eq!(p.p_motion, step.prediction.p_motion);
        assert_eq!(p.posteriors, step.prediction.posteriors[..4]);
        assert_eq!(p.classes, model.classes);
        assert_eq!(
            p.header.stamp.as_nanos(),
            i128::from(p.seq) * 10_000_000,
            "frame k at k / 100 Hz"
        );
    }

    let statuses: Vec<FsmStatus> = messages(&bytes, FSM_STATUS_TOPIC);
    let transitions: Vec<(usize, String, String)> = statuses
        .iter()
        .filter(|s| s.from_state != s.to_state)
        .map(|s| (s.seq as usize, s.from_state.clone(), s.to_state.clone()))
        .collect();
    let name = |s: FsmState| state_name(s).to_owned();
    let expected: Vec<(usize, String, String)> = live
        .transitions
        .iter()
        .map(|&(k, from, to)| (k, name(from), name(to)))
        .collect();
    assert_eq!(transitions, expected);

    let commands: Vec<RobotCommand> = messages(&bytes, ROBOT_COMMAND_TOPIC);
    let targets: Vec<(usize, usize)> = commands
        .iter()
        .filter(|c| c.kind == "GO_TO")
        .map(|c| (c.seq as usize, c.target as usize))
        .collect();
    assert_eq!(targets, live.commands);
    let homes = commands.iter().filter(|c| c.kind == "GO_HOME").count();
    let expected_homes = chain_actions(&model, &session, |a| a == Action::GoHome);
    assert_eq!(homes, expected_homes);

    // Written as it was, the refused frame is refused again when the file is read, as every
    // loader refuses one.
    let err = read_export(&bytes, "replayed.mcap").unwrap_err();
    assert!(
        matches!(&err, RosbagError::Value { topic, reason, .. }
            if topic == "/reachcast/upper_arm/imu" && reason == "linear_acceleration.x is NaN"),
        "{err}"
    );
}

/// The FSM's actions over `session` that `keep` keeps.
fn chain_actions(model: &Model, session: &Session, keep: impl Fn(Action) -> bool) -> usize {
    let mut chain = OnlineChain::new(model);
    (0..session.frames.len())
        .filter_map(|k| {
            let stamp = Stamp {
                stream: 0,
                seq: k as u64,
            };
            chain.step(stamp, &session.frames[k]).ok()
        })
        .filter_map(|step| step.decision.fsm.action)
        .filter(|a| keep(*a))
        .count()
}

#[test]
fn a_damaged_or_contradictory_export_is_an_error_naming_the_file_and_never_a_panic() {
    let (_, session) = trained_on_simulation(4, ReducerKind::Fda, 5);
    let bytes = written(&session, RecordingFormat::Sessions, None);
    for cut in (0..bytes.len()).step_by(bytes.len() / 97) {
        // Cut before its metadata record, a file is no export; after it, a damaged one.
        match read_export(&bytes[..cut], "cut.mcap") {
            Ok(None) => assert!(cut < 200, "cut at {cut} of {}", bytes.len()),
            Ok(Some(_)) => panic!("a file cut at {cut} of {} read", bytes.len()),
            Err(err) => assert!(err.to_string().starts_with("cut.mcap: "), "{err}"),
        }
    }
    // A metadata record that says one frame, or one trial, more than the file holds: the record
    // has no CRC. Its entries are length-prefixed strings.
    let entry = |key: &str, value: &str| -> Vec<u8> {
        let mut out = Vec::new();
        for text in [key, value] {
            out.extend_from_slice(&(text.len() as u32).to_le_bytes());
            out.extend_from_slice(text.as_bytes());
        }
        out
    };
    for (key, held) in [
        ("frames", session.frames.len()),
        ("trials", session.trials.len()),
    ] {
        let (said, more) = (held.to_string(), (held + 1).to_string());
        assert_eq!(said.len(), more.len(), "a replacement of the same length");
        let (was, now) = (entry(key, &said), entry(key, &more));
        let at = bytes.windows(was.len()).position(|w| w == was).unwrap();
        let mut told = bytes.clone();
        told[at..at + was.len()].copy_from_slice(&now);
        let err = read_export(&told, "told.mcap").unwrap_err();
        assert!(matches!(err, RosbagError::Export { .. }), "{err}");
        let expected = format!("{held} {key}, but its metadata says {more}");
        assert!(err.to_string().ends_with(&expected), "{err}");
    }
}

/// `reachcast_msgs/msg/Trial` as a file might declare it, its integers as `float64`.
#[derive(serde::Serialize)]
struct FloatTrial {
    header: Header,
    target: f64,
    target_name: String,
    forward: Vec<f64>,
    backward: Vec<f64>,
    cued: Vec<f64>,
}

const FLOAT_TRIAL: &str = "std_msgs/Header header\nfloat64 target\nstring target_name\n\
float64[] forward\nfloat64[] backward\nfloat64[] cued\n\
================================================================================\n\
MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

fn cdr<M: serde::Serialize>(message: &M) -> Vec<u8> {
    let mut data = vec![0, 1, 0, 0];
    cdr_encoding::to_writer::<_, LittleEndian, _>(&mut data, message).unwrap();
    data
}

/// The small session's export written again message by message with the `mcap` crate's writer:
/// the trial as `trial` gives it, in `FLOAT_TRIAL`'s schema, and every Emg message through `emg`.
fn rewritten(trial: &FloatTrial, emg: impl Fn(Emg) -> Emg) -> Vec<u8> {
    let bytes = written(&small_session(), RecordingFormat::Sessions, None);
    let mut out = mcap::WriteOptions::new()
        .profile("ros2")
        .create(Cursor::new(Vec::new()))
        .unwrap();
    out.write_metadata(&mcap::records::Metadata {
        name: SESSION_METADATA.into(),
        metadata: metadata(&small_session(), RecordingFormat::Sessions),
    })
    .unwrap();
    for message in mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
    {
        let mut message = message.clone();
        match message.channel.topic.as_str() {
            "/reachcast/trial" => {
                let mut channel = (*message.channel).clone();
                let mut schema = (**channel.schema.as_ref().unwrap()).clone();
                schema.data = FLOAT_TRIAL.as_bytes().to_vec().into();
                channel.schema = Some(std::sync::Arc::new(schema));
                message.channel = std::sync::Arc::new(channel);
                message.data = cdr(trial).into();
            }
            "/reachcast/emg" => {
                let decoded: Emg =
                    cdr_encoding::from_bytes::<Emg, LittleEndian>(&message.data[4..])
                        .unwrap()
                        .0;
                message.data = cdr(&emg(decoded)).into();
            }
            _ => {}
        }
        out.write(&message).unwrap();
    }
    out.finish().unwrap();
    out.into_inner().into_inner()
}

#[test]
fn numbers_that_are_not_a_trials_or_a_frames_are_refused_whatever_type_the_schema_gives_them() {
    let trial = |target: f64, forward: Vec<f64>| FloatTrial {
        header: Header::default(),
        target,
        target_name: "S".into(),
        forward,
        backward: vec![4.0, 6.0],
        cued: Vec::new(),
    };
    let same = |e: Emg| e;
    // Whole numbers in another type read as the writer's.
    let (read, _) = read_export(&rewritten(&trial(2.0, vec![1.0, 3.0]), same), "float.mcap")
        .unwrap()
        .unwrap();
    assert_eq!(read.trials, small_session().trials);
    for (bad, says) in [
        (
            trial(2.5, vec![1.0, 3.0]),
            "target is 2.5, not a whole number",
        ),
        (
            trial(-1.0, vec![1.0, 3.0]),
            "target is -1.0, not a whole number",
        ),
        (trial(f64::NAN, vec![1.0, 3.0]), "target is NaN"),
        (trial(2.0, vec![1.0, 1e300]), "forward is 1e300"),
        (trial(2.0, vec![1.0, 3.0, 5.0]), "forward has 3 values"),
    ] {
        let err = read_export(&rewritten(&bad, same), "float.mcap").unwrap_err();
        assert!(
            matches!(&err, RosbagError::Value { topic, .. } if topic == "/reachcast/trial"),
            "{err}"
        );
        assert!(err.to_string().contains(says), "{err}");
    }
    // A class beyond the names, or a span beyond the frames, is the protocol's to refuse.
    let err = read_export(&rewritten(&trial(7.0, vec![1.0, 3.0]), same), "float.mcap").unwrap_err();
    assert!(
        err.to_string().contains("its protocol: trials[0].class"),
        "{err}"
    );
    // Two frames with one stamp: the IMU of one of them would go unread.
    let twice = |mut e: Emg| {
        if e.seq == 3 {
            e.header.stamp.nanosec -= 10_000_000;
        }
        e
    };
    let err =
        read_export(&rewritten(&trial(2.0, vec![1.0, 3.0]), twice), "twice.mcap").unwrap_err();
    assert!(
        err.to_string().contains("frame 3 has the stamp of another"),
        "{err}"
    );
}

#[test]
fn a_real_rosbag_converted_to_an_export_reads_back_as_the_session_it_gave() {
    let Some(dir) = shared_data("myo-franka-9dir") else {
        return;
    };
    let dataset = reachcast_datasets::open(dir.join("H_r1deg45h0.mcap")).unwrap();
    assert_eq!(dataset.format, RecordingFormat::Rosbag);
    let session = &dataset.sessions[0];
    let bytes = written(session, dataset.format, None);
    assert_round_trip(session, RecordingFormat::Rosbag, &bytes);
}

/// What `tools/reference/read_mcap.py` makes of `bytes`, or `None` when no Python has the packages.
fn read_by_the_pypi_package(bytes: &[u8], name: &str) -> Option<Value> {
    let Ok(python) = std::env::var("REACHCAST_MCAP_PYTHON") else {
        eprintln!(
            "skipped: REACHCAST_MCAP_PYTHON is not set (a Python with mcap and mcap-ros2-support)"
        );
        return None;
    };
    let path = std::env::temp_dir().join(format!("reachcast-bag-{}-{name}", std::process::id()));
    std::fs::write(&path, bytes).unwrap();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tools/reference/read_mcap.py"
    );
    let run = Command::new(python)
        .arg(script)
        .arg(&path)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&path);
    assert!(
        run.status.success(),
        "read_mcap.py: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    Some(serde_json::from_slice(&run.stdout).unwrap())
}

#[test]
fn the_pypi_mcap_reader_decodes_every_message_as_it_was_written() {
    let (model, mut session) = trained_on_simulation(4, ReducerKind::Fda, 6);
    session.trials[2].backward = None;
    let bytes = written(&session, RecordingFormat::Sessions, Some(&model));
    let Some(peer) = read_by_the_pypi_package(&bytes, "replayed.mcap") else {
        return;
    };
    assert_eq!(peer["profile"], "ros2");
    let expected: serde_json::Map<String, Value> = metadata(&session, RecordingFormat::Sessions)
        .into_iter()
        .map(|(k, v)| (k, Value::String(v)))
        .collect();
    assert_eq!(
        peer["metadata"]["reachcast_session"],
        Value::Object(expected)
    );
    let topic = |name: &str| &peer["topics"][name];
    let n = session.frames.len();
    let all: usize = peer["topics"]
        .as_object()
        .unwrap()
        .values()
        .map(|t| t["messages"].as_array().unwrap().len())
        .sum();
    assert_eq!(peer["linear_messages"].as_u64(), Some(all as u64));
    for (name, schema, count) in [
        ("/reachcast/upper_arm/imu", "sensor_msgs/msg/Imu", n),
        ("/reachcast/forearm/imu", "sensor_msgs/msg/Imu", n),
        ("/reachcast/emg", "reachcast_msgs/msg/Emg", n),
        (
            "/reachcast/trial",
            "reachcast_msgs/msg/Trial",
            session.trials.len(),
        ),
        ("/reachcast/prediction", "reachcast_msgs/msg/Prediction", n),
        ("/reachcast/fsm_status", "reachcast_msgs/msg/FsmStatus", n),
    ] {
        assert_eq!(topic(name)["schema"], schema, "{name}");
        assert_eq!(topic(name)["schema_encoding"], "ros2msg", "{name}");
        assert_eq!(topic(name)["message_encoding"], "cdr", "{name}");
        let messages = topic(name)["messages"].as_array().unwrap();
        assert_eq!(messages.len(), count, "{name}");
    }
    let field = |m: &Value, path: &str| -> f64 {
        path.split('.')
            .fold(&m["fields"], |v, p| &v[p])
            .as_f64()
            .unwrap_or_else(|| panic!("{path} in {m}"))
    };
    for (band, name) in Armband::ALL.into_iter().zip(["upper_arm", "forearm"]) {
        let messages = topic(&format!("/reachcast/{name}/imu"))["messages"]
            .as_array()
            .unwrap();
        for (k, m) in messages.iter().enumerate() {
            let frame = &session.frames[k];
            assert_eq!(m["log_time"].as_u64(), Some(k as u64 * 10_000_000));
            assert_eq!(
                m["fields"]["header"]["frame_id"],
                format!("reachcast_{name}")
            );
            for (i, axis) in ["x", "y", "z"].into_iter().enumerate() {
                let gyro = field(m, &format!("angular_velocity.{axis}"));
                let accel = field(m, &format!("linear_acceleration.{axis}"));
                assert_eq!(gyro, frame[band.gyro()][i]);
                assert_eq!(accel, frame[band.accel()][i] * STANDARD_GRAVITY);
            }
        }
    }
    let emg = topic("/reachcast/emg")["messages"].as_array().unwrap();
    for (k, m) in emg.iter().enumerate() {
        assert_eq!(m["fields"]["seq"].as_u64(), Some(k as u64));
        let envelope: Vec<f64> = serde_json::from_value(m["fields"]["envelope"].clone()).unwrap();
        let frame = &session.frames[k];
        let both = [
            &frame[Armband::UpperArm.emg()],
            &frame[Armband::Forearm.emg()],
        ]
        .concat();
        assert_eq!(envelope, both);
    }
    let trials = topic("/reachcast/trial")["messages"].as_array().unwrap();
    for (t, m) in session.trials.iter().zip(trials) {
        let span = |r: &Option<std::ops::Range<usize>>| {
            r.as_ref()
                .map_or_else(Vec::new, |r| vec![r.start as u64, r.end as u64])
        };
        let values =
            |key: &str| -> Vec<u64> { serde_json::from_value(m["fields"][key].clone()).unwrap() };
        assert_eq!(m["fields"]["target"].as_u64(), Some(t.class as u64));
        assert_eq!(m["fields"]["target_name"], session.classes[t.class]);
        assert_eq!(values("forward"), span(&t.forward));
        assert_eq!(values("backward"), span(&t.backward));
        assert_eq!(values("cued"), span(&t.cued));
    }
    let live = record_live(&model, &session);
    let commands: Vec<(usize, usize)> = topic("/reachcast/robot_command")["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["fields"]["kind"] == "GO_TO")
        .map(|m| (field(m, "seq") as usize, field(m, "target") as usize))
        .collect();
    assert_eq!(commands, live.commands);
    let predictions = topic("/reachcast/prediction")["messages"]
        .as_array()
        .unwrap();
    let motion = predictions
        .iter()
        .filter(|m| m["fields"]["motion"] == true)
        .count();
    let expected = live
        .intention
        .iter()
        .filter(|i| **i == Some(reachcast_motion::fsm::Intention::Motion))
        .count();
    assert_eq!(motion, expected);
}

/// A small session, 8 frames of distinct values and one trial: the `rosbag` fuzz target's export
/// seed, and the file the property below edits.
fn small_session() -> Session {
    Session {
        subject: "s1".into(),
        session: 0,
        sample_rate_hz: 100.0,
        classes: class_names(4),
        movement_class: None,
        frames: (0..8)
            .map(|i| std::array::from_fn(|c| (i * CHANNELS + c) as f64 * 0.37))
            .collect(),
        trials: vec![Trial {
            class: 2,
            forward: Some(1..3),
            backward: Some(4..6),
            cued: None,
        }],
    }
}

/// The fuzz target's seed, relative to the repository.
const EXPORT_SEED: &str = "fuzz/corpus/rosbag/seed_export.mcap";

#[test]
fn the_fuzz_targets_export_seed_is_the_small_session_as_written_now() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(EXPORT_SEED);
    let bytes = written(&small_session(), RecordingFormat::Sessions, None);
    if std::env::var_os("REACHCAST_WRITE_SEED").is_some() {
        std::fs::write(&path, &bytes).unwrap();
    }
    assert!(
        std::fs::read(&path).is_ok_and(|seed| seed == bytes),
        "{EXPORT_SEED} is not the writer's output; write it again with \
         REACHCAST_WRITE_SEED=1 cargo test -p reachcast-ros2-bridge --test bag seed"
    );
    assert_round_trip(&small_session(), RecordingFormat::Sessions, &bytes);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn an_edited_export_is_read_or_refused_without_panic(
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
        cut in prop::option::of(any::<prop::sample::Index>()),
    ) {
        let mut bytes = written(&small_session(), RecordingFormat::Sessions, None);
        for (at, byte) in edits {
            let i = at.index(bytes.len());
            bytes[i] = byte;
        }
        if let Some(cut) = cut {
            bytes.truncate(cut.index(bytes.len()));
        }
        if let Ok(Some((session, _))) = read_export(&bytes, "twin.mcap") {
            prop_assert_eq!(session.validate(), Ok(()));
            prop_assert!(session.frames.iter().flatten().all(|x| x.is_finite()));
        }
    }
}
