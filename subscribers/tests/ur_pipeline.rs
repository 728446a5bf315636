//! The pipeline driving a UR10 on the fake controller, faults for real: the robot-driver killed
//! with SIGKILL mid-move, and a protective stop mid-move. Each test has its own iceoryx2
//! isolation and its own fake on a loopback address of its own.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use reachcast_motion::reduce::ReducerKind;
use reachcast_shared_types::isolation::{Claim, Isolation};
use reachcast_shared_types::messages::RobotStatus;
use reachcast_shared_types::seam::{RobotFault, RobotState};
use reachcast_shared_types::transport::{Receiver, node, receiver};
use reachcast_subscribers::launch::{LaunchConfig, write_robot};
use reachcast_subscribers::pipeline::session_launch;
use reachcast_subscribers::supervisor::{Event, Supervisor};
use reachcast_ur::cell::Cell;
use reachcast_ur::fake::robot::Robot;
use reachcast_ur::fake::{Fake, Series};
use reachcast_ur::modes::runtime_state;
use reachcast_ur::urscript::goto_id;

/// The deadline of the pipeline's robot-driver.
const DEADLINE: Duration = Duration::from_millis(200);

/// A scratch folder with a small model and the cell of config/ur10.toml, slowed so a motion
/// lasts about two seconds.
fn setup(name: &str) -> (PathBuf, PathBuf, Cell) {
    let dir = std::env::temp_dir().join(format!("reachcast-ur-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (model, _) = reachcast_tests::trained_on_simulation(4, ReducerKind::Fda, 1);
    let model_path = dir.join("model.json");
    model.save(&model_path).unwrap();
    let mut cell = LaunchConfig::ur10().robot.unwrap();
    cell.poses.speed = 0.15;
    cell.poses.acceleration = 0.5;
    cell.validate(4).unwrap();
    let cell_path = dir.join("cell.toml");
    write_robot(&cell_path, &cell).unwrap();
    (dir, model_path, cell)
}

/// The pipeline on a simulated subject reaching for ever, every process restarted when it dies,
/// its robot-driver driving the fake.
fn launch(
    claim: &Claim,
    dir: &Path,
    model: &Path,
    fake: &Fake,
    events: &mut Vec<(Instant, Event)>,
) -> Supervisor {
    reachcast_tests::process_binaries();
    let sensor = [
        "--source",
        "sim",
        "--seed",
        "2",
        "--classes",
        "4",
        "--repetitions",
        "20",
    ]
    .map(String::from)
    .to_vec();
    let mut config = session_launch(model, sensor, false, claim.isolation()).unwrap();
    for p in &mut config.process {
        p.restart = true;
        p.finish = false;
    }
    config
        .drive_ur(fake.host(), &dir.join("cell.toml"))
        .unwrap();
    Supervisor::start(&config, claim, &mut |e| {
        events.push((Instant::now(), e.clone()))
    })
    .unwrap()
}

/// Polls `supervisor` and drains `statuses` into `seen` until `done` holds, or `within` passes.
fn wait(
    supervisor: &mut Supervisor,
    events: &mut Vec<(Instant, Event)>,
    statuses: &Receiver<ipc::Service, RobotStatus>,
    seen: &mut Vec<RobotStatus>,
    within: Duration,
    mut done: impl FnMut(&[RobotStatus]) -> bool,
) -> bool {
    let start = Instant::now();
    while start.elapsed() < within {
        supervisor
            .poll(&mut |e| events.push((Instant::now(), e.clone())))
            .unwrap();
        statuses.drain(|s| seen.push(*s)).unwrap();
        if done(seen) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

#[test]
fn a_driver_killed_mid_move_is_restarted_stops_the_orphaned_motion_first_and_moves_only_on_fresh_commands()
 {
    let claim = Isolation::private("urkill").claim().unwrap();
    let (dir, model, cell) = setup("kill");
    let fake = Fake::on_free_loopback(Series::Cb3, Robot::at(cell.poses.home)).unwrap();
    let observer = node::<ipc::Service>("observer", claim.isolation()).unwrap();
    let statuses = receiver::<_, RobotStatus>(&observer).unwrap();
    let mut events = Vec::new();
    let mut supervisor = launch(&claim, &dir, &model, &fake, &mut events);
    let mut seen = Vec::new();

    // Mid-move: a goto running, well before its end.
    let moving = || {
        fake.with_robot(|r| {
            r.program()
                .and_then(goto_id)
                .filter(|_| r.qd.iter().any(|v| v.abs() > 0.05))
                .map(|id| (id, r.history.len()))
        })
    };
    let start = Instant::now();
    let (killed_id, before) = loop {
        supervisor
            .poll(&mut |e| events.push((Instant::now(), e.clone())))
            .unwrap();
        if let Some(m) = moving() {
            break m;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the arm never moved: {events:?}"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    let pid = supervisor.pid("robot-driver").unwrap();
    let killed = Instant::now();
    kill(Pid::from_raw(pid as i32), Signal::SIGKILL).unwrap();

    // Back within a second; the first program the new driver sends stops the orphaned motion.
    // What the killed driver published before it died is not the new one's.
    statuses.drain(|_| {}).unwrap();
    seen.clear();
    let first_after = |fake: &Fake| fake.with_robot(|r| r.history.get(before).cloned());
    assert!(
        wait(
            &mut supervisor,
            &mut events,
            &statuses,
            &mut seen,
            Duration::from_secs(5),
            |_| { first_after(&fake).is_some() }
        ),
        "the restarted driver sent nothing: {events:?}"
    );
    let back = events
        .iter()
        .find_map(|(t, e)| match e {
            Event::Started { name, restarts, .. }
                if name == "robot-driver" && *restarts > 0 && *t > killed =>
            {
                Some(*t)
            }
            _ => None,
        })
        .expect("robot-driver restarted");
    assert!(
        back - killed < Duration::from_secs(1),
        "back after {:?}",
        back - killed
    );
    assert_eq!(first_after(&fake).as_deref(), Some("reachcast_stop"));
    std::thread::sleep(Duration::from_millis(50));
    let (state, register) = fake.with_robot(|r| (r.runtime_state, r.int_registers[24]));
    assert_eq!(state, runtime_state::STOPPED);
    assert_ne!(
        register, killed_id as i32,
        "the orphaned motion never arrived"
    );

    // Then it moves again, on fresh commands only, with ids after the killed one's.
    assert!(
        wait(
            &mut supervisor,
            &mut events,
            &statuses,
            &mut seen,
            Duration::from_secs(30),
            |s| { s.iter().any(|s| s.state() == Ok(RobotState::Moving)) }
        ),
        "no command after the restart"
    );
    for status in seen.iter().filter(|s| s.state() == Ok(RobotState::Moving)) {
        let taken = status.last_command().unwrap();
        let age = Duration::from_nanos(taken.t_received_ns - taken.t_sensor_ns);
        assert!(age <= DEADLINE, "a command from {age:?} old evidence");
    }
    // The status is published as the program is sent; the fake runs it a moment later.
    let ids = || -> Vec<u32> {
        fake.with_robot(|r| {
            r.history
                .iter()
                .skip(before)
                .filter_map(|n| goto_id(n))
                .collect()
        })
    };
    wait(
        &mut supervisor,
        &mut events,
        &statuses,
        &mut seen,
        Duration::from_secs(1),
        |_| !ids().is_empty(),
    );
    let ids = ids();
    assert!(
        !ids.is_empty() && ids.iter().all(|&id| id > killed_id),
        "{ids:?} after {killed_id}"
    );

    supervisor.stop();
    drop((statuses, observer));
    assert!(claim.release().unwrap().left.is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_protective_stop_mid_move_reaches_the_robot_status_and_no_program_follows() {
    let claim = Isolation::private("urstop").claim().unwrap();
    let (dir, model, cell) = setup("stop");
    let fake = Fake::on_free_loopback(Series::Cb3, Robot::at(cell.poses.home)).unwrap();
    fake.with_robot(|r| r.faults.protective_stop_after = Some(Duration::from_millis(500)));
    let observer = node::<ipc::Service>("observer", claim.isolation()).unwrap();
    let statuses = receiver::<_, RobotStatus>(&observer).unwrap();
    let mut events = Vec::new();
    let mut supervisor = launch(&claim, &dir, &model, &fake, &mut events);
    let mut seen = Vec::new();
    assert!(
        wait(
            &mut supervisor,
            &mut events,
            &statuses,
            &mut seen,
            Duration::from_secs(60),
            |s| { s.iter().any(|s| s.state() == Ok(RobotState::Faulted)) }
        ),
        "no fault reached the robot's status: {seen:?}"
    );
    let faulted = seen
        .iter()
        .find(|s| s.state() == Ok(RobotState::Faulted))
        .unwrap();
    assert_eq!(faulted.fault(), Ok(Some(RobotFault::ProtectiveStop)));
    let programs = fake.with_robot(|r| r.history.len());

    // The subject goes on reaching and the FSM on commanding: nothing reaches the arm, and the
    // driver is not restarted.
    seen.clear();
    wait(
        &mut supervisor,
        &mut events,
        &statuses,
        &mut seen,
        Duration::from_secs(8),
        |_| false,
    );
    assert_eq!(
        fake.with_robot(|r| r.history.len()),
        programs,
        "a program after the fault"
    );
    assert!(
        !seen.iter().any(|s| s.state() == Ok(RobotState::Moving)),
        "moved after the fault: {seen:?}"
    );
    assert!(
        !events
            .iter()
            .any(|(_, e)| matches!(e, Event::Exited { name, .. } if name == "robot-driver")),
        "{events:?}"
    );

    supervisor.stop();
    drop((statuses, observer));
    assert!(claim.release().unwrap().left.is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}
