//! Runs one session through a launch of the pipeline under a supervisor, and watches what the
//! processes say.
//!
//! The observer subscribes to every service before the processes start (history is 0), and the
//! sensor waits for its chain, so nothing the processes publish is missed. It is a handler behind
//! the serve loop like the processes it watches, polling the supervisor on its ticks.

use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use reachcast_motion::decision::DecisionStep;
use reachcast_motion::fsm::{Action, FsmState};
use reachcast_motion::predictor::FramePrediction;
use reachcast_shared_types::isolation::{Claim, Isolation, IsolationError};
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotCommand, RobotStatus};
use reachcast_shared_types::seam::{Pose, RobotState};
use reachcast_shared_types::serve::{Ended, Flow, Handler, Receive, Serve};
use reachcast_shared_types::transport::{TransportError, node, receiver};

use crate::launch::{LaunchConfig, LaunchError};
use crate::supervisor::{Event, Supervisor};

/// The pipeline ([`LaunchConfig::pipeline`]) with `model`, in `isolation`, and a sensor with
/// `source_args` that ends the launch when its session is over (it is not restarted). In
/// `lock_step` the sensor goes as fast as the chain takes its frames, and the predictor and fsm run
/// without timeouts of silence: a run then gives exactly what the stages give in one process,
/// however the machine schedules it.
pub fn session_launch(
    model: &Path,
    mut source_args: Vec<String>,
    lock_step: bool,
    isolation: &Isolation,
) -> Result<LaunchConfig, LaunchError> {
    let mut config = LaunchConfig::pipeline();
    config.set_var("model", model.display().to_string());
    config.isolation = Some(isolation.clone());
    if lock_step {
        source_args.push("--as-fast-as-possible".into());
        for stage in ["predictor", "fsm"] {
            config.process_mut(stage)?.args.push("--lock-step".into());
        }
    }
    let sensor = config.process_mut("sensor")?;
    sensor.args = source_args;
    sensor.restart = false;
    sensor.finish = true;
    Ok(config)
}

/// Everything the processes published during one launch, in arrival order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Observation {
    /// The predictor's output.
    pub predictions: Vec<Prediction>,
    /// The FSM's statuses.
    pub statuses: Vec<FsmStatus>,
    /// The robot commands.
    pub commands: Vec<RobotCommand>,
    /// The robot driver's statuses.
    pub robot: Vec<RobotStatus>,
    /// Every exit that did not end the launch, as `name (how)`: a process that crashed and was
    /// restarted lost its stream, so the run is not what the session alone would give.
    pub exits: Vec<String>,
}

impl Observation {
    /// The predictions that decode, each with its frame.
    pub fn decoded_predictions(&self) -> impl Iterator<Item = (usize, FramePrediction)> + '_ {
        self.predictions.iter().filter_map(|p| {
            FramePrediction::try_from(p)
                .ok()
                .map(|prediction| (p.seq as usize, prediction))
        })
    }

    /// The FSM steps that decode, each with its frame.
    pub fn decoded_steps(&self) -> impl Iterator<Item = (usize, DecisionStep)> + '_ {
        self.statuses.iter().filter_map(|s| {
            DecisionStep::try_from(s)
                .ok()
                .map(|step| (s.seq as usize, step))
        })
    }
}

/// What the observer reports as it happens, read through the seam (a message that does not
/// decode is kept in the [`Observation`] but not reported).
#[derive(Debug, Clone, PartialEq)]
pub enum Seen<'a> {
    /// A supervisor event.
    Process(&'a Event),
    /// An FSM step with a transition, at frame `seq`.
    Transition {
        /// The frame.
        seq: u64,
        /// The state before.
        from: FsmState,
        /// The state after.
        to: FsmState,
    },
    /// A robot command, triggered by frame `seq`.
    Command {
        /// The frame.
        seq: u64,
        /// What the robot is told.
        action: Action,
    },
    /// A robot status.
    Robot {
        /// What the robot does.
        state: RobotState,
        /// Where it is or goes.
        pose: Pose,
    },
}

/// Why a pipeline run failed.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The launch failed.
    #[error(transparent)]
    Launch(#[from] LaunchError),
    /// The launch's isolation cannot be claimed, or released.
    #[error(transparent)]
    Isolation(#[from] IsolationError),
    /// The launch did not end in time.
    #[error("the session did not end within {0:?}")]
    Timeout(Duration),
    /// SIGINT or SIGTERM ended the run before the session did.
    #[error("interrupted before the session ended")]
    Interrupted,
    /// A process that is not restarted failed, so the launch cannot end.
    #[error("{0} failed and is not restarted; its own message above says why")]
    Failed(String),
}

/// Launches `config`, observes until the sensor is done (or `timeout`), stops everything and
/// removes what the launch made.
pub fn run(
    config: &LaunchConfig,
    timeout: Duration,
    mut seen: impl FnMut(Seen<'_>),
) -> Result<Observation, PipelineError> {
    config.check()?;
    let claim = config.isolation().claim()?;
    let observed = observe(&claim, config, timeout, &mut seen);
    claim.release()?;
    observed
}

fn observe(
    claim: &Claim,
    config: &LaunchConfig,
    timeout: Duration,
    seen: &mut impl FnMut(Seen<'_>),
) -> Result<Observation, PipelineError> {
    let node = node::<ipc::Service>("observer", claim.isolation())?;
    let predictions = receiver::<_, Prediction>(&node)?;
    let statuses = receiver::<_, FsmStatus>(&node)?;
    let commands = receiver::<_, RobotCommand>(&node)?;
    let robot = receiver::<_, RobotStatus>(&node)?;
    let supervisor = Supervisor::start(config, claim, &mut |e| seen(Seen::Process(e)))?;
    let mut observer = Observer {
        supervisor,
        seen,
        observed: Observation::default(),
        started: Instant::now(),
        timeout,
        finished_at: None,
        failure: None,
    };
    let ended = Serve::new()
        .input(&predictions)
        .input(&statuses)
        .input(&commands)
        .input(&robot)
        .interval(POLL)
        .run(&mut observer);
    observer.supervisor.stop();
    if ended? == Ended::Signal {
        return Err(PipelineError::Interrupted);
    }
    observer.failure.map_or(Ok(observer.observed), Err)
}

/// How often the observer polls the supervisor.
const POLL: Duration = Duration::from_millis(20);

/// How long the observer goes on after the launch finished, so the last frame's messages arrive.
const LINGER: Duration = Duration::from_millis(300);

/// Records what the processes publish, reports it as [`Seen`], and polls the supervisor on each
/// tick until the launch has finished (and lingered), failed or timed out.
struct Observer<'a, F> {
    supervisor: Supervisor,
    seen: &'a mut F,
    observed: Observation,
    started: Instant,
    timeout: Duration,
    finished_at: Option<Instant>,
    failure: Option<PipelineError>,
}

impl<F> Observer<'_, F> {
    fn fail(&mut self, failure: PipelineError) -> Flow {
        self.failure = Some(failure);
        Flow::Stop
    }
}

impl<F: FnMut(Seen<'_>)> Handler for Observer<'_, F> {
    fn tick(&mut self, _now_ns: u64) -> Result<Flow, TransportError> {
        let (mut exits, mut failed) = (Vec::new(), None);
        let seen = &mut *self.seen;
        let polled = self.supervisor.poll(&mut |e| {
            if let Event::Exited {
                name,
                status,
                restart_in,
                finished: false,
            } = e
            {
                exits.push(format!("{name} ({status})"));
                if restart_in.is_none() {
                    failed = Some(name.clone());
                }
            }
            seen(Seen::Process(e));
        });
        self.observed.exits.extend(exits);
        if let Err(e) = polled {
            return Ok(self.fail(e.into()));
        }
        if let Some(name) = failed {
            return Ok(self.fail(PipelineError::Failed(name)));
        }
        if self.supervisor.finished()
            && self.finished_at.get_or_insert_with(Instant::now).elapsed() > LINGER
        {
            return Ok(Flow::Stop);
        }
        if self.started.elapsed() > self.timeout {
            return Ok(self.fail(PipelineError::Timeout(self.timeout)));
        }
        Ok(Flow::Continue)
    }
}

impl<F: FnMut(Seen<'_>)> Receive<Prediction> for Observer<'_, F> {
    fn receive(&mut self, p: &Prediction, _now_ns: u64) -> Result<Flow, TransportError> {
        self.observed.predictions.push(*p);
        Ok(Flow::Continue)
    }
}

impl<F: FnMut(Seen<'_>)> Receive<FsmStatus> for Observer<'_, F> {
    fn receive(&mut self, s: &FsmStatus, _now_ns: u64) -> Result<Flow, TransportError> {
        self.observed.statuses.push(*s);
        if let Ok(step) = DecisionStep::try_from(s)
            && step.fsm.from != step.fsm.to
        {
            (self.seen)(Seen::Transition {
                seq: s.seq,
                from: step.fsm.from,
                to: step.fsm.to,
            });
        }
        Ok(Flow::Continue)
    }
}

impl<F: FnMut(Seen<'_>)> Receive<RobotCommand> for Observer<'_, F> {
    fn receive(&mut self, c: &RobotCommand, _now_ns: u64) -> Result<Flow, TransportError> {
        self.observed.commands.push(*c);
        if let Ok(action) = Action::try_from(c) {
            (self.seen)(Seen::Command { seq: c.seq, action });
        }
        Ok(Flow::Continue)
    }
}

impl<F: FnMut(Seen<'_>)> Receive<RobotStatus> for Observer<'_, F> {
    fn receive(&mut self, r: &RobotStatus, _now_ns: u64) -> Result<Flow, TransportError> {
        self.observed.robot.push(*r);
        if let (Ok(state), Ok(pose)) = (r.state(), r.pose()) {
            (self.seen)(Seen::Robot { state, pose });
        }
        Ok(Flow::Continue)
    }
}
