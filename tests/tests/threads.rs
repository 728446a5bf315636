//! The four handlers of the pipeline, each on a thread of its own and served by the serve loop over
//! iceoryx2 (inter-process and process-local services): a held-out session, replayed in lock-step,
//! gives exactly the record of the online chain run in one process, and the robot takes every
//! command.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use reachcast_evaluation::test::{LiveRecord, record_live};
use reachcast_motion::decision::DecisionStep;
use reachcast_motion::fsm::Action;
use reachcast_motion::model::Model;
use reachcast_motion::online::{DECISION_TIMEOUT, PREDICTOR_TIMEOUT};
use reachcast_motion::predictor::FramePrediction;
use reachcast_motion::reduce::ReducerKind;
use reachcast_publishers::{ACK_TIMEOUT, Pacing, SensorHandler};
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotCommand, RobotStatus};
use reachcast_shared_types::seam::RobotState;
use reachcast_shared_types::serve::{Flow, Handler, Publish, Receive, Serve};
use reachcast_shared_types::transport::{
    Isolation, Sender, Topic, TransportError, Waited, node, receiver, sender, wait_until,
};
use reachcast_subscribers::handlers::{
    FsmHandler, PredictorHandler, ROBOT_TICK, RobotDriverHandler,
};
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

/// A handler that stops at its first tick or silence after `stop` is set.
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

    fn silence(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        let flow = self.inner.silence(now_ns)?;
        Ok(self.flow(flow))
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

/// What the pipeline's threads sent.
struct Sent {
    predictions: Vec<Prediction>,
    statuses: Vec<FsmStatus>,
    commands: Vec<RobotCommand>,
    robot: Vec<RobotStatus>,
}

/// Runs the four handlers on four threads over services of type `S` until the sensor is done.
fn run_threads<S: Service>(model: &Model, frames: Vec<[f64; 28]>, isolation: &Isolation) -> Sent
where
    Listener<S>: SynchronousMultiplexing,
{
    let stop = Arc::new(AtomicBool::new(false));

    let (m, iso) = (model.clone(), isolation.clone());
    let stopping = Arc::clone(&stop);
    let robot: JoinHandle<Vec<RobotStatus>> = std::thread::spawn(move || {
        let node = node::<S>("robot-driver", &iso).unwrap();
        let heartbeats = receiver::<_, FsmStatus>(&node).unwrap();
        let commands = receiver::<_, RobotCommand>(&node).unwrap();
        let mut handler = UntilStopped {
            inner: RobotDriverHandler::new(
                SimRobot::taught(m.classes.len(), 0.15),
                Duration::from_millis(200),
                Tee::new(sender(&node).unwrap()),
            ),
            stop: stopping,
        };
        Serve::new()
            .input(&heartbeats)
            .input(&commands)
            .interval(ROBOT_TICK)
            .run(&mut handler)
            .unwrap();
        handler.inner.output().sent.clone()
    });

    let (m, iso) = (model.clone(), isolation.clone());
    let stopping = Arc::clone(&stop);
    let fsm = std::thread::spawn(move || {
        let node = node::<S>("fsm", &iso).unwrap();
        let predictions = receiver::<_, Prediction>(&node).unwrap();
        let mut handler = UntilStopped {
            inner: FsmHandler::new(
                &m,
                Tee::new(sender(&node).unwrap()),
                Tee::new(sender(&node).unwrap()),
            ),
            stop: stopping,
        };
        Serve::new()
            .input(&predictions)
            .deadline(DECISION_TIMEOUT)
            .run(&mut handler)
            .unwrap();
        (
            handler.inner.statuses().sent.clone(),
            handler.inner.commands().sent.clone(),
        )
    });

    let (m, iso) = (model.clone(), isolation.clone());
    let stopping = Arc::clone(&stop);
    let predictor = std::thread::spawn(move || {
        let node = node::<S>("predictor", &iso).unwrap();
        let frames = receiver(&node).unwrap();
        let mut handler = UntilStopped {
            inner: PredictorHandler::new(&m, 1, Tee::new(sender(&node).unwrap())),
            stop: stopping,
        };
        Serve::new()
            .input(&frames)
            .deadline(PREDICTOR_TIMEOUT)
            .run(&mut handler)
            .unwrap();
        handler.inner.output().sent.clone()
    });

    let iso = isolation.clone();
    let sensor = std::thread::spawn(move || {
        let node = node::<S>("sensor", &iso).unwrap();
        let out = sender(&node).unwrap();
        let acks = receiver::<_, FsmStatus>(&node).unwrap();
        let ready = wait_until(&node, Duration::from_secs(20), || {
            out.receivers() > 0 && acks.senders() > 0
        });
        assert_eq!(ready, Waited::Ready);
        let mut handler = SensorHandler::new(&frames, 42, Pacing::LockStep, out);
        Serve::new()
            .input(&acks)
            .deadline(ACK_TIMEOUT)
            .run(&mut handler)
            .unwrap();
        assert_eq!(handler.sent(), frames.len());
    });

    sensor.join().unwrap();
    // Let the robot take the last command, then stop the others.
    std::thread::sleep(Duration::from_millis(50));
    stop.store(true, Ordering::Relaxed);
    let (statuses, commands) = fsm.join().unwrap();
    Sent {
        predictions: predictor.join().unwrap(),
        statuses,
        commands,
        robot: robot.join().unwrap(),
    }
}

/// The live record of what the threads sent, read through the seam.
fn record(sent: &Sent, frames: usize) -> LiveRecord {
    let mut record = LiveRecord::new(frames);
    for p in &sent.predictions {
        record.record_prediction(p.seq as usize, &FramePrediction::try_from(p).unwrap());
    }
    for s in &sent.statuses {
        record.record_decision(s.seq as usize, &DecisionStep::try_from(s).unwrap());
    }
    record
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
    assert_eq!(record(&sent, session.frames.len()), in_process);

    let taken: Vec<u64> = sent
        .robot
        .iter()
        .filter(|s| s.state() == Ok(RobotState::Moving))
        .map(|s| s.command_seq)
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
    let isolation = Isolation::private("threadsipc");
    holds_the_chain_over::<ipc::Service>(&isolation);
    isolation.remove_files().unwrap();
}

#[test]
fn threads_over_local_services_give_the_in_process_record() {
    holds_the_chain_over::<local::Service>(&Isolation::private("threadslocal"));
}
