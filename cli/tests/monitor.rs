//! `reachcast monitor` attached to a running launch: it shows the chain, and the chain does not
//! know it is there.

use std::process::Command;
use std::time::{Duration, Instant};

use iceoryx2::prelude::ipc;
use reachcast_motion::reduce::ReducerKind;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotStatus};
use reachcast_shared_types::transport::{Audience, audience, node, watcher};
use reachcast_subscribers::pipeline::{Until, run, session_launch};

/// Who receives the topics the monitor reads.
fn audiences(node: &iceoryx2::node::Node<ipc::Service>) -> [Audience; 3] {
    [
        audience::<_, Prediction>(node).unwrap(),
        audience::<_, FsmStatus>(node).unwrap(),
        audience::<_, RobotStatus>(node).unwrap(),
    ]
}

#[test]
fn the_monitor_shows_a_running_launch_and_adds_no_wake_up_to_the_chain() {
    let bin = reachcast_tests::process_binaries();
    let (model, _) = reachcast_tests::trained_on_simulation(4, ReducerKind::Fda, 3);
    let dir = std::env::temp_dir().join(format!("reachcast-monitor-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model_file = dir.join("model.json");
    model.save(&model_file).unwrap();

    let isolation = Isolation::private("monitor-test");
    // Nodes of this process do not count against the launch's claim.
    let ours = node::<ipc::Service>("test", &isolation).unwrap();
    let statuses = watcher::<_, FsmStatus>(&ours).unwrap();
    let source = reachcast_tests::SIM_SESSION;
    let config = session_launch(
        &model_file,
        source.iter().map(|s| s.to_string()).collect(),
        false,
        &isolation,
    )
    .unwrap();
    let launch =
        std::thread::spawn(move || run(&config, Until::Elapsed(Duration::from_secs(7)), |_| {}));

    let up = Instant::now();
    while statuses.senders() == 0 || statuses.read(|_| {}).unwrap() == 0 {
        assert!(
            up.elapsed() < Duration::from_secs(20),
            "the launch did not come up"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let without = audiences(&ours);
    let monitor = Command::new(bin.join("reachcast"))
        .args(["monitor", "--snapshot", "3", "--model"])
        .arg(&model_file)
        .envs(isolation.env())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Attached once it subscribes to every topic it reads.
    let attached = |now: &[Audience; 3]| {
        now.iter()
            .zip(&without)
            .all(|(n, w)| n.subscribers == w.subscribers + 1)
    };
    let mut with = audiences(&ours);
    let waiting = Instant::now();
    while !attached(&with) {
        assert!(
            waiting.elapsed() < Duration::from_secs(3),
            "the monitor did not attach: {with:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
        with = audiences(&ours);
    }
    let shown = monitor.wait_with_output().unwrap();
    let launched = launch.join().unwrap();
    assert!(
        shown.status.success(),
        "{}",
        String::from_utf8_lossy(&shown.stderr)
    );
    let listeners = |a: &[Audience; 3]| a.map(|a| a.listeners);
    assert_eq!(
        listeners(&with),
        listeners(&without),
        "the monitor is woken by no send"
    );
    launched.unwrap();

    let screen = String::from_utf8(shown.stdout).unwrap();
    assert!(screen.contains("reachcast monitor"), "{screen}");
    assert!(
        [
            "HOME",
            "EVIDENCE ACCUMULATION",
            "SEND COMMAND",
            "ON TARGET",
            "BACK MOVEMENT"
        ]
        .iter()
        .any(|s| screen.contains(s)),
        "the FSM's state: {screen}"
    );
    let fps: f64 = screen
        .split_whitespace()
        .zip(screen.split_whitespace().skip(1))
        .find(|(_, unit)| *unit == "frames/s")
        .and_then(|(n, _)| n.parse().ok())
        .expect("a frame rate");
    // The sensor's 100 Hz, give or take what a loaded machine does to its ticks.
    assert!((50.0..=150.0).contains(&fps), "{fps} frames/s: {screen}");
    for stage in ["predictor step", "fsm step", "sensor → fsm"] {
        let row = screen
            .lines()
            .find(|l| l.contains(stage))
            .unwrap_or_else(|| panic!("no {stage} row: {screen}"));
        let count: u64 = row
            .split_whitespace()
            .find_map(|w| w.parse().ok())
            .expect("a count");
        assert!(count > 100, "{row}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
