//! A fake UR controller that speaks the controller's own protocols on its own ports — RTDE
//! (30004), the secondary interface (30002) and the dashboard server (29999) — over one modelled
//! robot that runs the driver's URScript: what the driver is tested against, and what a
//! third-party client (ur-rtde) holds it to. [`Fake::start`] binds every port on one address, so
//! several fakes run side by side on 127.0.0.N.

pub mod dashboard;
pub mod robot;
pub mod rtde_server;
pub mod script;
pub mod secondary;

use std::net::{IpAddr, SocketAddr, TcpListener};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::cell::Ports;
use crate::rtde::ControllerVersion;
use robot::Robot;

/// Which controller generation the fake is: its software version and RTDE's top rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Series {
    /// CB3, software 3.15: RTDE at up to 125 Hz.
    Cb3,
    /// e-Series, software 5.11: RTDE at up to 500 Hz.
    E,
}

impl Series {
    /// The software version it reports.
    pub fn version(self) -> ControllerVersion {
        match self {
            Self::Cb3 => ControllerVersion {
                major: 3,
                minor: 15,
                bugfix: 7,
                build: 106_331,
            },
            Self::E => ControllerVersion {
                major: 5,
                minor: 11,
                bugfix: 6,
                build: 1_097_032,
            },
        }
    }

    /// RTDE's top output rate, Hz.
    pub fn max_hz(self) -> f64 {
        match self {
            Self::Cb3 => 125.0,
            Self::E => 500.0,
        }
    }
}

/// How long a write to a client may block.
const WRITE_TIMEOUT: Duration = Duration::from_secs(1);

/// How often the fake advances its arm: the e-Series' control rate.
pub const MOTION_PERIOD: Duration = Duration::from_millis(2);

/// A running fake; dropping it stops its servers.
#[derive(Debug)]
pub struct Fake {
    robot: Arc<Mutex<Robot>>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    /// The addresses it listens on: RTDE, secondary, dashboard.
    pub addresses: [SocketAddr; 3],
}

impl Fake {
    /// Binds RTDE, the secondary interface and the dashboard on `host` and serves `robot` there,
    /// each client in a thread, and moves the arm in another.
    pub fn start(
        host: IpAddr,
        ports: Ports,
        series: Series,
        robot: Robot,
    ) -> std::io::Result<Self> {
        let robot = Arc::new(Mutex::new(robot));
        let stop = Arc::new(AtomicBool::new(false));
        let rtde = TcpListener::bind((host, ports.rtde))?;
        let secondary = TcpListener::bind((host, ports.secondary))?;
        let dashboard = TcpListener::bind((host, ports.dashboard))?;
        let addresses = [
            rtde.local_addr()?,
            secondary.local_addr()?,
            dashboard.local_addr()?,
        ];
        let threads = vec![
            motion(&robot, &stop),
            accept(rtde, &robot, &stop, move |stream, robot, stop| {
                if let Err(e) = rtde_server::serve(stream, robot, series, stop) {
                    eprintln!("fake-ur: {e}");
                }
            })?,
            accept(secondary, &robot, &stop, |stream, robot, stop| {
                if let Err(e) = secondary::serve(stream, robot, stop) {
                    eprintln!("fake-ur: secondary connection: {e}");
                }
            })?,
            accept(dashboard, &robot, &stop, |stream, robot, stop| {
                if let Err(e) = dashboard::serve(stream, robot, stop) {
                    eprintln!("fake-ur: dashboard connection: {e}");
                }
            })?,
        ];
        Ok(Self {
            robot,
            stop,
            threads,
            addresses,
        })
    }

    /// A fake on the standard ports of the first loopback address from 127.0.0.2 on where they
    /// are free: each fake its own controller address, as each cell has, so several run side by
    /// side (tests, demos) and a driver dials the ports a real controller has.
    pub fn on_free_loopback(series: Series, robot: Robot) -> std::io::Result<Self> {
        let mut last = None;
        for n in 2..=254u8 {
            let host = IpAddr::from([127, 0, 0, n]);
            match Self::start(host, Ports::default(), series, robot.clone()) {
                Ok(fake) => return Ok(fake),
                Err(e) if e.kind() == std::io::ErrorKind::AddrInUse => last = Some(e),
                Err(e) => return Err(e),
            }
        }
        Err(last.unwrap_or_else(|| std::io::Error::other("no loopback address")))
    }

    /// The address it listens on.
    pub fn host(&self) -> IpAddr {
        self.addresses[0].ip()
    }

    /// Changes the robot, as a fault or a motion would.
    pub fn with_robot<T>(&self, change: impl FnOnce(&mut Robot) -> T) -> T {
        change(&mut self.robot.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

impl Drop for Fake {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

/// The thread that moves the arm every [`MOTION_PERIOD`], by the time that really passed.
fn motion(robot: &Arc<Mutex<Robot>>, stop: &Arc<AtomicBool>) -> JoinHandle<()> {
    let (robot, stop) = (Arc::clone(robot), Arc::clone(stop));
    std::thread::spawn(move || {
        let mut last = std::time::Instant::now();
        while !stop.load(Ordering::Relaxed) {
            std::thread::sleep(MOTION_PERIOD);
            let now = std::time::Instant::now();
            robot
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .step(now - last);
            last = now;
        }
    })
}

/// A thread that accepts clients on `listener` until `stop`, serving each in a thread of its own.
fn accept(
    listener: TcpListener,
    robot: &Arc<Mutex<Robot>>,
    stop: &Arc<AtomicBool>,
    serve: impl Fn(std::net::TcpStream, &Mutex<Robot>, &AtomicBool) + Send + Sync + Copy + 'static,
) -> std::io::Result<JoinHandle<()>> {
    listener.set_nonblocking(true)?;
    let (robot, stop) = (Arc::clone(robot), Arc::clone(stop));
    Ok(std::thread::spawn(move || {
        let mut clients = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            match listener.accept() {
                Ok((stream, _)) => {
                    let (robot, stop) = (Arc::clone(&robot), Arc::clone(&stop));
                    clients.push(std::thread::spawn(move || {
                        // A client that stops reading fails a write within a second, so
                        // its server thread, and the fake's drop, never hang on it.
                        if stream.set_nonblocking(false).is_ok()
                            && stream.set_write_timeout(Some(WRITE_TIMEOUT)).is_ok()
                        {
                            let _ = stream.set_nodelay(true);
                            serve(stream, &robot, &stop);
                        }
                    }));
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    std::thread::sleep(Duration::from_millis(10));
                }
                Err(e) => {
                    eprintln!("fake-ur: accepting on {:?}: {e}", listener.local_addr());
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        }
        for client in clients {
            let _ = client.join();
        }
    }))
}
