//! The twins of the `session_file`, `myo_csv` and `rosbag` fuzz targets, run by `cargo test`:
//! structured edits of small valid files (cut, flipped or inserted bytes, hostile field values,
//! repeated or dropped rows and header keys) never panic the parsers, and the edits that leave a
//! file valid leave it readable.

#[path = "../../fuzz/twins/edits.rs"]
mod edits;

use edits::{HOSTILE_VALUES, apply, edits};
use proptest::prelude::*;
use proptest::sample::select;
use reachcast_datasets::format::{FormatError, read_session_from, write_session_to};
use reachcast_datasets::myo::{MAX_GAP_S, MyoError, Stream, parse_emg, parse_imu};
use reachcast_datasets::rosbag::{BagTopics, read_streams};
use reachcast_datasets::{Session, Trial, class_names};
use reachcast_motion::CHANNELS;

/// Frames of the small session.
const FRAMES: usize = 8;

/// Cases per property: the twins together stay within a few seconds of `cargo test`.
const CASES: u32 = 256;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: CASES,
        ..ProptestConfig::default()
    }
}

/// A small valid session file: 8 frames of distinct values, one trial.
fn session_text() -> String {
    let session = Session {
        subject: "s1".into(),
        session: 0,
        sample_rate_hz: 100.0,
        classes: class_names(4),
        movement_class: None,
        frames: (0..FRAMES)
            .map(|i| std::array::from_fn(|c| (i * CHANNELS + c) as f64 * 0.37 - 3.0))
            .collect(),
        trials: vec![Trial {
            class: 2,
            forward: Some(1..3),
            backward: Some(4..6),
            cued: None,
        }],
    };
    let mut out = Vec::new();
    write_session_to(&session, &mut out).unwrap();
    String::from_utf8(out).unwrap()
}

fn read_session(text: &[u8]) -> Result<Session, FormatError> {
    read_session_from(text, "twin.session.csv")
}

/// The header's keys, as the writer spells them.
const HEADER_KEYS: [&str; 9] = [
    "format",
    "version",
    "subject",
    "session",
    "sample_rate_hz",
    "classes",
    "movement_class",
    "frames",
    "trials",
];

/// The session file with the header's `key` given the JSON `value`, or dropped (`None`).
fn with_header_key(text: &str, key: &str, value: Option<serde_json::Value>) -> String {
    let (first, rest) = text.split_once('\n').unwrap();
    let mut header: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(&first[2..]).unwrap();
    match value {
        Some(value) => header.insert(key.into(), value),
        None => header.remove(key),
    };
    format!("# {}\n{rest}", serde_json::Value::Object(header))
}

/// A hostile value as JSON: a number where it is one JSON can hold, else a string.
fn json_value(text: &str) -> serde_json::Value {
    serde_json::from_str::<serde_json::Number>(text)
        .map_or_else(|_| text.into(), serde_json::Value::Number)
}

/// Replaces field `column` of line `line` (0-based) of a CSV text.
fn with_field(text: &str, line: usize, column: usize, value: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let mut fields: Vec<&str> = lines[line].split(',').collect();
    fields[column] = value;
    lines[line] = fields.join(",");
    lines.join("\n") + "\n"
}

/// The finite number `text` reads as, if it is one.
fn finite(text: &str) -> Option<f64> {
    text.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn an_edited_session_file_is_read_or_refused_without_panic(edits in edits()) {
        let text = apply(session_text().as_bytes(), &edits);
        if let Ok(session) = read_session(&text) {
            prop_assert!(session.frames.iter().flatten().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn a_hostile_field_in_a_row_is_refused_naming_its_line_unless_it_is_a_finite_number(
        row in 0..FRAMES,
        column in 0..=CHANNELS,
        value in select(&HOSTILE_VALUES[..]),
    ) {
        let text = with_field(&session_text(), row + 2, column, value);
        let rate = 100.0;
        let valid = finite(value).filter(|v| column > 0 || (v - row as f64 / rate).abs() <= 0.5 / rate);
        match (read_session(text.as_bytes()), valid) {
            (Ok(session), Some(v)) if column > 0 => prop_assert_eq!(session.frames[row][column - 1], v),
            (Ok(_), Some(_)) => {}
            (Err(FormatError::Row { line, .. }), None) => prop_assert_eq!(line, row as u64 + 3),
            (other, _) => prop_assert!(false, "{value:?} at row {row}, column {column}: {other:?}"),
        }
    }

    #[test]
    fn a_hostile_header_value_is_refused_or_read_without_panic(
        key in select(&HEADER_KEYS[..]),
        value in select(&HOSTILE_VALUES[..]),
    ) {
        let _ = read_session(with_header_key(&session_text(), key, Some(json_value(value))).as_bytes());
        for shape in [serde_json::json!(null), serde_json::json!([]), serde_json::json!({})] {
            let _ = read_session(with_header_key(&session_text(), key, Some(shape)).as_bytes());
        }
    }

}

#[test]
fn a_dropped_header_key_is_refused_unless_it_is_optional() {
    for key in HEADER_KEYS {
        let result = read_session(with_header_key(&session_text(), key, None).as_bytes());
        if key == "movement_class" {
            assert!(result.is_ok(), "{result:?}");
        } else {
            assert!(
                matches!(result, Err(FormatError::Header { .. })),
                "{key}: {result:?}"
            );
        }
    }
}

#[test]
fn a_repeated_or_dropped_row_is_refused() {
    let text = session_text();
    for row in 0..FRAMES {
        for repeat in [false, true] {
            let mut lines: Vec<&str> = text.lines().collect();
            if repeat {
                lines.insert(row + 2, lines[row + 2]);
            } else {
                lines.remove(row + 2);
            }
            let result = read_session((lines.join("\n") + "\n").as_bytes());
            assert!(
                matches!(
                    result,
                    Err(FormatError::Row { .. } | FormatError::FrameCount { .. })
                ),
                "row {row}, repeated {repeat}: {result:?}"
            );
        }
    }
}

#[test]
fn a_repeated_header_key_is_refused() {
    let text = session_text();
    let repeated = text.replacen("{\"format\"", "{\"version\":1,\"format\"", 1);
    assert!(matches!(
        read_session(repeated.as_bytes()),
        Err(FormatError::Header { reason, .. }) if reason.contains("duplicate field `version`")
    ));
}

/// The IMU columns of the real recordings (a flattened `sensor_msgs/Imu`).
const IMU_HEADER: &str = "time,.header.seq,.header.stamp.secs,.header.stamp.nsecs,.header.frame_id,.orientation.x,.orientation.y,.orientation.z,.orientation.w,.orientation_covariance,.angular_velocity.x,.angular_velocity.y,.angular_velocity.z,.angular_velocity_covariance,.linear_acceleration.x,.linear_acceleration.y,.linear_acceleration.z,.linear_acceleration_covariance";

/// Columns of the IMU values the parser reads, in the file's column order.
const IMU_VALUE_COLUMNS: [usize; 6] = [10, 11, 12, 14, 15, 16];

/// Rows of the small Myo files.
const ROWS: usize = 8;

fn stamp(ms: usize) -> String {
    format!(
        "2022/11/28/22:55:{:02}.{:06}",
        17 + ms / 1000,
        (ms % 1000) * 1000
    )
}

/// A small valid IMU file: rows 20 ms apart, covariances as the recordings write them (one
/// field each: no commas inside, so a row splits on `,`).
fn imu_text() -> String {
    let mut text = format!("{IMU_HEADER}\n");
    for i in 0..ROWS {
        let v = i as f64;
        text += &format!(
            "{},{},1700000000,100000000,RU_myo,0.5,0.5,-0.5,0.5,(0.0),{},{},{},(0.0),{},{},{},(0.0)\n",
            stamp(20 * i),
            i + 1,
            -91.875 + v,
            -19.5 - v,
            20.5,
            0.95,
            0.08 * v,
            -0.12
        );
    }
    text
}

/// A small valid EMG file: notifications 10 ms apart, two samples each under one stamp.
fn emg_text() -> String {
    let mut text = String::from("time,.data\n");
    for i in 0..ROWS {
        let tuple: Vec<String> = (0..8)
            .map(|k| (i as i64 * 8 + k - 30).to_string())
            .collect();
        text += &format!("{},\"({})\"\n", stamp(10 * (i / 2)), tuple.join(", "));
    }
    text
}

/// What every stream the parsers return holds.
fn holds<const N: usize>(
    stream: &Stream<N>,
    value_is_valid: impl Fn(f64) -> bool,
) -> Result<(), TestCaseError> {
    prop_assert_eq!(stream.t.len(), stream.values.len());
    prop_assert!(
        stream
            .t
            .windows(2)
            .all(|w| (0.0..=MAX_GAP_S).contains(&(w[1] - w[0])))
    );
    prop_assert!(stream.values.iter().flatten().all(|&v| value_is_valid(v)));
    Ok(())
}

fn is_int8(v: f64) -> bool {
    v.fract() == 0.0 && (-128.0..=127.0).contains(&v)
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn an_edited_myo_file_is_read_or_refused_without_panic(edits in edits(), emg in any::<bool>()) {
        if emg {
            if let Ok(stream) = parse_emg(apply(emg_text().as_bytes(), &edits).as_slice(), "twin-emg.csv") {
                holds(&stream, is_int8)?;
            }
        } else if let Ok(stream) = parse_imu(apply(imu_text().as_bytes(), &edits).as_slice(), "twin-imu.csv") {
            holds(&stream, f64::is_finite)?;
        }
    }

    #[test]
    fn a_hostile_imu_field_is_refused_naming_its_line_unless_the_parser_can_use_it(
        row in 0..ROWS,
        column in 0..18usize,
        value in select(&HOSTILE_VALUES[..]),
    ) {
        let text = with_field(&imu_text(), row + 1, column, value);
        let result = parse_imu(text.as_bytes(), "twin-imu.csv");
        let read = IMU_VALUE_COLUMNS.contains(&column);
        match result {
            Ok(stream) => {
                prop_assert!(column != 0 && (!read || finite(value).is_some()), "{value:?} in column {column} was read");
                prop_assert_eq!(stream.t.len(), ROWS);
            }
            Err(MyoError::Field { line, .. }) => {
                prop_assert!(column == 0 || (read && finite(value).is_none()), "{value:?} in column {column} was refused");
                prop_assert_eq!(line, row as u64 + 2);
            }
            Err(other) => prop_assert!(false, "{value:?} in column {column}: {other}"),
        }
    }

    #[test]
    fn a_hostile_emg_value_is_refused_naming_its_line_unless_it_is_an_int8(
        row in 0..ROWS,
        slot in 0..8usize,
        value in select(&HOSTILE_VALUES[..]),
    ) {
        let text = emg_text();
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        let (stamp, tuple) = lines[row + 1].split_once(',').unwrap();
        let mut values: Vec<&str> = tuple.trim_matches(|c| c == '"' || c == '(' || c == ')').split(", ").collect();
        values[slot] = value;
        lines[row + 1] = format!("{stamp},\"({})\"", values.join(", "));
        let result = parse_emg((lines.join("\n") + "\n").as_bytes(), "twin-emg.csv");
        let expected = value.parse::<i16>().ok().filter(|v| (-128..=127).contains(v));
        match (result, expected) {
            (Ok(stream), Some(v)) => prop_assert_eq!(stream.values[row][slot], f64::from(v)),
            (Err(MyoError::Field { line, .. }), None) => prop_assert_eq!(line, row as u64 + 2),
            (other, _) => prop_assert!(false, "{value:?}: {other:?}"),
        }
    }

    #[test]
    fn a_stamp_is_read_only_with_every_field_in_its_calendar_range(
        date in (prop_oneof![0..=9999i64, any::<i64>()], -1..=13i64, -1..=32i64),
        time in (-1..=24i64, -1..=60i64, prop_oneof![0.0..61.0, any::<f64>()]),
    ) {
        let ((year, month, day), (hour, minute, second)) = (date, time);
        let text = format!("time,.data\n{year}/{month}/{day}/{hour}:{minute}:{second},\"(1, 2, 3, 4, 5, 6, 7, 8)\"\n");
        let valid = (0..=9999).contains(&year)
            && (1..=12).contains(&month)
            && (1..=31).contains(&day)
            && (0..=23).contains(&hour)
            && (0..=59).contains(&minute)
            && (0.0..61.0).contains(&second);
        let result = parse_emg(text.as_bytes(), "twin-emg.csv");
        prop_assert_eq!(result.is_ok(), valid, "{}: {:?}", text, result);
    }

    #[test]
    fn a_repeated_imu_row_or_one_dropped_within_the_gap_limit_still_reads(row in 0..ROWS, repeat in any::<bool>()) {
        let text = imu_text();
        let mut lines: Vec<&str> = text.lines().collect();
        if repeat {
            lines.insert(row + 1, lines[row + 1]);
        } else {
            lines.remove(row + 1);
        }
        let stream = parse_imu((lines.join("\n") + "\n").as_bytes(), "twin-imu.csv").unwrap();
        prop_assert_eq!(stream.t.len(), if repeat { ROWS + 1 } else { ROWS - 1 });
    }
}

#[test]
fn imu_rows_dropped_beyond_the_gap_limit_are_refused_naming_the_line() {
    let text = imu_text();
    let mut lines: Vec<&str> = text.lines().collect();
    // Rows 20 ms apart: dropping five leaves a gap of 120 ms.
    lines.drain(2..7);
    let err = parse_imu((lines.join("\n") + "\n").as_bytes(), "twin-imu.csv").unwrap_err();
    assert!(matches!(err, MyoError::Timing { line: 3, .. }), "{err}");
    assert!(err.to_string().contains("a gap of 120 ms"), "{err}");
}

/// The `rosbag` fuzz target's seeds: a tenth of a second of two Myos, in chunks without
/// compression and with zstd (tools/reference/generate_rosbag.py writes them).
const BAG_SEEDS: [&[u8]; 2] = [
    include_bytes!("../../fuzz/corpus/rosbag/seed_plain.mcap"),
    include_bytes!("../../fuzz/corpus/rosbag/seed_zstd.mcap"),
];

#[test]
fn the_rosbag_seeds_read() {
    for seed in BAG_SEEDS {
        let streams = read_streams(seed, "seed.mcap", &BagTopics::default()).unwrap();
        assert!(streams.imu.iter().all(|s| s.t.len() >= 4));
        assert!(streams.emg.iter().all(|s| s.t.len() >= 19));
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn an_edited_rosbag_is_read_or_refused_without_panic(edits in edits(), zstd in any::<bool>()) {
        let bag = apply(BAG_SEEDS[usize::from(zstd)], &edits);
        if let Ok(streams) = read_streams(&bag, "twin.mcap", &BagTopics::default()) {
            for imu in &streams.imu {
                holds(imu, f64::is_finite)?;
            }
            for emg in &streams.emg {
                holds(emg, is_int8)?;
            }
        }
    }
}
