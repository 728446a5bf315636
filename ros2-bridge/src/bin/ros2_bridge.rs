//! `ros2-bridge`: the local pipeline's messages out to ROS 2, or frames and commands from ROS 2
//! into it.

use clap::{Args, Parser};
use iceoryx2::prelude::*;
use reachcast_motion::model::Model;
use reachcast_ros2_bridge::convert::Clock;
use reachcast_ros2_bridge::inbound::{CommandSource, FrameSource, InHandler};
use reachcast_ros2_bridge::out::{OutHandler, Publishers};
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{
    FsmStatus, OperatorCommand, Prediction, RobotCommand, SensorFrame,
};
use reachcast_shared_types::process::{Transport, WireArgs};
use reachcast_shared_types::serve::Serve;
use reachcast_shared_types::transport::{Topic, Wire, node, now_ns};
use reachcast_shared_types::uds::Uds;
use ros2_client::{Context, ContextOptions, Node, NodeName, NodeOptions};

/// Carries the pipeline's messages between hosts on ROS 2 (DDS): `out` republishes the local
/// pipeline's topics, `in` brings another host's frames and any node's commands into it. One
/// process per direction, each topic in one direction on a host: a frame brought in and sent
/// out again would come back.
#[derive(Debug, Parser)]
#[command(version, about)]
enum Direction {
    /// Republishes the pipeline's frames, predictions, FSM statuses and robot commands on ROS 2.
    Out(OutArgs),
    /// Publishes frames (from another host's `out`) and commands (from any node) into the pipeline.
    In(InArgs),
}

#[derive(Debug, Args)]
struct Common {
    /// The launch's model: the names of its classes.
    #[arg(long)]
    model: std::path::PathBuf,
    /// The ROS 2 domain (ROS_DOMAIN_ID), 0-232: DDS's UDP ports end there.
    #[arg(
        long,
        env = "ROS_DOMAIN_ID",
        default_value_t = 0,
        value_parser = clap::value_parser!(u16).range(0..=232)
    )]
    domain: u16,
    #[command(flatten)]
    wire: WireArgs,
}

#[derive(Debug, Args)]
struct OutArgs {
    #[command(flatten)]
    common: Common,
    /// The local topics republished.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "sensor-frame,prediction,fsm-status,robot-command",
        value_parser = [SensorFrame::NAME, Prediction::NAME, FsmStatus::NAME, RobotCommand::NAME],
    )]
    topics: Vec<String>,
}

#[derive(Debug, Args)]
struct InArgs {
    #[command(flatten)]
    common: Common,
    /// The local topics published from ROS 2: `sensor-frame` from the armbands' topics,
    /// `operator-command` (for `fsm --operator-commands`) from `/reachcast/command`.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "sensor-frame,operator-command",
        value_parser = [SensorFrame::NAME, OperatorCommand::NAME],
    )]
    topics: Vec<String>,
}

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("ros2-bridge", run())
}

type Failure = Box<dyn core::error::Error>;

fn run() -> Result<(), Failure> {
    let direction = Direction::parse();
    let common = match &direction {
        Direction::Out(a) => &a.common,
        Direction::In(a) => &a.common,
    };
    let isolation = Isolation::from_env();
    match common.wire.transport {
        Transport::Iceoryx2 => bridge(
            &node::<ipc::Service>("ros2-bridge", &isolation)?,
            &direction,
        ),
        Transport::Uds => bridge(&Uds::new(&isolation, "ros2-bridge")?, &direction),
    }
}

/// The ROS 2 node of `direction` and the clock that stamps its messages.
fn ros(common: &Common, name: &str) -> Result<(Node, Clock), Failure> {
    let context = Context::with_options(ContextOptions::new().domain_id(common.domain))
        .map_err(|e| format!("ROS 2 domain {}: {e:?}", common.domain))?;
    let node = context
        .new_node(
            NodeName::new("/reachcast", name).map_err(|e| format!("{e:?}"))?,
            NodeOptions::new(),
        )
        .map_err(|e| format!("creating the ROS 2 node: {e:?}"))?;
    Ok((node, Clock::now()))
}

fn bridge<W: Wire>(wire: &W, direction: &Direction) -> Result<(), Failure> {
    match direction {
        Direction::Out(args) => out(wire, args),
        Direction::In(args) => inbound(wire, args),
    }
}

fn out<W: Wire>(wire: &W, args: &OutArgs) -> Result<(), Failure> {
    let common = &args.common;
    let model = Model::load(&common.model)?;
    let (mut node, clock) = ros(common, "bridge_out")?;
    let publishers = Publishers::new(&mut node)?;
    let wants = |name: &str| args.topics.iter().any(|t| t == name);
    let frames = wants(SensorFrame::NAME)
        .then(|| wire.receiver::<SensorFrame>())
        .transpose()?;
    let predictions = wants(Prediction::NAME)
        .then(|| wire.receiver::<Prediction>())
        .transpose()?;
    let statuses = wants(FsmStatus::NAME)
        .then(|| wire.receiver::<FsmStatus>())
        .transpose()?;
    let commands = wants(RobotCommand::NAME)
        .then(|| wire.receiver::<RobotCommand>())
        .transpose()?;
    let mut handler = OutHandler::new(publishers, clock, model.classes.clone());
    let serve = Serve::new()
        .input_if(frames.as_ref())
        .input_if(predictions.as_ref())
        .input_if(statuses.as_ref())
        .input_if(commands.as_ref());
    eprintln!(
        "ros2-bridge: {} out to ROS 2 domain {}",
        args.topics.join(", "),
        common.domain
    );
    // Probed as its direction: a cell may run one of each on a host.
    common.wire.run("bridge-out", serve, &mut handler)?;
    eprintln!(
        "ros2-bridge: stopped; {} messages did not decode, {} writes refused",
        handler.undecodable, handler.refused
    );
    Ok(())
}

fn inbound<W: Wire>(wire: &W, args: &InArgs) -> Result<(), Failure> {
    let common = &args.common;
    let model = Model::load(&common.model)?;
    let (mut node, clock) = ros(common, "bridge_in")?;
    let wants = |name: &str| args.topics.iter().any(|t| t == name);
    let frames = wants(SensorFrame::NAME)
        .then(|| FrameSource::new(&mut node, now_ns(), clock))
        .transpose()?;
    let commands = wants(OperatorCommand::NAME)
        .then(|| CommandSource::new(&mut node, model.classes.clone()))
        .transpose()?;
    let mut handler = InHandler::new(
        frames
            .is_some()
            .then(|| wire.sender::<SensorFrame>())
            .transpose()?,
        commands
            .is_some()
            .then(|| wire.sender::<OperatorCommand>())
            .transpose()?,
    );
    let serve = Serve::new()
        .input_if(frames.as_ref())
        .input_if(commands.as_ref());
    eprintln!(
        "ros2-bridge: {} in from ROS 2 domain {}",
        args.topics.join(", "),
        common.domain
    );
    common.wire.run("bridge-in", serve, &mut handler)?;
    if let Some(frames) = &frames {
        let c = frames.counts();
        eprintln!(
            "ros2-bridge: stopped; {} frames in, {} lost a part, {} held up and dropped, {} parts refused, {} messages did not decode, {} of a second writer, {} new streams",
            c.frames, c.lost, c.late, c.refused, c.undecodable, c.other_writers, c.gaps
        );
    }
    if let Some(commands) = &commands {
        eprintln!("ros2-bridge: {} commands refused", commands.refused());
    }
    Ok(())
}
