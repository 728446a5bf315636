//! Runs one session through a launch of the pipeline under a supervisor, and watches what the
//! processes say.
//!
//! The observer subscribes to every service before the processes start (history is 0), and the
//! sensor waits for its chain, so nothing the processes publish is missed.

use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use reachcast_motion::decision::DecisionStep;
use reachcast_motion::fsm::{Action, FsmState};
use reachcast_motion::predictor::FramePrediction;
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotCommand, RobotStatus};
use reachcast_shared_types::seam::{Pose, RobotState};
use reachcast_shared_types::transport::{Isolation, TransportError, node, receiver};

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
/// removes the launch's files.
pub fn run(
    config: &LaunchConfig,
    timeout: Duration,
    mut seen: impl FnMut(Seen<'_>),
) -> Result<Observation, PipelineError> {
    let isolation = config.isolation();
    let observed = observe(&isolation, config, timeout, &mut seen);
    let _ = isolation.remove_files();
    observed
}

fn observe(
    isolation: &Isolation,
    config: &LaunchConfig,
    timeout: Duration,
    seen: &mut impl FnMut(Seen<'_>),
) -> Result<Observation, PipelineError> {
    let node = node::<ipc::Service>("observer", isolation)?;
    let predictions = receiver::<_, Prediction>(&node)?;
    let statuses = receiver::<_, FsmStatus>(&node)?;
    let commands = receiver::<_, RobotCommand>(&node)?;
    let robot = receiver::<_, RobotStatus>(&node)?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(TransportError::WaitSet)?;
    let attach = |what, listener| {
        waitset
            .attach_notification(listener)
            .map_err(|source| TransportError::Attach { what, source })
    };
    let guards = [
        attach("the predictions' listener", predictions.listener())?,
        attach("the FSM statuses' listener", statuses.listener())?,
        attach("the robot commands' listener", commands.listener())?,
        attach("the robot statuses' listener", robot.listener())?,
    ];
    let tick = waitset
        .attach_interval(Duration::from_millis(20))
        .map_err(|source| TransportError::Attach {
            what: "the supervisor's interval",
            source,
        })?;

    let mut supervisor = Supervisor::start(config, &mut |e| seen(Seen::Process(e)))?;
    let mut observed = Observation::default();
    let started = Instant::now();
    let mut finished_at: Option<Instant> = None;
    let mut failure: Option<PipelineError> = None;
    let run = waitset
        .wait_and_process(|id| {
            let result = (|| -> Result<(), PipelineError> {
                if id.has_event_from(&guards[0]) {
                    predictions.drain(|p| observed.predictions.push(*p))?;
                }
                if id.has_event_from(&guards[1]) {
                    statuses.drain(|s| {
                        observed.statuses.push(*s);
                        if let Ok(step) = DecisionStep::try_from(s)
                            && step.fsm.from != step.fsm.to
                        {
                            seen(Seen::Transition {
                                seq: s.seq,
                                from: step.fsm.from,
                                to: step.fsm.to,
                            });
                        }
                    })?;
                }
                if id.has_event_from(&guards[2]) {
                    commands.drain(|c| {
                        observed.commands.push(*c);
                        if let Ok(action) = Action::try_from(c) {
                            seen(Seen::Command { seq: c.seq, action });
                        }
                    })?;
                }
                if id.has_event_from(&guards[3]) {
                    robot.drain(|r| {
                        observed.robot.push(*r);
                        if let (Ok(state), Ok(pose)) = (r.state(), r.pose()) {
                            seen(Seen::Robot { state, pose });
                        }
                    })?;
                }
                if id.has_event_from(&tick) {
                    let mut failed = None;
                    supervisor.poll(&mut |e| {
                        if let Event::Exited {
                            name,
                            status,
                            restart_in,
                            finished: false,
                        } = e
                        {
                            observed.exits.push(format!("{name} ({status})"));
                            if restart_in.is_none() {
                                failed = Some(name.clone());
                            }
                        }
                        seen(Seen::Process(e));
                    })?;
                    if let Some(name) = failed {
                        return Err(PipelineError::Failed(name));
                    }
                }
                Ok(())
            })();
            if let Err(e) = result {
                failure = Some(e);
                return CallbackProgression::Stop;
            }
            if supervisor.finished() {
                // Let the last frame's messages arrive.
                let at = *finished_at.get_or_insert_with(Instant::now);
                if at.elapsed() > Duration::from_millis(300) {
                    return CallbackProgression::Stop;
                }
            }
            if started.elapsed() > timeout {
                failure = Some(PipelineError::Timeout(timeout));
                return CallbackProgression::Stop;
            }
            CallbackProgression::Continue
        })
        .map_err(TransportError::Wait)?;
    supervisor.stop();
    if let Some(failure) = failure {
        return Err(failure);
    }
    match run {
        WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest => {
            Err(PipelineError::Interrupted)
        }
        _ => Ok(observed),
    }
}
