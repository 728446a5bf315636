//! The `reachcast` commands as a user runs them: exit codes, files written, messages on bad input.

use std::path::PathBuf;
use std::process::{Command, Output};

fn reachcast(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reachcast"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Runs a command that must succeed; a failure shows its stderr.
fn reachcast_ok(args: &[&str]) -> Output {
    let run = reachcast(args);
    assert!(
        run.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    run
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reachcast-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Two 4-class subjects of two short sessions each, seed 4.
fn simulate_into(dir: &std::path::Path) {
    let args = "simulate --subjects 2 --classes 4 --sessions 2 --repetitions 1 --seed 4 --out";
    let mut args: Vec<&str> = args.split(' ').collect();
    args.push(dir.to_str().unwrap());
    reachcast_ok(&args);
}

#[test]
fn simulate_writes_sessions_that_open_and_plot() {
    let dir = scratch("simulate");
    simulate_into(&dir);
    let dataset = reachcast_datasets::open(&dir).unwrap();
    assert_eq!(dataset.sessions.len(), 4);
    assert_eq!(dataset.sessions[0].classes, ["N", "E", "S", "W"]);
    assert!(dataset.sessions.iter().all(|s| s.trials.len() == 4));
    // The same seed writes the same files.
    let again = scratch("simulate-again");
    simulate_into(&again);
    let name = "s2-session1.session.csv";
    assert_eq!(
        std::fs::read(dir.join(name)).unwrap(),
        std::fs::read(again.join(name)).unwrap()
    );

    let png = dir.join("plot.png");
    let run = reachcast_ok(&[
        "plot-session",
        dir.join(name).to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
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
    let cases: [(&[&str], &str); 9] = [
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
        // Options are checked before the recordings are read: the folder does not exist.
        (
            &[
                "train",
                "--data",
                "/nonexistent",
                "--confidence",
                "1.5",
                "--out",
                "/tmp/never.json",
            ],
            "confidence 1.5 must be in (0, 1]",
        ),
        (
            &[
                "train",
                "--data",
                "/nonexistent",
                "--folds",
                "1",
                "--out",
                "/tmp/never.json",
            ],
            "cross-validation needs at least 2 folds, not 1",
        ),
        (
            &[
                "train",
                "--data",
                "/nonexistent",
                "--reducer",
                "lda",
                "--out",
                "/tmp/never.json",
            ],
            "unknown reducer 'lda'; expected one of none, pca, pca-nmf, fda, fda-imu, imu, or auto",
        ),
        (
            &[
                "train",
                "--data",
                "/nonexistent",
                "--features",
                "orientation",
                "--out",
                "/tmp/never.json",
            ],
            "unknown feature set 'orientation'; expected paper, rotation-since-onset or time-since-onset",
        ),
        (
            &[
                "train",
                "--data",
                "/nonexistent",
                "--evidence",
                "logs",
                "--out",
                "/tmp/never.json",
            ],
            "unknown evidence accumulation 'logs'; expected posteriors or log-posteriors",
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

#[test]
fn train_writes_a_model_per_subject_that_test_model_scores_and_evaluate_reports() {
    let dir = scratch("pipeline");
    let data = dir.join("data");
    reachcast_ok(&[
        "simulate",
        "--subjects",
        "2",
        "--classes",
        "8",
        "--sessions",
        "3",
        "--repetitions",
        "2",
        "--seed",
        "6",
        "--out",
        data.to_str().unwrap(),
    ]);
    let data = data.to_str().unwrap();

    // Two subjects: --out becomes a folder of models.
    let models = dir.join("models");
    let run = reachcast_ok(&[
        "train",
        "--data",
        data,
        "--sessions",
        "0,1",
        "--folds",
        "3",
        "--confidence",
        "0.9",
        "--out",
        models.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        stdout.contains("s1: 32 movements of 8 classes; fda reducer, stratified folds: th_r = "),
        "{stdout}"
    );
    // The other split beside it, and the gap between the two.
    assert!(
        stdout.contains("   blocked folds: ") && stdout.contains("gap, stratified − blocked: "),
        "{stdout}"
    );
    // Protocol recordings keep the paper's intention filter and FSM.
    assert!(
        stdout.contains("out-and-back FSM") && !stdout.contains("intention filter: order "),
        "{stdout}"
    );
    let model = models.join("s2.model.json");
    // The model says how it was trained: the paper's mixtures and no budget for protocol
    // recordings, the folds and confidence given, and what the folds gave the rule it carries.
    let training = reachcast_motion::model::Model::load(&model)
        .unwrap()
        .training
        .expect("train records how it trained");
    assert_eq!(
        (training.movements, training.folds, training.split.as_str()),
        (32, 3, "stratified")
    );
    assert_eq!((training.confidence, training.max_decision_ms), (0.9, None));
    assert_eq!(
        training.direction,
        reachcast_motion::gmm::DirectionParams::default()
    );
    let line = stdout.lines().find(|l| l.starts_with("s2: ")).unwrap();
    let expected = format!(
        "→ {:.1} ± {:.1} % in {:.0} ± {:.0} ms",
        100.0 * training.expected.accuracy,
        100.0 * training.expected.accuracy_std,
        training.expected.decision_ms,
        training.expected.decision_std_ms
    );
    assert!(line.contains(&expected), "{line} should hold {expected}");
    assert_eq!(
        training.expected.reached_confidence,
        line.contains("the fastest at ≥ 90 %"),
        "{line}"
    );
    let test_model = |json: &[&str]| {
        let args = [
            "test-model",
            "--model",
            model.to_str().unwrap(),
            "--data",
            data,
        ];
        let on = ["--subject", "s2", "--sessions", "2"];
        reachcast_ok(&[&args[..], &on, json].concat())
    };
    let run = test_model(&[]);
    let said = String::from_utf8_lossy(&run.stdout);
    assert!(
        said.contains("  in hindsight, the same selection on these movements: th_r = "),
        "{said}"
    );
    assert!(
        said.contains(&format!(
            "  cross-validated in training (3 stratified folds, 32 movements): {:.1} ± ",
            100.0 * training.expected.accuracy
        )),
        "{said}"
    );

    let run = test_model(&["--json"]);
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(report["segmented"]["movements"], 16);
    assert_eq!(report["training"]["split"], "stratified");
    assert_eq!(report["segmented"]["hindsight"]["confidence"], 0.9);
    for key in [
        "accuracy",
        "mean_decision_ms",
        "std_decision_ms",
        "accuracy_at_pct",
        "per_class",
    ] {
        assert!(report["segmented"].get(key).is_some(), "segmented.{key}");
    }
    for key in [
        "decisions",
        "accuracy",
        "mean_decision_ms",
        "median_first_right_ms",
        "hmm_agreement",
        "wrong_transitions",
        "per_class",
    ] {
        assert!(report["live"].get(key).is_some(), "live.{key}");
    }
    assert!(
        report["live"]["accuracy"].as_f64().unwrap() > 0.7,
        "{report}"
    );
    assert_eq!(
        report["segmented"]["accuracy_at_pct"]
            .as_object()
            .unwrap()
            .len(),
        5
    );

    let out = dir.join("report");
    reachcast_ok(&[
        "evaluate",
        "--data",
        data,
        "--folds",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    let index = std::fs::read_to_string(out.join("index.md")).unwrap();
    for part in [
        "## 4 classes",
        "## 8 classes",
        "## Comparison",
        "accuracy-8-classes.png",
        "grid-time-4-classes.png",
        "| stratified | ",
        "| blocked | ",
        "| gap, stratified − blocked | ",
        "The reducer `train --reducer auto` takes for s1 (stratified folds",
        "![accuracy-time front](front-8-classes.png)",
        "## Motion intention",
        "| paper: HMM, order-4 band-pass | ",
    ] {
        assert!(index.contains(part), "index.md lacks {part}");
    }
    for file in [
        "accuracy-4-classes.png",
        "grid-accuracy-8-classes.png",
        "thresholds-8-classes.csv",
        "comparison.csv",
        "front-4-classes.png",
        "front-8-classes.csv",
        "movements-8-classes.csv",
    ] {
        assert!(out.join(file).is_file(), "{file}");
    }
    // The scikit-learn peer runs where a Python with it is given (CI's peers venv).
    if std::env::var_os("REACHCAST_SKLEARN_PYTHON").is_some() {
        let peer: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("peer-4-classes.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(peer["movements"], 24);
        assert!(index.contains("| scikit-learn, stratified (first subject) | "));
    } else {
        eprintln!("REACHCAST_SKLEARN_PYTHON not set: the scikit-learn peer of evaluate is not run");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["class_sets"].as_array().unwrap().len(), 2);
    let splits = summary["class_sets"][0]["splits"].as_array().unwrap();
    assert_eq!(
        (&splits[0]["split"], &splits[1]["split"]),
        (&"stratified".into(), &"blocked".into())
    );
    assert_eq!(
        summary["class_sets"][1]["comparison"]
            .as_array()
            .unwrap()
            .len(),
        3
    );

    // A folder with nothing recognisable says what it expected.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let run = reachcast(&[
        "train",
        "--data",
        empty.to_str().unwrap(),
        "--out",
        "/tmp/never.json",
    ]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("no recordings found"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn recordings_without_a_protocol_train_with_the_continuous_defaults_that_the_model_records() {
    let dir = scratch("continuous");
    let sim = dir.join("sim");
    let args = "simulate --subjects 1 --classes 4 --sessions 4 --repetitions 2 --seed 5 --out";
    let mut args: Vec<&str> = args.split(' ').collect();
    args.push(sim.to_str().unwrap());
    reachcast_ok(&args);
    // The same frames as recordings of one direction each with no trials, as the two-Myo files
    // are: every movement a recording holds has its class.
    let data = dir.join("continuous");
    std::fs::create_dir_all(&data).unwrap();
    for (i, mut session) in reachcast_datasets::open(&sim)
        .unwrap()
        .sessions
        .into_iter()
        .enumerate()
    {
        session.trials.clear();
        session.movement_class = Some(i % 4);
        let name = format!("s1-session{}.session.csv", session.session);
        reachcast_datasets::format::write_session(&session, data.join(name)).unwrap();
    }
    let model = dir.join("continuous.model.json");
    let run = reachcast_ok(&[
        "train",
        "--data",
        data.to_str().unwrap(),
        "--reducer",
        "none",
        "--folds",
        "3",
        "--out",
        model.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        stdout.contains("none reducer, log-posteriors evidence, the leading class at an undecided movement's end, blocked folds")
            && stdout.contains("  recordings without a protocol: log-posteriors evidence"),
        "{stdout}"
    );
    let model = reachcast_motion::model::Model::load(&model).unwrap();
    use reachcast_motion::evidence::{Accumulation, AtEnd};
    assert_eq!(
        (model.rule.accumulation, model.rule.at_end),
        (Accumulation::LogPosteriors, AtEnd::LeadingClass)
    );
    let training = model.training.unwrap();
    assert_eq!((training.folds, training.split.as_str()), (3, "blocked"));
    assert_eq!(
        (
            training.confidence,
            training.max_decision_ms,
            training.plateau
        ),
        (0.9, Some(250.0), 1)
    );
    // The choice says what it was held to: the mean of the chosen pair's neighbourhood.
    assert!(
        stdout.contains(", each cell by the mean accuracy of those within 1 grid step of it ("),
        "{stdout}"
    );
    // The live evidence starts the detector's onset delay before the live onset, as printed.
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("  lookback: live evidence starts "))
        .unwrap_or_else(|| panic!("no lookback line: {stdout}"));
    let number = |after: &str| -> f64 {
        let rest = &line[line.find(after).unwrap() + after.len()..];
        let end = rest
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap();
        rest[..end].parse().unwrap()
    };
    let samples = number("");
    let delay_ms = number("on held-out recordings, ");
    assert!(delay_ms > 50.0, "{line}");
    // Within half a sample of the delay, printed to the millisecond.
    let delay = delay_ms * model.sample_rate_hz / 1e3;
    assert!((samples - delay).abs() <= 0.55, "{line}");
    assert_eq!(model.rule.lookback as f64, samples);
    let d = &training.direction;
    assert_eq!(
        (d.max_components, d.gmm.restarts, d.gmm.reg_covar),
        (4, 5, 1e-2)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn train_on_derived_features_writes_a_model_that_records_them_and_runs() {
    let dir = scratch("derived");
    let data = dir.join("data");
    let data = data.to_str().unwrap();
    let model = dir.join("derived.model.json");
    let model = model.to_str().unwrap();
    // The options, then the paths, which may hold spaces.
    let run = |options: &str, paths: &[&str]| {
        let mut args: Vec<&str> = options.split(' ').collect();
        args.extend_from_slice(paths);
        reachcast_ok(&args)
    };
    let simulate = "simulate --subjects 1 --classes 4 --sessions 2 --repetitions 3 --seed 9 --out";
    run(simulate, &[data]);
    let train = "train --features rotation-since-onset --evidence log-posteriors --folds 3 \
                 --confidence 0.9 --data";
    let trained = run(train, &[data, "--out", model]);
    let stdout = String::from_utf8_lossy(&trained.stdout);
    assert!(
        stdout.contains(
            "fda reducer on rotation-since-onset inputs, log-posteriors evidence, stratified folds"
        ),
        "{stdout}"
    );
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model).unwrap()).unwrap();
    assert_eq!(file["features"], "rotation-since-onset");
    assert_eq!(file["reducer"]["inputs"], 46);
    assert_eq!(file["rule"]["accumulation"], "log-posteriors");
    // th_r is a margin from the grid of nats.
    let th_r = file["rule"]["ratio_threshold"].as_f64().unwrap();
    assert!(
        stdout.contains(&format!("th_r = {th_r:.0} nats")),
        "{stdout}"
    );
    let tested = run("test-model --json --data", &[data, "--model", model]);
    let report: serde_json::Value = serde_json::from_slice(&tested.stdout).unwrap();
    assert_eq!(report["segmented"]["movements"], 24);
    assert!(
        report["live"]["decisions"].as_u64().unwrap() > 0,
        "{report}"
    );

    let train = "train --features time-since-onset --folds 3 --data";
    let trained = run(train, &[data, "--out", model]);
    let stdout = String::from_utf8_lossy(&trained.stdout);
    assert!(
        stdout.contains("fda reducer on time-since-onset inputs, stratified folds"),
        "{stdout}"
    );
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model).unwrap()).unwrap();
    assert_eq!(file["features"], "time-since-onset");
    assert_eq!(file["reducer"]["inputs"], 29);
    let tested = run("test-model --json --data", &[data, "--model", model]);
    let report: serde_json::Value = serde_json::from_slice(&tested.stdout).unwrap();
    assert!(
        report["live"]["decisions"].as_u64().unwrap() > 0,
        "{report}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn replay_eval_through_the_processes_gives_test_models_live_block() {
    // replay-eval starts the processes from the folder of the `reachcast` binary.
    let bin = reachcast_tests::process_binaries();
    assert_eq!(
        bin,
        std::path::Path::new(env!("CARGO_BIN_EXE_reachcast"))
            .parent()
            .unwrap()
    );
    let dir = scratch("replay");
    let data = dir.join("data");
    let args = "simulate --subjects 1 --classes 4 --sessions 3 --repetitions 3 --seed 12 --out";
    let mut args: Vec<&str> = args.split(' ').collect();
    args.push(data.to_str().unwrap());
    reachcast_ok(&args);
    let data = data.to_str().unwrap();
    let model = dir.join("s1.json");
    reachcast_ok(&[
        "train",
        "--data",
        data,
        "--sessions",
        "0,1",
        "--folds",
        "3",
        "--out",
        model.to_str().unwrap(),
    ]);
    let model = model.to_str().unwrap();
    let offline = reachcast(&[
        "test-model",
        "--model",
        model,
        "--data",
        data,
        "--sessions",
        "2",
        "--json",
    ]);
    let live = reachcast_ok(&[
        "replay-eval",
        "--model",
        model,
        "--data",
        data,
        "--sessions",
        "2",
        "--json",
    ]);
    let offline: serde_json::Value = serde_json::from_slice(&offline.stdout).unwrap();
    let live: serde_json::Value = serde_json::from_slice(&live.stdout).unwrap();
    assert!(
        offline["live"]["decisions"].as_u64().unwrap() >= 10,
        "{offline}"
    );
    assert_eq!(
        live["live"], offline["live"],
        "the processes changed the result"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn test_model_refuses_a_malformed_model_naming_the_field_without_a_panic() {
    let dir = scratch("malformed-model");
    std::fs::create_dir_all(&dir).unwrap();
    let (model, session) =
        reachcast_tests::trained_on_simulation(4, reachcast_motion::reduce::ReducerKind::Fda, 3);
    let data = dir.join("data");
    std::fs::create_dir_all(&data).unwrap();
    reachcast_datasets::format::write_session(&session, data.join("s1-session0.session.csv"))
        .unwrap();
    type Edit = fn(&mut serde_json::Value);
    let cases: [(&str, Edit, &str); 3] = [
        (
            "zero-classes",
            |v| {
                v["classes"] = serde_json::json!([]);
                v["direction"]["classes"] = serde_json::json!([]);
            },
            "classes: 0 classes; 2 to 16 are supported",
        ),
        (
            "unstable-filter",
            |v| v["intention"]["sections"][0]["a"] = serde_json::json!([1.0, -2.0, 1.0018]),
            "intention.sections[0]: pole magnitude 1.0008",
        ),
        (
            "other-rate",
            |v| v["sample_rate_hz"] = 50.0.into(),
            "trained at 50 Hz but the frames are at 100 Hz",
        ),
    ];
    for (name, edit, expected) in cases {
        let mut json: serde_json::Value = serde_json::from_str(&model.to_json()).unwrap();
        edit(&mut json);
        let path = dir.join(format!("{name}.model.json"));
        std::fs::write(&path, json.to_string()).unwrap();
        let run = reachcast(&[
            "test-model",
            "--model",
            path.to_str().unwrap(),
            "--data",
            data.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{name}: test-model succeeded");
        assert!(stderr.contains(expected), "{name}: {stderr}");
        assert!(
            !stderr.contains("panicked") && !stderr.contains("backtrace"),
            "{name}: {stderr}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn train_refuses_an_intention_order_whose_filter_cannot_be_used_before_reading_data() {
    let run = reachcast(&[
        "train",
        "--data",
        "/nonexistent",
        "--intention-order",
        "50",
        "--out",
        "/tmp/never.json",
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        stderr.contains("intention filter order 50 is outside 1-8")
            && stderr.contains("--intention-order"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn train_refuses_gmm_starts_or_a_reg_covar_that_cannot_fit_before_reading_data() {
    for (flag, value, said) in [
        ("--gmm-starts", "0", "0 is not in 1..=100"),
        ("--reg-covar", "-1e-3", "'-1e-3' is not a finite number ≥ 0"),
    ] {
        let run = reachcast(&[
            "train",
            "--data",
            "/nonexistent",
            flag,
            value,
            "--out",
            "/tmp/never.json",
        ]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success());
        assert!(stderr.contains(said) && stderr.contains(flag), "{stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

#[test]
fn plot_session_draws_a_real_rosbag_and_names_what_is_wrong_with_a_damaged_one() {
    let dir = scratch("rosbag");
    std::fs::create_dir_all(&dir).unwrap();
    let fixtures =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tools/reference/fixtures/rosbag");
    let png = dir.join("bag.png");
    if let Some(real) = reachcast_tests::shared_data("myo-franka-9dir") {
        let run = reachcast_ok(&[
            "plot-session",
            real.join("H_r2deg90h1.mcap").to_str().unwrap(),
            "--out",
            png.to_str().unwrap(),
        ]);
        assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
        let said = String::from_utf8_lossy(&run.stdout);
        assert!(said.contains("H_r2deg90h1.mcap: 1972 frames"), "{said}");
    }

    let whole = std::fs::read(fixtures.join("synthetic_deg45_zstd.mcap")).unwrap();
    let cut = dir.join("synthetic_deg45_zstd.mcap");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    let run = reachcast(&[
        "plot-session",
        cut.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    let said = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{said}");
    assert!(!said.contains("panicked"), "{said}");
    assert!(
        said.contains("synthetic_deg45_zstd.mcap: offset ") && said.contains("truncated"),
        "{said}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn export_writes_mcap_files_that_open_as_the_sessions_they_were_and_converts_them_back() {
    let dir = scratch("export");
    let sim = dir.join("sim");
    simulate_into(&sim);
    let mcap = dir.join("mcap");
    let run = reachcast_ok(&[
        "export",
        "--data",
        sim.to_str().unwrap(),
        "--out",
        mcap.to_str().unwrap(),
    ]);
    let said = String::from_utf8_lossy(&run.stdout);
    assert!(
        said.contains("[4/4] ") && said.contains("s2-session1.mcap"),
        "{said}"
    );
    let original = reachcast_datasets::open(&sim).unwrap();
    let exported = reachcast_datasets::open(&mcap).unwrap();
    // Read from session files, and segmented as they are.
    assert_eq!(exported.format, original.format);
    assert_eq!(exported.sessions.len(), 4);
    for (a, b) in exported.sessions.iter().zip(&original.sessions) {
        assert_eq!(
            (&a.subject, a.session, &a.trials),
            (&b.subject, b.session, &b.trials)
        );
        assert_eq!(a.frames.len(), b.frames.len());
    }
    // Back to session files: what the exported files hold, exactly.
    let back = dir.join("back");
    reachcast_ok(&[
        "export",
        "--data",
        mcap.to_str().unwrap(),
        "--format",
        "session",
        "--out",
        back.to_str().unwrap(),
    ]);
    assert_eq!(
        reachcast_datasets::open(&back).unwrap().sessions,
        exported.sessions
    );

    let run = reachcast(&[
        "export",
        "--data",
        sim.to_str().unwrap(),
        "--format",
        "session",
        "--model",
        "model.json",
        "--out",
        back.to_str().unwrap(),
    ]);
    let said = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{said}");
    assert!(
        said.contains("--model replays sessions into MCAP files"),
        "{said}"
    );

    // A class subset, renumbered in the order given; a class the recordings lack is named.
    let subset = dir.join("subset");
    reachcast_ok(&[
        "export",
        "--data",
        sim.to_str().unwrap(),
        "--only-classes",
        "W,N",
        "--format",
        "session",
        "--out",
        subset.to_str().unwrap(),
    ]);
    let kept = reachcast_datasets::open(&subset).unwrap();
    assert_eq!(kept.sessions.len(), original.sessions.len());
    for (a, b) in kept.sessions.iter().zip(&original.sessions) {
        assert_eq!(a.classes, ["W", "N"]);
        let names = |s: &reachcast_datasets::Session| -> Vec<String> {
            s.trials
                .iter()
                .map(|t| s.classes[t.class].clone())
                .collect()
        };
        let expected: Vec<String> = names(b)
            .into_iter()
            .filter(|c| c == "W" || c == "N")
            .collect();
        assert_eq!(names(a), expected);
        assert_eq!(a.frames, b.frames);
    }
    let run = reachcast(&[
        "export",
        "--data",
        sim.to_str().unwrap(),
        "--only-classes",
        "N,up",
        "--out",
        subset.to_str().unwrap(),
    ]);
    let said = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{said}");
    assert!(said.contains("--only-classes: no class \"up\""), "{said}");
    let run = reachcast(&["export", "--data", "x", "--cut-at-rest", "--out", "y"]);
    let said = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{said}");
    assert!(
        said.contains("--part"),
        "--cut-at-rest needs --part: {said}"
    );

    // A recording beside the exports: the folder is refused, naming both kinds.
    let fixtures =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tools/reference/fixtures/rosbag");
    std::fs::copy(
        fixtures.join("synthetic_deg45_zstd.mcap"),
        mcap.join("synthetic_deg45_zstd.mcap"),
    )
    .unwrap();
    let png = dir.join("mixed.png");
    let run = reachcast(&[
        "plot-session",
        mcap.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    let said = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{said}");
    assert!(
        said.contains("mix sessions exported from sessions and rosbag recordings"),
        "{said}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
