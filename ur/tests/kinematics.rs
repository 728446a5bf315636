//! The UR10's forward kinematics against numpy and scipy (`tools/reference/generate_ur10.py`), and
//! against the arm's own geometry where it is plain to see.

use glam::DVec3;
use reachcast_ur::kinematics::{Joints, forward};

#[derive(serde::Deserialize)]
struct Case {
    q: Joints,
    position: [f64; 3],
    rotation: [f64; 3],
}

#[derive(serde::Deserialize)]
struct Fixture {
    cases: Vec<Case>,
}

fn fixture() -> Fixture {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tools/reference/fixtures/ur10.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn flange_poses_match_numpy_and_scipy() {
    let cases = fixture().cases;
    assert_eq!(cases.len(), 200);
    for case in &cases {
        let pose = forward(&case.q);
        let position = DVec3::from(case.position);
        assert!(
            (pose.position - position).abs().max_element() < 1e-12,
            "q {:?}: position {} against {position}",
            case.q,
            pose.position
        );
        // A rotation vector stays within π; at π exactly, r and -r are the same rotation.
        let rotation = DVec3::from(case.rotation);
        assert!(pose.rotation.length() <= core::f64::consts::PI + 1e-12);
        let near = |r: DVec3| (pose.rotation - r).abs().max_element() < 1e-9;
        let at_pi = rotation.length() > core::f64::consts::PI - 1e-6;
        assert!(
            near(rotation) || (at_pi && near(-rotation)),
            "q {:?}: rotation {} against {rotation}",
            case.q,
            pose.rotation
        );
    }
}

#[test]
fn the_zero_pose_is_the_arm_stretched_out_along_x() {
    // All joints at zero: upper arm and forearm (0.612 + 0.5723 m) along -x, the wrist offsets
    // (0.163941 + 0.0922 m) along -y, the base height less wrist 2 (0.1273 - 0.1157 m) up.
    let pose = forward(&[0.0; 6]);
    let expected = DVec3::new(-1.1843, -0.256141, 0.0116);
    assert!(
        (pose.position - expected).abs().max_element() < 1e-12,
        "{}",
        pose.position
    );
    // Upright (shoulder and wrist 1 at -90°): the arm points straight up, 1.4273 m.
    let up = forward(&[
        0.0,
        -core::f64::consts::FRAC_PI_2,
        0.0,
        -core::f64::consts::FRAC_PI_2,
        0.0,
        0.0,
    ]);
    assert!(
        (up.position.z - (0.1273 + 0.612 + 0.5723 + 0.1157)).abs() < 1e-12,
        "{}",
        up.position
    );
}
