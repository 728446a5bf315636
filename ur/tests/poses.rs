//! Taught poses: what a launch file may teach, and every way it may be wrong.

use core::f64::consts::FRAC_PI_2 as QUARTER;
use reachcast_ur::poses::{JOINT_RANGE, MAX_SPEED, PoseError, TaughtPoses, Which};

fn taught() -> TaughtPoses {
    TaughtPoses {
        home: [0.0, -QUARTER, QUARTER, -QUARTER, -QUARTER, 0.0],
        targets: vec![
            [0.5, -1.2, 1.4, -1.7, -QUARTER, 0.0],
            [-0.5, -1.2, 1.4, -1.7, -QUARTER, 0.0],
        ],
        speed: 1.05,
        acceleration: 1.4,
    }
}

#[test]
fn good_poses_pass_and_each_fault_is_named() {
    assert_eq!(taught().validate(2), Ok(()));
    assert_eq!(
        taught().validate(3),
        Err(PoseError::TargetCount { got: 2, classes: 3 })
    );
    let mut none = taught();
    none.targets.clear();
    assert_eq!(none.validate(0), Err(PoseError::NoTargets));
    let mut nan = taught();
    nan.targets[1][4] = f64::NAN;
    assert!(matches!(
        nan.validate(2),
        Err(PoseError::NotFinite {
            pose: Which::Target(1),
            joint: 4,
            ..
        })
    ));
    let mut far = taught();
    far.home[0] = JOINT_RANGE + 0.01;
    assert!(matches!(
        far.validate(2),
        Err(PoseError::OutOfRange {
            pose: Which::Home,
            joint: 0,
            ..
        })
    ));
    for (speed, acceleration, what) in [
        (0.0, 1.4, "speed"),
        (MAX_SPEED * 1.01, 1.4, "speed"),
        (f64::NAN, 1.4, "speed"),
        (1.0, -1.0, "acceleration"),
        (1.0, f64::INFINITY, "acceleration"),
    ] {
        let limits = TaughtPoses {
            speed,
            acceleration,
            ..taught()
        };
        assert!(
            matches!(limits.validate(2), Err(PoseError::Limit { what: w, .. }) if w == what),
            "speed {speed}, acceleration {acceleration}"
        );
    }
}

#[test]
fn a_launch_file_gives_six_joints_a_pose_and_nothing_unknown() {
    let good = "home = [0, -1.5708, 1.5708, -1.5708, -1.5708, 0]\n\
                targets = [[0.5, -1.2, 1.4, -1.7, -1.5708, 0]]\n\
                speed = 1.05\nacceleration = 1.4\n";
    let poses: TaughtPoses = toml::from_str(good).unwrap();
    assert_eq!(poses.targets.len(), 1);
    assert_eq!(poses.validate(1), Ok(()));
    let five = good.replace(
        "[0.5, -1.2, 1.4, -1.7, -1.5708, 0]",
        "[0.5, -1.2, 1.4, -1.7, 0]",
    );
    assert!(toml::from_str::<TaughtPoses>(&five).is_err());
    let unknown = format!("{good}blend = 0.1\n");
    assert!(toml::from_str::<TaughtPoses>(&unknown).is_err());
}

#[test]
fn the_table_shows_every_pose_with_its_flange() {
    let table = taught().table();
    let rows: Vec<&str> = table.lines().collect();
    assert_eq!(rows.len(), 4, "{table}");
    assert!(rows[1].starts_with("home"));
    assert!(rows[3].starts_with("target 1"));
}
