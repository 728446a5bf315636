//! The driver against the fake controller, over TCP: bring-up refuses a robot that is not ready,
//! commands reach their taught pose and are recognised on arrival, and every fault of a cell
//! reaches the driver as a fault, never as a retry.

use std::net::IpAddr;
use std::time::{Duration, Instant};

use reachcast_ur::cell::{Cell, Ports};
use reachcast_ur::dashboard::NotReady;
use reachcast_ur::driver::{DriverError, Fault, State, Ur};
use reachcast_ur::fake::robot::{Faults, Robot};
use reachcast_ur::fake::script::parse;
use reachcast_ur::fake::{Fake, Series};
use reachcast_ur::kinematics::forward;
use reachcast_ur::modes::{robot_mode, runtime_state, safety_mode};
use reachcast_ur::poses::{TaughtPoses, Which};

const HOST: &str = "127.0.0.1";

fn poses() -> TaughtPoses {
    TaughtPoses {
        home: [0.0, -1.5, 1.5, -1.5, -1.5, 0.0],
        targets: vec![
            [0.4, -1.3, 1.4, -1.6, -1.5, 0.0],
            [-0.4, -1.3, 1.4, -1.6, -1.5, 0.0],
        ],
        // Slow, so every motion outlasts what a test does during it by a second or more.
        speed: 0.3,
        acceleration: 1.0,
    }
}

/// A fake with `robot` on ports the system picks, and the cell that reaches it.
fn cell_with(robot: Robot) -> (Fake, Cell) {
    let any = Ports {
        rtde: 0,
        secondary: 0,
        dashboard: 0,
    };
    let fake = Fake::start(HOST.parse().unwrap(), any, Series::Cb3, robot).unwrap();
    let [rtde, secondary, dashboard] = fake.addresses.map(|a| a.port());
    let cell = Cell {
        ports: Ports {
            rtde,
            secondary,
            dashboard,
        },
        register: 24,
        frequency_hz: 125.0,
        // Looser than a cell's 100 ms: the fake's threads share two cores with the test suite.
        timeout_ms: 250,
        joint_tolerance: 0.005,
        poses: poses(),
    };
    cell.validate(2).unwrap();
    (fake, cell)
}

fn host() -> IpAddr {
    HOST.parse().unwrap()
}

/// Polls the driver until `done` holds of a state, or a fault, or `within` passes.
fn until(ur: &Ur, within: Duration, done: impl Fn(&State) -> bool) -> Result<State, Fault> {
    let start = Instant::now();
    loop {
        let state = ur.observe()?;
        if done(&state) {
            return Ok(state);
        }
        assert!(start.elapsed() < within, "not within {within:?}: {state:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_command_reaches_its_taught_pose_and_is_recognised_on_arrival() {
    let (fake, cell) = cell_with(Robot::at(poses().home));
    let (mut ur, up) = Ur::connect(host(), cell).unwrap();
    assert_eq!(up.version, Series::Cb3.version());
    assert_eq!(up.state.q, poses().home);
    assert_eq!(up.stopped_orphan, None);
    let id = ur.go(Which::Target(1)).unwrap();
    let moving = until(&ur, Duration::from_secs(2), |s| {
        s.runtime_state == runtime_state::PLAYING && s.q != poses().home
    })
    .unwrap();
    assert!(!ur.arrived(&moving, Which::Target(1), id));
    let there = until(&ur, Duration::from_secs(6), |s| {
        ur.arrived(s, Which::Target(1), id)
    })
    .unwrap();
    assert_eq!(there.register, id);
    assert_eq!(there.q, poses().targets[1]);
    let tcp = forward(&poses().targets[1]).to_array();
    assert!(
        there
            .tcp
            .iter()
            .zip(&tcp)
            .all(|(a, b)| (a - b).abs() < 1e-12)
    );
    assert_eq!(fake.with_robot(|r| r.int_registers[24]), id);
    drop(ur);
}

#[test]
fn a_newer_command_replaces_the_running_one_and_stop_holds_the_arm_short() {
    let (fake, cell) = cell_with(Robot::at(poses().home));
    let (mut ur, _) = Ur::connect(host(), cell).unwrap();
    let first = ur.go(Which::Target(0)).unwrap();
    until(&ur, Duration::from_secs(2), |s| s.q[0] > 0.05).unwrap();
    let second = ur.go(Which::Home).unwrap();
    assert_eq!(second, first + 1);
    let home = until(&ur, Duration::from_secs(3), |s| {
        ur.arrived(s, Which::Home, second)
    })
    .unwrap();
    assert_eq!(home.q, poses().home);

    ur.go(Which::Target(1)).unwrap();
    until(&ur, Duration::from_secs(2), |s| s.q[0] < -0.05).unwrap();
    ur.stop().unwrap();
    let stopped = until(&ur, Duration::from_secs(1), |s| {
        s.runtime_state == runtime_state::STOPPED
    })
    .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let later = ur.observe().unwrap();
    assert_eq!(later.q, stopped.q, "still");
    assert!(later.q[0] > -0.39, "short of the pose: {:?}", later.q);
    assert_eq!(later.register, second, "the stopped command never arrived");
    drop(fake);
}

#[test]
fn bring_up_refuses_a_robot_that_is_not_ready_and_says_why() {
    type Break = fn(&mut Robot);
    let cases: [(&str, Break); 4] = [
        ("power off", |r| r.robot_mode = robot_mode::POWER_OFF),
        ("protective stop", |r| {
            r.safety_mode = safety_mode::PROTECTIVE_STOP
        }),
        ("local control", |r| r.remote_control = false),
        ("a pendant program", |r| {
            let slow = "def pick_and_place():\n  movej([3.0, 0.0, 0.0, 0.0, 0.0, 0.0], a=0.1, v=0.1)\nend\n";
            r.run(parse(slow).unwrap()).unwrap()
        }),
    ];
    let mut refusals = Vec::new();
    for (what, break_it) in cases {
        let mut robot = Robot::at(poses().home);
        break_it(&mut robot);
        let (_fake, cell) = cell_with(robot);
        match Ur::connect(host(), cell) {
            Err(DriverError::NotReady(why)) => refusals.push(why),
            other => panic!("{what}: {other:?}"),
        }
    }
    assert_eq!(
        refusals,
        [
            NotReady::Mode("POWER_OFF".into()),
            NotReady::Safety("PROTECTIVE_STOP".into()),
            NotReady::Local,
            NotReady::Busy("pick_and_place".into()),
        ]
    );
    assert!(refusals[0].to_string().contains("power the arm on"));
}

#[test]
fn outputs_the_controller_refuses_are_named_and_nothing_moves() {
    let mut robot = Robot::at(poses().home);
    robot.faults = Faults {
        not_found: vec!["actual_TCP_pose".into()],
        in_use: vec!["output_int_register_24".into()],
        ..Faults::default()
    };
    let (fake, cell) = cell_with(robot);
    let err = Ur::connect(host(), cell).unwrap_err();
    assert_eq!(
        err.to_string(),
        "the controller refused RTDE outputs: actual_TCP_pose is NOT_FOUND, output_int_register_24 is IN_USE"
    );
    assert_eq!(fake.with_robot(|r| r.program().map(String::from)), None);
}

#[test]
fn a_protective_stop_mid_move_is_a_fault_and_no_command_goes_after_it() {
    let (fake, cell) = cell_with(Robot::at(poses().home));
    let (mut ur, _) = Ur::connect(host(), cell).unwrap();
    fake.with_robot(|r| r.faults.protective_stop_after = Some(Duration::from_millis(150)));
    let id = ur.go(Which::Target(0)).unwrap();
    let fault = until(&ur, Duration::from_secs(2), |_| false).unwrap_err();
    assert_eq!(fault, Fault::ProtectiveStop);
    let q = fake.with_robot(|r| r.q);
    assert!(q[0] > 0.0 && q[0] < 0.39, "stopped on the way: {q:?}");
    assert!(matches!(
        ur.go(Which::Home),
        Err(DriverError::Fault(Fault::ProtectiveStop))
    ));
    assert_ne!(fake.with_robot(|r| r.int_registers[24]), id);
}

#[test]
fn a_dropped_stream_and_a_slow_controller_are_faults() {
    let (fake, cell) = cell_with(Robot::at(poses().home));
    let (ur, _) = Ur::connect(host(), cell.clone()).unwrap();
    fake.with_robot(|r| r.faults.drop_rtde_after = Some(Duration::from_millis(200)));
    let dropped = until(&ur, Duration::from_secs(2), |_| false).unwrap_err();
    assert!(
        matches!(dropped, Fault::Disconnected(ref why) if why.contains("RTDE")),
        "{dropped}"
    );
    drop(ur);

    fake.with_robot(|r| {
        r.faults = Faults {
            slow: Some(Duration::from_millis(600)),
            ..Faults::default()
        }
    });
    // The handshake's replies come within the bring-up timeout; the stream does not keep 250 ms.
    let (ur, _) = Ur::connect(host(), cell).unwrap();
    let late = until(&ur, Duration::from_secs(3), |_| false).unwrap_err();
    // Whole milliseconds of an age past 250 ms: 250 or more.
    assert!(matches!(late, Fault::Timeout(ms) if ms >= 250), "{late}");
}

#[test]
fn a_driver_that_died_mid_move_leaves_a_program_the_next_one_stops_first() {
    let (_fake, cell) = cell_with(Robot::at(poses().home));
    let (mut ur, _) = Ur::connect(host(), cell.clone()).unwrap();
    let id = ur.go(Which::Target(0)).unwrap();
    until(&ur, Duration::from_secs(2), |s| s.q[0] > 0.05).unwrap();
    // As kill -9: no stop sent, the sockets left open until the process would have gone.
    std::mem::forget(ur);
    let (next, up) = Ur::connect(host(), cell).unwrap();
    assert_eq!(
        up.stopped_orphan.as_deref(),
        Some(format!("reachcast_goto_{id}").as_str())
    );
    let stopped = until(&next, Duration::from_secs(1), |s| {
        s.runtime_state == runtime_state::STOPPED
    })
    .unwrap();
    assert!(stopped.q[0] < 0.39, "stopped short: {:?}", stopped.q);
    assert_ne!(stopped.register, id);
}

#[test]
fn an_emergency_stop_or_a_loss_of_power_mid_move_is_a_fault() {
    for (stop, expected) in [
        (
            (|r: &mut Robot| r.safety_mode = safety_mode::ROBOT_EMERGENCY_STOP) as fn(&mut Robot),
            Fault::EmergencyStop("ROBOT_EMERGENCY_STOP"),
        ),
        (
            |r: &mut Robot| r.robot_mode = robot_mode::IDLE,
            Fault::Power("IDLE"),
        ),
    ] {
        let (fake, cell) = cell_with(Robot::at(poses().home));
        let (mut ur, _) = Ur::connect(host(), cell).unwrap();
        ur.go(Which::Target(0)).unwrap();
        until(&ur, Duration::from_secs(2), |s| s.q[0] > 0.05).unwrap();
        fake.with_robot(stop);
        assert_eq!(
            until(&ur, Duration::from_secs(2), |_| false).unwrap_err(),
            expected
        );
        assert_eq!(fake.with_robot(|r| r.program().map(String::from)), None);
    }
}

#[test]
fn a_driver_that_stops_stops_the_arm_it_moved() {
    let (fake, cell) = cell_with(Robot::at(poses().home));
    let (mut ur, _) = Ur::connect(host(), cell).unwrap();
    ur.go(Which::Target(0)).unwrap();
    until(&ur, Duration::from_secs(2), |s| s.q[0] > 0.05).unwrap();
    drop(ur);
    // The drop waited for RTDE to show the arm stopped.
    let (state, q, last) = fake.with_robot(|r| {
        (
            r.runtime_state,
            r.q,
            r.history.back().cloned().unwrap_or_default(),
        )
    });
    assert_eq!(state, runtime_state::STOPPED);
    assert_eq!(last, "reachcast_stop");
    assert!(q[0] < 0.39, "short of the pose: {q:?}");
}

#[test]
fn a_dropped_secondary_interface_is_a_fault_and_the_dashboard_stops_the_arm() {
    let (fake, cell) = cell_with(Robot::at(poses().home));
    let (mut ur, _) = Ur::connect(host(), cell).unwrap();
    ur.go(Which::Target(0)).unwrap();
    until(&ur, Duration::from_secs(2), |s| s.q[0] > 0.05).unwrap();
    fake.with_robot(|r| r.faults.drop_secondary_after = Some(Duration::ZERO));
    let lost = until(&ur, Duration::from_secs(2), |_| false).unwrap_err();
    assert!(
        matches!(lost, Fault::Disconnected(ref why) if why.contains("secondary")),
        "{lost}"
    );
    let programs = fake.with_robot(|r| r.history.len());
    ur.stop().unwrap();
    let (state, q) = fake.with_robot(|r| (r.runtime_state, r.q));
    assert_eq!(state, runtime_state::STOPPED, "the dashboard's stop");
    assert!(q[0] < 0.39, "short of the pose: {q:?}");
    assert_eq!(
        fake.with_robot(|r| r.history.len()),
        programs,
        "no program sent"
    );
    assert!(matches!(ur.go(Which::Home), Err(DriverError::Fault(_))));
}
