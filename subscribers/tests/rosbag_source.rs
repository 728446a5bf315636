//! `sensor --source rosbag`: a rosbag2 file through the four processes, every frame of the
//! session it opens as published and predicted; and a file the sensor cannot read, refused with
//! what is wrong before anything is published.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use reachcast_motion::reduce::ReducerKind;
use reachcast_shared_types::isolation::Isolation;
use reachcast_subscribers::pipeline::{Until, run, session_launch};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tools/reference/fixtures/rosbag")
        .join(name)
}

#[test]
fn a_rosbag_file_runs_through_the_pipeline_frame_for_frame() {
    let bag = fixture("synthetic_deg45_zstd.mcap");
    let session = reachcast_datasets::open(&bag).unwrap().sessions.remove(0);
    let dir = std::env::temp_dir().join(format!("reachcast-rosbag-source-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (model, _) = reachcast_tests::trained_on_simulation(4, ReducerKind::Fda, 1);
    let model_path = dir.join("model.json");
    model.save(&model_path).unwrap();
    let sensor = ["--source", "rosbag", "--path", bag.to_str().unwrap()]
        .map(String::from)
        .to_vec();
    let mut config =
        session_launch(&model_path, sensor, true, &Isolation::private("rosbag")).unwrap();
    let bin = reachcast_tests::process_binaries();
    for p in &mut config.process {
        p.program = Some(bin.join(&p.name));
    }
    let observed = run(
        &config,
        Until::Finished {
            timeout: Duration::from_secs(60),
        },
        |_| {},
    )
    .unwrap();
    let frames = session.frames.len();
    assert!(frames > 150, "{frames} frames");
    assert_eq!(observed.frames_seen(), frames as u64);
    assert_eq!(observed.decoded_predictions().count(), frames);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bag_with_the_wrong_schema_is_refused_naming_the_topic() {
    // Named as a recording is, so that it is the schema that is refused.
    let dir = std::env::temp_dir().join(format!("reachcast-rosbag-wrong-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bag = dir.join("wrong_deg135.mcap");
    std::fs::copy(fixture("wrong_schema.mcap"), &bag).unwrap();
    let run = Command::new(reachcast_tests::process_binaries().join("sensor"))
        .args(["--source", "rosbag", "--path"])
        .arg(&bag)
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let said = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{said}");
    assert!(!said.contains("panicked"), "{said}");
    assert!(
        said.contains("topic /RU_myo/imu") && said.contains("std_msgs/msg/String"),
        "{said}"
    );
}
