//! The `reachcast` commands as a user runs them: exit codes, files written, messages on bad input.

use std::path::PathBuf;
use std::process::{Command, Output};

fn reachcast(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reachcast"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reachcast-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn simulate_writes_sessions_that_open_and_plot() {
    let dir = scratch("simulate");
    let out = dir.to_str().unwrap();
    let run = reachcast(&[
        "simulate",
        "--subjects",
        "2",
        "--classes",
        "4",
        "--sessions",
        "2",
        "--repetitions",
        "1",
        "--seed",
        "4",
        "--out",
        out,
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let dataset = reachcast_datasets::open(&dir).unwrap();
    assert_eq!(dataset.sessions.len(), 4);
    assert_eq!(dataset.sessions[0].classes, ["N", "E", "S", "W"]);
    assert!(dataset.sessions.iter().all(|s| s.trials.len() == 4));
    // The same seed writes the same files.
    let again = scratch("simulate-again");
    assert!(
        reachcast(&[
            "simulate",
            "--subjects",
            "2",
            "--classes",
            "4",
            "--sessions",
            "2",
            "--repetitions",
            "1",
            "--seed",
            "4",
            "--out",
            again.to_str().unwrap()
        ])
        .status
        .success()
    );
    let name = "s2-session1.session.csv";
    assert_eq!(
        std::fs::read(dir.join(name)).unwrap(),
        std::fs::read(again.join(name)).unwrap()
    );

    let png = dir.join("plot.png");
    let run = reachcast(&[
        "plot-session",
        dir.join(name).to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    assert_eq!(width, 1600);
    assert!(
        String::from_utf8_lossy(&run.stdout).contains("8 movements found"),
        "{}",
        String::from_utf8_lossy(&run.stdout)
    );
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&again).unwrap();
}

#[test]
fn bad_input_fails_with_a_message_and_no_panic() {
    let dir = scratch("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("broken.session.csv");
    std::fs::write(&file, "# {\"format\":\"reachcast-session\"}\n").unwrap();
    let cases: [(&[&str], &str); 4] = [
        (
            &[
                "plot-session",
                file.to_str().unwrap(),
                "--out",
                "/tmp/x.png",
            ],
            "broken.session.csv:1: not a reachcast session header",
        ),
        (
            &["plot-session", dir.to_str().unwrap(), "--out", "/tmp/x.png"],
            "broken.session.csv:1",
        ),
        (
            &[
                "plot-session",
                "/nonexistent/s.session.csv",
                "--out",
                "/tmp/x.png",
            ],
            "/nonexistent/s.session.csv",
        ),
        (
            &["simulate", "--classes", "5", "--out", dir.to_str().unwrap()],
            "4 or 8 targets",
        ),
    ];
    for (args, expected) in cases {
        let run = reachcast(args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
