//! The fake controller's URScript and motion: it runs exactly what the driver's programs say, at
//! the speed and acceleration they say, and refuses what it does not understand.

use std::time::Duration;

use reachcast_ur::fake::robot::{Faults, Refusal, Robot};
use reachcast_ur::fake::script::{Program, Statement, SyntaxError, complete, parse};
use reachcast_ur::modes::{robot_mode, runtime_state, safety_mode};
use reachcast_ur::poses::{JOINT_RANGE, MAX_ACCELERATION, MAX_SPEED, TaughtPoses, Which};
use reachcast_ur::urscript::{DEFAULT_REGISTER, goto, stop};

const TICK: Duration = Duration::from_millis(2);

fn taught(speed: f64, acceleration: f64) -> TaughtPoses {
    TaughtPoses {
        home: [0.0, -1.5, 1.5, -1.5, -1.5, 0.0],
        // The base leads: it moves 1 rad, the others less.
        targets: vec![
            [1.0, -1.2, 1.4, -1.5, -1.5, 0.3],
            [0.1, -1.5, 1.5, -1.5, -1.5, 0.0],
        ],
        speed,
        acceleration,
    }
}

/// Steps `robot` until its program ends; returns the time it took and the fastest joint speed.
fn run_out(robot: &mut Robot) -> (f64, f64) {
    let (mut t, mut fastest) = (0.0, 0.0f64);
    while robot.program().is_some() {
        robot.step(TICK);
        t += TICK.as_secs_f64();
        fastest = robot.qd.iter().fold(fastest, |m, v| m.max(v.abs()));
        assert!(t < 30.0, "the program never ends");
    }
    (t, fastest)
}

#[test]
fn the_driver_s_programs_parse_to_what_they_say() {
    let poses = taught(0.5, 1.0);
    let program = parse(&goto(&poses, Which::Target(0), 7, DEFAULT_REGISTER).unwrap()).unwrap();
    assert_eq!(
        program,
        Program {
            name: "reachcast_goto_7".into(),
            body: vec![
                Statement::MoveJ {
                    q: poses.targets[0],
                    a: 1.0,
                    v: 0.5
                },
                Statement::WriteRegister {
                    register: 24,
                    value: 7
                },
            ],
        }
    );
    assert_eq!(
        parse(&stop(&poses)).unwrap().body,
        vec![Statement::StopJ { a: 4.0 }]
    );
    let two = format!("{}{}", stop(&poses), "def half");
    assert_eq!(complete(&two), Some(stop(&poses).len()));
    assert_eq!(complete("def x():\n  stopj(1.0)\n"), None);
}

#[test]
fn what_is_not_the_subset_is_refused_with_its_line() {
    for (text, line) in [
        ("movej([0,0,0,0,0,0])\n", 1),
        ("def 9lives():\nend\n", 1),
        ("def p():\n  movej([0, 0, 0], a=1, v=1)\nend\n", 2),
        (
            "def p():\n  movej([0, 0, 0, 0, 0, nan], a=1, v=1)\nend\n",
            2,
        ),
        ("def p():\n  movel(p[0, 0, 0, 0, 0, 0])\nend\n", 2),
        ("def p():\n  write_output_integer_register(48, 1)\nend\n", 2),
        ("def p():\n  movej([0, 0, 0, 0, 0, 0], t=2)\nend\n", 2),
        ("def p():\n  stopj(1.0)\n", 2),
        ("def p():\nend\nstopj(1)\n", 3),
    ] {
        let got: Result<Program, SyntaxError> = parse(text);
        assert_eq!(got.map_err(|e| e.line), Err(line), "{text:?}");
    }
}

#[test]
fn movej_takes_the_trapezoid_s_time_at_the_commanded_limits_and_writes_its_register_last() {
    // Leading joint 1 rad at v 0.5 rad/s, a 1 rad/s²: 0.5 s up, 1.5 s at speed, 0.5 s down.
    let poses = taught(0.5, 1.0);
    let mut robot = Robot::at(poses.home);
    robot
        .run(parse(&goto(&poses, Which::Target(0), 3, 30).unwrap()).unwrap())
        .unwrap();
    assert_eq!(robot.runtime_state, runtime_state::PLAYING);
    robot.step(TICK);
    robot.step(Duration::from_secs(1));
    assert_eq!(robot.int_registers[30], 0, "not written before arrival");
    let (t, fastest) = run_out(&mut robot);
    assert!((t + 1.002 - 2.5).abs() < 0.01, "took {t} s more");
    assert!(fastest <= 0.5 + 1e-9, "leading joint at {fastest} rad/s");
    assert!(fastest > 0.49, "never reached its speed: {fastest}");
    assert_eq!(robot.q, poses.targets[0]);
    assert_eq!(robot.int_registers[30], 3);
    assert_eq!(robot.runtime_state, runtime_state::STOPPED);

    // 0.1 rad never reaches 0.5 rad/s at 1 rad/s²: a triangle of 2·√0.1 s.
    let mut short = Robot::at(poses.home);
    short
        .run(parse(&goto(&poses, Which::Target(1), 4, 30).unwrap()).unwrap())
        .unwrap();
    let (t, fastest) = run_out(&mut short);
    assert!((t - 2.0 * 0.1f64.sqrt()).abs() < 0.01, "took {t} s");
    assert!((fastest - 0.1f64.sqrt()).abs() < 0.01, "peak {fastest}");
}

#[test]
fn a_new_program_replaces_the_running_one_and_stopj_ends_it_where_it_is() {
    let poses = taught(0.5, 1.0);
    let mut robot = Robot::at(poses.home);
    robot
        .run(parse(&goto(&poses, Which::Target(0), 1, 24).unwrap()).unwrap())
        .unwrap();
    for _ in 0..200 {
        robot.step(TICK);
    }
    robot
        .run(parse(&goto(&poses, Which::Home, 2, 24).unwrap()).unwrap())
        .unwrap();
    run_out(&mut robot);
    assert_eq!(robot.q, poses.home);
    assert_eq!(robot.int_registers[24], 2, "the first never arrived");

    robot
        .run(parse(&goto(&poses, Which::Target(0), 3, 24).unwrap()).unwrap())
        .unwrap();
    for _ in 0..200 {
        robot.step(TICK);
    }
    robot.run(parse(&stop(&poses)).unwrap()).unwrap();
    let there = robot.q;
    run_out(&mut robot);
    assert_eq!(robot.q, there);
    assert!(robot.q[0] > 0.05 && robot.q[0] < 0.9, "stopped on the way");
    assert_eq!(robot.int_registers[24], 2);
}

#[test]
fn a_protective_stop_or_no_power_stops_the_arm_and_refuses_programs() {
    let poses = taught(0.5, 1.0);
    let mut robot = Robot::at(poses.home);
    robot.faults = Faults {
        protective_stop_after: Some(Duration::from_millis(300)),
        ..Faults::default()
    };
    robot
        .run(parse(&goto(&poses, Which::Target(0), 1, 24).unwrap()).unwrap())
        .unwrap();
    let (t, _) = run_out(&mut robot);
    assert!((t - 0.302).abs() < 0.005, "stopped after {t} s");
    assert_eq!(robot.safety_mode, safety_mode::PROTECTIVE_STOP);
    assert_eq!(robot.int_registers[24], 0);
    let again = robot.run(parse(&goto(&poses, Which::Home, 2, 24).unwrap()).unwrap());
    assert!(matches!(
        again,
        Err(Refusal::Safety {
            mode: "PROTECTIVE_STOP",
            ..
        })
    ));

    let mut off = Robot::at(poses.home);
    off.robot_mode = robot_mode::POWER_OFF;
    let refused = off.run(parse(&stop(&poses)).unwrap());
    assert!(matches!(
        refused,
        Err(Refusal::NotRunning {
            mode: "POWER_OFF",
            ..
        })
    ));
}

proptest::proptest! {
    /// Every program the driver can make parses back to its pose, limits, register and id.
    #[test]
    fn every_goto_program_parses_back_to_what_it_was_made_of(
        q in proptest::array::uniform6(-JOINT_RANGE..JOINT_RANGE),
        speed in 0.01..MAX_SPEED,
        acceleration in 0.01..MAX_ACCELERATION,
        id in 1u32..=i32::MAX as u32,
        register in 0u8..48,
    ) {
        let poses = TaughtPoses { home: q, targets: vec![q], speed, acceleration };
        let program = parse(&goto(&poses, Which::Home, id, register).unwrap()).unwrap();
        proptest::prop_assert_eq!(program.name, format!("reachcast_goto_{id}"));
        proptest::prop_assert_eq!(program.body, vec![
            Statement::MoveJ { q, a: acceleration, v: speed },
            Statement::WriteRegister { register: usize::from(register), value: id as i32 },
        ]);
    }

    /// Any text, cut anywhere, is a program or an error with a line; never a panic.
    #[test]
    fn garbage_and_cut_programs_never_panic(
        text in "(def [a-z_0-9]{0,8}\\(\\):\n|  movej\\(\\[[-0-9., e]{0,30}\\][, av=0-9.]{0,12}\\)\n|  stopj\\([0-9.]{0,4}\\)\n|  write_output_integer_register\\([0-9, -]{0,8}\\)\n|end\n|[^\n]{0,20}\n){0,6}",
        cut in 0usize..200,
    ) {
        let cut = text.char_indices().map(|(i, _)| i).find(|&i| i >= cut).unwrap_or(text.len());
        for piece in [&text[..], &text[..cut]] {
            if let Err(e) = parse(piece) {
                proptest::prop_assert!(e.line >= 1);
            }
            if let Some(end) = complete(piece) {
                proptest::prop_assert!(end <= piece.len());
            }
        }
    }
}
