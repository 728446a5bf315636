//! `fake-ur`: a fake UR10 controller on one address — RTDE and the dashboard server on their
//! standard ports — for the driver's tests and a bring-up without a robot.
//!
//! ```text
//! fake-ur                                  # 127.0.0.1:30004 and :29999, a CB3 at 125 Hz
//! fake-ur --host 127.0.0.9 --series e      # an e-Series (500 Hz) on its own loopback address
//! ```

use std::net::IpAddr;
use std::process::ExitCode;
use std::sync::mpsc;

use clap::Parser;
use reachcast_ur::fake::{Fake, Ports, Series, robot::Robot};
use reachcast_ur::kinematics::{Joints, forward};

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
        dashboard: args.dashboard_port,
    };
    let fake = match Fake::start(args.host, ports, args.series, Robot::at(q)) {
        Ok(fake) => fake,
        Err(e) => {
            eprintln!("fake-ur: cannot listen on {}: {e}", args.host);
            return ExitCode::FAILURE;
        }
    };
    let [rtde, dashboard] = fake.addresses;
    let flange = forward(&q);
    println!(
        "fake-ur: UR10 ({:?}, RTDE up to {} Hz): RTDE on {rtde}, dashboard on {dashboard}; joints {q:?}, flange at {:?} m",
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
