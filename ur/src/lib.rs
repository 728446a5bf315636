//! Universal Robots for reachcast. Free of I/O, so each is tested without a controller: the UR10's
//! forward kinematics ([`kinematics`]), the poses a cell teaches it ([`poses`]) and the rest of
//! its launch file's `[robot]` table ([`cell`]), the controller's Real-Time Data Exchange as a
//! codec ([`rtde`]) with its output variables ([`variables`]) and modes ([`modes`]), the
//! dashboard's answers ([`dashboard`]), and the URScript programs the driver sends
//! ([`urscript`]). Over TCP: the driver's side of a controller ([`driver`]), and a fake
//! controller ([`fake`], the `fake-ur` binary) that the driver is tested against.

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
