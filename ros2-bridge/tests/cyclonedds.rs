//! The bridge's ROS 2 messages against an independent DDS implementation: a Cyclone DDS peer
//! (`tests/peer.py`, PyPI `cyclonedds`) receives what `ros2-client` publishes, by ROS 2's topic and
//! type names, with the values the conversion gave. Skipped with a message when
//! `REACHCAST_CYCLONEDDS_PYTHON` does not name a Python with `cyclonedds` (`.ci/run` sets it).

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use reachcast_motion::online::Stamp;
use reachcast_motion::{Armband, CHANNELS};
use reachcast_ros2_bridge::convert::{Clock, STANDARD_GRAVITY, imu};
use reachcast_ros2_bridge::messages::Imu;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::SensorFrame;
use reachcast_shared_types::seam::FrameOrigin;
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, QosProfile,
};

fn peer_python() -> Option<String> {
    let python = std::env::var("REACHCAST_CYCLONEDDS_PYTHON").ok();
    if python.is_none() {
        eprintln!("skipped: REACHCAST_CYCLONEDDS_PYTHON is not set (a Python with cyclonedds 11)");
    }
    python
}

#[test]
fn a_cyclone_dds_peer_receives_an_armbands_imu_by_ros_2_names_in_si_units() {
    let Some(python) = peer_python() else { return };
    // A domain of this test's own: parallel runs do not meet.
    // DDS domains go up to 232 (their UDP ports); each test has a range of its own.
    let domain = 100 + (std::process::id() % 60) as u16;
    let peer = Command::new(python)
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peer.py"))
        .args([
            domain.to_string(),
            "imu".into(),
            "reachcast/upper_arm/imu".into(),
            "20".into(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the peer starts");

    let context = Context::with_options(ContextOptions::new().domain_id(domain)).unwrap();
    let mut node = context
        .new_node(
            NodeName::new("/reachcast", "bridge_test").unwrap(),
            NodeOptions::new(),
        )
        .unwrap();
    let qos = QosProfile::publisher_default().reliability_best_effort();
    let topic = node
        .create_topic(
            &Name::new("/reachcast/upper_arm", "imu").unwrap(),
            MessageTypeName::new("sensor_msgs", "Imu"),
            &qos,
        )
        .unwrap();
    let publisher = node.create_publisher::<Imu>(&topic, None).unwrap();
    let values: [f64; CHANNELS] = std::array::from_fn(|c| c as f64 * 0.25);
    let frame = SensorFrame::new(
        FrameOrigin {
            stamp: Stamp { stream: 1, seq: 0 },
            t_sensor_ns: 2_000_000_000,
        },
        values,
    );
    let clock = Clock::new(1_700_000_000_000_000_000, 1_000_000_000);
    let message = imu(&frame, Armband::UpperArm, &clock);
    // Best effort, and discovery takes a moment: publish until the peer has one.
    let started = Instant::now();
    let mut peer = peer;
    let status = loop {
        publisher.publish(message.clone()).unwrap();
        if let Some(status) = peer.try_wait().unwrap() {
            break status;
        }
        assert!(
            started.elapsed() < Duration::from_secs(25),
            "the peer never answered"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let output = peer.wait_with_output().unwrap();
    assert!(
        status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let got: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(got["frame_id"], "reachcast_upper_arm");
    assert_eq!(
        (got["sec"].as_i64(), got["nanosec"].as_u64()),
        (Some(1_700_000_001), Some(0))
    );
    assert_eq!(got["angular_velocity"], serde_json::json!([0.0, 0.25, 0.5]));
    let accel: Vec<f64> = serde_json::from_value(got["linear_acceleration"].clone()).unwrap();
    for (a, c) in accel.iter().zip([0.75, 1.0, 1.25]) {
        assert!((a - c * STANDARD_GRAVITY).abs() < 1e-12, "{accel:?}");
    }
    assert_eq!(got["orientation_covariance"][0], -1.0);
}

/// Starts the workspace's `program` with `args` in `isolation`, quiet.
fn start(isolation: &Isolation, program: &str, args: &[&str]) -> Child {
    Command::new(reachcast_tests::process_binaries().join(program))
        .args(args)
        .envs(isolation.env())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the process starts")
}

/// Processes killed and reaped when dropped, also when the test fails.
struct Running(Vec<Child>);

impl Drop for Running {
    fn drop(&mut self) {
        for process in &mut self.0 {
            let _ = process.kill();
            let _ = process.wait();
        }
    }
}

/// Starts the peer on `topic` of `kind` (`imu` or `prediction`) in `domain`.
fn peer(python: &str, domain: u16, kind: &str, topic: &str) -> Child {
    Command::new(python)
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peer.py"))
        .args([&domain.to_string(), kind, topic, "30"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the peer starts")
}

/// What a peer printed, once it exits successfully.
fn received(peer: Child) -> serde_json::Value {
    let output = peer.wait_with_output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

#[test]
fn the_bridge_process_republishes_a_running_pipelines_frames_predictions_statuses_and_commands() {
    let Some(python) = peer_python() else { return };
    // Built before a peer's time starts.
    reachcast_tests::process_binaries();
    let domain = 160 + (std::process::id() % 40) as u16;
    let dir = std::env::temp_dir().join(format!("reachcast-bridge-{}", std::process::id()));
    let model_file = reachcast_tests::saved_model(&dir, 4, 3);
    let model_arg = model_file.to_str().unwrap();
    let isolation = Isolation::private("bridge-test");
    let spawn = |program: &str, args: &[&str]| start(&isolation, program, args);
    let imu_peer = peer(&python, domain, "imu", "reachcast/forearm/imu");
    let emg_peer = peer(&python, domain, "emg", "reachcast/emg");
    let prediction_peer = peer(&python, domain, "prediction", "reachcast/prediction");
    let status_peer = peer(&python, domain, "fsm_status", "reachcast/fsm_status");
    let command_peer = peer(&python, domain, "robot_command", "reachcast/robot_command");
    let domain_arg = domain.to_string();
    let processes = Running(vec![
        spawn(
            "ros2-bridge",
            &["out", "--model", model_arg, "--domain", &domain_arg],
        ),
        spawn("predictor", &["--model", model_arg]),
        spawn("fsm", &["--model", model_arg]),
        spawn("robot-driver", &["--model", model_arg]),
        spawn("sensor", &reachcast_tests::SIM_SESSION),
    ]);
    let imu = received(imu_peer);
    let emg = received(emg_peer);
    let prediction = received(prediction_peer);
    let status = received(status_peer);
    // The session's first movement comes some seconds in.
    let command = received(command_peer);
    drop(processes);

    assert_eq!(imu["frame_id"], "reachcast_forearm");
    // At rest on the bench: little rotation, and gravity, 1 g, in m/s².
    let norm = |key: &str| -> f64 {
        let v: Vec<f64> = serde_json::from_value(imu[key].clone()).unwrap();
        v.iter().map(|x| x * x).sum::<f64>().sqrt()
    };
    assert!(norm("angular_velocity") < 0.2, "{imu}");
    let g = norm("linear_acceleration");
    assert!((g - STANDARD_GRAVITY).abs() < 0.5, "{g} m/s²: {imu}");
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs() as i64;
    assert!(
        (imu["sec"].as_i64().unwrap() - now).abs() < 60,
        "a wall-clock stamp: {imu}"
    );

    assert_eq!(
        prediction["classes"],
        serde_json::json!(["N", "E", "S", "W"])
    );
    let posteriors: Vec<f64> = serde_json::from_value(prediction["posteriors"].clone()).unwrap();
    assert_eq!(posteriors.len(), 4);
    assert!(
        (posteriors.iter().sum::<f64>() - 1.0).abs() < 1e-9,
        "{prediction}"
    );
    let p_motion = prediction["p_motion"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&p_motion), "{prediction}");

    assert_eq!(emg["frame_id"], "reachcast_armbands");
    let envelope: Vec<f64> = serde_json::from_value(emg["envelope"].clone()).unwrap();
    assert!(
        envelope.len() == 16 && envelope.iter().all(|v| v.is_finite() && *v >= 0.0),
        "{emg}"
    );
    let states = [
        "HOME",
        "EVIDENCE_ACCUMULATION",
        "SEND_COMMAND",
        "ON_TARGET",
        "BACK_MOVEMENT",
    ];
    for key in ["from_state", "to_state"] {
        assert!(states.contains(&status[key].as_str().unwrap()), "{status}");
    }
    assert!(status["prediction"].as_u64().unwrap() < 4, "{status}");
    // The first command of a session is to a target: the subject reaches before coming back.
    assert_eq!(command["kind"], "GO_TO", "{command}");
    assert!(command["target"].as_u64().unwrap() < 4, "{command}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_cyclone_dds_peers_commands_reach_the_pipeline_through_the_bridges_and_the_fsms_checks() {
    use iceoryx2::prelude::*;
    use reachcast_motion::fsm::Action;
    use reachcast_shared_types::messages::RobotCommand;
    use reachcast_shared_types::transport::{node, receiver};
    use reachcast_subscribers::handlers::OPERATOR_STREAM;

    let Some(python) = peer_python() else { return };
    reachcast_tests::process_binaries();
    let domain = 200 + (std::process::id() % 32) as u16;
    let dir = std::env::temp_dir().join(format!("reachcast-command-{}", std::process::id()));
    let model_file = reachcast_tests::saved_model(&dir, 4, 3);
    let model_arg = model_file.to_str().unwrap();
    let claim = Isolation::private("command-test").claim().unwrap();
    let isolation = claim.isolation().clone();
    let observer = node::<ipc::Service>("observer", &isolation).unwrap();
    let commands = receiver::<_, RobotCommand>(&observer).unwrap();
    let spawn = |program: &str, args: &[&str]| start(&isolation, program, args);
    let domain_arg = domain.to_string();
    let processes = Running(vec![
        spawn("fsm", &["--model", model_arg, "--operator-commands"]),
        spawn(
            "ros2-bridge",
            &[
                "in",
                "--model",
                model_arg,
                "--domain",
                &domain_arg,
                "--topics",
                "operator-command",
            ],
        ),
    ]);
    // A target the model does not have, one it has, a kind that is none, and home stamped 5 s ago.
    let mut peer = Command::new(python)
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peer.py"))
        .args([&domain_arg, "command", "reachcast/command", "30"])
        .args(["GO_TO:X", "GO_TO:S", "STOP:", "GO_HOME::5"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the peer starts");
    let started = Instant::now();
    let mut seen: Vec<RobotCommand> = Vec::new();
    while seen.len() < 3 && started.elapsed() < Duration::from_secs(30) {
        commands
            .drain(&mut |c: &RobotCommand| seen.push(*c))
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = peer.kill();
    let peer = peer.wait_with_output().unwrap();
    drop(processes);
    drop(commands);
    drop(observer);
    claim.release().unwrap();
    std::fs::remove_dir_all(&dir).unwrap();

    assert!(
        seen.len() >= 3,
        "only {} commands reached the robot; the peer said: {}",
        seen.len(),
        String::from_utf8_lossy(&peer.stderr)
    );
    for c in &seen {
        assert_eq!(c.stream, OPERATOR_STREAM);
        assert_eq!(
            Action::try_from(c),
            Ok(Action::GoTo { target: 2 }),
            "S is the model's third class; X, STOP and the stale GO_HOME are refused"
        );
    }
    assert!(
        seen.windows(2).all(|w| w[1].seq > w[0].seq),
        "the bridge numbers its commands"
    );
}
