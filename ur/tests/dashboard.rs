//! Reading the dashboard's answers at bring-up: the robot is ready only when every answer says
//! so, a CB3's lack of a remote mode is no refusal, and an answer the driver cannot read is one.

use reachcast_ur::dashboard::{NotReady, Readiness};

fn answers(mode: &str, safety: &str, program: &str, remote: &str) -> [String; 4] {
    [mode, safety, program, remote].map(String::from)
}

#[test]
fn a_ready_robot_on_either_series_and_an_orphan_of_the_driver_s() {
    let ready = Readiness::read(&answers(
        "Robotmode: RUNNING",
        "Safetystatus: NORMAL",
        "STOPPED <unnamed>",
        "true",
    ));
    assert_eq!(ready, Ok(Readiness { orphan: None }));
    let cb3 = Readiness::read(&answers(
        "Robotmode: RUNNING\n",
        "Safetystatus: NORMAL",
        "STOPPED pick.urp",
        "could not understand: 'is in remote control'",
    ));
    assert_eq!(cb3, Ok(Readiness { orphan: None }));
    for state in ["PLAYING", "PAUSED"] {
        let left = Readiness::read(&answers(
            "Robotmode: RUNNING",
            "Safetystatus: NORMAL",
            &format!("{state} reachcast_goto_12"),
            "true",
        ));
        assert_eq!(
            left,
            Ok(Readiness {
                orphan: Some("reachcast_goto_12".into())
            })
        );
    }
}

#[test]
fn each_reason_not_to_drive_is_named() {
    let read = |mode: &str, safety: &str, program: &str, remote: &str| {
        Readiness::read(&answers(mode, safety, program, remote)).unwrap_err()
    };
    let ok = (
        "Robotmode: RUNNING",
        "Safetystatus: NORMAL",
        "STOPPED x",
        "true",
    );
    assert_eq!(
        read("Robotmode: IDLE", ok.1, ok.2, ok.3),
        NotReady::Mode("IDLE".into())
    );
    assert_eq!(
        read(ok.0, "Safetystatus: SYSTEM_EMERGENCY_STOP", ok.2, ok.3),
        NotReady::Safety("SYSTEM_EMERGENCY_STOP".into())
    );
    assert_eq!(read(ok.0, ok.1, ok.2, "false"), NotReady::Local);
    assert_eq!(
        read(ok.0, ok.1, "PAUSED pick.urp", ok.3),
        NotReady::Busy("pick.urp".into())
    );
    for (mode, safety, program, remote, question) in [
        ("RUNNING", ok.1, ok.2, ok.3, "robotmode"),
        (ok.0, "NORMAL", ok.2, ok.3, "safetystatus"),
        (ok.0, ok.1, "RUNNING x", ok.3, "programState"),
        (ok.0, ok.1, ok.2, "maybe", "is in remote control"),
    ] {
        assert!(
            matches!(read(mode, safety, program, remote), NotReady::Unreadable { question: q, .. } if q == question),
            "{question}"
        );
    }
}
