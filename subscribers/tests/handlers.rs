//! The handlers of the predictor, fsm and robot-driver processes without IPC: messages and times
//! fed by hand, what they publish read back from a `Vec`.

use std::time::Duration;

use reachcast_motion::decision::DecisionStep;
use reachcast_motion::fsm::{Action, FsmState};
use reachcast_motion::online::{OnlineChain, Stamp};
use reachcast_motion::predictor::FramePrediction;
use reachcast_motion::reduce::ReducerKind;
use reachcast_shared_types::messages::{
    FsmStatus, OperatorCommand, Prediction, RobotCommand, RobotStatus, SensorFrame,
};
use reachcast_shared_types::seam::{FrameOrigin, Pose, RobotFault, RobotState};
use reachcast_shared_types::serve::{Handler, Receive};
use reachcast_subscribers::handlers::{
    FsmHandler, OPERATOR_STREAM, PredictorHandler, RobotDriverHandler,
};
use reachcast_subscribers::robot::{CommandError, Event, Robot, SimRobot};
use reachcast_tests::{resting_step, trained_on_simulation};

const MS: u64 = 1_000_000;

fn frame(stream: u64, seq: usize, values: [f64; 28]) -> SensorFrame {
    let origin = FrameOrigin {
        stamp: Stamp {
            stream,
            seq: seq as u64,
        },
        t_sensor_ns: seq as u64 * 10 * MS,
    };
    SensorFrame::new(origin, values)
}

#[test]
fn predictor_and_fsm_handlers_give_what_the_chain_gives_in_one_process() {
    let (model, session) = trained_on_simulation(4, ReducerKind::Fda, 3);
    let mut predictor = PredictorHandler::new(&model, 77, Vec::new());
    let mut fsm = FsmHandler::new(&model, Vec::new(), Vec::new());
    let mut chain = OnlineChain::new(&model);
    let mut expected_commands = Vec::new();
    for (i, values) in session.frames.iter().enumerate() {
        let message = frame(5, i, *values);
        let now = message.t_sensor_ns + MS;
        predictor.receive(&message, now).unwrap();
        let prediction = predictor.output().last().unwrap();
        assert_eq!(
            (prediction.seq, prediction.stream, prediction.epoch),
            (i as u64, 5, 77)
        );
        assert_eq!(prediction.t_received_ns, now);
        fsm.receive(prediction, now + MS).unwrap();

        let step = chain.step(message.origin().stamp, values).unwrap();
        assert_eq!(FramePrediction::try_from(prediction), Ok(step.prediction));
        let status = fsm.statuses().last().unwrap();
        assert_eq!(DecisionStep::try_from(status), Ok(step.decision));
        if let Some(action) = step.decision.fsm.action {
            expected_commands.push((i as u64, action));
        }
    }
    assert_eq!(predictor.output().len(), session.frames.len());
    assert_eq!(fsm.statuses().len(), session.frames.len());
    let commands: Vec<(u64, Action)> = fsm
        .commands()
        .iter()
        .map(|c| (c.seq, Action::try_from(c).unwrap()))
        .collect();
    assert_eq!(commands, expected_commands);
    assert!(commands.len() >= 2 * session.trials.len() - 2);
    assert_eq!((predictor.rejected(), fsm.refused()), (0, 0));
}

type Predictor = PredictorHandler<Vec<Prediction>>;
type Fsm = FsmHandler<Vec<FsmStatus>, Vec<RobotCommand>>;

/// When [`until_busy`]'s handlers receive their messages.
const BUSY_AT: u64 = 1_000 * MS;

/// Runs the predictor and fsm handlers over a session until the FSM is On Target, and returns
/// them with the frame it got there.
fn until_busy(
    model: &reachcast_motion::model::Model,
    frames: &[[f64; 28]],
) -> (Predictor, Fsm, usize) {
    let mut predictor = PredictorHandler::new(model, 1, Vec::new());
    let mut fsm = FsmHandler::new(model, Vec::new(), Vec::new());
    for (i, values) in frames.iter().enumerate() {
        predictor.receive(&frame(5, i, *values), BUSY_AT).unwrap();
        fsm.receive(predictor.output().last().unwrap(), BUSY_AT)
            .unwrap();
        let step = DecisionStep::try_from(fsm.statuses().last().unwrap()).unwrap();
        if step.fsm.to == FsmState::OnTarget {
            return (predictor, fsm, i);
        }
    }
    panic!("the FSM never reached On Target");
}

fn last_step(fsm: &Fsm) -> DecisionStep {
    DecisionStep::try_from(fsm.statuses().last().unwrap()).unwrap()
}

#[test]
fn a_gap_a_new_epoch_or_silence_sends_the_fsm_home_and_a_bad_frame_is_not_predicted() {
    let (model, session) = trained_on_simulation(4, ReducerKind::Fda, 3);
    let frames = &session.frames;

    // A rejected frame: no prediction, and the FSM starts from Home at the next one.
    let (mut predictor, mut fsm, i) = until_busy(&model, frames);
    let mut corrupt = frames[i + 1];
    corrupt[16] = f64::INFINITY;
    let before = predictor.output().len();
    predictor.receive(&frame(5, i + 1, corrupt), 0).unwrap();
    assert_eq!(predictor.output().len(), before);
    assert_eq!(predictor.rejected(), 1);
    predictor
        .receive(&frame(5, i + 2, frames[i + 2]), 0)
        .unwrap();
    fsm.receive(predictor.output().last().unwrap(), 0).unwrap();
    assert_eq!(last_step(&fsm).fsm.from, FsmState::Home);

    // Another predictor epoch (a restarted predictor).
    let (predictor, mut fsm, _) = until_busy(&model, frames);
    let mut restarted = *predictor.output().last().unwrap();
    restarted.seq += 1;
    restarted.epoch += 1;
    fsm.receive(&restarted, 0).unwrap();
    assert_eq!(last_step(&fsm).fsm.from, FsmState::Home);

    // Silence: the FSM loses the stream; the next prediction starts from Home.
    let (predictor, mut fsm, _) = until_busy(&model, frames);
    let mut next = *predictor.output().last().unwrap();
    fsm.silence(0).unwrap();
    next.seq += 1;
    fsm.receive(&next, 0).unwrap();
    assert_eq!(last_step(&fsm).fsm.from, FsmState::Home);

    // A prediction of another model (8 classes) is refused: no status, no command.
    let (other, other_session) = trained_on_simulation(8, ReducerKind::Fda, 3);
    let mut foreign = PredictorHandler::new(&other, 1, Vec::new());
    foreign
        .receive(&frame(5, 0, other_session.frames[0]), 0)
        .unwrap();
    let (_, mut fsm, _) = until_busy(&model, frames);
    let (statuses, commands) = (fsm.statuses().len(), fsm.commands().len());
    fsm.receive(&foreign.output()[0], 0).unwrap();
    assert_eq!(fsm.refused(), 1);
    assert_eq!(
        (fsm.statuses().len(), fsm.commands().len()),
        (statuses, commands)
    );
}

fn command(seq: u64, t_sensor_ns: u64, action: Action) -> RobotCommand {
    let origin = FrameOrigin {
        stamp: Stamp { stream: 1, seq },
        t_sensor_ns,
    };
    RobotCommand::new(origin, action)
}

/// An FSM status at Home: the heartbeat of a resting subject.
fn heartbeat() -> FsmStatus {
    FsmStatus::new(frame(1, 0, [0.0; 28]).origin(), 0, &resting_step())
}

#[test]
fn the_robot_driver_refuses_bad_commands_moves_on_good_ones_and_holds_without_heartbeats() {
    let beat = heartbeat();
    let mut sut = RobotDriverHandler::new(
        SimRobot::taught(4, 0.15),
        Duration::from_millis(200),
        Vec::new(),
    );
    let t0 = 1_000 * MS;
    sut.start(t0).unwrap();
    // It says where it is first, so a restarted driver is heard.
    let home = sut.output()[0];
    assert_eq!(
        (home.state(), home.pose(), home.last_command()),
        (Ok(RobotState::AtPose), Ok(Pose::Home), None)
    );
    // No heartbeat yet: nothing supervises a command.
    sut.receive(&command(0, t0, Action::GoTo { target: 1 }), t0)
        .unwrap();
    sut.receive(&beat, t0).unwrap();
    // Not a taught pose; older than the deadline; stamped in the future.
    sut.receive(&command(1, t0, Action::GoTo { target: 9 }), t0)
        .unwrap();
    sut.receive(&command(2, t0 - 300 * MS, Action::GoTo { target: 1 }), t0)
        .unwrap();
    sut.receive(&command(2, t0 + 50 * MS, Action::GoTo { target: 1 }), t0)
        .unwrap();
    assert_eq!(sut.refused(), 4);
    assert!(sut.output().len() == 1 && sut.robot().goal().is_none());

    // A fresh command with live heartbeats: it moves, and arrives 15 cm away at 0.5 m/s.
    sut.receive(&command(3, t0, Action::GoTo { target: 1 }), t0 + MS)
        .unwrap();
    let moving = sut.output()[1];
    assert_eq!(
        (moving.state(), moving.pose()),
        (Ok(RobotState::Moving), Ok(Pose::Target(1)))
    );
    let taken = moving.last_command().unwrap();
    assert_eq!((taken.seq, taken.t_received_ns), (3, t0 + MS));
    let mut t = t0;
    while sut.output().len() < 3 && t < t0 + 1_000 * MS {
        t += 10 * MS;
        sut.receive(&beat, t).unwrap();
        sut.tick(t).unwrap();
    }
    let arrived = sut.output()[2];
    assert_eq!(
        (arrived.state(), arrived.pose(), arrived.last_command()),
        (
            Ok(RobotState::AtPose),
            Ok(Pose::Target(1)),
            moving.last_command()
        )
    );
    assert!(
        (290 * MS..=310 * MS).contains(&(t - t0)),
        "{} ms",
        (t - t0) / MS
    );

    // Going home, the heartbeats stop: it holds at the first tick past the deadline.
    sut.receive(&command(4, t, Action::GoHome), t).unwrap();
    let last_beat = t;
    while sut.output().len() < 5 {
        t += 10 * MS;
        sut.tick(t).unwrap();
    }
    let held = sut.output()[4];
    assert_eq!(
        (held.state(), held.pose()),
        (Ok(RobotState::Holding), Ok(Pose::Home))
    );
    assert!((t - last_beat) > 200 * MS && (t - last_beat) <= 210 * MS);
    let position = sut.robot().position();
    for _ in 0..10 {
        t += 10 * MS;
        sut.tick(t).unwrap();
    }
    assert_eq!(sut.robot().position(), position, "moved while holding");
    assert_eq!(sut.output().len(), 5);
}

/// A robot that takes one command, then stops on a protective stop at its next tick, as a UR arm
/// does when it hits something; faulted, it refuses every command.
#[derive(Debug, Default)]
struct StopsOnFirstTick {
    goal: Option<Pose>,
    faulted: bool,
}

impl Robot for StopsOnFirstTick {
    fn go(&mut self, pose: Pose) -> Result<(), CommandError> {
        if self.faulted {
            return Err(CommandError::Faulted("protective stop".into()));
        }
        self.goal = Some(pose);
        Ok(())
    }

    fn hold(&mut self) {
        self.goal = None;
    }

    fn goal(&self) -> Option<Pose> {
        self.goal
    }

    fn at(&self) -> Option<Pose> {
        None
    }

    fn tick(&mut self, _dt: f64) -> Option<Event> {
        self.goal.take().map(|_| {
            self.faulted = true;
            Event::Fault {
                fault: RobotFault::ProtectiveStop,
                why: "protective stop".into(),
            }
        })
    }
}

#[test]
fn a_robot_fault_is_published_with_its_kind_and_every_later_command_refused() {
    let beat = heartbeat();
    let mut sut = RobotDriverHandler::new(
        StopsOnFirstTick::default(),
        Duration::from_millis(200),
        Vec::new(),
    );
    let t0 = 1_000 * MS;
    sut.start(t0).unwrap();
    sut.receive(&beat, t0).unwrap();
    sut.receive(&command(1, t0, Action::GoTo { target: 2 }), t0)
        .unwrap();
    sut.tick(t0 + 10 * MS).unwrap();
    let [holding, moving, faulted] = sut.output()[..] else {
        panic!("{:?}", sut.output());
    };
    assert_eq!(
        (holding.state(), holding.pose()),
        (Ok(RobotState::Holding), Ok(Pose::Home)),
        "not at a taught pose at its start"
    );
    assert_eq!(moving.state(), Ok(RobotState::Moving));
    assert_eq!(
        (faulted.state(), faulted.fault(), faulted.pose()),
        (
            Ok(RobotState::Faulted),
            Ok(Some(RobotFault::ProtectiveStop)),
            Ok(Pose::Target(2))
        )
    );
    assert_eq!(faulted.last_command().map(|c| c.seq), Some(1));

    for seq in 2..5 {
        let t = t0 + seq * 20 * MS;
        sut.receive(&beat, t).unwrap();
        sut.receive(&command(seq, t, Action::GoHome), t).unwrap();
        sut.tick(t + MS).unwrap();
    }
    assert_eq!(sut.refused(), 3);
    assert_eq!(sut.output().len(), 3, "nothing after the fault");
}

#[test]
fn the_fsm_withholds_commands_while_the_robot_is_faulted_and_sends_them_once_it_is_back() {
    let (model, session) = trained_on_simulation(4, ReducerKind::Fda, 3);
    let mut predictor = PredictorHandler::new(&model, 1, Vec::new());
    for (i, values) in session.frames.iter().enumerate() {
        predictor.receive(&frame(5, i, *values), 0).unwrap();
    }
    let predictions = predictor.output();
    let mut free = FsmHandler::new(&model, Vec::new(), Vec::new());
    let mut sut = FsmHandler::new(&model, Vec::new(), Vec::new());
    let stopped = RobotStatus::faulted(None, RobotFault::ProtectiveStop, Pose::Target(0));
    let back = RobotStatus::new(None, RobotState::AtPose, Pose::Home);
    let half = predictions.len() / 2;
    sut.receive(&stopped, 0).unwrap();
    assert_eq!(sut.robot_fault(), Some(RobotFault::ProtectiveStop));
    for (i, p) in predictions.iter().enumerate() {
        if i == half {
            sut.receive(&back, 0).unwrap();
        }
        free.receive(p, 0).unwrap();
        sut.receive(p, 0).unwrap();
    }
    // The decisions are the same; only the commands of the first half are held back.
    assert_eq!(sut.statuses(), free.statuses());
    let second_half: Vec<_> = free
        .commands()
        .iter()
        .filter(|c| c.seq >= half as u64)
        .copied()
        .collect();
    assert!(!second_half.is_empty() && second_half.len() < free.commands().len());
    assert_eq!(sut.commands(), &second_half);
    assert_eq!(
        sut.withheld() as usize,
        free.commands().len() - second_half.len()
    );
    assert_eq!(sut.robot_fault(), None);
}

#[test]
fn an_operators_command_goes_out_with_the_fsms_checks_and_leaves_its_state_alone() {
    let (model, session) = trained_on_simulation(4, ReducerKind::Fda, 3);
    // The operator speaks within the decision timeout of the FSM's last prediction.
    let now = BUSY_AT + 100 * MS;
    let asked = |seq, action| OperatorCommand::new(seq, now - MS, action);
    let (predictor, mut fsm, _) = until_busy(&model, &session.frames);
    let before = fsm.commands().len();
    let state = last_step(&fsm).fsm.to;
    assert_eq!(state, FsmState::OnTarget);

    // On Target: a taught target and home go out, stamped with their arrival.
    fsm.receive(&asked(0, Action::GoTo { target: 3 }), now)
        .unwrap();
    fsm.receive(&asked(1, Action::GoHome), now).unwrap();
    let out: Vec<_> = fsm.commands()[before..].to_vec();
    assert_eq!(
        out.iter()
            .map(|c| (c.stream, c.seq, c.t_sensor_ns, Action::try_from(c).unwrap()))
            .collect::<Vec<_>>(),
        vec![
            (OPERATOR_STREAM, 0, now - MS, Action::GoTo { target: 3 }),
            (OPERATOR_STREAM, 1, now - MS, Action::GoHome),
        ]
    );

    // Refused: an untaught target, a stale command, one that does not decode.
    fsm.receive(&asked(2, Action::GoTo { target: 4 }), now)
        .unwrap();
    let stale = OperatorCommand::new(3, now - 201 * MS, Action::GoHome);
    fsm.receive(&stale, now).unwrap();
    let mut garbled = asked(4, Action::GoHome);
    bytemuck::bytes_of_mut(&mut garbled)[24] = 9;
    fsm.receive(&garbled, now).unwrap();
    assert_eq!(fsm.commands().len(), before + 2);
    assert_eq!(fsm.operator_refused(), 3);

    // The FSM's own decisions go on as before the operator spoke.
    let mut next = *predictor.output().last().unwrap();
    next.seq += 1;
    fsm.receive(&next, now).unwrap();
    assert_eq!(last_step(&fsm).fsm.from, state);

    // While it decides or brings the robot back, a target is refused; home is not.
    let mut deciding = FsmHandler::new(&model, Vec::new(), Vec::new());
    let mut predictor = PredictorHandler::new(&model, 1, Vec::new());
    for (i, values) in session.frames.iter().enumerate() {
        predictor.receive(&frame(5, i, *values), 0).unwrap();
        deciding
            .receive(predictor.output().last().unwrap(), now)
            .unwrap();
        let to = last_step(&deciding).fsm.to;
        if matches!(to, FsmState::EvidenceAccumulation | FsmState::BackMovement) {
            break;
        }
    }
    assert!(matches!(
        last_step(&deciding).fsm.to,
        FsmState::EvidenceAccumulation | FsmState::BackMovement
    ));
    let decided = deciding.commands().len();
    deciding
        .receive(&asked(5, Action::GoTo { target: 1 }), now)
        .unwrap();
    deciding.receive(&asked(6, Action::GoHome), now).unwrap();
    assert_eq!(deciding.commands().len(), decided + 1);
    assert_eq!(deciding.operator_refused(), 1);

    // A robot on its way to a pose is not sent to another.
    let moving = RobotStatus::new(None, RobotState::Moving, Pose::Target(0));
    deciding.receive(&moving, 0).unwrap();
    let later = now + 300 * MS;
    let asked_later = |seq, action| OperatorCommand::new(seq, later, action);
    deciding
        .receive(&asked_later(7, Action::GoTo { target: 1 }), later)
        .unwrap();
    assert_eq!(deciding.operator_refused(), 2);
    // Its predictions stopped 300 ms ago: the FSM is at Home, and once the robot stands still,
    // the target goes out.
    let arrived = RobotStatus::new(None, RobotState::AtPose, Pose::Target(0));
    deciding.receive(&arrived, 0).unwrap();
    deciding
        .receive(&asked_later(8, Action::GoTo { target: 1 }), later)
        .unwrap();
    assert_eq!(deciding.commands().len(), decided + 2);

    // A faulted robot is told nothing.
    let stopped = RobotStatus::faulted(None, RobotFault::ProtectiveStop, Pose::Home);
    deciding.receive(&stopped, 0).unwrap();
    deciding
        .receive(&asked_later(9, Action::GoHome), later)
        .unwrap();
    assert_eq!(deciding.commands().len(), decided + 2);
    assert_eq!(deciding.operator_refused(), 3);
}
