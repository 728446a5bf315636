//! The fake controller's dashboard server (port 29999): one line in, one line out, as the
//! controller's own answers them.

use std::io::{BufRead, BufReader, ErrorKind, Write};
use std::net::TcpStream;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::robot::Robot;
use crate::dashboard::GREETING;
use crate::modes::{robot_mode, runtime_state, safety_mode};

/// The answer to command `line`, and whether the connection then closes.
pub fn answer(line: &str, robot: &mut Robot) -> (String, bool) {
    let command = line.trim();
    let reply = match command {
        "robotmode" => format!("Robotmode: {}", robot_mode::name(robot.robot_mode)),
        "safetymode" => format!("Safetymode: {}", safety_mode::name(robot.safety_mode)),
        "safetystatus" => format!("Safetystatus: {}", safety_mode::name(robot.safety_mode)),
        "programState" => match (robot.runtime_state, robot.program()) {
            (runtime_state::PLAYING, Some(name)) => format!("PLAYING {name}"),
            _ => "STOPPED <unnamed>".into(),
        },
        "running" => format!(
            "Program running: {}",
            robot.runtime_state == runtime_state::PLAYING
        ),
        "is in remote control" => robot.remote_control.to_string(),
        "get robot model" => "UR10".into(),
        "PolyscopeVersion" => "URSoftware 5.11.6.1097032 (Jan 01 2024)".into(),
        "power on" => {
            if robot.robot_mode == robot_mode::POWER_OFF {
                robot.robot_mode = robot_mode::IDLE;
            }
            "Powering on".into()
        }
        "power off" => {
            robot.robot_mode = robot_mode::POWER_OFF;
            "Powering off".into()
        }
        "brake release" => {
            if robot.robot_mode == robot_mode::IDLE {
                robot.robot_mode = robot_mode::RUNNING;
            }
            "Brake releasing".into()
        }
        "unlock protective stop" => {
            if robot.safety_mode == safety_mode::PROTECTIVE_STOP {
                robot.safety_mode = safety_mode::NORMAL;
            }
            "Protective stop releasing".into()
        }
        "stop" => {
            robot.abort();
            "Stopped".into()
        }
        "quit" => return ("Disconnected".into(), true),
        _ => format!("could not understand: '{command}'"),
    };
    (reply, false)
}

/// Serves one client until it quits or leaves, or `stop` is set.
pub fn serve(stream: TcpStream, robot: &Mutex<Robot>, stop: &AtomicBool) -> std::io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_millis(100)))?;
    let mut writer = stream.try_clone()?;
    writeln!(writer, "{GREETING}")?;
    let mut reader = BufReader::new(stream);
    let mut line = String::new();
    while !stop.load(Ordering::Relaxed) {
        match reader.read_line(&mut line) {
            Ok(0) => return Ok(()),
            Ok(_) => {
                let (reply, close) = {
                    let mut robot = robot.lock().unwrap_or_else(|e| e.into_inner());
                    answer(&line, &mut robot)
                };
                line.clear();
                writeln!(writer, "{reply}")?;
                if close {
                    return Ok(());
                }
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(e) if e.kind() == ErrorKind::ConnectionReset => return Ok(()),
            Err(e) => return Err(e),
        }
    }
    Ok(())
}
