//! `replay-eval` when a process dies mid-run: a restarted predictor is reported and fails the run
//! unless tolerated; a dead sensor ends the run at once, naming it. The processes are killed by pid,
//! found as children of the `reachcast` process (the replay's supervisor runs inside it).

use std::io::Read;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use reachcast_datasets::format::write_session;
use reachcast_motion::reduce::ReducerKind;

/// The model, the data folder and the frame count of the short session every test replays: one
/// trial and the rest around it, ~7 s paced.
static FIXTURE: OnceLock<(PathBuf, PathBuf, usize)> = OnceLock::new();

/// A model and a folder with one short held-out session of its subject, written once for all the
/// tests of this file.
fn fixture() -> &'static (PathBuf, PathBuf, usize) {
    FIXTURE.get_or_init(|| {
        // replay-eval starts the processes from the folder of the `reachcast` binary.
        reachcast_tests::process_binaries();
        let dir = std::env::temp_dir().join(format!("reachcast-cli-faults-{}", std::process::id()));
        let data = dir.join("data");
        std::fs::create_dir_all(&data).unwrap();
        let (model, mut session) = reachcast_tests::trained_on_simulation(4, ReducerKind::Fda, 5);
        session.trials.truncate(1);
        let end = session.trials[0].backward.clone().unwrap().end + 150;
        session.frames.truncate(end);
        let path = dir.join("model.json");
        model.save(&path).unwrap();
        write_session(
            &session,
            data.join(format!(
                "{}-session{}.session.csv",
                session.subject, session.session
            )),
        )
        .unwrap();
        (path, data, session.frames.len())
    })
}

/// `reachcast replay-eval --json` of the fixture's session, with `extra` arguments, running.
fn replay_eval(extra: &[&str]) -> Child {
    let (model, data, _) = fixture();
    Command::new(env!("CARGO_BIN_EXE_reachcast"))
        .args(["replay-eval", "--model", model.to_str().unwrap()])
        .args(["--data", data.to_str().unwrap(), "--json"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The pid of `parent`'s child process running `program`, waited for up to 20 s.
fn child_named(parent: u32, program: &str) -> u32 {
    let start = Instant::now();
    loop {
        let found = std::fs::read_dir("/proc")
            .unwrap()
            .flatten()
            .find_map(|entry| {
                let pid: u32 = entry.file_name().to_str()?.parse().ok()?;
                let stat = std::fs::read_to_string(entry.path().join("stat")).ok()?;
                // `pid (comm) state ppid …`; comm may hold spaces, so split at its closing paren.
                let (head, tail) = stat.rsplit_once(") ")?;
                let comm = head.split_once(" (")?.1;
                let ppid: u32 = tail.split(' ').nth(1)?.parse().ok()?;
                (ppid == parent && comm == program).then_some(pid)
            });
        if let Some(pid) = found {
            return pid;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no {program} under pid {parent}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Kills `victim` with SIGKILL once the paced replay has been sending frames for a while; returns
/// the exit status, stdout and stderr, and how long after the kill `reachcast` exited.
fn kill_mid_run(victim: &str, extra: &[&str]) -> (ExitStatus, String, String, Duration) {
    let mut run = replay_eval(&[&["--paced"], extra].concat());
    // The sensor is the last process started: once it runs, the chain is up; 1.5 s later about
    // 150 frames of the ~7 s session went through.
    child_named(run.id(), "sensor");
    std::thread::sleep(Duration::from_millis(1500));
    let pid = child_named(run.id(), victim);
    kill(Pid::from_raw(pid as i32), Signal::SIGKILL).unwrap();
    let killed = Instant::now();
    let status = loop {
        if let Some(status) = run.try_wait().unwrap() {
            break status;
        }
        assert!(
            killed.elapsed() < Duration::from_secs(60),
            "replay-eval did not end"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let ended = killed.elapsed();
    let (mut stdout, mut stderr) = (String::new(), String::new());
    run.stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
    run.stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    (status, stdout, stderr, ended)
}

fn json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

#[test]
fn a_clean_replay_reports_zero_faults() {
    let frames = fixture().2 as u64;
    // Paced, as the kill tests: at 100 Hz the observer never falls behind its buffers.
    let run = replay_eval(&["--paced"]).wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    let faults = &json(&String::from_utf8_lossy(&run.stdout))["faults"];
    assert_eq!(
        *faults,
        serde_json::json!({
            "restarts": {"fsm": 0, "predictor": 0, "robot-driver": 0, "sensor": 0},
            "exits": [],
            "frames_sent": frames,
            "frames_lost": 0,
            "stale_commands": 0,
            "clean": true,
        })
    );
}

#[test]
fn a_predictor_killed_mid_run_fails_the_replay_and_names_the_restart() {
    let (status, stdout, stderr, _) = kill_mid_run("predictor", &[]);
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("the run was not clean — faults: predictor restarted 1×")
            && stderr.contains("--tolerate-faults"),
        "{stderr}"
    );
    let faults = &json(&stdout)["faults"];
    assert_eq!(faults["clean"], false, "{faults}");
    assert_eq!(faults["restarts"]["predictor"], 1, "{faults}");
    assert_eq!(faults["exits"], serde_json::json!(["predictor (SIGKILL)"]));
}

#[test]
fn a_tolerated_predictor_restart_is_scored_with_its_lost_frames() {
    let frames = fixture().2 as u64;
    let (status, stdout, stderr, _) = kill_mid_run("predictor", &["--tolerate-faults"]);
    assert!(status.success(), "{stderr}");
    let out = json(&stdout);
    let faults = &out["faults"];
    assert_eq!(faults["clean"], false, "{faults}");
    assert!(
        faults["restarts"]["predictor"].as_u64().unwrap() >= 1,
        "{faults}"
    );
    assert_eq!(faults["frames_sent"], frames, "{faults}");
    // Paced at 100 Hz, the predictor is away for at least its 100 ms back-off: ≥ 10 frames.
    let lost = faults["frames_lost"].as_u64().unwrap();
    assert!((10..frames / 2).contains(&lost), "{faults}");
    assert_eq!(faults["stale_commands"], 0, "{faults}");
    // A frame with no prediction has no FSM status either: it is among the lost.
    let unpredicted = out["live"]["unpredicted_frames"].as_u64().unwrap();
    assert!((1..=lost).contains(&unpredicted), "{out}");
}

#[test]
fn a_sensor_killed_mid_run_ends_the_replay_within_two_seconds_naming_it() {
    let frames = fixture().2;
    // Not even tolerated: the rest of the session was never sent.
    let (status, stdout, stderr, ended) = kill_mid_run("sensor", &["--tolerate-faults"]);
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        ended < Duration::from_secs(2),
        "ended {ended:?} after the kill"
    );
    assert!(stdout.is_empty(), "{stdout}");
    let said = stderr
        .lines()
        .find(|l| l.contains("sensor died (SIGKILL) before the session ended; frames 0.."))
        .unwrap_or_else(|| panic!("{stderr}"));
    // `frames 0..N of M were sent`, N about 150 (1.5 s at 100 Hz): well inside the session.
    let sent: usize = said
        .split("frames 0..")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{said}"));
    assert!((50..frames - 100).contains(&sent), "{said}");
    assert!(said.ends_with(&format!("of {frames} were sent")), "{said}");
}
