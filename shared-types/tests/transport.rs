//! The services and the serve loop over real iceoryx2 shared memory, each test isolated by a prefix
//! and root path of its own.

use std::time::{Duration, Instant};

use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::prelude::*;
use reachcast_motion::fsm::Action;
use reachcast_motion::online::Stamp;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{Prediction, RobotCommand, SensorFrame};
use reachcast_shared_types::seam::FrameOrigin;
use reachcast_shared_types::serve::{Ended, Flow, Handler, Receive, Serve};
use reachcast_shared_types::transport::{TransportError, node, now_ns, receiver, sender};

fn origin(stream: u64, seq: u64) -> FrameOrigin {
    FrameOrigin {
        stamp: Stamp { stream, seq },
        t_sensor_ns: now_ns(),
    }
}

/// Runs `test` in a claimed isolation of its own, then checks that releasing it leaves nothing.
fn isolated(tag: &str, test: impl FnOnce(&Isolation)) {
    let claim = Isolation::private(tag).claim().unwrap();
    let isolation = claim.isolation().clone();
    test(&isolation);
    assert!(isolation.node_segment().exists());
    assert_eq!(claim.release().unwrap(), Default::default());
    let left = std::fs::read_dir("/dev/shm").unwrap().flatten();
    assert!(!left.into_iter().any(|e| {
        e.file_name()
            .to_string_lossy()
            .starts_with(&isolation.prefix)
    }));
    assert!(!std::path::Path::new(&isolation.root).exists());
}

#[test]
fn messages_cross_the_services_and_a_second_publisher_is_refused() {
    isolated("transport", |isolation| {
        let node = node::<ipc::Service>("transport-test", isolation).unwrap();
        let frames = sender::<_, SensorFrame>(&node).unwrap();
        let received = receiver::<_, SensorFrame>(&node).unwrap();
        let commands = receiver::<_, RobotCommand>(&node).unwrap();

        let second = sender::<_, SensorFrame>(&node)
            .err()
            .expect("a second publisher is refused");
        assert!(
            matches!(
                second,
                TransportError::Publisher {
                    service: "reachcast/sensor-frame",
                    source: PublisherCreateError::ExceedsMaxSupportedPublishers,
                }
            ),
            "{second:?}"
        );
        assert!(
            second
                .to_string()
                .contains("another process publishes it already"),
            "{second}"
        );

        let before = now_ns();
        for seq in 0..5u64 {
            let mut values = [0.0; 28];
            values[3] = seq as f64 * 0.5;
            frames
                .send(SensorFrame::new(origin(7, seq), values))
                .unwrap();
        }
        let mut got = Vec::new();
        let start = Instant::now();
        while got.len() < 5 && start.elapsed() < Duration::from_secs(2) {
            received.drain(|f| got.push(*f)).unwrap();
        }
        assert_eq!(
            got.iter().map(|f| f.seq).collect::<Vec<_>>(),
            [0, 1, 2, 3, 4]
        );
        assert_eq!(got[4].values[3], 2.0);
        // The sender stamps the time each message goes out.
        assert!(
            got.iter()
                .all(|f| f.t_sent_ns >= before && f.t_sent_ns >= f.t_sensor_ns)
        );
        // Nothing was sent on the command service: history 0 means nothing old arrives either.
        assert_eq!(commands.drain(|_| {}).unwrap(), 0);
        let command_sender = sender::<_, RobotCommand>(&node).unwrap();
        command_sender
            .send(RobotCommand::new(origin(7, 9), Action::GoTo { target: 3 }))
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
        assert_eq!(Action::try_from(&seen[0]), Ok(Action::GoTo { target: 3 }));
        assert!(receiver::<_, Prediction>(&node).is_ok());
    });
}

/// Records what the serve loop calls, and stops after `frames` frames.
#[derive(Default)]
struct Recorder {
    frames: usize,
    started: Option<u64>,
    seqs: Vec<u64>,
    ticks: Vec<u64>,
    silences: Vec<u64>,
}

impl Handler for Recorder {
    fn start(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        self.started = Some(now_ns);
        Ok(Flow::Continue)
    }

    fn tick(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        self.ticks.push(now_ns);
        Ok(Flow::Continue)
    }

    fn silence(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        self.silences.push(now_ns);
        Ok(Flow::Continue)
    }
}

impl Receive<SensorFrame> for Recorder {
    fn receive(&mut self, frame: &SensorFrame, _now_ns: u64) -> Result<Flow, TransportError> {
        self.seqs.push(frame.seq);
        Ok(if self.seqs.len() == self.frames {
            Flow::Stop
        } else {
            Flow::Continue
        })
    }
}

/// Serves a [`Recorder`] with a 10 ms interval and a 50 ms deadline, spinning for `spin` if given,
/// while another thread sends 3 frames, then 5 more after 150 ms of silence.
fn serve_a_burst_a_silence_and_a_burst<S: Service>(isolation: &Isolation, spin: Option<Duration>)
where
    iceoryx2::port::listener::Listener<S>: SynchronousMultiplexing,
{
    let serving = node::<S>("serve-test", isolation).unwrap();
    let frames = receiver::<_, SensorFrame>(&serving).unwrap();
    let sending = {
        let isolation = isolation.clone();
        std::thread::spawn(move || {
            let node = node::<S>("serve-sender", &isolation).unwrap();
            let out = sender::<_, SensorFrame>(&node).unwrap();
            std::thread::sleep(Duration::from_millis(30));
            for seq in 0..3 {
                out.send(SensorFrame::new(origin(1, seq), [0.0; 28]))
                    .unwrap();
            }
            std::thread::sleep(Duration::from_millis(150));
            for seq in 3..8 {
                out.send(SensorFrame::new(origin(1, seq), [0.0; 28]))
                    .unwrap();
            }
        })
    };
    let mut recorder = Recorder {
        frames: 8,
        ..Recorder::default()
    };
    for (serve, what) in [
        (
            Serve::new().input(&frames).interval(Duration::ZERO),
            "interval",
        ),
        (
            Serve::new().input(&frames).deadline(Duration::ZERO),
            "deadline",
        ),
    ] {
        match serve.run(&mut recorder) {
            Err(TransportError::ZeroPeriod(w)) => assert_eq!(w, what),
            other => panic!("a zero {what} was served: {other:?}"),
        }
    }
    let started = Instant::now();
    let ended = Serve::new()
        .input(&frames)
        .interval(Duration::from_millis(10))
        .deadline(Duration::from_millis(50))
        .spin(spin)
        .run(&mut recorder)
        .unwrap();
    let elapsed = started.elapsed();
    sending.join().unwrap();
    assert_eq!(ended, Ended::Done);
    assert_eq!(recorder.seqs, (0..8).collect::<Vec<_>>());
    // About 180 ms of serving: a tick every 10 ms from the start, on schedule.
    let expected = elapsed.as_millis() as usize / 10;
    assert!(
        recorder.ticks.len().abs_diff(expected) <= 2,
        "{} ticks in {elapsed:?}",
        recorder.ticks.len()
    );
    let start = recorder.started.unwrap();
    for (k, t) in recorder.ticks.iter().enumerate() {
        let due = start + k as u64 * 10_000_000;
        assert!(
            t + 1_000_000 >= due,
            "tick {k} came {} ms early",
            (due - t) / 1_000_000
        );
    }
    // The 150 ms pause holds two 50 ms deadlines (the third falls after the second burst).
    assert!(
        (2..=3).contains(&recorder.silences.len()),
        "{:?}",
        recorder.silences
    );
}

#[test]
fn the_serve_loop_delivers_ticks_and_silences_over_ipc_and_local_services() {
    isolated("serveipc", |isolation| {
        serve_a_burst_a_silence_and_a_burst::<ipc::Service>(isolation, None)
    });
    // Spinning around the ticks and the frames' cadence changes when the loop runs, not what it
    // delivers: the same ticks on schedule, the same silences, every frame once.
    isolated("servespin", |isolation| {
        serve_a_burst_a_silence_and_a_burst::<ipc::Service>(
            isolation,
            Some(Duration::from_micros(300)),
        )
    });
    let claim = Isolation::private("servelocal").claim().unwrap();
    serve_a_burst_a_silence_and_a_burst::<local::Service>(claim.isolation(), None);
    assert_eq!(claim.release().unwrap(), Default::default());
}
