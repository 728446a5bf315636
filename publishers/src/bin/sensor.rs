//! `sensor`: publishes one session's frames.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use reachcast_publishers::{Source, frames_of};
use reachcast_shared_types::messages::{FsmStatus, SensorFrame};
use reachcast_shared_types::transport::{Isolation, node, now_ns, receiver, sender};

/// Publishes the frames of one session as `SensorFrame`s.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Where frames come from.
    #[arg(long, value_enum, default_value_t = Kind::Sim)]
    source: Kind,
    /// The session file (replay) or the recordings folder (myo-csv).
    #[arg(long)]
    path: Option<PathBuf>,
    /// Simulator seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulated targets, 4 or 8.
    #[arg(long, default_value_t = 4)]
    classes: usize,
    /// Simulated repetitions of each direction.
    #[arg(long, default_value_t = 5)]
    repetitions: usize,
    /// Which session (simulator) or task (myo-csv), 0-based.
    #[arg(long, default_value_t = 0)]
    index: usize,
    /// Publish as fast as the chain takes the frames (lock-step on the FSM's status) instead of at
    /// the recording's rate.
    #[arg(long)]
    as_fast_as_possible: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Kind {
    Sim,
    Replay,
    MyoCsv,
}

/// How long lock-step waits for the chain before sending the next frame anyway (a rejected frame
/// gets no status).
const ACK_TIMEOUT: Duration = Duration::from_millis(500);

/// How long the sensor waits for the rest of the chain to come up.
const CHAIN_TIMEOUT: Duration = Duration::from_secs(20);

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("sensor", run())
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    let path = || {
        args.path
            .clone()
            .ok_or("--path is required for this source")
    };
    let source = match args.source {
        Kind::Sim => Source::Sim {
            seed: args.seed,
            classes: args.classes,
            repetitions: args.repetitions,
            session: args.index,
        },
        Kind::Replay => Source::Replay(path()?),
        Kind::MyoCsv => Source::MyoCsv(path()?, args.index),
    };
    let session = source.load()?;
    let (frames, period) = frames_of(&session);
    let node = node::<ipc::Service>("sensor", &Isolation::from_env())?;
    let out = sender::<_, SensorFrame>(&node)?;
    let acks = receiver::<_, FsmStatus>(&node)?;
    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let guard = waitset.attach_deadline(acks.listener(), ACK_TIMEOUT)?;
    let id = now_ns();
    eprintln!(
        "sensor: {} session {}, {} frames at {:.0} Hz{}",
        session.subject,
        session.session,
        frames.len(),
        1.0 / period.as_secs_f64(),
        if args.as_fast_as_possible {
            ", as fast as possible"
        } else {
            ""
        }
    );
    // History is 0: frames sent before the predictor subscribes would be lost, so wait for the
    // chain (the predictor's subscription and, in lock-step, the FSM's status publisher).
    let ready = || out.receivers() > 0 && (!args.as_fast_as_possible || acks.senders() > 0);
    let waiting = Instant::now();
    while !ready() {
        if waiting.elapsed() > CHAIN_TIMEOUT {
            return Err(format!(
                "no predictor (and fsm) appeared within {} s",
                CHAIN_TIMEOUT.as_secs()
            )
            .into());
        }
        if node.wait(Duration::from_millis(10)).is_err() {
            return Ok(());
        }
    }
    let start = Instant::now();
    for (seq, frame) in frames.iter().enumerate() {
        let seq = seq as u64;
        if !args.as_fast_as_possible {
            let due = start + period * seq as u32;
            match node.wait(due.saturating_duration_since(Instant::now())) {
                Ok(()) => {}
                Err(_) => return Ok(()), // SIGINT or SIGTERM
            }
        }
        let t = now_ns();
        out.send(SensorFrame {
            seq,
            t_sensor_ns: t,
            t_sent_ns: now_ns(),
            session: id,
            values: *frame,
        })?;
        if args.as_fast_as_possible {
            let mut acked = false;
            let result = waitset.wait_and_process(|event| {
                if event.has_event_from(&guard) {
                    let _ = acks.drain(|s| acked |= s.session == id && s.seq >= seq);
                } else if event.has_missed_deadline(&guard) {
                    return CallbackProgression::Stop;
                }
                if acked {
                    CallbackProgression::Stop
                } else {
                    CallbackProgression::Continue
                }
            })?;
            if matches!(
                result,
                WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest
            ) {
                return Ok(());
            }
        }
    }
    eprintln!("sensor: done after {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}
