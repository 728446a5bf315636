//! Runs one session through a launch of the pipeline under a supervisor, and watches what the
//! processes say.
//!
//! The observer subscribes to every service before the processes start (history is 0), and the
//! sensor waits for its chain, so nothing the processes publish is missed. It is a handler behind
//! the serve loop like the processes it watches, polling the supervisor on its ticks. What went
//! wrong during a run — restarts, lost frames, commands from stale evidence — is counted from what
//! it recorded ([`faults`]).

pub mod faults;

pub use faults::{Faults, Sent};

use std::collections::BTreeMap;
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
/// `source_args` (and the model, whose rate its source must have) that ends the launch when its
/// session is over (it is not restarted). In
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
    sensor.args = ["--model".into(), "{model}".into()]
        .into_iter()
        .chain(source_args)
        .collect();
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
    /// Per process of the launch, how many times it was restarted.
    pub restarts: BTreeMap<String, u32>,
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

    /// 1 + the highest frame number a prediction or FSM status carries (0 if none does): the
    /// sensor numbers its frames from 0 in order, so at least these frames were sent.
    pub fn frames_seen(&self) -> u64 {
        let predicted = self.predictions.iter().map(|p| p.seq);
        let decided = self.statuses.iter().map(|s| s.seq);
        predicted.chain(decided).max().map_or(0, |seq| seq + 1)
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
    /// A process that is not restarted died before the launch finished, so it cannot end.
    #[error(
        "{name} died ({status}) and is not restarted, so the launch cannot end; frames 0..{frames_seen} were sent"
    )]
    Died {
        /// The process.
        name: String,
        /// How it ended.
        status: String,
        /// [`Observation::frames_seen`] when it died.
        frames_seen: u64,
    },
}

/// Launches `config` in its claimed isolation, observes until `until`, stops everything and
/// removes what the launch made.
pub fn run(
    config: &LaunchConfig,
    until: Until,
    mut seen: impl FnMut(Seen<'_>),
) -> Result<Observation, PipelineError> {
    let claim = config.isolation().claim()?;
    let observed = observe(&claim, config, until, &mut seen);
    claim.release()?;
    observed
}

/// When a run ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Until {
    /// When the sensor is done (a `finish` process exited successfully), after the last frame's
    /// messages had time to arrive; [`PipelineError::Timeout`] if it is not done by `timeout`.
    Finished {
        /// The longest the session may take.
        timeout: Duration,
    },
    /// After this long, whatever the processes do: a launch whose sensor is restarted and never
    /// finishes (a soak).
    Elapsed(Duration),
}

fn observe(
    claim: &Claim,
    config: &LaunchConfig,
    until: Until,
    seen: &mut impl FnMut(Seen<'_>),
) -> Result<Observation, PipelineError> {
    let node = node::<ipc::Service>("observer", claim.isolation())?;
    let predictions = receiver::<_, Prediction>(&node)?;
    let statuses = receiver::<_, FsmStatus>(&node)?;
    let commands = receiver::<_, RobotCommand>(&node)?;
    let robot = receiver::<_, RobotStatus>(&node)?;
    let supervisor = Supervisor::start(config, claim, &mut |e| seen(Seen::Process(e)))?;
    let observed = Observation {
        restarts: config.process.iter().map(|p| (p.name.clone(), 0)).collect(),
        ..Observation::default()
    };
    let mut observer = Observer {
        supervisor,
        seen,
        observed,
        started: Instant::now(),
        until,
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
/// tick until the launch has finished (and lingered), failed, or its time is up.
struct Observer<'a, F> {
    supervisor: Supervisor,
    seen: &'a mut F,
    observed: Observation,
    started: Instant,
    until: Until,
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
        let mut died = None;
        let (seen, observed) = (&mut *self.seen, &mut self.observed);
        let polled = self.supervisor.poll(&mut |e| {
            match e {
                Event::Started { name, restarts, .. } => {
                    observed.restarts.insert(name.clone(), *restarts);
                }
                Event::Exited {
                    name,
                    status,
                    restart_in,
                    finished: false,
                } => {
                    observed.exits.push(format!("{name} ({status})"));
                    if restart_in.is_none() {
                        died = Some((name.clone(), status.clone()));
                    }
                }
                Event::Exited { .. } => {}
            }
            seen(Seen::Process(e));
        });
        if let Err(e) = polled {
            return Ok(self.fail(e.into()));
        }
        if let Some((name, status)) = died {
            let frames_seen = self.observed.frames_seen();
            return Ok(self.fail(PipelineError::Died {
                name,
                status,
                frames_seen,
            }));
        }
        let elapsed = self.started.elapsed();
        match self.until {
            Until::Elapsed(duration) if elapsed > duration => Ok(Flow::Stop),
            Until::Elapsed(_) => Ok(Flow::Continue),
            Until::Finished { .. }
                if self.supervisor.finished()
                    && self.finished_at.get_or_insert_with(Instant::now).elapsed() > LINGER =>
            {
                Ok(Flow::Stop)
            }
            Until::Finished { timeout } if elapsed > timeout => {
                Ok(self.fail(PipelineError::Timeout(timeout)))
            }
            Until::Finished { .. } => Ok(Flow::Continue),
        }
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
