//! The pipeline driving a UR10 on the fake controller, faults for real: the robot-driver killed
//! with SIGKILL mid-move, and a protective stop mid-move, which reaches the FSM too. Each test has
//! its own iceoryx2 isolation and its own fake on a loopback address of its own.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use reachcast_motion::reduce::ReducerKind;
use reachcast_shared_types::isolation::{Claim, Isolation};
use reachcast_shared_types::messages::{RobotCommand, RobotStatus};
use reachcast_shared_types::seam::{RobotFault, RobotState};
use reachcast_shared_types::transport::{Receiver, node, receiver};
use reachcast_subscribers::launch::{LaunchConfig, write_robot};
use reachcast_subscribers::pipeline::session_launch;
use reachcast_subscribers::supervisor::{Event, Supervisor};
use reachcast_ur::fake::robot::Robot;
use reachcast_ur::fake::{Fake, Series};
use reachcast_ur::urscript::goto_id;

/// The deadline of the pipeline's robot-driver.
const DEADLINE: Duration = Duration::from_millis(200);

/// The pipeline on a simulated subject reaching for ever, every process restarted when it dies,
/// its robot-driver driving a fake UR10 with the cell of config/ur10.toml, slowed so a motion
/// lasts about two seconds; and what the test saw of it.
struct UrRun {
    // Dropped first, when a test fails: the launch stops before its controller does.
    supervisor: Supervisor,
    fake: Fake,
    events: Vec<(Instant, Event)>,
    statuses: Receiver<ipc::Service, RobotStatus>,
    commands: Receiver<ipc::Service, RobotCommand>,
    seen: Vec<RobotStatus>,
    dir: PathBuf,
    observer: Node<ipc::Service>,
    claim: Claim,
}

impl UrRun {
    fn start(name: &str, robot: impl FnOnce(&mut Robot)) -> Self {
        let claim = Isolation::private(name).claim().unwrap();
        let dir = std::env::temp_dir().join(format!("reachcast-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (model, _) = reachcast_tests::trained_on_simulation(4, ReducerKind::Fda, 1);
        let model_path = dir.join("model.json");
        model.save(&model_path).unwrap();
        let mut cell = LaunchConfig::ur10().robot.unwrap();
        cell.poses.speed = 0.15;
        cell.poses.acceleration = 0.5;
        // The fake's threads share two cores with the pipeline and the rest of the suite.
        cell.timeout_ms = 500;
        cell.validate(4).unwrap();
        write_robot(&dir.join("cell.toml"), &cell).unwrap();
        let mut arm = Robot::at(cell.poses.home);
        robot(&mut arm);
        let fake = Fake::on_free_loopback(Series::Cb3, arm).unwrap();

        let observer = node::<ipc::Service>("observer", claim.isolation()).unwrap();
        let statuses = receiver(&observer).unwrap();
        let commands = receiver(&observer).unwrap();
        reachcast_tests::process_binaries();
        let sensor = ["--source", "sim", "--seed", "2", "--classes", "4"]
            .into_iter()
            .chain(["--repetitions", "20"])
            .map(String::from)
            .collect();
        let mut config = session_launch(&model_path, sensor, false, claim.isolation()).unwrap();
        for p in &mut config.process {
            p.restart = true;
            p.finish = false;
        }
        config
            .drive_ur(fake.host(), &dir.join("cell.toml"))
            .unwrap();
        let mut events = Vec::new();
        let supervisor = Supervisor::start(&config, &claim, &mut |e| {
            events.push((Instant::now(), e.clone()))
        })
        .unwrap();
        Self {
            fake,
            supervisor,
            events,
            statuses,
            commands,
            seen: Vec::new(),
            dir,
            observer,
            claim,
        }
    }

    /// Stops the launch and checks it left nothing behind.
    fn finish(self) {
        let Self {
            mut supervisor,
            statuses,
            commands,
            observer,
            claim,
            dir,
            ..
        } = self;
        supervisor.stop();
        drop((statuses, commands, observer));
        assert!(claim.release().unwrap().left.is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Polls the supervisor and drains the robot's statuses into `seen` until `done` holds of the
    /// run, or `within` passes.
    fn until(&mut self, within: Duration, mut done: impl FnMut(&Self) -> bool) -> bool {
        let start = Instant::now();
        while start.elapsed() < within {
            let events = &mut self.events;
            self.supervisor
                .poll(&mut |e| events.push((Instant::now(), e.clone())))
                .unwrap();
            let seen = &mut self.seen;
            self.statuses.drain(|s| seen.push(*s)).unwrap();
            if done(self) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }

    fn saw(&self, state: RobotState) -> bool {
        self.seen.iter().any(|s| s.state() == Ok(state))
    }

    /// Forgets what was seen, and what is still on its way.
    fn forget(&mut self) {
        self.statuses.drain(|_| {}).unwrap();
        self.seen.clear();
    }

    /// The ids of the goto programs the fake started from its `from`-th program on.
    fn gotos_from(&self, from: usize) -> Vec<u32> {
        self.fake.with_robot(|r| {
            r.history
                .iter()
                .skip(from)
                .filter_map(|n| goto_id(n))
                .collect()
        })
    }
}

#[test]
fn a_driver_killed_mid_move_is_restarted_stops_the_orphaned_motion_first_and_moves_only_on_fresh_commands()
 {
    let mut run = UrRun::start("urkill", |_| {});

    // Mid-move: a goto running, well before its end.
    let mut mid_move = None;
    let moved = run.until(Duration::from_secs(60), |run| {
        mid_move = run.fake.with_robot(|r| {
            r.program()
                .and_then(goto_id)
                .filter(|_| r.qd.iter().any(|v| v.abs() > 0.05))
                .map(|id| (id, r.history.len()))
        });
        mid_move.is_some()
    });
    assert!(moved, "the arm never moved: {:?}", run.events);
    let (killed_id, before) = mid_move.unwrap();
    let pid = run.supervisor.pid("robot-driver").unwrap();
    let killed = Instant::now();
    kill(Pid::from_raw(pid as i32), Signal::SIGKILL).unwrap();
    // What the killed driver published before it died is not the new one's.
    run.forget();

    // Back within a second; the first program the new driver sends stops the orphaned motion.
    let first_after = |run: &UrRun| run.fake.with_robot(|r| r.history.get(before).cloned());
    assert!(
        run.until(Duration::from_secs(5), |run| first_after(run).is_some()),
        "the restarted driver sent nothing: {:?}",
        run.events
    );
    let back = run
        .events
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
    // The stop ran (a new command may already follow it), and the orphan never arrived.
    assert_eq!(first_after(&run).as_deref(), Some("reachcast_stop"));
    let register = run.fake.with_robot(|r| r.int_registers[24]);
    assert_ne!(register, killed_id as i32, "the orphaned motion arrived");

    // Then it moves again, on fresh commands only, with ids after the killed one's (the status
    // is published as the program is sent; the fake runs it a moment later).
    assert!(
        run.until(Duration::from_secs(30), |run| run.saw(RobotState::Moving)
            && !run.gotos_from(before).is_empty()),
        "no command after the restart"
    );
    for status in run
        .seen
        .iter()
        .filter(|s| s.state() == Ok(RobotState::Moving))
    {
        let taken = status.last_command().unwrap();
        let age = Duration::from_nanos(taken.t_received_ns - taken.t_sensor_ns);
        assert!(age <= DEADLINE, "a command from {age:?} old evidence");
    }
    let ids = run.gotos_from(before);
    assert!(
        ids.iter().all(|&id| id > killed_id),
        "{ids:?} after {killed_id}"
    );
}

#[test]
fn a_protective_stop_mid_move_reaches_the_robot_status_and_the_fsm_and_no_program_follows() {
    let mut run = UrRun::start("urstop", |arm| {
        arm.faults.protective_stop_after = Some(Duration::from_millis(500));
    });
    assert!(
        run.until(Duration::from_secs(60), |run| run.saw(RobotState::Faulted)),
        "no fault reached the robot's status: {:?}",
        run.seen
    );
    let faulted = run
        .seen
        .iter()
        .find(|s| s.state() == Ok(RobotState::Faulted))
        .unwrap();
    assert_eq!(faulted.fault(), Ok(Some(RobotFault::ProtectiveStop)));
    let programs = run.fake.with_robot(|r| r.history.len());
    // What the FSM sent before it heard of the fault.
    std::thread::sleep(Duration::from_millis(100));
    run.commands.drain(|_| {}).unwrap();

    // The subject goes on reaching and the FSM on deciding: no command goes out, nothing reaches
    // the arm, and the driver is not restarted.
    run.forget();
    run.until(Duration::from_secs(8), |_| false);
    assert_eq!(
        run.fake.with_robot(|r| r.history.len()),
        programs,
        "a program after the fault"
    );
    let mut sent = 0;
    run.commands.drain(|_| sent += 1).unwrap();
    assert_eq!(sent, 0, "the FSM commanded a faulted robot");
    assert!(
        !run.saw(RobotState::Moving),
        "moved after the fault: {:?}",
        run.seen
    );
    assert!(
        !run.events
            .iter()
            .any(|(_, e)| matches!(e, Event::Exited { name, .. } if name == "robot-driver")),
        "{:?}",
        run.events
    );
    run.finish();
}
