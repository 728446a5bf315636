//! The fake controller's secondary interface (port 30002): URScript programs in, each run as it
//! completes, replacing the one running. A program the fake cannot parse, or one sent while the
//! arm cannot move, is reported on its standard error and not run, as the controller logs it and
//! leaves the arm where it is.

use std::io::{ErrorKind, Read};
use std::net::TcpStream;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::robot::Robot;
use super::script::{complete, parse};

/// The longest text the fake holds without a complete program in it: a driver that sends more
/// sends no program of the subset.
const MAX_PENDING: usize = 64 * 1024;

/// Serves one client until it leaves, sends what is not text, or `stop` is set.
pub fn serve(
    mut stream: TcpStream,
    robot: &Mutex<Robot>,
    stop: &AtomicBool,
) -> std::io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_millis(100)))?;
    let mut pending = Vec::new();
    let mut chunk = [0u8; 4096];
    let connected = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let dropped = robot
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .faults
            .drop_secondary_after
            .is_some_and(|after| connected.elapsed() >= after);
        if dropped {
            return Ok(());
        }
        match stream.read(&mut chunk) {
            Ok(0) => return Ok(()),
            Ok(n) => pending.extend_from_slice(&chunk[..n]),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => continue,
            Err(e) if e.kind() == ErrorKind::ConnectionReset => return Ok(()),
            Err(e) => return Err(e),
        }
        let text = match std::str::from_utf8(&pending) {
            Ok(text) => text,
            // A character cut by the chunk's end: the rest comes with the next read.
            Err(e) if e.error_len().is_none() => {
                std::str::from_utf8(&pending[..e.valid_up_to()]).unwrap_or_default()
            }
            Err(e) => {
                return Err(std::io::Error::new(
                    ErrorKind::InvalidData,
                    format!("script is not UTF-8: {e}"),
                ));
            }
        };
        let mut taken = 0;
        while let Some(end) = complete(&text[taken..]) {
            match parse(&text[taken..taken + end]) {
                Ok(program) => {
                    let mut robot = robot.lock().unwrap_or_else(|e| e.into_inner());
                    if let Err(refused) = robot.run(program) {
                        eprintln!("fake-ur: {refused}");
                    }
                }
                Err(e) => eprintln!("fake-ur: {e}"),
            }
            taken += end;
        }
        pending.drain(..taken);
        if pending.len() > MAX_PENDING {
            return Err(std::io::Error::new(
                ErrorKind::InvalidData,
                format!("{} bytes without a complete program", pending.len()),
            ));
        }
    }
    Ok(())
}
