//! The real two-Myo recordings: ROS-flattened CSV streams, one set of four files per direction.
//!
//! A task folder holds `task_{k}-{RU,RL}_myo-{imu,emg}.csv`: `RU` is the armband on the upper arm,
//! `RL` on the forearm. IMU rows are a flattened `sensor_msgs/Imu` at ~50 Hz with angular velocity in
//! **deg/s** and acceleration in g; EMG rows carry a quoted tuple of 8 raw int8 values at ~200 Hz
//! (notifications of two samples share one stamp). Every movement of task k goes to direction k:
//! 0°, 45°, 90°, 135°, 180° counter-clockwise from the subject's right (E, NE, N, NW, W).
//!
//! Loading converts deg/s to rad/s, turns raw sEMG into envelopes at the raw rate, and resamples
//! all four streams by linear interpolation onto one 100 Hz grid spanning the time that all four
//! cover — sample by sample, through [`frames`], the code path a live source shares. Consecutive stamps up to 100 ms apart are interpolated across; a longer gap,
//! or time going backwards, is an error naming the file and line.
//!
//! [`ble`] is the armbands' own Bluetooth protocol, for a live source: what they send, in the same
//! units.

pub mod ble;
pub mod frames;

use std::io::Read;
use std::path::{Path, PathBuf};

use reachcast_motion::{Armband, Frame};

use crate::session::Session;
use frames::FrameAssembler;

/// The frame rate loaded sessions are resampled to, Hz.
pub const FRAME_RATE_HZ: f64 = 100.0;

/// Largest gap between consecutive stamps that is interpolated across, s.
pub const MAX_GAP_S: f64 = 0.1;

/// Raw sEMG rate of the Myo, Hz.
const EMG_RATE_HZ: f64 = 200.0;

/// Direction names of tasks 1..=5.
const TASK_NAMES: [&str; 5] = ["E", "NE", "N", "NW", "W"];

/// Why a Myo recording could not be loaded. Lines are 1-based.
#[derive(Debug, thiserror::Error)]
pub enum MyoError {
    /// The OS refused.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// A task lacks one of its four files.
    #[error("task {task}: missing {missing}")]
    MissingFile {
        /// Task number.
        task: usize,
        /// The file that is not there.
        missing: String,
    },
    /// A required column is absent.
    #[error("{path}: no column {column:?}")]
    MissingColumn {
        /// The file.
        path: String,
        /// The column.
        column: String,
    },
    /// A field is malformed.
    #[error("{path}:{line}: column {column:?}: {source}")]
    Field {
        /// The file.
        path: String,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: String,
        /// What is wrong.
        #[source]
        source: FieldError,
    },
    /// A row has the wrong number of fields.
    #[error("{path}:{line}: {reason}")]
    Row {
        /// The file.
        path: String,
        /// 1-based line.
        line: u64,
        /// What is wrong.
        reason: String,
    },
    /// Stamps go backwards or jump.
    #[error("{path}:{line}: {reason}")]
    Timing {
        /// The file.
        path: String,
        /// 1-based line.
        line: u64,
        /// What is wrong.
        reason: String,
    },
    /// The four streams do not overlap in time, or a stream has too few rows.
    #[error("task {task}: {reason}")]
    NoOverlap {
        /// Task number.
        task: usize,
        /// What is wrong.
        reason: String,
    },
}

/// What is wrong with one field of a Myo CSV row.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FieldError {
    /// A `time` stamp in another format.
    #[error("{0:?} is not YYYY/MM/DD/HH:MM:SS.ffffff")]
    Stamp(String),
    /// An IMU value that is not a finite number.
    #[error("{0:?} is not a finite number")]
    NotANumber(String),
    /// An EMG field that is not a parenthesised tuple.
    #[error("{0:?} is not a tuple \"(e1, …, e8)\"")]
    NotATuple(String),
    /// An EMG tuple with fewer than 8 values.
    #[error("{0:?} has fewer than 8 values")]
    TooFewValues(String),
    /// An EMG tuple with more than 8 values.
    #[error("{0:?} has more than 8 values")]
    TooManyValues(String),
    /// An EMG value that is not an integer.
    #[error("{part:?} in {text:?} is not an integer")]
    NotAnInteger {
        /// The value.
        part: String,
        /// The field.
        text: String,
    },
    /// An EMG value outside the armband's int8 samples.
    #[error("{value} in {text:?} is outside int8")]
    OutsideInt8 {
        /// The value.
        value: i16,
        /// The field.
        text: String,
    },
}

/// The four files of one task.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MyoTask {
    /// Task number (1-based, as in the file names).
    pub task: usize,
    /// IMU then EMG file, for the upper arm (`RU`) then the forearm (`RL`).
    pub files: [[PathBuf; 2]; 2],
}

/// The tasks in `dir`, ordered by task number; empty if the folder holds no Myo files.
pub fn find_tasks(dir: &Path) -> Result<Vec<MyoTask>, MyoError> {
    let entries = std::fs::read_dir(dir).map_err(|source| MyoError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    let mut numbers: Vec<usize> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let rest = name.strip_prefix("task_")?;
            let (k, tail) = rest.split_once('-')?;
            tail.ends_with(".csv").then_some(())?;
            tail.contains("_myo-").then_some(())?;
            k.parse().ok()
        })
        .collect();
    numbers.sort_unstable();
    numbers.dedup();
    numbers
        .into_iter()
        .map(|task| {
            let file =
                |arm: &str, kind: &str| dir.join(format!("task_{task}-{arm}_myo-{kind}.csv"));
            let files = [["RU", "imu"], ["RU", "emg"], ["RL", "imu"], ["RL", "emg"]]
                .map(|[a, k]| file(a, k));
            if let Some(missing) = files.iter().find(|f| !f.is_file()) {
                return Err(MyoError::MissingFile {
                    task,
                    missing: missing.display().to_string(),
                });
            }
            let [ru_imu, ru_emg, rl_imu, rl_emg] = files;
            Ok(MyoTask {
                task,
                files: [[ru_imu, ru_emg], [rl_imu, rl_emg]],
            })
        })
        .collect()
}

/// One file's stream of stamped samples, as read, before pairs are spread and streams resampled.
#[derive(Debug, Clone, PartialEq)]
pub struct Stream<const N: usize> {
    /// Stamps, s since the Unix epoch; never decreasing, consecutive ones at most [`MAX_GAP_S`]
    /// apart.
    pub t: Vec<f64>,
    /// One row's values per stamp.
    pub values: Vec<[f64; N]>,
}

/// Seconds since the Unix epoch from `YYYY/MM/DD/HH:MM:SS.ffffff` (UTC-agnostic: only differences
/// matter). Every field must be in its calendar range; the year has at most four digits, which
/// also keeps the day arithmetic far from overflowing.
fn parse_stamp(text: &str) -> Option<f64> {
    let (date, time) = text.trim().rsplit_once('/')?;
    let mut d = date.split('/').map(|p| p.parse::<i64>().ok());
    let (y, m, day) = (d.next()??, d.next()??, d.next()??);
    let mut hms = time.split(':');
    let (h, min, sec) = (
        hms.next()?.parse::<i64>().ok()?,
        hms.next()?.parse::<i64>().ok()?,
        hms.next()?.parse::<f64>().ok()?,
    );
    if !(0..=9999).contains(&y)
        || !(1..=12).contains(&m)
        || !(1..=31).contains(&day)
        || !(0..=23).contains(&h)
        || !(0..=59).contains(&min)
        || !(0.0..61.0).contains(&sec)
    {
        return None;
    }
    // Days from the civil date (Howard Hinnant's algorithm).
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Some((days * 86_400 + h * 3600 + min * 60) as f64 + sec)
}

/// Opens one of a task's files for [`parse_imu`] or [`parse_emg`].
fn read_file<T>(
    path: &Path,
    parse: impl FnOnce(std::fs::File, &str) -> Result<T, MyoError>,
) -> Result<T, MyoError> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| MyoError::Io {
        path: name.clone(),
        source,
    })?;
    parse(file, &name)
}

/// Reads a CSV stream: finds `columns` by name, checks the stamps of the `time` column, and hands
/// each row's fields (in `columns` order) to `parse`, which returns the values or the index of the
/// offending column with what is wrong.
fn read_stream<const N: usize>(
    input: impl Read,
    name: &str,
    columns: &[&str],
    mut parse: impl FnMut(&[&str]) -> Result<[f64; N], (usize, FieldError)>,
) -> Result<Stream<N>, MyoError> {
    let mut reader = csv::Reader::from_reader(input);
    let headers = reader
        .headers()
        .map_err(|e| MyoError::Row {
            path: name.into(),
            line: 1,
            reason: e.to_string(),
        })?
        .clone();
    let find = |column: &str| {
        headers
            .iter()
            .position(|h| h == column)
            .ok_or_else(|| MyoError::MissingColumn {
                path: name.into(),
                column: column.into(),
            })
    };
    let time = find("time")?;
    let indices = columns
        .iter()
        .map(|c| find(c))
        .collect::<Result<Vec<_>, _>>()?;
    let mut stream = Stream {
        t: Vec::new(),
        values: Vec::new(),
    };
    for record in reader.records() {
        let record = record.map_err(|e| MyoError::Row {
            path: name.into(),
            line: e.position().map_or(0, |p| p.line()),
            reason: match e.kind() {
                csv::ErrorKind::UnequalLengths {
                    expected_len, len, ..
                } => {
                    format!("{len} fields, expected {expected_len} (a truncated or overlong row)")
                }
                _ => e.to_string(),
            },
        })?;
        let line = record.position().map_or(0, |p| p.line());
        let field_error = |column: &str, source| MyoError::Field {
            path: name.into(),
            line,
            column: column.into(),
            source,
        };
        let t = parse_stamp(&record[time])
            .ok_or_else(|| field_error("time", FieldError::Stamp(record[time].to_string())))?;
        let timing = |reason: String| MyoError::Timing {
            path: name.into(),
            line,
            reason,
        };
        if let Some(reason) = stream
            .t
            .last()
            .and_then(|&previous| step_problem(previous, t))
        {
            return Err(timing(reason));
        }
        let fields: Vec<&str> = indices.iter().map(|&i| &record[i]).collect();
        let values = parse(&fields).map_err(|(i, source)| field_error(columns[i], source))?;
        stream.t.push(t);
        stream.values.push(values);
    }
    Ok(stream)
}

/// What is wrong with a stream's step from a sample at `previous` to one at `t` (s), if anything:
/// time going back, or a gap too long to interpolate across ([`MAX_GAP_S`]). Every front end
/// checks its streams with this before they reach [`assemble`].
pub(crate) fn step_problem(previous: f64, t: f64) -> Option<String> {
    let step = t - previous;
    if step < 0.0 {
        Some(format!("time goes back by {:.1} ms", -step * 1e3))
    } else if step > MAX_GAP_S {
        Some(format!(
            "a gap of {:.0} ms; gaps over {:.0} ms are not interpolated",
            step * 1e3,
            MAX_GAP_S * 1e3
        ))
    } else {
        None
    }
}

fn number(text: &str) -> Result<f64, FieldError> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(FieldError::NotANumber(text.to_string())),
    }
}

const IMU_COLUMNS: [&str; 6] = [
    ".angular_velocity.x",
    ".angular_velocity.y",
    ".angular_velocity.z",
    ".linear_acceleration.x",
    ".linear_acceleration.y",
    ".linear_acceleration.z",
];

/// Parses one `*_myo-imu.csv` file's text (`name` says which in errors): the gyro (rad/s,
/// converted from deg/s) and acceleration (g) of one armband. [`load_task`] reads each IMU file
/// through this; it is public so that a file's text can be checked on its own.
pub fn parse_imu(input: impl Read, name: &str) -> Result<Stream<6>, MyoError> {
    read_stream(input, name, &IMU_COLUMNS, |fields| {
        let mut v = [0.0; 6];
        for (i, (out, text)) in v.iter_mut().zip(fields).enumerate() {
            let x = number(text).map_err(|error| (i, error))?;
            *out = if i < 3 { x.to_radians() } else { x };
        }
        Ok(v)
    })
}

/// Parses one `*_myo-emg.csv` file's text (`name` says which in errors): the raw sEMG samples of
/// one armband, 8 per row, as a tuple `"(a, b, …)"` of int8 values. [`load_task`] reads each EMG
/// file through this; it is public so that a file's text can be checked on its own.
pub fn parse_emg(input: impl Read, name: &str) -> Result<Stream<8>, MyoError> {
    read_stream(input, name, &[".data"], |fields| {
        let text = fields[0].trim();
        let wrong = |error| (0, error);
        let inner = text
            .strip_prefix('(')
            .and_then(|t| t.strip_suffix(')'))
            .ok_or_else(|| wrong(FieldError::NotATuple(text.to_string())))?;
        let mut v = [0.0; 8];
        let mut parts = inner.split(',');
        for out in v.iter_mut() {
            let part = parts
                .next()
                .ok_or_else(|| wrong(FieldError::TooFewValues(text.to_string())))?;
            let x: i16 = part.trim().parse().map_err(|_| {
                wrong(FieldError::NotAnInteger {
                    part: part.to_string(),
                    text: text.to_string(),
                })
            })?;
            if !(-128..=127).contains(&x) {
                return Err(wrong(FieldError::OutsideInt8 {
                    value: x,
                    text: text.to_string(),
                }));
            }
            *out = f64::from(x);
        }
        if parts.next().is_some() {
            return Err(wrong(FieldError::TooManyValues(text.to_string())));
        }
        Ok(v)
    })
}

/// The sample rates of a task's streams, Hz: `[[IMU, EMG] of the upper arm, [IMU, EMG] of the
/// forearm]`, as rows per second of recording (the Myo streams IMU at 50 Hz and two 8-value EMG
/// samples per notification at 200 Hz; an EMG row is one sample).
pub fn stream_rates(task: &MyoTask) -> Result<[[f64; 2]; 2], MyoError> {
    let rate = |t: &[f64]| {
        (t.len().saturating_sub(1)) as f64 / (t[t.len() - 1] - t[0]).max(f64::MIN_POSITIVE)
    };
    let mut rates = [[0.0; 2]; 2];
    for (band, [imu, emg]) in task.files.iter().enumerate() {
        let (imu, emg) = (read_file(imu, parse_imu)?, read_file(emg, parse_emg)?);
        if imu.t.len() < 2 || emg.t.len() < 2 {
            return Err(MyoError::NoOverlap {
                task: task.task,
                reason: "a stream has fewer than two rows".into(),
            });
        }
        rates[band] = [rate(&imu.t), rate(&emg.t)];
    }
    Ok(rates)
}

/// The direction names of tasks.
pub fn task_class_name(task: usize) -> String {
    TASK_NAMES
        .get(task.wrapping_sub(1))
        .map_or_else(|| format!("task{task}"), |s| s.to_string())
}

/// The frames of two armbands' streams (upper arm first), through [`FrameAssembler`], the one code
/// path from armband samples to frames that live sources share; every file format is a front end
/// to it. Fails, saying why, when a stream has fewer than two samples or the four share no span.
pub fn assemble(imu: &[Stream<6>; 2], emg: &[Stream<8>; 2]) -> Result<Vec<Frame>, &'static str> {
    if imu.iter().any(|s| s.t.len() < 2) || emg.iter().any(|s| s.t.len() < 2) {
        return Err("a stream has fewer than two rows");
    }
    let mut assembler = FrameAssembler::new();
    for (band, (imu, emg)) in Armband::ALL.into_iter().zip(imu.iter().zip(emg)) {
        for (&t, &v) in imu.t.iter().zip(&imu.values) {
            assembler.imu(band, t, v);
        }
        for (&t, &v) in emg.t.iter().zip(&emg.values) {
            assembler.emg(band, t, v);
        }
    }
    let frames = assembler.finish();
    if assembler.span().is_none_or(|(start, end)| end <= start) {
        return Err("the four streams share no time span");
    }
    Ok(frames)
}

/// Loads one task as a session at 100 Hz whose every movement has class `class`.
pub fn load_task(
    task: &MyoTask,
    subject: &str,
    classes: Vec<String>,
    class: usize,
) -> Result<Session, MyoError> {
    let [[upper_imu, upper_emg], [forearm_imu, forearm_emg]] = &task.files;
    let imu = [
        read_file(upper_imu, parse_imu)?,
        read_file(forearm_imu, parse_imu)?,
    ];
    let emg = [
        read_file(upper_emg, parse_emg)?,
        read_file(forearm_emg, parse_emg)?,
    ];
    let frames = assemble(&imu, &emg).map_err(|reason| MyoError::NoOverlap {
        task: task.task,
        reason: reason.into(),
    })?;
    Ok(one_class_session(
        subject,
        task.task as u32,
        classes,
        class,
        frames,
    ))
}

/// A recording of movements all towards `class`, as a session at the frames' 100 Hz with no
/// protocol: what both front ends of [`assemble`] make of a file.
pub(crate) fn one_class_session(
    subject: &str,
    session: u32,
    classes: Vec<String>,
    class: usize,
    frames: Vec<Frame>,
) -> Session {
    Session {
        subject: subject.into(),
        session,
        sample_rate_hz: FRAME_RATE_HZ,
        classes,
        movement_class: Some(class),
        frames,
        trials: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_parse_across_midnight() {
        let a = parse_stamp("2022/11/28/23:59:59.500000").unwrap();
        let b = parse_stamp("2022/11/29/00:00:00.250000").unwrap();
        assert!((b - a - 0.75).abs() < 1e-6);
        assert!(parse_stamp("2022/13/28/23:59:59.5").is_none());
        assert!(parse_stamp("yesterday").is_none());
    }

    #[test]
    fn a_stamp_outside_the_calendar_is_refused_naming_the_line() {
        assert!(parse_stamp("0000/01/01/00:00:00.0").is_some());
        assert!(parse_stamp("10000/01/01/00:00:00.0").is_none());
        assert!(parse_stamp("-1/01/01/00:00:00.0").is_none());
        assert!(parse_stamp("2022/11/28/-1:00:00.0").is_none());
        assert!(parse_stamp("2022/11/28/00:-1:00.0").is_none());
        // A year that overflowed the day count (found by the myo_csv fuzz target).
        let text = "time,.data\n0005874670205051659150/11/14/22:13:20.100000,\"(1, 2, -3, 4, -5, 6, -7, 8)\"\n";
        let err = parse_emg(text.as_bytes(), "task_1-RU_myo-emg.csv").unwrap_err();
        assert!(
            matches!(&err, MyoError::Field { line: 2, column, source: FieldError::Stamp(_), .. } if column == "time"),
            "{err}"
        );
        assert!(
            err.to_string()
                .starts_with("task_1-RU_myo-emg.csv:2: column \"time\":"),
            "{err}"
        );
    }
}
