//! `ros2-bridge`: the local pipeline's messages out to ROS 2.

use std::time::{SystemTime, UNIX_EPOCH};

use clap::Parser;
use iceoryx2::prelude::*;
use reachcast_motion::model::Model;
use reachcast_ros2_bridge::convert::Clock;
use reachcast_ros2_bridge::out::{OutHandler, Publishers};
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotCommand, SensorFrame};
use reachcast_shared_types::process::WireArgs;
use reachcast_shared_types::serve::Serve;
use reachcast_shared_types::transport::{node, now_ns, receiver};
use ros2_client::{Context, ContextOptions, NodeName, NodeOptions};

/// Republishes the pipeline's frames, predictions, FSM statuses and robot commands on ROS 2.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// The launch's model: the class names of the predictions.
    #[arg(long)]
    model: std::path::PathBuf,
    /// The ROS 2 domain (ROS_DOMAIN_ID).
    #[arg(long, env = "ROS_DOMAIN_ID", default_value_t = 0)]
    domain: u16,
    #[command(flatten)]
    wire: WireArgs,
}

fn main() -> std::process::ExitCode {
    reachcast_shared_types::process::exit_code("ros2-bridge", run())
}

fn run() -> Result<(), Box<dyn core::error::Error>> {
    let args = Args::parse();
    let model = Model::load(&args.model)?;
    let context = Context::with_options(ContextOptions::new().domain_id(args.domain))
        .map_err(|e| format!("ROS 2 domain {}: {e:?}", args.domain))?;
    let mut ros = context
        .new_node(
            NodeName::new("/reachcast", "bridge").map_err(|e| format!("{e:?}"))?,
            NodeOptions::new(),
        )
        .map_err(|e| format!("creating the ROS 2 node: {e:?}"))?;
    let publishers = Publishers::new(&mut ros)?;
    let wall = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_err(|e| format!("the wall clock is before 1970: {e}"))?;
    let clock = Clock::new(wall.as_nanos(), now_ns());

    let local = node::<ipc::Service>("ros2-bridge", &Isolation::from_env())?;
    let frames = receiver::<_, SensorFrame>(&local)?;
    let predictions = receiver::<_, Prediction>(&local)?;
    let statuses = receiver::<_, FsmStatus>(&local)?;
    let commands = receiver::<_, RobotCommand>(&local)?;
    let mut handler = OutHandler::new(publishers, clock, model.classes.clone());
    eprintln!("ros2-bridge: out to ROS 2 domain {}", args.domain);
    let serve = Serve::new()
        .input(&frames)
        .input(&predictions)
        .input(&statuses)
        .input(&commands);
    args.wire.run("ros2-bridge", serve, &mut handler)?;
    eprintln!(
        "ros2-bridge: stopped; {} messages did not decode, {} writes refused",
        handler.undecodable, handler.refused
    );
    Ok(())
}
