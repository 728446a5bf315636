//! The session-file parser (`datasets::format`): no input panics it, and a session it accepts has
//! at most one frame per data line, holds only finite values, and writes out and reads back as
//! itself.
#![no_main]

use libfuzzer_sys::fuzz_target;
use reachcast_datasets::format::{read_session_from, write_session_to};

fuzz_target!(|data: &[u8]| {
    let Ok(session) = read_session_from(data, "fuzz.session.csv") else {
        return;
    };
    // The CSV reader ends a row at `\n` or `\r`; the first two lines are the headers.
    let lines = data.split(|&b| b == b'\n' || b == b'\r').count();
    assert!(session.frames.len() <= lines.saturating_sub(2));
    assert!(session.frames.iter().flatten().all(|v| v.is_finite()));
    let mut text = Vec::new();
    write_session_to(&session, &mut text).expect("writing to memory succeeds");
    let again = read_session_from(text.as_slice(), "rewritten.session.csv")
        .expect("a session that was read writes a file that reads back");
    assert_eq!(again, session);
});
