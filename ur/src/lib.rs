//! Universal Robots for reachcast, free of I/O so every part is tested without a controller: the
//! UR10's forward kinematics ([`kinematics`]), the poses a cell teaches it ([`poses`]), and the
//! controller's Real-Time Data Exchange as a codec ([`rtde`]).

pub mod kinematics;
pub mod poses;
pub mod rtde;
