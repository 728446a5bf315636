//! `reachcast record`: cues the operator through the paper's training protocol, records the frames
//! and writes the session, ready for `reachcast train`.
//!
//! The cues go to the terminal and, as `Cue` messages, onto the pipeline, where a simulated subject
//! (`sensor --source sim --follow-cues`) follows them. By default the recorder starts that sensor
//! itself, in a private isolation of its own; with `--source none` it joins a running launch (the
//! isolation of `--launch FILE`) and records whatever its sensor publishes.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use clap::Args;
use iceoryx2::prelude::ipc;
use reachcast_datasets::class_names;
use reachcast_datasets::format::{SESSION_EXTENSION, write_session};
use reachcast_datasets::record::{Prompt, ProtocolParams, Recorder, Schedule, Scheduled, Timing};
use reachcast_datasets::simulate::FRAME_RATE_HZ;
use reachcast_shared_types::isolation::{Claim, Isolation};
use reachcast_shared_types::messages::{Cue, SensorFrame};
use reachcast_shared_types::serve::{Ended, Flow, Handler, Publish, Receive, Serve};
use reachcast_shared_types::transport::{
    Sender, Topic, TransportError, node, now_ns, receiver, sender,
};
use reachcast_subscribers::launch::LaunchConfig;
use reachcast_subscribers::supervisor::{Event, Supervisor};

/// Where the recorder's frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RecordSource {
    /// A simulated subject who follows the cues, in a sensor the recorder starts.
    Sim,
    /// Two Myo armbands, in a sensor the recorder starts (`--upper`, `--forearm`; a sensor
    /// built with the `myo-ble` feature).
    Myo,
    /// The sensor of a running launch (`--launch`).
    None,
}

/// Options of `reachcast record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Targets: 4 (N, E, S, W) or 8 (with the diagonals).
    #[arg(long, default_value_t = 4)]
    classes: usize,
    /// Trials of each target in this session (the paper: 5, and 4 sessions).
    #[arg(long, default_value_t = 5)]
    repetitions: usize,
    /// Folder to write the session into (created if missing), as
    /// `<subject>-session<k>.session.csv` with the subject's next free k.
    #[arg(long)]
    out: PathBuf,
    /// Who is recorded.
    #[arg(long, default_value = "me")]
    subject: String,
    /// Seed of the order of the trials (default: a new order each run, printed).
    #[arg(long)]
    order_seed: Option<u64>,
    /// Where the frames come from.
    #[arg(long, value_enum, default_value_t = RecordSource::Sim)]
    source: RecordSource,
    /// With `--source none`: the launch file of the running launch to record from.
    #[arg(long)]
    launch: Option<PathBuf>,
    /// With `--source sim`: the simulated subject's seed (`reachcast demo --seed` draws the same
    /// person).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// With `--source sim`: run this many times faster than real time (1 to 100).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// With `--source myo`: the upper arm's armband, by name or address.
    #[arg(long, value_name = "NAME|ADDRESS")]
    upper: Option<String>,
    /// With `--source myo`: the forearm's armband, by name or address.
    #[arg(long, value_name = "NAME|ADDRESS")]
    forearm: Option<String>,
    /// Print only the summary, not every cue.
    #[arg(long)]
    quiet: bool,
}

/// The launch the recorder starts: the sensor alone. A simulated subject follows the cues the
/// recorder (outside the launch's processes) publishes.
const SENSOR: &str = r#"
outside = ["cue"]

[[process]]
name = "sensor"
publishes = ["sensor-frame"]
subscribes = []
restart = false
"#;

/// How long without a frame before the recorder says it is waiting.
const STALL: Duration = Duration::from_secs(2);

/// How often the recorder looks at its sensor and the time.
const POLL: Duration = Duration::from_millis(100);

/// Runs `record`.
pub fn run(args: &RecordArgs) -> Result<(), Box<dyn std::error::Error>> {
    let seed = args.order_seed.unwrap_or_else(now_ns);
    let schedule = Schedule::new(
        &ProtocolParams {
            classes: args.classes,
            repetitions: args.repetitions,
            seed,
            timing: Timing::default(),
        },
        FRAME_RATE_HZ,
    )?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let session = next_session(&args.out, &args.subject)?;
    let file = args.out.join(format!(
        "{}-session{session}{SESSION_EXTENSION}",
        args.subject
    ));
    println!(
        "recording {} session {session}: {} trials to {} targets in shuffled order (seed {seed}), {:.0} s; sit with the hand at home",
        args.subject,
        schedule.order().len(),
        args.classes,
        schedule.frames() as f64 / FRAME_RATE_HZ,
    );
    let recorder = Recorder::new(schedule, FRAME_RATE_HZ);
    let recorded = match args.source {
        RecordSource::Sim | RecordSource::Myo => {
            let mut config = LaunchConfig::parse(SENSOR, "reachcast record")?;
            config.process_mut("sensor")?.args = sensor_args(args)?;
            if args.source == RecordSource::Sim {
                config.process_mut("sensor")?.subscribes = vec![Cue::NAME.into()];
            }
            let claim = Isolation::private("record").claim()?;
            let recorded = record_in(
                recorder,
                claim.isolation(),
                Some((&config, &claim)),
                args.quiet,
            );
            claim.release()?;
            recorded?
        }
        RecordSource::None => {
            let launch = args.launch.as_deref().ok_or(
                "--source none records from a running launch: name its file with --launch",
            )?;
            let isolation = crate::monitor::joined(launch)?.0;
            record_in(recorder, &isolation, None, args.quiet)?
        }
    };
    let Some(recorder) = recorded else {
        println!("interrupted: nothing written");
        return Ok(());
    };
    let written = recorder.session(&args.subject, session);
    write_session(&written, &file)?;
    println!(
        "wrote {}: {} trials, {:.0} s; train with `reachcast train --data {} --out model.json`",
        file.display(),
        written.trials.len(),
        written.duration_s(),
        args.out.display()
    );
    Ok(())
}

/// The arguments of the sensor the recorder starts.
fn sensor_args(args: &RecordArgs) -> Result<Vec<String>, String> {
    Ok(match args.source {
        RecordSource::Sim => {
            if !(1.0..=100.0).contains(&args.speed) {
                return Err(format!("--speed {}: from 1 to 100", args.speed));
            }
            [
                "--source",
                "sim",
                "--follow-cues",
                "--seed",
                &args.seed.to_string(),
                "--classes",
                &args.classes.to_string(),
                "--speed",
                &args.speed.to_string(),
            ]
            .map(String::from)
            .to_vec()
        }
        RecordSource::Myo => {
            let (Some(upper), Some(forearm)) = (&args.upper, &args.forearm) else {
                return Err(
                    "--source myo needs --upper NAME|ADDRESS and --forearm NAME|ADDRESS".into(),
                );
            };
            [
                "--source",
                "myo",
                "--upper",
                upper,
                "--forearm",
                forearm,
                "--check-placement",
            ]
            .map(String::from)
            .to_vec()
        }
        RecordSource::None => Vec::new(),
    })
}

/// The subject's next free session number in `dir`.
fn next_session(dir: &Path, subject: &str) -> Result<u32, Box<dyn std::error::Error>> {
    let prefix = format!("{subject}-session");
    let mut next = 0;
    for entry in std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))? {
        let name = entry?.file_name();
        let taken = name
            .to_str()
            .and_then(|n| n.strip_prefix(&prefix))
            .and_then(|n| n.strip_suffix(SESSION_EXTENSION))
            .and_then(|k| k.parse::<u32>().ok());
        if let Some(k) = taken {
            let after = k.checked_add(1).ok_or_else(|| {
                format!("{}: session {k} is the last number there is", dir.display())
            })?;
            next = next.max(after);
        }
    }
    Ok(next)
}

/// Records in `isolation`, starting `launch` there (in its claim) once the recorder's ports are
/// open: the sensor waits for a subscriber. `None` when interrupted.
fn record_in(
    recorder: Recorder,
    isolation: &Isolation,
    launch: Option<(&LaunchConfig, &Claim)>,
    quiet: bool,
) -> Result<Option<Recorder>, Box<dyn std::error::Error>> {
    let node = node::<ipc::Service>("recorder", isolation)?;
    let frames = receiver::<_, SensorFrame>(&node)?;
    let cues: Sender<ipc::Service, Cue> = sender(&node)?;
    let supervisor = match launch {
        Some((config, claim)) => Some(Supervisor::start(config, claim, &mut report)?),
        None => None,
    };
    let mut handler = RecordHandler {
        recorder,
        cues,
        supervisor,
        quiet,
        expected: None,
        lost: 0,
        refused: 0,
        last_frame: Instant::now(),
        waiting: false,
        failure: None,
    };
    let ended = Serve::new().input(&frames).interval(POLL).run(&mut handler);
    if let Some(s) = handler.supervisor.as_mut() {
        s.stop();
    }
    if let Some(failure) = handler.failure {
        return Err(failure.into());
    }
    if ended? == Ended::Signal {
        return Ok(None);
    }
    if handler.lost + handler.refused > 0 {
        println!(
            "{} frames lost on the way and {} refused (not finite): the recording runs on without them",
            handler.lost, handler.refused
        );
    }
    Ok(Some(handler.recorder))
}

fn report(event: &Event) {
    if let Event::Exited { name, status, .. } = event {
        eprintln!("record: {name} exited ({status})");
    }
}

/// Takes the frames, cues the operator and the pipeline as each cue falls due, and watches the
/// sensor.
struct RecordHandler<P> {
    recorder: Recorder,
    cues: P,
    supervisor: Option<Supervisor>,
    quiet: bool,
    /// The stream and frame number the next frame should have.
    expected: Option<(u64, u64)>,
    lost: u64,
    refused: u64,
    last_frame: Instant,
    waiting: bool,
    failure: Option<String>,
}

impl<P: Publish<Cue>> RecordHandler<P> {
    fn cue(&mut self, scheduled: Scheduled) -> Result<Flow, TransportError> {
        self.cues.publish(Cue::new(&scheduled))?;
        let trials = self.recorder.schedule().order().len();
        let classes = class_names(self.recorder.schedule().classes());
        let name = |t: usize| classes.get(t).map_or("?", String::as_str).to_string();
        let line = match scheduled.prompt {
            Prompt::Ready { target, seconds } => {
                format!(
                    "trial {}/{trials}   next: {:<2}   {seconds}…",
                    scheduled.trial + 1,
                    name(target)
                )
            }
            Prompt::Go { target } => format!(
                "trial {}/{trials}   ▶ GO  {}",
                scheduled.trial + 1,
                name(target)
            ),
            Prompt::Home => format!("trial {}/{trials}   ◀ back home, rest", scheduled.trial + 1),
            Prompt::Done => "done: rest".into(),
        };
        if !self.quiet {
            println!("{line}");
        }
        Ok(if scheduled.prompt == Prompt::Done {
            Flow::Stop
        } else {
            Flow::Continue
        })
    }
}

impl<P: Publish<Cue>> Handler for RecordHandler<P> {
    fn start(&mut self, _now_ns: u64) -> Result<Flow, TransportError> {
        match self.recorder.due() {
            Some(cue) => self.cue(cue),
            None => Ok(Flow::Continue),
        }
    }

    fn tick(&mut self, _now_ns: u64) -> Result<Flow, TransportError> {
        if let Some(supervisor) = self.supervisor.as_mut() {
            let mut died = None;
            let polled = supervisor.poll(&mut |e| {
                report(e);
                if let Event::Exited { name, status, .. } = e {
                    died = Some(format!(
                        "{name} exited ({status}) mid-session; nothing written"
                    ));
                }
            });
            if let Some(failure) = died.or(polled.err().map(|e| e.to_string())) {
                self.failure = Some(failure);
                return Ok(Flow::Stop);
            }
        }
        // Before the first frame the sensor is starting (a scan, a placement check): no alarm.
        if !self.waiting && self.expected.is_some() && self.last_frame.elapsed() > STALL {
            self.waiting = true;
            println!(
                "no frames for {} s: the protocol waits (is the sensor running, the armband on?)",
                STALL.as_secs()
            );
        }
        Ok(Flow::Continue)
    }
}

impl<P: Publish<Cue>> Receive<SensorFrame> for RecordHandler<P> {
    fn receive(&mut self, frame: &SensorFrame, _now_ns: u64) -> Result<Flow, TransportError> {
        self.last_frame = Instant::now();
        if std::mem::take(&mut self.waiting) {
            println!("frames again: the protocol goes on");
        }
        if let Some((stream, seq)) = self.expected {
            if frame.stream != stream {
                println!("a new sensor stream: the recording goes on with it");
            } else if frame.seq > seq {
                self.lost = self.lost.saturating_add(frame.seq - seq);
            }
        }
        self.expected = Some((frame.stream, frame.seq.wrapping_add(1)));
        if frame.values.iter().any(|v| !v.is_finite()) {
            self.refused = self.refused.saturating_add(1);
            return Ok(Flow::Continue);
        }
        match self.recorder.push(frame.values) {
            Some(cue) => self.cue(cue),
            None => Ok(Flow::Continue),
        }
    }
}
