//! The predictor, fsm and robot-driver processes of reachcast: thin loops around the stages of
//! `reachcast-motion` (`Predictor`, `DecisionFsm`) and the robot drivers. Until the transport lands,
//! the stages run chained in one process (`reachcast demo`, the `reachcast-tests` crate).
