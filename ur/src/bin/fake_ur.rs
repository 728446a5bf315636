//! `fake-ur`: a fake UR10 controller on one address — RTDE, the secondary interface and the
//! dashboard server on their standard ports — that runs the driver's URScript, for the driver's
//! tests and a bring-up without a robot; and the faults of a real cell, on request.
//!
//! ```text
//! fake-ur                                  # 127.0.0.1:30004, :30002 and :29999, a CB3 at 125 Hz
//! fake-ur --host 127.0.0.9 --series e      # an e-Series (500 Hz) on its own loopback address
//! fake-ur --protective-stop-after 0.5      # a protective stop half a second into the motion
//! ```

use std::net::IpAddr;
use std::process::ExitCode;
use std::sync::mpsc;

use std::time::Duration;

use clap::Parser;
use reachcast_ur::cell::Ports;
use reachcast_ur::fake::robot::{Faults, Robot};
use reachcast_ur::fake::{Fake, Series};
use reachcast_ur::kinematics::{Joints, forward};
use reachcast_ur::modes::robot_mode;

/// The usual home: upper arm up, forearm level, the wrist down.
const HOME: [f64; 6] = {
    use core::f64::consts::FRAC_PI_2 as QUARTER;
    [0.0, -QUARTER, QUARTER, -QUARTER, -QUARTER, 0.0]
};

#[derive(Parser, Debug)]
#[command(
    version,
    about = "A fake UR10 controller: RTDE and the dashboard server"
)]
struct Args {
    /// The address to listen on (any loopback address: several fakes run side by side).
    #[arg(long, default_value = "127.0.0.1")]
    host: IpAddr,
    /// RTDE's port.
    #[arg(long, default_value_t = Ports::default().rtde)]
    rtde_port: u16,
    /// The secondary interface's port (URScript).
    #[arg(long, default_value_t = Ports::default().secondary)]
    secondary_port: u16,
    /// The dashboard server's port.
    #[arg(long, default_value_t = Ports::default().dashboard)]
    dashboard_port: u16,
    /// The controller generation: cb3 (RTDE at 125 Hz) or e (500 Hz).
    #[arg(long, value_enum, default_value_t = Series::Cb3)]
    series: Series,
    /// Where the joints start, six comma-separated radians.
    #[arg(long, value_delimiter = ',', value_name = "Q1,...,Q6", allow_hyphen_values = true,
          default_values_t = HOME)]
    joints: Vec<f64>,
    /// Fault: the arm is powered off.
    #[arg(long)]
    power_off: bool,
    /// Fault: the pendant has the robot in local control.
    #[arg(long)]
    local: bool,
    /// Fault: a protective stop once the arm has moved this many seconds.
    #[arg(long, value_name = "SECONDS", value_parser = seconds)]
    protective_stop_after: Option<Duration>,
    /// Fault: every RTDE connection dropped once it has streamed this many seconds.
    #[arg(long, value_name = "SECONDS", value_parser = seconds)]
    drop_rtde_after: Option<Duration>,
    /// Fault: every secondary-interface (URScript) connection dropped once it is this many
    /// seconds old.
    #[arg(long, value_name = "SECONDS", value_parser = seconds)]
    drop_secondary_after: Option<Duration>,
    /// Fault: the RTDE setup answers NOT_FOUND to this output (repeatable).
    #[arg(long, value_name = "OUTPUT")]
    not_found: Vec<String>,
    /// Fault: the RTDE setup answers IN_USE to this output (repeatable).
    #[arg(long, value_name = "OUTPUT")]
    in_use: Vec<String>,
    /// Fault: every RTDE package this many seconds late.
    #[arg(long, value_name = "SECONDS", value_parser = seconds)]
    slow: Option<Duration>,
}

fn seconds(text: &str) -> Result<Duration, String> {
    text.parse::<f64>()
        .ok()
        .and_then(|s| Duration::try_from_secs_f64(s).ok())
        .ok_or_else(|| format!("{text:?} is not a number of seconds"))
}

fn main() -> ExitCode {
    let args = Args::parse();
    let Ok(q) = Joints::try_from(args.joints.as_slice()) else {
        eprintln!("fake-ur: --joints takes six angles");
        return ExitCode::from(2);
    };
    if q.iter().any(|x| !x.is_finite()) {
        eprintln!("fake-ur: --joints must be finite");
        return ExitCode::from(2);
    }
    let ports = Ports {
        rtde: args.rtde_port,
        secondary: args.secondary_port,
        dashboard: args.dashboard_port,
    };
    let mut robot = Robot::at(q);
    if args.power_off {
        robot.robot_mode = robot_mode::POWER_OFF;
    }
    robot.remote_control = !args.local;
    robot.faults = Faults {
        protective_stop_after: args.protective_stop_after,
        drop_rtde_after: args.drop_rtde_after,
        drop_secondary_after: args.drop_secondary_after,
        not_found: args.not_found,
        in_use: args.in_use,
        slow: args.slow,
    };
    let fake = match Fake::start(args.host, ports, args.series, robot) {
        Ok(fake) => fake,
        Err(e) => {
            eprintln!("fake-ur: cannot listen on {}: {e}", args.host);
            return ExitCode::FAILURE;
        }
    };
    let [rtde, secondary, dashboard] = fake.addresses;
    let flange = forward(&q);
    println!(
        "fake-ur: UR10 ({:?}, RTDE up to {} Hz): RTDE on {rtde}, URScript on {secondary}, dashboard on {dashboard}; joints {q:?}, flange at {:?} m",
        args.series,
        args.series.max_hz(),
        flange.position.to_array()
    );
    let (stop, stopped) = mpsc::channel();
    if let Err(e) = ctrlc::set_handler(move || {
        let _ = stop.send(());
    }) {
        eprintln!("fake-ur: cannot catch signals: {e}");
        return ExitCode::FAILURE;
    }
    let _ = stopped.recv();
    drop(fake);
    ExitCode::SUCCESS
}
