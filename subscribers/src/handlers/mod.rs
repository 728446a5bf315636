//! The handlers of the predictor, fsm and robot-driver processes: what each does with its inputs and
//! with time, free of iceoryx2, so each is unit-tested by feeding it messages and times and reading
//! what it published. Next to each handler, its process's serve loop (inputs, interval, deadline),
//! which the process and the tests that run handlers on threads both use.

mod fsm;
mod predictor;
mod robot_driver;

pub use fsm::{FsmHandler, fsm_loop};
pub use predictor::{PredictorHandler, predictor_loop};
pub use robot_driver::{ROBOT_TICK, RobotDriverHandler, robot_driver_loop};
