//! Runs one session through the four processes under a supervisor, and watches what they say.
//!
//! The observer subscribes to every service before the processes start (history is 0), and the
//! sensor waits for its chain, so nothing the processes publish is missed.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotCommand, RobotStatus};
use reachcast_shared_types::transport::{Isolation, TransportError, node, receiver};

use crate::supervisor::{
    Event, IsolationConfig, LaunchConfig, LaunchError, ProcessConfig, RestartPolicy, Supervisor,
};

/// Where the process binaries are: next to the running executable (all of the workspace's binaries
/// land in one target folder).
pub fn binaries_dir() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .map(|dir| {
            if dir.ends_with("deps") {
                dir.parent().map_or(dir.clone(), Path::to_path_buf)
            } else {
                dir
            }
        })
        .unwrap_or_else(|| PathBuf::from("."))
}

/// A launch of the four processes: robot driver, fsm, predictor, then the sensor with `sensor_args`,
/// which ends the launch when its session is over.
pub fn launch(
    bin: &Path,
    model: &Path,
    sensor_args: Vec<String>,
    isolation: &Isolation,
) -> LaunchConfig {
    let model = model.display().to_string();
    let process = |name: &str, args: Vec<String>| ProcessConfig {
        name: name.into(),
        program: bin.join(name),
        args,
        restart: true,
        finish: false,
    };
    let with_model = vec!["--model".to_string(), model];
    LaunchConfig {
        isolation: Some(IsolationConfig {
            prefix: isolation.prefix.clone(),
            root: isolation.root.clone(),
        }),
        restart: RestartPolicy::default(),
        process: vec![
            process("robot-driver", with_model.clone()),
            process("fsm", with_model.clone()),
            process("predictor", with_model),
            ProcessConfig {
                restart: false,
                finish: true,
                ..process("sensor", sensor_args)
            },
        ],
    }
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
}

/// What the observer reports as it happens.
#[derive(Debug, Clone, PartialEq)]
pub enum Seen<'a> {
    /// A supervisor event.
    Process(&'a Event),
    /// An FSM status with a transition.
    Transition(&'a FsmStatus),
    /// A robot command.
    Command(&'a RobotCommand),
    /// A robot status.
    Robot(&'a RobotStatus),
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
    /// The observer's WaitSet failed.
    #[error("observer waitset: {0}")]
    WaitSet(String),
    /// The launch did not end in time.
    #[error("the session did not end within {0:?}")]
    Timeout(Duration),
}

/// Launches `config`, observes until the sensor is done (or `timeout`), stops everything.
pub fn run(
    config: LaunchConfig,
    timeout: Duration,
    mut seen: impl FnMut(Seen<'_>),
) -> Result<Observation, PipelineError> {
    let isolation = config
        .isolation
        .as_ref()
        .map_or_else(Isolation::from_env, |i| Isolation {
            prefix: i.prefix.clone(),
            root: i.root.clone(),
        });
    let observed = observe(&isolation, config, timeout, &mut seen);
    let _ = isolation.remove_files();
    observed
}

fn observe(
    isolation: &Isolation,
    config: LaunchConfig,
    timeout: Duration,
    seen: &mut impl FnMut(Seen<'_>),
) -> Result<Observation, PipelineError> {
    let node = node::<ipc::Service>("observer", isolation)?;
    let predictions = receiver::<_, Prediction>(&node)?;
    let statuses = receiver::<_, FsmStatus>(&node)?;
    let commands = receiver::<_, RobotCommand>(&node)?;
    let robot = receiver::<_, RobotStatus>(&node)?;
    let waitset_error = |e: &dyn core::fmt::Debug| PipelineError::WaitSet(format!("{e:?}"));
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| waitset_error(&e))?;
    let guards = [
        waitset
            .attach_notification(predictions.listener())
            .map_err(|e| waitset_error(&e))?,
        waitset
            .attach_notification(statuses.listener())
            .map_err(|e| waitset_error(&e))?,
        waitset
            .attach_notification(commands.listener())
            .map_err(|e| waitset_error(&e))?,
        waitset
            .attach_notification(robot.listener())
            .map_err(|e| waitset_error(&e))?,
    ];
    let tick = waitset
        .attach_interval(Duration::from_millis(20))
        .map_err(|e| waitset_error(&e))?;

    let mut supervisor = Supervisor::start(config, &mut |e| seen(Seen::Process(e)))?;
    let mut observed = Observation::default();
    let started = Instant::now();
    let mut finished_at: Option<Instant> = None;
    let mut failure: Option<PipelineError> = None;
    waitset
        .wait_and_process(|id| {
            let result = (|| -> Result<(), PipelineError> {
                if id.has_event_from(&guards[0]) {
                    predictions.drain(|p| observed.predictions.push(*p))?;
                }
                if id.has_event_from(&guards[1]) {
                    statuses.drain(|s| {
                        observed.statuses.push(*s);
                        if s.from != s.to {
                            seen(Seen::Transition(s));
                        }
                    })?;
                }
                if id.has_event_from(&guards[2]) {
                    commands.drain(|c| {
                        observed.commands.push(*c);
                        seen(Seen::Command(c));
                    })?;
                }
                if id.has_event_from(&guards[3]) {
                    robot.drain(|r| {
                        observed.robot.push(*r);
                        seen(Seen::Robot(r));
                    })?;
                }
                if id.has_event_from(&tick) {
                    supervisor.poll(&mut |e| seen(Seen::Process(e)))?;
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
        .map_err(|e| waitset_error(&e))?;
    supervisor.stop();
    failure.map_or(Ok(observed), Err)
}
