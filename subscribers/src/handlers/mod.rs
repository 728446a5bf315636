//! The handlers of the predictor, fsm and robot-driver processes: what each does with its inputs and
//! with time, free of iceoryx2, so each is unit-tested by feeding it messages and times and reading
//! what it published. Next to each handler, its process's serve loop (inputs, interval, deadline),
//! which the process and the tests that run handlers on threads both use.

mod fsm;
mod predictor;
mod robot_driver;

pub use fsm::{FsmHandler, OPERATOR_STREAM, OperatorRefusal, fsm_loop};
pub use predictor::{PredictorHandler, predictor_loop};
pub use robot_driver::{ROBOT_TICK, RobotDriverHandler, robot_driver_loop};

use core::time::Duration;

use reachcast_shared_types::serve::{Receive, Serve, Source};
use reachcast_shared_types::transport::Topic;

/// The serve loop of a stage process: its one input, and `timeout` of silence unless the sensor
/// replays in lock-step (then a pause is the chain's own, not the stream's).
fn stage_loop<'a, T: Topic, H: Receive<T>>(
    input: &'a dyn Source<T>,
    timeout: Duration,
    lock_step: bool,
) -> Serve<'a, H> {
    let serve = Serve::new().input(input);
    if lock_step {
        serve
    } else {
        serve.deadline(timeout)
    }
}
