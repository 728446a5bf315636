//! The UR10 as the driver's `Robot`, on the fake controller: a dropped RTDE stream or a silent
//! controller mid-move stops the arm and is the robot's fault, reported once, and no command
//! moves it afterwards.

use std::time::{Duration, Instant};

use reachcast_shared_types::seam::{Pose, RobotFault};
use reachcast_subscribers::launch::LaunchConfig;
use reachcast_subscribers::robot::{CommandError, Event, Robot, UrRobot};
use reachcast_ur::cell::{Cell, Ports};
use reachcast_ur::fake::robot::Robot as Arm;
use reachcast_ur::fake::{Fake, Series};
use reachcast_ur::modes::runtime_state;

/// A fake at home on ports the system picks, and the cell of config/ur10.toml that reaches it.
fn fake() -> (Fake, Cell) {
    let mut cell = LaunchConfig::ur10().robot.unwrap();
    cell.poses.speed = 0.2;
    cell.timeout_ms = 300;
    let any = Ports {
        rtde: 0,
        secondary: 0,
        dashboard: 0,
    };
    let fake = Fake::start(
        "127.0.0.1".parse().unwrap(),
        any,
        Series::Cb3,
        Arm::at(cell.poses.home),
    )
    .unwrap();
    let [rtde, secondary, dashboard] = fake.addresses.map(|a| a.port());
    cell.ports = Ports {
        rtde,
        secondary,
        dashboard,
    };
    (fake, cell)
}

/// Whether the fake's program ends within a second (the stop is sent as the fault is seen; the
/// fake runs it a moment later).
fn stops(fake: &Fake) -> bool {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(1) {
        if fake.with_robot(|r| r.runtime_state) == runtime_state::STOPPED {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

/// Ticks `robot` every 10 ms until it reports something, for at most `within`.
fn next_event(robot: &mut UrRobot, within: Duration) -> Option<Event> {
    let start = Instant::now();
    while start.elapsed() < within {
        if let Some(event) = robot.tick(0.01) {
            return Some(event);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

#[test]
fn a_move_is_reached_and_a_dropped_stream_mid_move_stops_the_arm_for_good() {
    let (fake, cell) = fake();
    let (mut robot, _) = UrRobot::connect(fake.host(), cell).unwrap();
    assert_eq!(robot.at(), Some(Pose::Home));
    robot.go(Pose::Target(1)).unwrap();
    assert_eq!(robot.goal(), Some(Pose::Target(1)));
    assert_eq!(robot.at(), None);
    assert_eq!(
        next_event(&mut robot, Duration::from_secs(5)),
        Some(Event::Reached(Pose::Target(1)))
    );
    assert_eq!(robot.at(), Some(Pose::Target(1)));
    assert!(matches!(
        robot.go(Pose::Target(4)),
        Err(CommandError::UnknownTarget {
            target: 4,
            taught: 4
        })
    ));

    robot.go(Pose::Home).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    fake.with_robot(|r| r.faults.drop_rtde_after = Some(Duration::ZERO));
    let Some(Event::Fault { fault, why }) = next_event(&mut robot, Duration::from_secs(2)) else {
        panic!("no fault");
    };
    assert_eq!(fault, RobotFault::Disconnected, "{why}");
    assert!(stops(&fake), "the arm was not stopped");
    let q = fake.with_robot(|r| r.q);
    assert_ne!(
        q,
        LaunchConfig::ur10().robot.unwrap().poses.home,
        "short of home"
    );
    assert_eq!(robot.tick(0.01), None, "reported once");
    let history = fake.with_robot(|r| r.history.len());
    assert!(matches!(
        robot.go(Pose::Home),
        Err(CommandError::Faulted(_))
    ));
    assert_eq!(fake.with_robot(|r| r.history.len()), history);
}

#[test]
fn a_controller_that_falls_silent_mid_move_is_a_timeout_and_the_arm_stops() {
    let (fake, cell) = fake();
    let (mut robot, _) = UrRobot::connect(fake.host(), cell).unwrap();
    robot.go(Pose::Target(0)).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    fake.with_robot(|r| r.faults.slow = Some(Duration::from_secs(2)));
    let Some(Event::Fault { fault, .. }) = next_event(&mut robot, Duration::from_secs(3)) else {
        panic!("no fault");
    };
    assert_eq!(fault, RobotFault::Timeout);
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(fake.with_robot(|r| r.runtime_state), runtime_state::STOPPED);
    assert_eq!(robot.goal(), None);
}
