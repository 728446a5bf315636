//! The services over real iceoryx2 shared memory, isolated by a prefix and root path of this test's
//! own.

use std::time::Duration;

use iceoryx2::prelude::*;
use reachcast_shared_types::messages::{Prediction, RobotCommand, SensorFrame, command};
use reachcast_shared_types::transport::{Isolation, node, now_ns, receiver, sender};

#[test]
fn messages_cross_the_services_and_a_second_publisher_is_refused() {
    let isolation = Isolation::private("transport");
    let root = std::path::PathBuf::from(&isolation.root);
    run(&isolation);
    assert!(isolation.remove_files().unwrap() > 0);
    let left = std::fs::read_dir("/dev/shm").unwrap().flatten();
    assert!(!left.into_iter().any(|e| {
        e.file_name()
            .to_string_lossy()
            .starts_with(&isolation.prefix)
    }));
    assert!(!root.exists());
}

fn run(isolation: &Isolation) {
    let node = node::<ipc::Service>("transport-test", isolation).unwrap();
    let frames = sender::<_, SensorFrame>(&node).unwrap();
    let received = receiver::<_, SensorFrame>(&node).unwrap();
    let commands = receiver::<_, RobotCommand>(&node).unwrap();

    let second = sender::<_, SensorFrame>(&node)
        .err()
        .expect("a second publisher is refused");
    assert!(
        second
            .to_string()
            .contains("another process may publish it already"),
        "{second}"
    );
    assert!(
        second.detail.contains("ExceedsMaxSupportedPublishers"),
        "{second}"
    );

    for seq in 0..5u64 {
        let mut values = [0.0; 28];
        values[3] = seq as f64 * 0.5;
        frames
            .send(SensorFrame {
                seq,
                t_sensor_ns: now_ns(),
                t_sent_ns: now_ns(),
                session: 7,
                values,
            })
            .unwrap();
    }
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
    let guard = waitset
        .attach_deadline(received.listener(), Duration::from_millis(200))
        .unwrap();
    let mut got = Vec::new();
    let mut timeouts = 0;
    waitset
        .wait_and_process(|id| {
            if id.has_event_from(&guard) {
                received.drain(|f| got.push(*f)).unwrap();
            } else if id.has_missed_deadline(&guard) {
                timeouts += 1;
            }
            if got.len() == 5 || timeouts > 0 {
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        })
        .unwrap();
    assert_eq!(
        got.iter().map(|f| f.seq).collect::<Vec<_>>(),
        [0, 1, 2, 3, 4]
    );
    assert_eq!(got[4].values[3], 2.0);
    assert!(got.windows(2).all(|w| w[0].t_sensor_ns <= w[1].t_sensor_ns));
    // Nothing was sent on the command service: history 0 means nothing old arrives either.
    assert_eq!(commands.drain(|_| {}).unwrap(), 0);
    let command_sender = sender::<_, RobotCommand>(&node).unwrap();
    command_sender
        .send(RobotCommand {
            seq: 9,
            t_sensor_ns: 1,
            t_sent_ns: 2,
            session: 7,
            kind: command::GO_TO,
            target: 3,
        })
        .unwrap();
    let late = receiver::<_, RobotCommand>(&node).unwrap();
    assert_eq!(
        late.drain(|_| {}).unwrap(),
        0,
        "a late receiver gets no old command"
    );
    let mut seen = Vec::new();
    commands.drain(|c| seen.push(*c)).unwrap();
    assert_eq!(seen.len(), 1);
    assert_eq!((seen[0].kind, seen[0].target), (command::GO_TO, 3));
    assert!(receiver::<_, Prediction>(&node).is_ok());
}
