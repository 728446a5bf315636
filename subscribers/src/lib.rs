//! The predictor, fsm and robot-driver processes of reachcast, and their supervisor.
//!
//! Each process is a thin loop ([`nodes`]) around a stage of `reachcast-motion` or around the robot
//! ([`robot`]): a WaitSet wakes it on its input's events and on a deadline that doubles as a
//! watchdog, the listener is drained in the callback, no process busy-polls. [`supervisor`] starts
//! the four processes from one TOML file, restarts one that dies, and stops all on Ctrl-C.

pub mod nodes;
pub mod pipeline;
pub mod robot;
pub mod supervisor;
