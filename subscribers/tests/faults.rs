//! Faults, for real: processes killed with SIGKILL under the supervisor, a silent FSM, stale and
//! unknown commands, a model that does not fit (or not the source's rate), NaN frames. Every test has an iceoryx2 prefix and
//! root path of its own.

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use reachcast_motion::decision::DecisionStep;
use reachcast_motion::fsm::{Action, FsmState};
use reachcast_motion::online::Stamp;
use reachcast_motion::predictor::FramePrediction;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{
    FsmStatus, Prediction, RobotCommand, RobotStatus, SensorFrame,
};
use reachcast_shared_types::seam::{FrameOrigin, Pose, RobotState};
use reachcast_shared_types::transport::{Receiver, node, now_ns, receiver, sender};
use reachcast_subscribers::launch::LaunchConfig;
use reachcast_subscribers::pipeline::session_launch;
use reachcast_subscribers::supervisor::{Event, Supervisor};

/// The workspace's process binaries, built if this test run has not built them.
fn bin() -> PathBuf {
    reachcast_tests::process_binaries()
}

/// A small model trained on the simulator, written into `dir`.
fn model(dir: &Path) -> PathBuf {
    reachcast_tests::saved_model(dir, 4, 1)
}

/// Waits up to `within` for `ready`, draining `rx` into `seen`.
fn wait_for<T: reachcast_shared_types::transport::Topic>(
    rx: &Receiver<ipc::Service, T>,
    seen: &mut Vec<T>,
    within: Duration,
    ready: impl Fn(&[T]) -> bool,
) -> bool {
    let start = Instant::now();
    while start.elapsed() < within {
        rx.drain(|m| seen.push(*m)).unwrap();
        if ready(seen) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

#[test]
fn a_killed_process_is_back_within_a_second_and_a_restarted_predictor_rearms_the_fsm() {
    let claim = Isolation::private("faultkill").claim().unwrap();
    let iso = claim.isolation().clone();
    let model = model(
        Path::new(&iso.root)
            .parent()
            .unwrap()
            .join(format!("model-kill-{}", std::process::id()))
            .as_path(),
    );
    let sensor = [
        "--source",
        "sim",
        "--seed",
        "2",
        "--classes",
        "4",
        "--repetitions",
        "5",
        "--index",
        "1",
    ]
    .map(String::from)
    .to_vec();
    bin();
    let mut config = session_launch(&model, sensor, false, &iso).unwrap();
    for p in &mut config.process {
        p.restart = true;
        p.finish = false;
    }
    let observer = node::<ipc::Service>("observer", &iso).unwrap();
    let statuses = receiver::<_, FsmStatus>(&observer).unwrap();
    let mut events: Vec<(Instant, Event)> = Vec::new();
    let mut supervisor = Supervisor::start(&config, &claim, &mut |e| {
        events.push((Instant::now(), e.clone()))
    })
    .unwrap();
    let mut seen = Vec::new();
    assert!(
        wait_for(&statuses, &mut seen, Duration::from_secs(20), |s| s.len()
            > 100),
        "the pipeline never ran"
    );

    for name in ["robot-driver", "fsm", "predictor", "sensor"] {
        let pid = supervisor.pid(name).unwrap();
        let killed = Instant::now();
        kill(Pid::from_raw(pid as i32), Signal::SIGKILL).unwrap();
        let mut back = None;
        while killed.elapsed() < Duration::from_secs(3) && back.is_none() {
            supervisor
                .poll(&mut |e| events.push((Instant::now(), e.clone())))
                .unwrap();
            back = events.iter().find_map(|(t, e)| match e {
                Event::Started {
                    name: n, restarts, ..
                } if n == name && *restarts > 0 && *t > killed => Some(*t),
                _ => None,
            });
            std::thread::sleep(Duration::from_millis(5));
        }
        let back = back.unwrap_or_else(|| panic!("{name} was not restarted"));
        assert!(
            back - killed < Duration::from_secs(1),
            "{name} back after {:?}",
            back - killed
        );

        // The chain runs again.
        seen.clear();
        let ok = wait_for(&statuses, &mut seen, Duration::from_secs(10), |s| {
            s.len() > 50
        });
        assert!(ok, "no FSM status within 10 s of restarting {name}");
        if name == "predictor" {
            // A new predictor epoch sends the FSM Home: its first step after the restart starts at Home.
            let first = DecisionStep::try_from(&seen[0]).unwrap();
            assert_eq!(
                first.fsm.from,
                FsmState::Home,
                "first status after the predictor restart: {first:?}"
            );
        }
    }
    supervisor.stop();
    drop((statuses, observer));
    assert!(claim.release().unwrap().left.is_empty());
}

/// Waits up to 10 s for a spawned process to subscribe.
fn up(subscribed: impl Fn() -> bool, what: &str) {
    let start = Instant::now();
    while !subscribed() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{what} did not come up"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Starts one process of the pipeline's launch, as the launch starts it, with `model`.
fn spawn(name: &str, model: &Path, iso: &Isolation) -> Child {
    bin();
    let mut launch = LaunchConfig::pipeline();
    launch.set_var("model", model.display().to_string());
    let process = launch.process.iter().find(|p| p.name == name).unwrap();
    let mut command = Command::new(launch.program(process));
    command.args(launch.args(process).unwrap());
    for (k, v) in iso.env() {
        command.env(k, v);
    }
    command.spawn().unwrap()
}

#[test]
fn the_robot_refuses_stale_and_unknown_commands_and_holds_without_heartbeats() {
    let claim = Isolation::private("faultrobot").claim().unwrap();
    let iso = claim.isolation().clone();
    let dir = std::env::temp_dir().join(format!(
        "reachcast-faults-model-robot-{}",
        std::process::id()
    ));
    let model = model(&dir);
    let test = node::<ipc::Service>("test", &iso).unwrap();
    let commands = sender::<_, RobotCommand>(&test).unwrap();
    let heartbeats = sender::<_, FsmStatus>(&test).unwrap();
    let status = receiver::<_, RobotStatus>(&test).unwrap();
    // The pipeline's robot driver: a 200 ms deadline.
    let mut driver = spawn("robot-driver", &model, &iso);
    up(|| commands.receivers() > 0, "robot-driver");
    let origin = |seq, age_ms: u64| FrameOrigin {
        stamp: Stamp { stream: 1, seq },
        t_sensor_ns: now_ns() - age_ms * 1_000_000,
    };
    let beat = |seq| FsmStatus::new(origin(seq, 0), now_ns(), &reachcast_tests::resting_step());
    let order =
        |seq, target, age_ms| RobotCommand::new(origin(seq, age_ms), Action::GoTo { target });
    let at = |s: &RobotStatus, state, pose| s.state() == Ok(state) && s.pose() == Ok(pose);
    heartbeats.send(beat(1)).unwrap();
    commands.send(order(1, 9, 0)).unwrap(); // not a taught pose
    commands.send(order(2, 1, 500)).unwrap(); // stale
    let mut seen = Vec::new();
    assert!(
        !wait_for(&status, &mut seen, Duration::from_millis(300), |s| s
            .iter()
            .any(|s| s.state() == Ok(RobotState::Moving))),
        "moved on a refused command: {seen:?}"
    );

    // A fresh command with live heartbeats: the robot moves and arrives (15 cm at 0.5 m/s).
    heartbeats.send(beat(2)).unwrap();
    let mut beats = 3;
    commands.send(order(3, 1, 0)).unwrap();
    let arrived = {
        let start = Instant::now();
        loop {
            heartbeats.send(beat(beats)).unwrap();
            beats += 1;
            status.drain(|s| seen.push(*s)).unwrap();
            let arrived = seen
                .iter()
                .any(|s| at(s, RobotState::AtPose, Pose::Target(1)));
            if arrived || start.elapsed() > Duration::from_secs(3) {
                break arrived;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    };
    assert!(arrived, "{seen:?}");
    assert!(
        seen.iter()
            .any(|s| at(s, RobotState::Moving, Pose::Target(1))
                && s.last_command().is_some_and(|c| c.seq == 3))
    );

    // Going home, the FSM falls silent: the robot holds within the deadline and a tick.
    seen.clear();
    commands
        .send(RobotCommand::new(origin(4, 0), Action::GoHome))
        .unwrap();
    let silent = Instant::now();
    assert!(
        wait_for(&status, &mut seen, Duration::from_secs(2), |s| s
            .iter()
            .any(|s| s.state() == Ok(RobotState::Holding))),
        "{seen:?}"
    );
    assert!(
        silent.elapsed() < Duration::from_millis(600),
        "held after {:?}",
        silent.elapsed()
    );
    assert!(
        !seen.iter().any(|s| at(s, RobotState::AtPose, Pose::Home)),
        "reached home without heartbeats"
    );
    driver.kill().unwrap();
    driver.wait().unwrap();
    drop((commands, heartbeats, status, test));
    assert!(claim.release().unwrap().left.is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nan_frames_are_not_predicted_and_a_model_that_does_not_fit_is_refused() {
    let claim = Isolation::private("faultinput").claim().unwrap();
    let iso = claim.isolation().clone();
    let dir = std::env::temp_dir().join(format!(
        "reachcast-faults-model-input-{}",
        std::process::id()
    ));
    let model = model(&dir);

    let broken = dir.join("broken.json");
    let text = std::fs::read_to_string(&model).unwrap().replacen(
        "\"channels\": 28",
        "\"channels\": 27",
        1,
    );
    std::fs::write(&broken, text).unwrap();
    let refused = Command::new(bin().join("predictor"))
        .args(["--model", broken.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("model does not fit") && stderr.contains("27 channels"),
        "{stderr}"
    );

    // A source at another rate than the model's: the sensor refuses it before it publishes.
    let mut other_rate: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    other_rate["sample_rate_hz"] = 50.0.into();
    let other_rate_path = dir.join("fifty-hz.json");
    std::fs::write(&other_rate_path, other_rate.to_string()).unwrap();
    let refused = Command::new(bin().join("sensor"))
        .args([
            "--model",
            other_rate_path.to_str().unwrap(),
            "--source",
            "sim",
        ])
        .envs(iso.env())
        .output()
        .unwrap();
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("trained at 50 Hz but the frames are at 100 Hz"),
        "{stderr}"
    );

    let test = node::<ipc::Service>("test", &iso).unwrap();
    let frames = sender::<_, SensorFrame>(&test).unwrap();
    let predictions = receiver::<_, Prediction>(&test).unwrap();
    let mut predictor = spawn("predictor", &model, &iso);
    up(|| frames.receivers() > 0, "predictor");
    let mut values = [0.0; 28];
    values[5] = 1.0;
    values[19] = 1.0;
    for seq in 0..10u64 {
        let mut v = values;
        if seq == 4 {
            v[2] = f64::NAN;
        }
        if seq == 6 {
            v[10] = 1e6; // beyond the sEMG range
        }
        let origin = FrameOrigin {
            stamp: Stamp { stream: 3, seq },
            t_sensor_ns: now_ns(),
        };
        frames.send(SensorFrame::new(origin, v)).unwrap();
    }
    let mut seen = Vec::new();
    assert!(wait_for(
        &predictions,
        &mut seen,
        Duration::from_secs(5),
        |p| p.len() >= 8
    ));
    let seqs: Vec<u64> = seen.iter().map(|p| p.seq).collect();
    assert_eq!(seqs, [0, 1, 2, 3, 5, 7, 8, 9]);
    for p in &seen {
        let p = FramePrediction::try_from(p).unwrap();
        assert!(p.p_motion.is_finite() && p.posteriors[..4].iter().all(|x| x.is_finite()));
    }
    predictor.kill().unwrap();
    predictor.wait().unwrap();
    drop((frames, predictions, test));
    assert!(claim.release().unwrap().left.is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}
