//! The predictor, fsm and robot-driver processes of reachcast.
