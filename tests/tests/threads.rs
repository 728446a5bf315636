//! The four handlers of the pipeline, each on a thread of its own and served by the serve loop over
//! iceoryx2 (inter-process and process-local services): a held-out session, replayed in lock-step,
//! gives exactly the record of the online chain run in one process, and the robot takes every
//! command.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use reachcast_evaluation::test::{LiveRecord, record_live};
use reachcast_motion::fsm::Action;
use reachcast_motion::model::Model;
use reachcast_motion::reduce::ReducerKind;
use reachcast_publishers::{Pacing, SensorHandler, sensor_loop, wait_for_chain};
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotCommand, RobotStatus};
use reachcast_shared_types::seam::RobotState;
use reachcast_shared_types::serve::{Flow, Handler, Publish, Receive};
use reachcast_shared_types::transport::{
    Sender, Topic, TransportError, Waited, node, receiver, sender,
};
use reachcast_subscribers::handlers::{
    FsmHandler, PredictorHandler, RobotDriverHandler, fsm_loop, predictor_loop, robot_driver_loop,
};
use reachcast_subscribers::pipeline::Observation;
use reachcast_subscribers::robot::SimRobot;
use reachcast_tests::trained_on_simulation;

/// Sends on the wire and keeps a copy of everything sent.
struct Tee<S: Service, T: Topic> {
    wire: Sender<S, T>,
    sent: Vec<T>,
}

impl<S: Service, T: Topic> Tee<S, T> {
    fn new(wire: Sender<S, T>) -> Self {
        Self {
            wire,
            sent: Vec::new(),
        }
    }
}

impl<S: Service, T: Topic> Publish<T> for Tee<S, T> {
    fn publish(&mut self, message: T) -> Result<(), TransportError> {
        self.sent.push(message);
        self.wire.publish(message)
    }
}

/// A handler that stops at its first tick or silence after `stop` is set. Silences are the test's
/// own way to look at the flag (the stages of a lock-step run have none), so they are not passed on.
struct UntilStopped<H> {
    inner: H,
    stop: Arc<AtomicBool>,
}

impl<H> UntilStopped<H> {
    fn flow(&self, flow: Flow) -> Flow {
        if self.stop.load(Ordering::Relaxed) {
            Flow::Stop
        } else {
            flow
        }
    }
}

impl<H: Handler> Handler for UntilStopped<H> {
    fn tick(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        let flow = self.inner.tick(now_ns)?;
        Ok(self.flow(flow))
    }

    fn silence(&mut self, _now_ns: u64) -> Result<Flow, TransportError> {
        Ok(self.flow(Flow::Continue))
    }

    fn start(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        self.inner.start(now_ns)
    }
}

impl<T, H: Receive<T>> Receive<T> for UntilStopped<H> {
    fn receive(&mut self, message: &T, now_ns: u64) -> Result<Flow, TransportError> {
        self.inner.receive(message, now_ns)
    }
}

/// Runs the four handlers on four threads over services of type `S`, each served by its
/// process's own loop, until the sensor is done; returns what they sent.
fn run_threads<S: Service>(
    model: &Model,
    frames: Vec<[f64; 28]>,
    isolation: &Isolation,
) -> Observation
where
    Listener<S>: SynchronousMultiplexing,
{
    let stop = Arc::new(AtomicBool::new(false));

    let (m, iso, stopping) = (model.clone(), isolation.clone(), Arc::clone(&stop));
    let robot = std::thread::spawn(move || {
        let node = node::<S>("robot-driver", &iso).unwrap();
        let heartbeats = receiver::<_, FsmStatus>(&node).unwrap();
        let commands = receiver::<_, RobotCommand>(&node).unwrap();
        let driver = RobotDriverHandler::new(
            SimRobot::taught(m.classes.len(), 0.15),
            Duration::from_millis(200),
            Tee::new(sender(&node).unwrap()),
        );
        let mut handler = UntilStopped {
            inner: driver,
            stop: stopping,
        };
        robot_driver_loop(&heartbeats, &commands)
            .run(&mut handler)
            .unwrap();
        handler.inner.output().sent.clone()
    });

    let (m, iso, stopping) = (model.clone(), isolation.clone(), Arc::clone(&stop));
    let fsm = std::thread::spawn(move || {
        let node = node::<S>("fsm", &iso).unwrap();
        let predictions = receiver::<_, Prediction>(&node).unwrap();
        let robot_status = receiver::<_, RobotStatus>(&node).unwrap();
        let fsm = FsmHandler::new(
            &m,
            Tee::new(sender(&node).unwrap()),
            Tee::new(sender(&node).unwrap()),
        );
        let mut handler = UntilStopped {
            inner: fsm,
            stop: stopping,
        };
        // Lock-step has no deadline of silence; the test's own looks at the stop flag.
        fsm_loop(&predictions, &robot_status, true)
            .deadline(Duration::from_millis(20))
            .run(&mut handler)
            .unwrap();
        let statuses = handler.inner.statuses().sent.clone();
        (statuses, handler.inner.commands().sent.clone())
    });

    let (m, iso, stopping) = (model.clone(), isolation.clone(), Arc::clone(&stop));
    let predictor = std::thread::spawn(move || {
        let node = node::<S>("predictor", &iso).unwrap();
        let frames = receiver(&node).unwrap();
        let predictor = PredictorHandler::new(&m, 1, Tee::new(sender(&node).unwrap()));
        let mut handler = UntilStopped {
            inner: predictor,
            stop: stopping,
        };
        predictor_loop(&frames, true)
            .deadline(Duration::from_millis(20))
            .run(&mut handler)
            .unwrap();
        handler.inner.output().sent.clone()
    });

    let iso = isolation.clone();
    let sensor = std::thread::spawn(move || {
        let node = node::<S>("sensor", &iso).unwrap();
        let out = sender(&node).unwrap();
        let acks = receiver::<_, FsmStatus>(&node).unwrap();
        let ready = wait_for_chain(&out, Some(&acks));
        assert_eq!(ready, Waited::Ready);
        let mut handler = SensorHandler::new(&frames, 42, Pacing::LockStep, out);
        sensor_loop(Some(&acks), Duration::from_millis(10))
            .run(&mut handler)
            .unwrap();
        assert_eq!(handler.sent(), frames.len());
    });

    sensor.join().unwrap();
    // Let the robot take the last command, then stop the others.
    std::thread::sleep(Duration::from_millis(50));
    stop.store(true, Ordering::Relaxed);
    let (statuses, commands) = fsm.join().unwrap();
    Observation {
        predictions: predictor.join().unwrap(),
        statuses,
        commands,
        robot: robot.join().unwrap(),
        ..Observation::default()
    }
}

fn holds_the_chain_over<S: Service>(isolation: &Isolation)
where
    Listener<S>: SynchronousMultiplexing,
{
    let (model, mut session) = trained_on_simulation(4, ReducerKind::Fda, 11);
    // Two bad frames, inside the first trial: no prediction for them, and the FSM goes Home.
    let trial = session.trials[0].forward.clone().unwrap();
    session.frames[trial.start + 3][2] = f64::NAN;
    session.frames[trial.start + 40][25] = -1.0;
    let sent = run_threads::<S>(&model, session.frames.clone(), isolation);

    let in_process = record_live(&model, &session);
    assert_eq!(in_process.unpredicted(), 2);
    assert!(in_process.commands.len() >= session.trials.len() - 2);
    let threaded = LiveRecord::from_steps(
        session.frames.len(),
        sent.decoded_predictions(),
        sent.decoded_steps(),
    );
    assert_eq!(threaded, in_process);

    let taken: Vec<u64> = sent
        .robot
        .iter()
        .filter(|s| s.state() == Ok(RobotState::Moving))
        .filter_map(|s| s.last_command().map(|c| c.seq))
        .collect();
    let commanded: Vec<u64> = sent.commands.iter().map(|c| c.seq).collect();
    assert_eq!(taken, commanded, "the robot took every command");
    let go_to = sent
        .commands
        .iter()
        .filter(|c| matches!(Action::try_from(*c), Ok(Action::GoTo { .. })))
        .count();
    assert_eq!(go_to, in_process.commands.len());
}

#[test]
fn threads_over_ipc_services_give_the_in_process_record() {
    let claim = Isolation::private("threadsipc").claim().unwrap();
    holds_the_chain_over::<ipc::Service>(claim.isolation());
    assert_eq!(claim.release().unwrap(), Default::default());
}

#[test]
fn threads_over_local_services_give_the_in_process_record() {
    let claim = Isolation::private("threadslocal").claim().unwrap();
    holds_the_chain_over::<local::Service>(claim.isolation());
    assert_eq!(claim.release().unwrap(), Default::default());
}
