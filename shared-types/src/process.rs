//! How every reachcast process reports: repeated warnings, and its end.

use std::process::ExitCode;

/// Prints a failed process's error as `name: error: …` (its `Display`, which names cause and place)
/// and turns the result into the exit code: 0, or 1 on error.
pub fn exit_code<E: core::fmt::Display>(name: &str, result: Result<(), E>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// A repeated warning printed the first few times and then every thousandth, so a stream of bad
/// input is visible without flooding the log.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Throttle {
    occurrences: u64,
}

impl Throttle {
    /// Counts one occurrence and prints `message()` (with the count) if this one is shown.
    pub fn warn(&mut self, message: impl FnOnce() -> String) {
        self.occurrences += 1;
        if self.occurrences <= 5 || self.occurrences.is_multiple_of(1000) {
            eprintln!("{} (occurrence {})", message(), self.occurrences);
        }
    }

    /// Occurrences so far.
    pub fn occurrences(&self) -> u64 {
        self.occurrences
    }
}
