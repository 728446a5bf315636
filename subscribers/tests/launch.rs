//! The launch file says what the processes do: each process's topics in `config/pipeline.toml`
//! are the ones its handler publishes and subscribes to, and `config/ur10.toml` is that pipeline
//! driving a cell of its own.

use reachcast_publishers::SensorHandler;
use reachcast_shared_types::messages::{
    FsmStatus, Prediction, RobotCommand, RobotStatus, SensorFrame,
};
use reachcast_shared_types::serve::Ports;
use reachcast_subscribers::handlers::{FsmHandler, PredictorHandler, RobotDriverHandler};
use reachcast_subscribers::launch::{LaunchConfig, LaunchError, robot_of};

fn ports<P: Ports>() -> (Vec<String>, Vec<String>) {
    let names = |topics: &[&str]| {
        let mut v: Vec<String> = topics.iter().map(|t| t.to_string()).collect();
        v.sort();
        v
    };
    (names(P::PUBLISHES), names(P::SUBSCRIBES))
}

#[test]
fn every_process_of_the_launch_file_declares_its_handlers_topics() {
    let pipeline = LaunchConfig::pipeline();
    let declared = |name: &str| {
        let p = pipeline.process.iter().find(|p| p.name == name).unwrap();
        let mut publishes = p.publishes.clone();
        let mut subscribes = p.subscribes.clone();
        publishes.sort();
        subscribes.sort();
        (publishes, subscribes)
    };
    assert_eq!(
        declared("sensor"),
        ports::<SensorHandler<'static, Vec<SensorFrame>>>()
    );
    assert_eq!(
        declared("predictor"),
        ports::<PredictorHandler<Vec<Prediction>>>()
    );
    assert_eq!(
        declared("fsm"),
        ports::<FsmHandler<Vec<FsmStatus>, Vec<RobotCommand>>>()
    );
    assert_eq!(
        declared("robot-driver"),
        ports::<RobotDriverHandler<Vec<RobotStatus>>>()
    );
    assert_eq!(pipeline.process.len(), 4);
}

#[test]
fn the_ur10_launch_file_is_the_pipeline_driving_its_own_cell() {
    let dir = std::env::temp_dir().join(format!("reachcast-ur10-launch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("cell.toml");
    std::fs::write(&file, reachcast_subscribers::launch::UR10).unwrap();
    let launch = LaunchConfig::load(&file).unwrap();
    launch.check().unwrap();
    let pipeline = LaunchConfig::pipeline();
    let topics = |l: &LaunchConfig| -> Vec<_> {
        l.process
            .iter()
            .map(|p| (p.name.clone(), p.publishes.clone(), p.subscribes.clone()))
            .collect()
    };
    assert_eq!(topics(&launch), topics(&pipeline));

    // The driver reads the launch file's own [robot] table, and connects to its one host.
    let driver = launch
        .process
        .iter()
        .find(|p| p.name == "robot-driver")
        .unwrap();
    let args = launch.args(driver).unwrap();
    let after = |flag: &str| args[args.iter().position(|a| a == flag).unwrap() + 1].clone();
    assert_eq!(after("--robot"), "ur");
    assert_eq!(after("--host"), launch.vars["robot_host"]);
    assert_eq!(after("--cell"), file.display().to_string());
    let cell = robot_of(&file).unwrap();
    assert_eq!(Some(&cell), launch.robot.as_ref());
    cell.validate(4).unwrap();
    assert_eq!(cell.poses.targets.len(), 4);

    // A [robot] table that cannot be driven stops the launch before anything starts.
    let mut fast = launch.clone();
    fast.robot.as_mut().unwrap().poses.speed = 5.0;
    let refused = fast.check().unwrap_err().to_string();
    assert!(refused.contains("speed 5 is not in (0, 2.09"), "{refused}");
    let typo = reachcast_subscribers::launch::UR10.replace("joint_tolerance", "joint_tolerence");
    assert!(LaunchConfig::parse(&typo, "typo.toml").is_err());
    std::fs::write(&file, "[vars]\n").unwrap();
    assert!(matches!(robot_of(&file), Err(LaunchError::NoRobot(_))));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_two_hosts_launch_files_split_the_pipeline_where_its_frames_cross() {
    let [sensor_pc, robot_pc] = LaunchConfig::two_hosts();
    sensor_pc.check().unwrap();
    robot_pc.check().unwrap();
    let pipeline = LaunchConfig::pipeline();
    let find = |l: &LaunchConfig, name: &str| l.process.iter().find(|p| p.name == name).cloned();
    // The stages are on the robot PC as in the pipeline; the fsm also takes operators' commands.
    for name in ["predictor", "fsm", "robot-driver"] {
        let here = find(&robot_pc, name).unwrap();
        let there = find(&pipeline, name).unwrap();
        assert_eq!(here.publishes, there.publishes, "{name}");
        let mut extra = here.subscribes.clone();
        extra.retain(|t| !there.subscribes.contains(t));
        let expected: &[&str] = if name == "fsm" {
            &["operator-command"]
        } else {
            &[]
        };
        assert_eq!(extra, expected, "{name}");
        assert!(find(&sensor_pc, name).is_none(), "{name}");
    }
    // The frames cross once: out of the sensor PC, into the robot PC, and not back.
    let out = find(&sensor_pc, "bridge-out").unwrap();
    assert_eq!(out.args[0], "out");
    assert_eq!(out.subscribes, ["sensor-frame"]);
    assert_eq!(
        find(&sensor_pc, "sensor").unwrap().publishes,
        ["sensor-frame"]
    );
    let into = find(&robot_pc, "bridge-in").unwrap();
    assert_eq!(into.args[0], "in");
    assert_eq!(into.publishes, ["sensor-frame", "operator-command"]);
    let back = find(&robot_pc, "bridge-out").unwrap();
    assert!(!back.subscribes.contains(&"sensor-frame".to_string()));
    let topics = back
        .args
        .iter()
        .skip_while(|a| *a != "--topics")
        .nth(1)
        .unwrap();
    assert_eq!(topics.split(',').collect::<Vec<_>>(), back.subscribes);
}
