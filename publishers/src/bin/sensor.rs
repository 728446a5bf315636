//! `sensor`: publishes one session's frames.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use iceoryx2::prelude::*;
use reachcast_datasets::simulate::FRAME_RATE_HZ;
use reachcast_datasets::simulate::cued::CuedSubject;
use reachcast_motion::Frame;
#[cfg(feature = "myo-ble")]
use reachcast_publishers::LiveSensorHandler;
use reachcast_publishers::source::BagArgs;
use reachcast_publishers::{
    CHAIN_TIMEOUT, CuedSensorHandler, FrameSource, Pacing, SensorHandler, sensor_loop,
    wait_for_chain,
};
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{Cue, FsmStatus, SensorFrame};
use reachcast_shared_types::process::{Transport, WireArgs};
use reachcast_shared_types::serve::{Ended, Outlet, Serve, Source};
use reachcast_shared_types::transport::{Waited, Wire, node, now_ns};
use reachcast_shared_types::uds::Uds;

/// Publishes the frames of one session as `SensorFrame`s.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Where frames come from.
    #[arg(long, value_enum, default_value_t = Kind::Sim)]
    source: Kind,
    /// The session file (replay), the recordings folder (myo-csv), or a rosbag2 `.mcap` file or
    /// folder of them (rosbag).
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
    /// With `--source rosbag`: how the recording is read.
    #[command(flatten)]
    bag: BagArgs,
    /// Which session (simulator), task (myo-csv) or file of a folder (rosbag), 0-based.
    #[arg(long, default_value_t = 0)]
    index: usize,
    /// The model the chain runs: a source whose frame rate differs from the model's is refused
    /// before anything is published (frames on the wire carry no rate, so the predictor cannot
    /// tell).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Publish as fast as the chain takes the frames (lock-step on the FSM's status) instead of at
    /// the recording's rate.
    #[arg(long)]
    as_fast_as_possible: bool,
    /// Send this many frames in all, starting the session over as often as it takes (a
    /// benchmark's long stream), instead of the session once.
    #[arg(long, value_name = "N")]
    frames: Option<usize>,
    /// With `--source sim`: instead of a session laid out in advance, a subject (the same person,
    /// a session of their own) who rests until the recorder cues a target or home, and moves after
    /// a human reaction time; frames until stopped.
    #[arg(long)]
    follow_cues: bool,
    /// With `--source myo`: the upper arm's armband, by its name or its address.
    #[arg(long, value_name = "NAME|ADDRESS")]
    upper: Option<String>,
    /// With `--source myo`: the forearm's armband, by its name or its address.
    #[arg(long, value_name = "NAME|ADDRESS")]
    forearm: Option<String>,
    /// With `--source myo`: how long to scan for the armbands, s.
    #[arg(long, default_value_t = 10)]
    scan_s: u64,
    /// With `--source myo`: before publishing, a guided check that the armbands are where the
    /// options say (the operator lifts the forearm for 3 s).
    #[arg(long)]
    check_placement: bool,
    /// Publish this many times faster than real time (a test's recording).
    #[arg(long, default_value_t = 1.0, value_parser = speed)]
    speed: f64,
    #[command(flatten)]
    wire: WireArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Kind {
    Sim,
    Replay,
    MyoCsv,
    /// A rosbag2 recording (MCAP) of two Myo armbands, as the `ros_myo` driver publishes them.
    Rosbag,
    /// Two Myo armbands, live over Bluetooth LE (a sensor built with the `myo-ble` feature).
    Myo,
}

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("sensor", run())
}

fn speed(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if (1.0..=100.0).contains(&v) => Ok(v),
        _ => Err(format!("{text:?} is not a speed from 1 to 100")),
    }
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    if args.follow_cues {
        return follow_cues(&args);
    }
    if args.source == Kind::Myo {
        return myo(&args);
    }
    let path = || {
        args.path
            .clone()
            .ok_or("--path is required for this source")
    };
    let source = match args.source {
        Kind::Sim => FrameSource::Sim {
            seed: args.seed,
            classes: args.classes,
            repetitions: args.repetitions,
            session: args.index,
        },
        Kind::Replay => FrameSource::Replay(path()?),
        Kind::MyoCsv => FrameSource::MyoCsv(path()?, args.index),
        Kind::Rosbag => FrameSource::Rosbag(path()?, args.index, args.bag.topics()),
        Kind::Myo => unreachable!("handled above"),
    };
    let session = source.load()?;
    if let Some(model) = &args.model {
        reachcast_motion::model::Model::load(model)?.check_rate(session.sample_rate_hz)?;
    }
    let period =
        Duration::try_from_secs_f64(1.0 / session.sample_rate_hz / args.speed).map_err(|_| {
            format!(
                "a frame rate of {} Hz has no period",
                session.sample_rate_hz
            )
        })?;
    let total = args.frames.unwrap_or(session.frames.len());
    eprintln!(
        "sensor: {} session {}, {} frames at {:.0} Hz{}",
        session.subject,
        session.session,
        total,
        session.sample_rate_hz,
        if args.as_fast_as_possible {
            ", as fast as possible"
        } else {
            ""
        }
    );
    let pacing = if args.as_fast_as_possible {
        Pacing::LockStep
    } else {
        Pacing::Paced
    };
    let isolation = Isolation::from_env();
    match args.wire.transport {
        Transport::Iceoryx2 => serve(
            &node::<ipc::Service>("sensor", &isolation)?,
            &session.frames,
            total,
            pacing,
            period,
            &args.wire,
        ),
        Transport::Uds => serve(
            &Uds::new(&isolation, "sensor")?,
            &session.frames,
            total,
            pacing,
            period,
            &args.wire,
        ),
    }
}

/// Two live Myo armbands.
#[cfg(feature = "myo-ble")]
fn myo(args: &Args) -> Result<(), Box<dyn core::error::Error>> {
    use reachcast_publishers::myo_ble::{MyoParams, connect};
    let selector = |s: &Option<String>, which: &str| {
        s.as_deref()
            .map(|s| s.parse().expect("infallible"))
            .ok_or_else(|| format!("--source myo needs --{which} NAME|ADDRESS"))
    };
    let params = MyoParams {
        upper: selector(&args.upper, "upper")?,
        forearm: selector(&args.forearm, "forearm")?,
        scan: Duration::from_secs(args.scan_s),
    };
    if let Some(model) = &args.model {
        reachcast_motion::model::Model::load(model)?.check_rate(FRAME_RATE_HZ)?;
    }
    eprintln!(
        "sensor: scanning {} s for the upper arm's armband {} and the forearm's {}",
        args.scan_s, params.upper, params.forearm
    );
    let (samples, link) = connect(params)?;
    eprintln!("sensor: both armbands streaming raw EMG and IMU");
    if args.check_placement {
        eprintln!("sensor: placement check — lift your forearm now, elbow on the table (3 s)");
        let until = Instant::now() + Duration::from_secs(3);
        let mut seen = Vec::new();
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match samples.recv_timeout(left) {
                Ok(sample) => seen.push(sample),
                Err(_) => break,
            }
        }
        reachcast_publishers::live::check_placement(&seen)?;
        eprintln!("sensor: placement confirmed; rest the arm at home");
    }
    let period = Duration::from_secs_f64(1.0 / FRAME_RATE_HZ);
    let isolation = Isolation::from_env();
    let served = match args.wire.transport {
        Transport::Iceoryx2 => serve_live(
            &node::<ipc::Service>("sensor", &isolation)?,
            samples,
            period,
            &args.wire,
        ),
        Transport::Uds => serve_live(
            &Uds::new(&isolation, "sensor")?,
            samples,
            period,
            &args.wire,
        ),
    };
    link.close();
    served
}

/// Without the `myo-ble` feature there is no Bluetooth to read the armbands with.
#[cfg(not(feature = "myo-ble"))]
fn myo(_args: &Args) -> Result<(), Box<dyn core::error::Error>> {
    Err("this sensor was built without Bluetooth: build it with `cargo build --release -p reachcast-publishers --features myo-ble`".into())
}

/// Publishes the live frames over `wire` once something subscribes, until the link ends or a
/// signal comes.
#[cfg(feature = "myo-ble")]
fn serve_live<W: Wire>(
    wire: &W,
    samples: std::sync::mpsc::Receiver<reachcast_publishers::Sample>,
    period: Duration,
    options: &WireArgs,
) -> Result<(), Box<dyn core::error::Error>> {
    let out = wire.sender::<SensorFrame>()?;
    if !chain_is_up(
        &out,
        None,
        "nothing subscribed to the frames; is the launch complete?",
    )? {
        return Ok(());
    }
    let mut handler = LiveSensorHandler::new(samples, now_ns(), out);
    options.run("sensor", Serve::new().interval(period), &mut handler)?;
    match handler.lost() {
        // Exit non-zero: the supervisor restarts the sensor, which connects again.
        Some(why) => Err(format!("{why}; exiting so that the sensor is restarted").into()),
        None => {
            eprintln!("sensor: stopped after {} frames", handler.sent());
            Ok(())
        }
    }
}

/// The subject who follows the recorder's cues, until stopped.
fn follow_cues(args: &Args) -> Result<(), Box<dyn core::error::Error>> {
    if args.source != Kind::Sim {
        return Err(
            "--follow-cues is for --source sim: a recording's subject did what they did".into(),
        );
    }
    if let Some(model) = &args.model {
        reachcast_motion::model::Model::load(model)?.check_rate(FRAME_RATE_HZ)?;
    }
    let subject = CuedSubject::new(args.seed, args.classes)?;
    let period = Duration::from_secs_f64(1.0 / FRAME_RATE_HZ / args.speed);
    eprintln!(
        "sensor: simulated subject of seed {} following cues to {} targets, {:.0} frames a second",
        args.seed,
        args.classes,
        FRAME_RATE_HZ * args.speed
    );
    let isolation = Isolation::from_env();
    match args.wire.transport {
        Transport::Iceoryx2 => serve_cued(
            &node::<ipc::Service>("sensor", &isolation)?,
            subject,
            period,
            &args.wire,
        ),
        Transport::Uds => serve_cued(
            &Uds::new(&isolation, "sensor")?,
            subject,
            period,
            &args.wire,
        ),
    }
}

/// Publishes `subject`'s frames over `wire` once something subscribes, following the cues.
fn serve_cued<W: Wire>(
    wire: &W,
    subject: CuedSubject,
    period: Duration,
    options: &WireArgs,
) -> Result<(), Box<dyn core::error::Error>> {
    let out = wire.sender::<SensorFrame>()?;
    let cues = wire.receiver::<Cue>()?;
    if !chain_is_up(
        &out,
        None,
        "nothing subscribed to the frames; is the recorder running?",
    )? {
        return Ok(());
    }
    let mut handler = CuedSensorHandler::new(subject, now_ns(), out);
    let serve = Serve::new()
        .input(&cues as &dyn Source<Cue>)
        .interval(period);
    options.run("sensor", serve, &mut handler)?;
    eprintln!(
        "sensor: stopped after {} frames and {} movements",
        handler.subject().frames(),
        handler.subject().moves().len()
    );
    Ok(())
}

/// Waits for the chain ([`wait_for_chain`]): `false` when a signal came first, an error saying
/// `missing` when the wait timed out.
fn chain_is_up(
    frames: &dyn Outlet<SensorFrame>,
    acks: Option<&dyn Source<FsmStatus>>,
    missing: &str,
) -> Result<bool, String> {
    match wait_for_chain(frames, acks) {
        Waited::Ready => Ok(true),
        Waited::Signal => Ok(false),
        Waited::TimedOut => Err(format!("{missing} (waited {} s)", CHAIN_TIMEOUT.as_secs())),
    }
}

/// Publishes `total` frames over `wire` once the chain is up.
fn serve<W: Wire>(
    wire: &W,
    frames: &[Frame],
    total: usize,
    pacing: Pacing,
    period: Duration,
    options: &WireArgs,
) -> Result<(), Box<dyn core::error::Error>> {
    let out = wire.sender::<SensorFrame>()?;
    let acks = match pacing {
        Pacing::Paced => None,
        Pacing::LockStep => Some(wire.receiver::<FsmStatus>()?),
    };
    let acks = acks.as_ref().map(|a| a as &dyn Source<FsmStatus>);
    let missing =
        "no predictor (and, as fast as possible, no fsm) appeared; is the launch complete?";
    if !chain_is_up(&out, acks, missing)? {
        return Ok(());
    }
    // The start time identifies this run's stream: a restarted sensor starts a new one.
    let mut handler = SensorHandler::new(frames, now_ns(), pacing, out).cycled(total);
    let start = Instant::now();
    let ended = options.run("sensor", sensor_loop(acks, period), &mut handler)?;
    if ended == Ended::Done {
        eprintln!("sensor: done after {:.1} s", start.elapsed().as_secs_f64());
    }
    Ok(())
}
