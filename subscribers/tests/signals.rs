//! The supervisor and its signals, for real: SIGTERM, SIGHUP and SIGINT stop a launch and remove
//! what it made; a SIGKILLed supervisor takes its children with it and the next launch cleans up
//! after it; a second launch of one isolation is refused while the first runs, and so are processes
//! left running in it; a process that cannot start ends the launch instead of restarting for ever.
//! Every test has an iceoryx2 prefix and root path of its own.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use reachcast_motion::reduce::ReducerKind;
use reachcast_shared_types::isolation::{Isolation, IsolationError};
use reachcast_shared_types::messages::RobotStatus;
use reachcast_shared_types::transport::{node, receiver};
use reachcast_subscribers::launch::{LaunchConfig, LaunchError};
use reachcast_subscribers::pipeline::session_launch;
use reachcast_subscribers::supervisor::{Event, Supervisor};

/// The workspace's process binaries, built if this test run has not built them.
fn bin() -> PathBuf {
    reachcast_tests::process_binaries()
}

/// A launch file of the pipeline in `iso`, with a small model, the simulator in real time and the
/// workspace's binaries named by path, written into a folder of the test's `tag`.
fn launch_file(tag: &str, iso: &Isolation) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reachcast-{tag}-launch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (model, _) = reachcast_tests::trained_on_simulation(4, ReducerKind::Fda, 1);
    let model_path = dir.join("model.json");
    model.save(&model_path).unwrap();
    let sensor = ["--source", "sim", "--seed", "3", "--classes", "4"]
        .map(String::from)
        .to_vec();
    let mut config = session_launch(&model_path, sensor, false, iso).unwrap();
    for p in &mut config.process {
        p.program = Some(bin().join(&p.name));
    }
    let file = dir.join("launch.toml");
    std::fs::write(&file, config.to_toml()).unwrap();
    file
}

fn supervise(file: &Path) -> Child {
    Command::new(bin().join("supervisor"))
        .arg(file)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The pids of the running processes whose parent is `parent`.
fn children(parent: u32) -> Vec<u32> {
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
                // `pid (comm) state ppid …`; comm may hold spaces, so split after its ')'.
                stat.rsplit_once(')')
                    .and_then(|(_, rest)| rest.split_whitespace().nth(1)?.parse::<u32>().ok())
                    == Some(parent)
            })
        })
        .collect()
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        !stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z'))
    })
}

/// Waits until `parent` runs the launch's four processes and they have been up for a moment.
fn four_children(parent: u32) -> Vec<u32> {
    let start = Instant::now();
    loop {
        let pids = children(parent);
        if pids.len() == 4 {
            std::thread::sleep(Duration::from_millis(500));
            return pids;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the launch never came up: {pids:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn wait_gone(pids: &[u32], within: Duration) {
    let start = Instant::now();
    while pids.iter().any(|&p| alive(p)) {
        assert!(
            start.elapsed() < within,
            "still running after {within:?}: {:?}",
            pids.iter().filter(|&&p| alive(p)).collect::<Vec<_>>()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The `/dev/shm` entries of a prefix (a test may scan; a launch never does).
fn segments(prefix: &str) -> usize {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .count()
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn sigterm_sighup_and_sigint_stop_the_launch_and_remove_what_it_made() {
    for (signal, tag) in [
        (Signal::SIGTERM, "sigterm"),
        (Signal::SIGHUP, "sighup"),
        (Signal::SIGINT, "sigint"),
    ] {
        let iso = Isolation::private(tag);
        let file = launch_file(tag, &iso);
        let supervisor = supervise(&file);
        let pids = four_children(supervisor.id());
        assert!(segments(&iso.prefix) >= 5, "{signal}: no shared memory");
        kill(Pid::from_raw(supervisor.id() as i32), signal).unwrap();
        let output = supervisor.wait_with_output().unwrap();
        assert!(output.status.success(), "{signal}: {}", stderr(&output));
        assert!(
            stderr(&output).contains("all processes stopped, shared memory removed"),
            "{signal}: {}",
            stderr(&output)
        );
        wait_gone(&pids, Duration::from_secs(1));
        assert_eq!(segments(&iso.prefix), 0, "{signal}: shared memory left");
        assert!(
            !Path::new(&iso.root).exists(),
            "{signal}: {} left",
            iso.root
        );
        std::fs::remove_dir_all(file.parent().unwrap()).unwrap();
    }
}

#[test]
fn a_sigkilled_supervisor_takes_its_children_and_the_next_launch_cleans_up_after_it() {
    let iso = Isolation::private("sigkill");
    let file = launch_file("sigkill", &iso);
    let mut first = supervise(&file);
    let pids = four_children(first.id());
    first.kill().unwrap();
    first.wait().unwrap();
    wait_gone(&pids, Duration::from_secs(3));

    // The next launch of the same file takes over: no refusal, no restart loop.
    let second = supervise(&file);
    let pids = four_children(second.id());
    std::thread::sleep(Duration::from_secs(1));
    assert_eq!(children(second.id()), pids, "a process was restarted");
    kill(Pid::from_raw(second.id() as i32), Signal::SIGTERM).unwrap();
    let output = second.wait_with_output().unwrap();
    let said = stderr(&output);
    assert!(output.status.success(), "{said}");
    assert!(!said.contains("restarting"), "{said}");
    assert_eq!(segments(&iso.prefix), 0);
    assert!(!Path::new(&iso.root).exists());
    std::fs::remove_dir_all(file.parent().unwrap()).unwrap();
}

#[test]
fn a_second_launch_of_a_running_isolation_is_refused_and_the_first_runs_on() {
    let iso = Isolation::private("second");
    let file = launch_file("second", &iso);
    let first = supervise(&file);
    let pids = four_children(first.id());
    let started = Instant::now();
    let second = supervise(&file).wait_with_output().unwrap();
    assert!(!second.status.success());
    assert!(started.elapsed() < Duration::from_secs(5));
    let said = stderr(&second);
    assert!(
        said.contains(&format!("another launch (pid {})", first.id())),
        "{said}"
    );
    assert_eq!(children(first.id()), pids, "the first launch was disturbed");
    kill(Pid::from_raw(first.id() as i32), Signal::SIGTERM).unwrap();
    assert!(first.wait_with_output().unwrap().status.success());
    assert_eq!(segments(&iso.prefix), 0);
    std::fs::remove_dir_all(file.parent().unwrap()).unwrap();
}

#[test]
fn processes_left_running_in_an_isolation_are_refused_and_cleaned_up_once_dead() {
    let iso = Isolation::private("orphan");
    let file = launch_file("orphan", &iso);
    let config = LaunchConfig::load(&file).unwrap();
    // A process started by hand in the launch's isolation, as an orphan of an older launch would be.
    let driver = config
        .process
        .iter()
        .find(|p| p.name == "robot-driver")
        .unwrap();
    let mut orphan = Command::new(config.program(driver))
        .args(config.args(driver).unwrap())
        .envs(iso.env())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Up once its status publisher is.
    {
        let node = node::<ipc::Service>("watcher", &iso).unwrap();
        let status = receiver::<_, RobotStatus>(&node).unwrap();
        let start = Instant::now();
        while status.senders() == 0 {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "the driver never came up"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    let error = iso.claim().unwrap_err();
    assert!(matches!(error, IsolationError::InUse { .. }), "{error}");
    assert!(
        error
            .to_string()
            .contains(&format!("robot-driver (pid {})", orphan.id())),
        "{error}"
    );
    let refused = supervise(&file).wait_with_output().unwrap();
    assert!(!refused.status.success());
    assert!(stderr(&refused).contains("processes still use this isolation"));

    orphan.kill().unwrap();
    orphan.wait().unwrap();
    let claim = iso.claim().unwrap();
    assert_eq!(claim.cleaned_nodes(), 1);
    let released = claim.release().unwrap();
    assert!(released.left.is_empty(), "{released:?}");
    assert_eq!(segments(&iso.prefix), 0);
    std::fs::remove_dir_all(file.parent().unwrap()).unwrap();
}

#[test]
fn a_process_that_keeps_failing_at_its_start_ends_the_launch() {
    let mut config = LaunchConfig::parse(
        "[restart]\ninitial_backoff_ms = 50\nmax_backoff_ms = 100\nmax_start_failures = 3\n\
         [[process]]\nname = \"fails\"\nprogram = \"/bin/false\"\npublishes = []\nsubscribes = []\n",
        "fails.toml",
    )
    .unwrap();
    config.isolation = Some(Isolation::private("givesup"));
    let claim = config.isolation().claim().unwrap();
    let mut events = Vec::new();
    let mut supervisor =
        Supervisor::start(&config, &claim, &mut |e| events.push(e.clone())).unwrap();
    let start = Instant::now();
    let error = loop {
        if let Err(error) = supervisor.poll(&mut |e| events.push(e.clone())) {
            break error;
        }
        assert!(start.elapsed() < Duration::from_secs(5), "{events:?}");
        std::thread::sleep(Duration::from_millis(5));
    };
    assert!(
        matches!(&error, LaunchError::GaveUp { name, times: 3, .. } if name == "fails"),
        "{error}"
    );
    assert_eq!(
        error.to_string(),
        "fails exited 3 times in a row within 10 s of its start (exit code 1); it is not restarted again: its own message above says why"
    );
    let started = events
        .iter()
        .filter(|e| matches!(e, Event::Started { .. }))
        .count();
    assert_eq!(started, 3, "{events:?}");
    supervisor.stop();
    claim.release().unwrap();
}
