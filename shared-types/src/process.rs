//! How every reachcast process ends.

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
