//! Universal Robots for reachcast. Free of I/O, so each is tested without a controller: the UR10's
//! forward kinematics ([`kinematics`]), the poses a cell teaches it ([`poses`]), the controller's
//! Real-Time Data Exchange as a codec ([`rtde`]) and its output variables ([`variables`]), and
//! the URScript programs the driver sends ([`urscript`]). Over
//! TCP: a fake controller ([`fake`], the `fake-ur` binary) that the driver is tested against.

pub mod cell;
pub mod dashboard;
pub mod driver;
pub mod fake;
pub mod kinematics;
pub mod modes;
pub mod poses;
pub mod rtde;
pub mod urscript;
pub mod variables;
