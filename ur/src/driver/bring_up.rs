//! The dashboard server: at bring-up, its greeting and then one line per question of
//! [`crate::dashboard::QUESTIONS`], each answered within a timeout; and its `stop`, the stop of
//! last resort.

use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use super::DriverError;
use crate::dashboard::{GREETING, QUESTIONS, Readiness};

/// A dashboard connection past its greeting.
struct Dashboard {
    writer: TcpStream,
    reader: BufReader<TcpStream>,
    timeout: Duration,
}

impl Dashboard {
    fn connect(address: SocketAddr, timeout: Duration) -> Result<Self, DriverError> {
        let stream = TcpStream::connect_timeout(&address, timeout)
            .map_err(|e| DriverError::connect("dashboard server", address, e))?;
        stream.set_read_timeout(Some(timeout))?;
        stream.set_write_timeout(Some(timeout))?;
        let mut dashboard = Self {
            writer: stream.try_clone()?,
            reader: BufReader::new(stream),
            timeout,
        };
        let greeting = dashboard.line("dashboard greeting")?;
        if !greeting.starts_with(GREETING) {
            return Err(DriverError::Controller(format!(
                "{address} is no dashboard server: it said {greeting:?}"
            )));
        }
        Ok(dashboard)
    }

    fn line(&mut self, what: &'static str) -> Result<String, DriverError> {
        let mut line = String::new();
        match self.reader.read_line(&mut line) {
            Ok(0) => Err(DriverError::Closed("dashboard")),
            Ok(_) => Ok(line.trim().to_string()),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Err(DriverError::NoReply {
                    what,
                    timeout: self.timeout,
                })
            }
            Err(e) => Err(e.into()),
        }
    }

    fn ask(&mut self, question: &'static str) -> Result<String, DriverError> {
        writeln!(self.writer, "{question}")?;
        self.line(question)
    }
}

/// Asks the dashboard at `address` whether the robot is ready.
pub(super) fn ask(address: SocketAddr, timeout: Duration) -> Result<Readiness, DriverError> {
    let mut dashboard = Dashboard::connect(address, timeout)?;
    let mut answers: [String; 4] = Default::default();
    for (question, answer) in QUESTIONS.iter().zip(&mut answers) {
        *answer = dashboard.ask(question)?;
    }
    Ok(Readiness::read(&answers)?)
}

/// Stops the running program through the dashboard at `address`: the stop of last resort, when
/// the secondary interface cannot take one.
pub(super) fn stop(address: SocketAddr, timeout: Duration) -> Result<(), DriverError> {
    let answer = Dashboard::connect(address, timeout)?.ask("stop")?;
    if answer.starts_with("Stopped") {
        Ok(())
    } else {
        Err(DriverError::Controller(format!(
            "the dashboard answered {answer:?} to stop"
        )))
    }
}
