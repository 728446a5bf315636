//! The ROS 2 bridge of reachcast: the pipeline's messages as ROS 2 messages over DDS (on the
//! pure-Rust `ros2-client`), so that a cell spans machines while each machine's processes keep
//! iceoryx2. [`messages`] holds the ROS 2 types, [`convert`] the units, frames and stamps, [`out`]
//! the direction from the pipeline to ROS 2, [`inbound`] the way back (with [`join`], a frame's
//! three messages joined into its values); [`bag`] writes a session as an MCAP file of the same
//! topics.

pub mod bag;
pub mod convert;
pub mod inbound;
pub mod join;
pub mod messages;
pub mod out;
