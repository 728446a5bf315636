//! The session file: one recording as text a person can open.
//!
//! ```text
//! # {"format":"reachcast-session","version":1,"subject":"s1","session":0,"sample_rate_hz":100.0,
//! #  "classes":["N","E","S","W"],"movement_class":null,"frames":11334,"trials":[…]}   (one line)
//! t_s,upper.gyro.x,upper.gyro.y,…,forearm.emg.8
//! 0,0.0123,…
//! ```
//!
//! Line 1 is `# ` and a JSON header: who, which session, the frame rate, the class names, the class of
//! every movement when the whole recording has one (`movement_class`), the frame count and the trials
//! (class and frame ranges of the forward and backward movements, where known). Then a CSV table: a
//! header row naming the 28 channels in `reachcast-shared-types` order after `t_s`, and one row per
//! frame, `t_s = index / sample_rate_hz`. Units: rad/s, g, raw sEMG envelope counts. Numbers are
//! written in the shortest form that reads back to the same `f64`, so a round trip is exact.
//! Files end in `.session.csv`.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;

use reachcast_motion::{CHANNEL_NAMES, CHANNELS, Frame};

use crate::session::{Session, SessionError, Trial};

/// The value of the header's `format`.
pub const SESSION_FORMAT: &str = "reachcast-session";

/// The version this build reads and writes.
pub const SESSION_VERSION: u32 = 1;

/// File name ending of session files.
pub const SESSION_EXTENSION: &str = ".session.csv";

#[derive(serde::Serialize, serde::Deserialize)]
struct Header {
    format: String,
    version: u32,
    subject: String,
    session: u32,
    sample_rate_hz: f64,
    classes: Vec<String>,
    movement_class: Option<usize>,
    frames: usize,
    trials: Vec<Trial>,
}

/// Why a session file could not be read or written. Places are 1-based lines and column names.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The OS refused.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// Line 1 is not a session header.
    #[error("{path}:1: not a reachcast session header ({reason})")]
    Header {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The column header row is not the expected one.
    #[error(
        "{path}:2: expected the columns t_s and the 28 channels in order; column {column} is {found:?}"
    )]
    Columns {
        /// The file.
        path: String,
        /// 1-based column.
        column: usize,
        /// What was found there.
        found: String,
    },
    /// A row is malformed.
    #[error("{path}:{line}: {reason}")]
    Row {
        /// The file.
        path: String,
        /// 1-based line.
        line: u64,
        /// What is wrong, with the column.
        reason: String,
    },
    /// The header's protocol contradicts its class names or its frame count.
    #[error("{path}:1: {source}; fix the header or re-export the recording")]
    Protocol {
        /// The file.
        path: String,
        /// The field and what is wrong with it.
        #[source]
        source: SessionError,
    },
    /// Fewer or more rows than the header says: a truncated or appended file.
    #[error("{path}: the header announces {expected} frames, the file has {found} (truncated?)")]
    FrameCount {
        /// The file.
        path: String,
        /// From the header.
        expected: usize,
        /// Rows read.
        found: usize,
    },
}

/// Writes a session file.
pub fn write_session(session: &Session, path: impl AsRef<Path>) -> Result<(), FormatError> {
    let path = path.as_ref();
    let io = |source| FormatError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    write_session_to(session, std::io::BufWriter::new(file)).map_err(io)
}

/// Writes a session to any writer.
pub fn write_session_to(session: &Session, mut out: impl Write) -> std::io::Result<()> {
    let header = Header {
        format: SESSION_FORMAT.into(),
        version: SESSION_VERSION,
        subject: session.subject.clone(),
        session: session.session,
        sample_rate_hz: session.sample_rate_hz,
        classes: session.classes.clone(),
        movement_class: session.movement_class,
        frames: session.frames.len(),
        trials: session.trials.clone(),
    };
    let json = serde_json::to_string(&header).expect("headers serialise");
    writeln!(out, "# {json}")?;
    writeln!(out, "t_s,{}", CHANNEL_NAMES.join(","))?;
    let mut line = String::new();
    for (i, frame) in session.frames.iter().enumerate() {
        use std::fmt::Write as _;
        line.clear();
        let _ = write!(line, "{}", i as f64 / session.sample_rate_hz);
        for v in frame {
            let _ = write!(line, ",{v}");
        }
        writeln!(out, "{line}")?;
    }
    out.flush()
}

/// Reads a session file.
pub fn read_session(path: impl AsRef<Path>) -> Result<Session, FormatError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| FormatError::Io {
        path: name.clone(),
        source,
    })?;
    read_session_from(BufReader::new(file), &name)
}

/// Reads a session from any reader; `name` is used in errors.
pub fn read_session_from(mut input: impl BufRead, name: &str) -> Result<Session, FormatError> {
    let header_error = |reason: String| FormatError::Header {
        path: name.into(),
        reason,
    };
    let mut first = String::new();
    input
        .read_line(&mut first)
        .map_err(|source| FormatError::Io {
            path: name.into(),
            source,
        })?;
    let json = first
        .strip_prefix("# ")
        .ok_or_else(|| header_error("line 1 must start with '# '".into()))?;
    let header: Header =
        serde_json::from_str(json.trim_end()).map_err(|e| header_error(e.to_string()))?;
    if header.format != SESSION_FORMAT {
        return Err(header_error(format!("format {:?}", header.format)));
    }
    if header.version != SESSION_VERSION {
        return Err(header_error(format!(
            "version {} (this build reads {SESSION_VERSION})",
            header.version
        )));
    }
    if !(header.sample_rate_hz.is_finite() && header.sample_rate_hz > 0.0) {
        return Err(header_error(format!(
            "sample rate {}",
            header.sample_rate_hz
        )));
    }
    let mut session = Session {
        subject: header.subject,
        session: header.session,
        sample_rate_hz: header.sample_rate_hz,
        classes: header.classes,
        movement_class: header.movement_class,
        frames: Vec::new(),
        trials: header.trials,
    };
    // Checked against the announced frame count before the table is read; the count is then held
    // to the rows, so the spans lie inside the frames.
    session
        .validate_protocol(header.frames)
        .map_err(|source| FormatError::Protocol {
            path: name.into(),
            source,
        })?;
    session.frames = read_table(input, name, header.sample_rate_hz)?;
    if session.frames.len() != header.frames {
        return Err(FormatError::FrameCount {
            path: name.into(),
            expected: header.frames,
            found: session.frames.len(),
        });
    }
    Ok(session)
}

fn read_table(input: impl Read, name: &str, rate: f64) -> Result<Vec<Frame>, FormatError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(input);
    // The CSV reader starts at file line 2: its line n is the file's n + 1.
    let row_error = |line: u64, reason: String| FormatError::Row {
        path: name.into(),
        line: line + 1,
        reason,
    };
    let columns = reader
        .headers()
        .map_err(|e| row_error(1, e.to_string()))?
        .clone();
    let expected = std::iter::once("t_s").chain(CHANNEL_NAMES);
    for (column, want) in expected.enumerate() {
        let found = columns.get(column).unwrap_or("");
        if found != want {
            return Err(FormatError::Columns {
                path: name.into(),
                column: column + 1,
                found: found.into(),
            });
        }
    }
    if columns.len() != CHANNELS + 1 {
        return Err(FormatError::Columns {
            path: name.into(),
            column: CHANNELS + 2,
            found: columns.get(CHANNELS + 1).unwrap_or("").into(),
        });
    }
    let mut frames = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        match reader.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => {
                let line = e.position().map_or(0, |p| p.line());
                let reason = match e.kind() {
                    csv::ErrorKind::UnequalLengths { len, .. } => {
                        format!(
                            "{len} fields, expected {} (a truncated or overlong row)",
                            CHANNELS + 1
                        )
                    }
                    _ => e.to_string(),
                };
                return Err(row_error(line, reason));
            }
        }
        let line = record.position().map_or(0, |p| p.line());
        let value = |i: usize| -> Result<f64, FormatError> {
            let text = &record[i];
            let column = if i == 0 { "t_s" } else { CHANNEL_NAMES[i - 1] };
            match text.trim().parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(row_error(
                    line,
                    format!("column {column}: {text:?} is not a finite number"),
                )),
            }
        };
        let t = value(0)?;
        let index = frames.len();
        let expected_t = index as f64 / rate;
        if (t - expected_t).abs() > 0.5 / rate {
            return Err(row_error(
                line,
                format!(
                    "t_s = {t} but frame {index} at {rate} Hz is at {expected_t} s (a gap, or time going backwards)"
                ),
            ));
        }
        let mut frame = [0.0; CHANNELS];
        for (c, f) in frame.iter_mut().enumerate() {
            *f = value(c + 1)?;
        }
        frames.push(frame);
    }
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::{SimParams, simulate_subject};

    fn small() -> Session {
        let params = SimParams {
            classes: 4,
            sessions: 1,
            repetitions: 1,
            seed: 3,
        };
        simulate_subject(0, &params).unwrap().remove(0)
    }

    fn text_of(session: &Session) -> String {
        let mut out = Vec::new();
        write_session_to(session, &mut out).unwrap();
        String::from_utf8(out).unwrap()
    }

    fn read(text: &str) -> Result<Session, FormatError> {
        read_session_from(text.as_bytes(), "test.session.csv")
    }

    #[test]
    fn round_trip_is_exact() {
        let sut = small();
        let back = read(&text_of(&sut)).unwrap();
        assert_eq!(back, sut);
    }

    #[test]
    fn malformed_files_fail_naming_the_place() {
        let sut = small();
        let text = text_of(&sut);
        let lines: Vec<&str> = text.lines().collect();
        let with = |i: usize, replacement: &str| {
            let mut l = lines.clone();
            l[i] = replacement;
            l.join("\n") + "\n"
        };
        // Truncated: rows missing.
        let truncated = lines[..lines.len() - 5].join("\n") + "\n";
        assert!(
            matches!(read(&truncated), Err(FormatError::FrameCount { found, .. }) if found == sut.frames.len() - 5)
        );
        // A row cut mid-way.
        let cut = lines[..10].join("\n") + "\n" + &lines[10][..20] + "\n";
        let err = read(&cut).unwrap_err().to_string();
        assert!(err.starts_with("test.session.csv:11:"), "{err}");
        // A non-numeric field.
        let mut fields: Vec<&str> = lines[5].split(',').collect();
        fields[4] = "abc";
        let err = read(&with(5, &fields.join(","))).unwrap_err().to_string();
        assert!(
            err.contains("test.session.csv:6: column upper.acc.x: \"abc\""),
            "{err}"
        );
        fields[4] = "NaN";
        assert!(
            read(&with(5, &fields.join(",")))
                .unwrap_err()
                .to_string()
                .contains("not a finite number")
        );
        // Time going backwards.
        let mut fields: Vec<&str> = lines[7].split(',').collect();
        fields[0] = "0";
        let err = read(&with(7, &fields.join(","))).unwrap_err().to_string();
        assert!(err.contains(":8: t_s = 0 but frame 5"), "{err}");
        // Wrong columns, wrong header.
        assert!(matches!(
            read(&with(1, "t_s,a,b")),
            Err(FormatError::Columns { column: 2, .. })
        ));
        assert!(matches!(
            read(&with(0, "t_s,x")),
            Err(FormatError::Header { .. })
        ));
        assert!(matches!(
            read(&with(
                0,
                &lines[0].replace("\"version\":1", "\"version\":9")
            )),
            Err(FormatError::Header { .. })
        ));
        assert!(matches!(read(""), Err(FormatError::Header { .. })));
    }

    /// The file's text with its header's JSON edited.
    fn with_header(session: &Session, edit: impl FnOnce(&mut serde_json::Value)) -> String {
        let text = text_of(session);
        let (first, rest) = text.split_once('\n').unwrap();
        let mut header: serde_json::Value = serde_json::from_str(&first[2..]).unwrap();
        edit(&mut header);
        format!("# {header}\n{rest}")
    }

    fn protocol_error(text: &str) -> (SessionError, String) {
        match read(text) {
            Err(FormatError::Protocol { source, path }) => {
                let message = FormatError::Protocol {
                    source: source.clone(),
                    path,
                }
                .to_string();
                (source, message)
            }
            other => panic!("expected a protocol error, got {other:?}"),
        }
    }

    #[test]
    fn a_header_whose_classes_are_out_of_range_is_refused_naming_the_trial() {
        let sut = small();
        let (err, message) =
            protocol_error(&with_header(&sut, |h| h["trials"][2]["class"] = 4.into()));
        assert_eq!(
            err,
            SessionError::TrialClass {
                trial: 2,
                class: 4,
                classes: 4
            }
        );
        assert!(
            message.starts_with("test.session.csv:1: trials[2].class: class 4 of 4"),
            "{message}"
        );
        let (err, message) = protocol_error(&with_header(&sut, |h| h["movement_class"] = 9.into()));
        assert_eq!(
            err,
            SessionError::MovementClass {
                class: 9,
                classes: 4
            }
        );
        assert!(message.contains("movement_class"), "{message}");
    }

    #[test]
    fn a_header_with_a_reversed_or_out_of_session_span_is_refused_naming_the_field() {
        let sut = small();
        let forward = sut.trials[1].forward.clone().unwrap();
        let (err, message) = protocol_error(&with_header(&sut, |h| {
            h["trials"][1]["forward"] =
                serde_json::json!({"start": forward.end, "end": forward.start})
        }));
        assert_eq!(
            err,
            SessionError::Reversed {
                trial: 1,
                field: "forward",
                start: forward.end,
                end: forward.start
            }
        );
        assert!(message.contains("trials[1].forward"), "{message}");
        let frames = sut.frames.len();
        let last = sut.trials.len() - 1;
        let (err, message) = protocol_error(&with_header(&sut, |h| {
            h["trials"][last]["backward"] =
                serde_json::json!({"start": frames - 10, "end": frames + 5})
        }));
        assert_eq!(
            err,
            SessionError::OutsideSession {
                trial: last,
                field: "backward",
                start: frames - 10,
                end: frames + 5,
                frames
            }
        );
        assert!(
            message.contains(&format!("trials[{last}].backward")),
            "{message}"
        );
        // The way back of trial 0 before its way out ends.
        let (err, _) = protocol_error(&with_header(&sut, |h| {
            h["trials"][0]["backward"] = h["trials"][0]["forward"].clone()
        }));
        assert!(
            matches!(
                err,
                SessionError::OutOfOrder {
                    trial: 0,
                    field: "backward",
                    ..
                }
            ),
            "{err}"
        );
    }
}
