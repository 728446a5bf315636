//! The URScript programs: the taught pose at the taught limits, every digit of every joint, and
//! nothing for a pose that was not taught.

use reachcast_ur::poses::{TaughtPoses, Which};
use reachcast_ur::urscript::{DEFAULT_REGISTER, ScriptError, goto, goto_id, stop};

fn taught() -> TaughtPoses {
    TaughtPoses {
        home: [0.0, -1.25, 1.5, -1.75, -1.5, 0.0],
        targets: vec![[0.1234567890123, -1.2, 1e-7, -1.7, -1.5, 2.0]],
        speed: 1.05,
        acceleration: 1.4,
    }
}

#[test]
fn a_goto_program_moves_to_the_taught_pose_then_writes_its_id() {
    let program = goto(&taught(), Which::Home, 17, DEFAULT_REGISTER).unwrap();
    let name = program
        .strip_prefix("def ")
        .and_then(|p| p.split_once("()"))
        .unwrap()
        .0;
    assert_eq!(goto_id(name), Some(17));
    assert_eq!(goto_id("reachcast_stop"), None);
    assert_eq!(
        program,
        "def reachcast_goto_17():\n  movej([0.0, -1.25, 1.5, -1.75, -1.5, 0.0], a=1.4, v=1.05)\n  \
         write_output_integer_register(24, 17)\nend\n"
    );
}

#[test]
fn every_joint_is_written_with_the_digits_that_give_it_back() {
    let poses = taught();
    let program = goto(&poses, Which::Target(0), 3, 30).unwrap();
    let list = program
        .split_once("movej([")
        .and_then(|(_, rest)| rest.split_once(']'))
        .map(|(list, _)| list)
        .unwrap();
    assert!(!list.contains('e'), "no exponent: {list}");
    let joints: Vec<f64> = list.split(", ").map(|x| x.parse().unwrap()).collect();
    assert_eq!(joints, poses.targets[0]);
    assert!(program.contains("write_output_integer_register(30, 3)"));
}

#[test]
fn only_taught_poses_and_real_registers_make_a_program() {
    assert_eq!(
        goto(&taught(), Which::Target(1), 1, DEFAULT_REGISTER),
        Err(ScriptError::Untaught(Which::Target(1)))
    );
    assert_eq!(
        goto(&taught(), Which::Home, 1, 48),
        Err(ScriptError::Register(48))
    );
    // A stop brakes at least at STOP_ACCELERATION, however gently the motions start.
    assert_eq!(
        stop(&taught()),
        "def reachcast_stop():\n  stopj(4.0)\nend\n"
    );
    let hard = TaughtPoses {
        acceleration: 6.5,
        ..taught()
    };
    assert_eq!(stop(&hard), "def reachcast_stop():\n  stopj(6.5)\nend\n");
}
