//! The pipeline's messages as ROS 2 messages: units, frames and stamps.
//!
//! ROS 2 stamps are wall-clock time; the pipeline's `t_sensor_ns` is CLOCK_MONOTONIC. A
//! [`Clock`] holds the offset between the two, taken once when the bridge starts, so every stamp
//! of a run moves with the monotonic clock and a step of the wall clock (NTP) does not reorder
//! them.

use std::time::{SystemTime, UNIX_EPOCH};

use reachcast_motion::Armband;
use reachcast_motion::decision::DecisionStep;
use reachcast_motion::fsm::{Action, FsmState, Intention};
use reachcast_motion::predictor::FramePrediction;
use reachcast_shared_types::messages::{self as wire, SensorFrame};
use reachcast_shared_types::seam::WireError;
use reachcast_shared_types::transport::now_ns;

use crate::messages::{
    Command, Emg, FsmStatus, Header, Imu, Prediction, Quaternion, RobotCommand, Time, Vector3,
};

pub use reachcast_motion::STANDARD_GRAVITY;

/// The coordinate frame of an armband's IMU.
pub fn frame_id(band: Armband) -> &'static str {
    match band {
        Armband::UpperArm => "reachcast_upper_arm",
        Armband::Forearm => "reachcast_forearm",
    }
}

/// The frame of the EMG message: both armbands.
pub const EMG_FRAME_ID: &str = "reachcast_armbands";

/// Monotonic nanoseconds to ROS 2 wall-clock stamps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Clock {
    /// Wall-clock minus monotonic time, ns.
    offset_ns: i128,
}

impl Clock {
    /// The offset between wall-clock time `wall_ns` (since the Unix epoch) and monotonic time
    /// `monotonic_ns`, read at the same moment.
    pub fn new(wall_ns: u128, monotonic_ns: u64) -> Self {
        Self {
            offset_ns: wall_ns as i128 - i128::from(monotonic_ns),
        }
    }

    /// The stamp of monotonic time `monotonic_ns`; the epoch for a time before it, and the
    /// largest stamp for one past 2038's `i32` seconds.
    pub fn stamp(&self, monotonic_ns: u64) -> Time {
        Time::from_nanos(i128::from(monotonic_ns) + self.offset_ns)
    }

    /// The offset between the wall clock and CLOCK_MONOTONIC now.
    pub fn now() -> Self {
        Self::new(wall_ns(), now_ns())
    }
}

/// The wall clock, ns since the Unix epoch (0 for a clock set before it).
fn wall_ns() -> u128 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos())
}

/// The wall clock now, as a ROS 2 stamp: what a command's stamp is compared with as it arrives,
/// so a step of the clock (NTP, PTP) since the bridge started counts.
pub fn wall_now() -> Time {
    Time::from_nanos(wall_ns() as i128)
}

impl Clock {
    /// The monotonic time of stamp `t`, by this clock; 0 for one before the monotonic clock's
    /// zero (the machine's boot).
    pub fn monotonic(&self, t: Time) -> u64 {
        u64::try_from(t.as_nanos() - self.offset_ns).unwrap_or(0)
    }
}

/// The IMU message of one armband of a frame.
pub fn imu(frame: &SensorFrame, band: Armband, clock: &Clock) -> Imu {
    let v = &frame.values;
    let gyro = &v[band.gyro()];
    let accel = &v[band.accel()];
    let mut no_orientation = [0.0; 9];
    no_orientation[0] = -1.0;
    Imu {
        header: Header {
            stamp: clock.stamp(frame.t_sensor_ns),
            frame_id: frame_id(band).into(),
        },
        orientation: Quaternion::default(),
        orientation_covariance: no_orientation,
        angular_velocity: Vector3 {
            x: gyro[0],
            y: gyro[1],
            z: gyro[2],
        },
        angular_velocity_covariance: [0.0; 9],
        linear_acceleration: Vector3 {
            x: accel[0] * STANDARD_GRAVITY,
            y: accel[1] * STANDARD_GRAVITY,
            z: accel[2] * STANDARD_GRAVITY,
        },
        linear_acceleration_covariance: [0.0; 9],
    }
}

/// The EMG message of a frame.
pub fn emg(frame: &SensorFrame, clock: &Clock) -> Emg {
    let v = &frame.values;
    let mut envelope = [0.0; 16];
    envelope[..8].copy_from_slice(&v[Armband::UpperArm.emg()]);
    envelope[8..].copy_from_slice(&v[Armband::Forearm.emg()]);
    Emg {
        header: Header {
            stamp: clock.stamp(frame.t_sensor_ns),
            frame_id: EMG_FRAME_ID.into(),
        },
        stream: frame.stream,
        seq: frame.seq,
        envelope,
    }
}

fn header(clock: &Clock, t_sensor_ns: u64) -> Header {
    Header {
        stamp: clock.stamp(t_sensor_ns),
        frame_id: EMG_FRAME_ID.into(),
    }
}

/// A state's name in [`FsmStatus`]: the paper's, in the ROS convention for constants.
pub fn state_name(state: FsmState) -> &'static str {
    match state {
        FsmState::Home => "HOME",
        FsmState::EvidenceAccumulation => "EVIDENCE_ACCUMULATION",
        FsmState::SendCommand => "SEND_COMMAND",
        FsmState::OnTarget => "ON_TARGET",
        FsmState::BackMovement => "BACK_MOVEMENT",
    }
}

/// A prediction, with the model's class names; a message that does not decode is refused.
pub fn prediction(
    message: &wire::Prediction,
    classes: &[String],
    clock: &Clock,
) -> Result<Prediction, WireError> {
    let p = FramePrediction::try_from(message)?;
    Ok(Prediction {
        header: header(clock, message.t_sensor_ns),
        stream: message.stream,
        seq: message.seq,
        p_motion: p.p_motion,
        motion: p.intention == Intention::Motion,
        posteriors: p.posteriors[..p.classes].to_vec(),
        classes: classes.to_vec(),
    })
}

/// An FSM status; a message that does not decode is refused.
pub fn fsm_status(message: &wire::FsmStatus, clock: &Clock) -> Result<FsmStatus, WireError> {
    let step = DecisionStep::try_from(message)?;
    Ok(FsmStatus {
        header: header(clock, message.t_sensor_ns),
        stream: message.stream,
        seq: message.seq,
        from_state: state_name(step.fsm.from).into(),
        to_state: state_name(step.fsm.to).into(),
        samples: u32::try_from(step.samples).unwrap_or(u32::MAX),
        prediction: u32::try_from(step.prediction).unwrap_or(u32::MAX),
        ratio: step.ratio,
    })
}

/// A robot command; a message that does not decode is refused.
pub fn robot_command(
    message: &wire::RobotCommand,
    clock: &Clock,
) -> Result<RobotCommand, WireError> {
    let (kind, target) = match Action::try_from(message)? {
        Action::GoTo { target } => ("GO_TO", u32::try_from(target).unwrap_or(u32::MAX)),
        Action::GoHome => ("GO_HOME", 0),
    };
    Ok(RobotCommand {
        header: header(clock, message.t_sensor_ns),
        stream: message.stream,
        seq: message.seq,
        kind: kind.into(),
        target,
    })
}

/// How far a command's stamp may be from the bridge's clock. The hosts of a cell keep their clocks
/// within milliseconds of each other (NTP, PTP); a command stamped longer ago waited somewhere — a
/// link that was down and a reliable writer that kept it — and is no longer what its sender wants.
pub const COMMAND_MAX_SKEW_NS: i128 = 1_000_000_000;

/// Why a ROS 2 command is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CommandError {
    /// Neither `GO_TO` nor `GO_HOME`.
    #[error("kind {0:?} is neither GO_TO nor GO_HOME")]
    Kind(String),
    /// Not a class of the model.
    #[error("target {target:?} is none of the model's classes ({})", classes.join(", "))]
    Target {
        /// The target named.
        target: String,
        /// The model's classes.
        classes: Vec<String>,
    },
    /// The stamp is zero.
    #[error("it is not stamped (with ros2 topic pub: header: {{stamp: now}})")]
    Unstamped,
    /// The stamp is more than [`COMMAND_MAX_SKEW_NS`] from the bridge's clock.
    #[error(
        "its stamp is {skew_ms} ms from this host's clock: stale, or the hosts' clocks are not in sync"
    )]
    Skewed {
        /// Stamp minus the bridge's clock.
        skew_ms: i64,
    },
}

/// The action a command asks for, checked against the model's `classes` and the bridge's clock,
/// `now`.
pub fn command(message: &Command, classes: &[String], now: Time) -> Result<Action, CommandError> {
    let stamp = message.header.stamp;
    if stamp == Time::default() {
        return Err(CommandError::Unstamped);
    }
    let skew = stamp.as_nanos() - now.as_nanos();
    if skew.abs() > COMMAND_MAX_SKEW_NS {
        return Err(CommandError::Skewed {
            skew_ms: i64::try_from(skew / 1_000_000).unwrap_or(i64::MAX),
        });
    }
    match message.kind.as_str() {
        "GO_HOME" => Ok(Action::GoHome),
        "GO_TO" => classes
            .iter()
            .position(|c| *c == message.target)
            .map(|target| Action::GoTo { target })
            .ok_or_else(|| CommandError::Target {
                target: message.target.clone(),
                classes: classes.to_vec(),
            }),
        other => Err(CommandError::Kind(other.into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachcast_motion::CHANNELS;
    use reachcast_motion::online::Stamp;
    use reachcast_shared_types::seam::FrameOrigin;

    fn frame() -> SensorFrame {
        let values: [f64; CHANNELS] = std::array::from_fn(|c| c as f64 + 0.5);
        SensorFrame::new(
            FrameOrigin {
                stamp: Stamp { stream: 1, seq: 2 },
                t_sensor_ns: 5_250_000_000,
            },
            values,
        )
    }

    #[test]
    fn each_armband_is_an_imu_message_in_si_units_and_the_emg_keeps_the_frame_order() {
        // Monotonic 5 s is wall 1 700 000 000 s.
        let clock = Clock::new(1_700_000_000_000_000_000, 5_000_000_000);
        let f = frame();
        let upper = imu(&f, Armband::UpperArm, &clock);
        assert_eq!(upper.header.frame_id, "reachcast_upper_arm");
        assert_eq!(
            upper.header.stamp,
            Time {
                sec: 1_700_000_000,
                nanosec: 250_000_000
            }
        );
        assert_eq!(
            upper.angular_velocity,
            Vector3 {
                x: 0.5,
                y: 1.5,
                z: 2.5
            }
        );
        assert!((upper.linear_acceleration.x - 3.5 * STANDARD_GRAVITY).abs() < 1e-12);
        assert_eq!(upper.orientation_covariance[0], -1.0);
        let fore = imu(&f, Armband::Forearm, &clock);
        assert_eq!(
            fore.angular_velocity.x, 14.5,
            "the forearm's channels start at 14"
        );
        let e = emg(&f, &clock);
        assert_eq!(e.envelope[0], 6.5);
        assert_eq!(e.envelope[8], 20.5);
        assert_eq!(e.envelope[15], 27.5);
        assert_eq!((e.stream, e.seq), (1, 2));
    }

    #[test]
    fn predictions_statuses_and_commands_carry_their_frame_and_decoded_codes() {
        use reachcast_motion::MAX_CLASSES;
        use reachcast_motion::fsm::FsmStep;
        let clock = Clock::new(1_000_000_000_000, 0);
        let origin = frame().origin();
        let mut posteriors = [0.0; MAX_CLASSES];
        posteriors[..4].copy_from_slice(&[0.1, 0.2, 0.3, 0.4]);
        let p = wire::Prediction::new(
            origin,
            9,
            0,
            &FramePrediction {
                p_motion: 0.75,
                intention: Intention::Motion,
                intention_feature: 0.1,
                classes: 4,
                posteriors,
                log_likelihood_total: 0.0,
            },
        );
        let classes = reachcast_datasets::class_names(4);
        let out = prediction(&p, &classes, &clock).unwrap();
        assert_eq!((out.stream, out.seq), (1, 2));
        assert_eq!(out.posteriors, [0.1, 0.2, 0.3, 0.4]);
        assert_eq!(out.classes, ["N", "E", "S", "W"]);
        assert!(out.motion && out.p_motion == 0.75);
        assert_eq!(out.header.stamp.sec, 1_005);
        let step = DecisionStep {
            fsm: FsmStep {
                from: FsmState::EvidenceAccumulation,
                to: FsmState::SendCommand,
                action: Some(Action::GoTo { target: 3 }),
            },
            samples: 12,
            prediction: 3,
            ratio: 0.9,
        };
        let s = fsm_status(&wire::FsmStatus::new(origin, 0, &step), &clock).unwrap();
        assert_eq!(
            (
                s.from_state.as_str(),
                s.to_state.as_str(),
                s.samples,
                s.prediction
            ),
            ("EVIDENCE_ACCUMULATION", "SEND_COMMAND", 12, 3)
        );
        let c = robot_command(
            &wire::RobotCommand::new(origin, Action::GoTo { target: 3 }),
            &clock,
        )
        .unwrap();
        assert_eq!((c.kind.as_str(), c.target, c.seq), ("GO_TO", 3, 2));
        let home = robot_command(&wire::RobotCommand::new(origin, Action::GoHome), &clock).unwrap();
        assert_eq!(home.kind, "GO_HOME");
    }

    #[test]
    fn stamps_before_the_epoch_or_past_2038_are_clamped() {
        let clock = Clock::new(1_000, 5_000);
        assert_eq!(clock.stamp(0), Time::default());
        let far = Clock::new(u128::from(u64::MAX) * 4, 0);
        assert_eq!(far.stamp(0).sec, i32::MAX);
        let clock = Clock::new(1_700_000_000_000_000_000, 5_000);
        assert_eq!(clock.monotonic(clock.stamp(123_456_789)), 123_456_789);
        assert_eq!(clock.monotonic(Time::default()), 0);
    }

    #[test]
    fn a_command_names_a_class_and_is_stamped_near_the_bridges_clock() {
        let classes = reachcast_datasets::class_names(4);
        let now = Time {
            sec: 1_700_000_000,
            nanosec: 500_000_000,
        };
        let asked = |kind: &str, target: &str, sec: i32, nanosec: u32| Command {
            header: Header {
                stamp: Time { sec, nanosec },
                frame_id: String::new(),
            },
            kind: kind.into(),
            target: target.into(),
        };
        assert_eq!(
            command(&asked("GO_TO", "S", 1_700_000_000, 0), &classes, now),
            Ok(Action::GoTo { target: 2 })
        );
        assert_eq!(
            command(
                &asked("GO_HOME", "", 1_700_000_001, 400_000_000),
                &classes,
                now
            ),
            Ok(Action::GoHome)
        );
        assert_eq!(
            command(&asked("GO_TO", "X", 1_700_000_000, 0), &classes, now),
            Err(CommandError::Target {
                target: "X".into(),
                classes: classes.clone()
            })
        );
        assert_eq!(
            command(&asked("STOP", "", 1_700_000_000, 0), &classes, now),
            Err(CommandError::Kind("STOP".into()))
        );
        assert_eq!(
            command(&asked("GO_HOME", "", 0, 0), &classes, now),
            Err(CommandError::Unstamped)
        );
        assert_eq!(
            command(
                &asked("GO_HOME", "", 1_699_999_999, 400_000_000),
                &classes,
                now
            ),
            Err(CommandError::Skewed { skew_ms: -1_100 })
        );
    }
}
