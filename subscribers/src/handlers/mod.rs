//! The handlers of the predictor, fsm and robot-driver processes: what each does with its inputs and
//! with time, free of iceoryx2, so each is unit-tested by feeding it messages and times and reading
//! what it published.

mod fsm;
mod predictor;
mod robot_driver;

pub use fsm::FsmHandler;
pub use predictor::PredictorHandler;
pub use robot_driver::{ROBOT_TICK, RobotDriverHandler};
