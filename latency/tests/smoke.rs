//! The `latency` command end to end: the real chain under the supervisor, every transport and
//! wait, for a second or a thousand frames each (what CI runs, so the command cannot rot).

use std::path::{Path, PathBuf};
use std::process::Command;

use reachcast_shared_types::probe::ProbeLog;

fn latency(out: &Path, args: &[&str]) -> std::process::Output {
    // The supervisor finds the processes next to the program that starts it, where cargo put
    // this package's binary.
    let bin = reachcast_tests::process_binaries();
    let exe = Path::new(env!("CARGO_BIN_EXE_latency"));
    assert_eq!(exe.parent(), Some(bin.as_path()));
    Command::new(exe)
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("latency runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reachcast-latency-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The row of stage `name` in a run of the JSON report.
fn stage<'a>(run: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    run["stages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["stage"] == name)
        .unwrap_or_else(|| panic!("{}: no stage {name}", run["name"]))
}

/// The budget the smoke run verifies against. The 3 ms bring-up budget is a release-build
/// check on a quiet control PC (`./launch.sh verify`); here the processes are debug builds
/// sharing two cores with the rest of the test suite, where one descheduled step of a hundred
/// is the p99.9. The check still runs and must report; its failing path is tested below.
const SMOKE_BUDGET: &str = "100ms";

#[test]
fn a_comparison_runs_every_wait_with_and_without_load_and_writes_its_reports() {
    let out = scratch("compare");
    let ran = latency(
        &out,
        &[
            "--paced",
            "1",
            "--afap",
            "1000",
            "--compare",
            "--spin-us",
            "20",
            "--verify",
            SMOKE_BUDGET,
            "--quiet",
        ],
    );
    let stdout = String::from_utf8_lossy(&ran.stdout);
    let stderr = String::from_utf8_lossy(&ran.stderr);
    assert!(ran.status.success(), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("verify: every per-step p99.9 within 100.000 ms"),
        "{stdout}"
    );

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("latency.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 12);
    for run in runs {
        let name = run["name"].as_str().unwrap();
        let frames = run["frames"].as_u64().unwrap();
        assert_eq!(frames, if name.contains("afap") { 1000 } else { 100 });
        let count = |name: &str| stage(run, name)["count"].as_u64().unwrap();
        // Every frame is predicted and decided; the last few may still be in flight at the end.
        for stage in ["predictor step", "fsm step", "sensor → robot-driver"] {
            assert!(
                count(stage) + 5 >= frames,
                "{name}: {stage} {}",
                count(stage)
            );
            assert!(count(stage) <= frames, "{name}: {stage} {}", count(stage));
        }
        let p50 = |name: &str| stage(run, name)["p50_ns"].as_u64().unwrap();
        assert!(
            p50("sensor → robot-driver") >= p50("fsm → robot-driver"),
            "end to end includes its last hop: {name}"
        );
        for process in ["sensor", "predictor", "fsm", "robot-driver"] {
            assert!(
                run["cpu"][process]["on_cpu_ms"].as_f64().unwrap() > 0.0,
                "{name}: {process}"
            );
        }
        assert!(out.join(format!("{name}.png")).exists());
        let logs: Vec<ProbeLog> = std::fs::read_dir(out.join(name))
            .unwrap()
            .map(|e| ProbeLog::read(&e.unwrap().path()).unwrap())
            .collect();
        assert_eq!(logs.len(), 4, "{name}: one log per process");
    }
    let ratios = json["ratios"].as_array().unwrap();
    // Blocking and spinning iceoryx2 against Unix sockets, at 3 hops and 3 end-to-end stages
    // (sampled → predictor, → fsm, → robot-driver), for each pacing and load.
    assert_eq!(ratios.len(), 2 * 4 * 6, "{ratios:?}");
    assert!(json["crossings"].as_array().unwrap().is_empty());
    assert!(out.join("end-to-end.png").exists());
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn a_step_over_the_budget_fails_the_check_and_is_named() {
    let out = scratch("budget");
    let ran = latency(&out, &["--paced", "0.5", "--verify", "0.001us", "--quiet"]);
    let stderr = String::from_utf8_lossy(&ran.stderr);
    assert_eq!(ran.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("over budget: predictor step p99.9"),
        "{stderr}"
    );
    assert!(stderr.contains("(iceoryx2-paced)"), "{stderr}");
    let refused = latency(&out, &["--paced", "1", "--verify", "fast"]);
    assert_eq!(
        refused.status.code(),
        Some(2),
        "clap refuses a budget that is no duration"
    );
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn two_hosts_are_measured_beside_one_from_the_frames_sampling() {
    let out = scratch("two-hosts");
    let ran = latency(&out, &["--paced", "1", "--two-hosts", "--quiet"]);
    let stdout = String::from_utf8_lossy(&ran.stdout);
    let stderr = String::from_utf8_lossy(&ran.stderr);
    assert!(ran.status.success(), "{stdout}\n{stderr}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("latency.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    let names: Vec<_> = runs.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["iceoryx2-paced", "iceoryx2-paced-two-hosts"]);
    let two = &runs[1];
    let across = stage(two, "sensor → bridge-in (ROS 2)");
    assert!(across["count"].as_u64().unwrap() > 50, "{across}");
    // The way across includes the sensor PC's own hop to its bridge.
    assert!(
        across["p50_ns"].as_u64() >= stage(two, "sensor → bridge-out")["p50_ns"].as_u64(),
        "{two}"
    );
    for process in ["bridge-in", "bridge-out", "predictor", "robot-driver"] {
        assert!(
            two["cpu"][process]["on_cpu_ms"].as_f64().unwrap() > 0.0,
            "{process}"
        );
    }
    let crossings = json["crossings"].as_array().unwrap();
    assert_eq!(crossings.len(), 1, "{crossings:?}");
    assert_eq!(crossings[0]["one_host"], "iceoryx2-paced");
    assert!(stdout.contains("two hosts (ROS 2) beside one"), "{stdout}");
    std::fs::remove_dir_all(&out).unwrap();
}
