//! The fixed order of the 28 channels of one sensor frame.

use core::ops::Range;

/// Standard gravity, m/s² per g: frames carry acceleration in g, ROS 2's `sensor_msgs/Imu` and
/// other SI sources in m/s².
pub const STANDARD_GRAVITY: f64 = 9.806_65;

/// Channels of one armband: 3 gyro + 3 accelerometer + 8 sEMG.
pub const CHANNELS_PER_ARMBAND: usize = 14;

/// Channels of one frame: two armbands.
pub const CHANNELS: usize = 2 * CHANNELS_PER_ARMBAND;

/// One sample of every channel, in the order this module defines.
pub type Frame = [f64; CHANNELS];

/// The two armbands, in frame order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Armband {
    /// Worn on the upper arm; channels 0..14.
    UpperArm,
    /// Worn on the forearm; channels 14..28.
    Forearm,
}

impl Armband {
    /// Both armbands in frame order.
    pub const ALL: [Armband; 2] = [Armband::UpperArm, Armband::Forearm];

    /// Its place in [`Self::ALL`], for per-armband arrays.
    pub const fn index(self) -> usize {
        match self {
            Armband::UpperArm => 0,
            Armband::Forearm => 1,
        }
    }

    const fn offset(self) -> usize {
        match self {
            Armband::UpperArm => 0,
            Armband::Forearm => CHANNELS_PER_ARMBAND,
        }
    }

    /// Angular velocity x, y, z in rad/s (body frame of the armband).
    pub const fn gyro(self) -> Range<usize> {
        self.offset()..self.offset() + 3
    }

    /// Specific force x, y, z in g (gravity included: |a| ≈ 1 at rest).
    pub const fn accel(self) -> Range<usize> {
        self.offset() + 3..self.offset() + 6
    }

    /// The 8 sEMG envelopes, non-negative, in the armband's electrode order.
    pub const fn emg(self) -> Range<usize> {
        self.offset() + 6..self.offset() + CHANNELS_PER_ARMBAND
    }
}

#[rustfmt::skip]
/// Column names of the channels, in frame order: `upper.gyro.x` … `forearm.emg.8`.
pub const CHANNEL_NAMES: [&str; CHANNELS] = [
    "upper.gyro.x", "upper.gyro.y", "upper.gyro.z",
    "upper.acc.x", "upper.acc.y", "upper.acc.z",
    "upper.emg.1", "upper.emg.2", "upper.emg.3", "upper.emg.4",
    "upper.emg.5", "upper.emg.6", "upper.emg.7", "upper.emg.8",
    "forearm.gyro.x", "forearm.gyro.y", "forearm.gyro.z",
    "forearm.acc.x", "forearm.acc.y", "forearm.acc.z",
    "forearm.emg.1", "forearm.emg.2", "forearm.emg.3", "forearm.emg.4",
    "forearm.emg.5", "forearm.emg.6", "forearm.emg.7", "forearm.emg.8",
];

/// The 12 inertial channels (gyro and accelerometer of both armbands), ascending.
pub const IMU_CHANNELS: [usize; 12] = [0, 1, 2, 3, 4, 5, 14, 15, 16, 17, 18, 19];

/// The 16 sEMG envelope channels of both armbands, ascending.
pub const EMG_CHANNELS: [usize; 16] = [6, 7, 8, 9, 10, 11, 12, 13, 20, 21, 22, 23, 24, 25, 26, 27];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_groups_partition_the_frame() {
        let mut seen = [0u8; CHANNELS];
        for band in Armband::ALL {
            for c in band.gyro().chain(band.accel()).chain(band.emg()) {
                seen[c] += 1;
            }
        }
        assert!(seen.iter().all(|&n| n == 1));

        let mut grouped: Vec<usize> = IMU_CHANNELS.iter().chain(&EMG_CHANNELS).copied().collect();
        grouped.sort_unstable();
        assert_eq!(grouped, (0..CHANNELS).collect::<Vec<_>>());
        assert_eq!(Armband::Forearm.gyro(), 14..17);
        assert_eq!(Armband::UpperArm.emg(), 6..14);
        for band in Armband::ALL {
            assert!(band.gyro().all(|c| CHANNEL_NAMES[c].contains("gyro")));
            assert!(band.accel().all(|c| CHANNEL_NAMES[c].contains("acc")));
            assert!(band.emg().all(|c| CHANNEL_NAMES[c].contains("emg")));
        }
        assert!(CHANNEL_NAMES[14].starts_with("forearm"));
    }
}
