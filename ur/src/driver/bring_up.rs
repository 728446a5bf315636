//! The dashboard server at bring-up: its greeting, then one line per question of
//! [`crate::dashboard::QUESTIONS`], each answered within a timeout.

use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use super::DriverError;
use crate::dashboard::{GREETING, QUESTIONS, Readiness};

/// Asks the dashboard at `address` whether the robot is ready.
pub(super) fn ask(address: SocketAddr, timeout: Duration) -> Result<Readiness, DriverError> {
    let stream = TcpStream::connect_timeout(&address, timeout)
        .map_err(|e| DriverError::connect("dashboard server", address, e))?;
    stream.set_read_timeout(Some(timeout))?;
    stream.set_write_timeout(Some(timeout))?;
    let mut writer = stream.try_clone()?;
    let mut reader = BufReader::new(stream);
    let mut line = |what: &'static str| -> Result<String, DriverError> {
        let mut line = String::new();
        match reader.read_line(&mut line) {
            Ok(0) => Err(DriverError::Closed("dashboard")),
            Ok(_) => Ok(line.trim().to_string()),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Err(DriverError::NoReply { what, timeout })
            }
            Err(e) => Err(e.into()),
        }
    };
    let greeting = line("dashboard greeting")?;
    if !greeting.starts_with(GREETING) {
        return Err(DriverError::Controller(format!(
            "{address} is no dashboard server: it said {greeting:?}"
        )));
    }
    let mut answers: [String; 4] = Default::default();
    for (question, answer) in QUESTIONS.iter().zip(&mut answers) {
        writeln!(writer, "{question}")?;
        *answer = line(question)?;
    }
    Ok(Readiness::read(&answers)?)
}
