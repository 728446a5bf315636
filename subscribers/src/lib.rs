//! The predictor, fsm and robot-driver processes of reachcast, and the launch that runs them.
//!
//! Each process is a handler ([`handlers`]) around a stage of `reachcast-motion` or around the
//! robot ([`robot`]), served by the one loop of `reachcast_shared_types::serve`: a WaitSet wakes it
//! on its inputs, its interval and its deadline, the listeners are drained in the callback, nothing
//! busy-polls. [`launch`] reads the launch graph (`config/pipeline.toml`: the processes, what each
//! publishes and subscribes, their arguments) and checks it; [`supervisor`] starts its processes,
//! restarts one that dies and stops all on Ctrl-C; [`pipeline`] runs one session through a launch
//! and watches what the processes say.

pub mod handlers;
pub mod launch;
pub mod pipeline;
pub mod robot;
pub mod supervisor;
