//! The Myo armband's Bluetooth protocol as a codec, no radio: the GATT characteristics a live
//! source reads and writes, the commands it sends (raw EMG and IMU data, never sleep), and the
//! notifications it decodes — EMG as two 8-channel int8 samples, IMU as little-endian int16
//! orientation, acceleration and angular velocity in the armband's fixed scales. The units are the
//! recorded files' (acceleration in g, angular velocity in rad/s after [`Imu::gyro_rad_s`]), so a
//! live stream and a recording meet the same resampling and envelopes.

use core::fmt;

/// The armband's 128-bit UUIDs: `d506XXXX-a904-deb9-4748-2c7f4a124842`, with `XXXX` the
/// characteristic's short id.
pub fn uuid(short: u16) -> String {
    format!("d506{short:04x}-a904-deb9-4748-2c7f4a124842")
}

/// Characteristic short ids.
pub mod characteristic {
    /// Firmware version (read).
    pub const FIRMWARE_VERSION: u16 = 0x0201;
    /// Commands (write).
    pub const COMMAND: u16 = 0x0401;
    /// IMU data (notify, 50 Hz).
    pub const IMU: u16 = 0x0402;
    /// The four EMG characteristics (notify, each two samples per notification: 200 Hz in all).
    pub const EMG: [u16; 4] = [0x0105, 0x0205, 0x0305, 0x0405];
    /// The standard battery level characteristic (percent), of the standard battery service.
    pub const BATTERY_LEVEL: &str = "00002a19-0000-1000-8000-00805f9b34fb";
}

/// What a client writes to a characteristic's configuration descriptor to get its notifications.
pub const ENABLE_NOTIFICATIONS: [u8; 2] = [0x01, 0x00];

/// IMU scales: orientation quaternion, acceleration (per g), angular velocity (per deg/s).
pub const ORIENTATION_SCALE: f64 = 16384.0;
/// Counts per g.
pub const ACCELEROMETER_SCALE: f64 = 2048.0;
/// Counts per deg/s.
pub const GYROSCOPE_SCALE: f64 = 16.0;

/// A command the live source sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// Raw (unfiltered, unrectified) EMG, IMU data streams, no on-board classifier.
    RawStreams,
    /// No EMG, no IMU: what the source leaves the armband in.
    NoStreams,
    /// Never sleep while connected (the armband otherwise sleeps when it thinks it is not worn).
    NeverSleep,
    /// Sleep as usual.
    NormalSleep,
    /// A short vibration: the guided check's "this one".
    VibrateShort,
}

impl Command {
    /// The bytes to write to [`characteristic::COMMAND`]: the command's id, its payload's length,
    /// its payload.
    pub fn bytes(self) -> Vec<u8> {
        let (id, payload): (u8, &[u8]) = match self {
            // Set mode: EMG mode 3 (raw), IMU mode 1 (data), classifier 0 (off).
            Self::RawStreams => (0x01, &[3, 1, 0]),
            Self::NoStreams => (0x01, &[0, 0, 0]),
            Self::NeverSleep => (0x09, &[1]),
            Self::NormalSleep => (0x09, &[0]),
            Self::VibrateShort => (0x03, &[1]),
        };
        [id, payload.len() as u8]
            .into_iter()
            .chain(payload.iter().copied())
            .collect()
    }
}

/// Why a notification or a read cannot be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LengthError {
    /// What it should have been.
    pub what: &'static str,
    /// Its length.
    pub got: usize,
    /// The length it has.
    pub expected: usize,
}

impl fmt::Display for LengthError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "a Myo {} of {} bytes, where the protocol has {}",
            self.what, self.got, self.expected
        )
    }
}

impl core::error::Error for LengthError {}

fn exactly<const N: usize>(what: &'static str, bytes: &[u8]) -> Result<[u8; N], LengthError> {
    <[u8; N]>::try_from(bytes).map_err(|_| LengthError {
        what,
        got: bytes.len(),
        expected: N,
    })
}

/// One EMG notification: two consecutive samples of the eight electrodes, raw int8.
pub fn emg(bytes: &[u8]) -> Result<[[i8; 8]; 2], LengthError> {
    let packet: [u8; 16] = exactly("EMG notification", bytes)?;
    Ok(core::array::from_fn(|s| {
        core::array::from_fn(|c| packet[8 * s + c] as i8)
    }))
}

/// One IMU notification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imu {
    /// Orientation quaternion, w x y z.
    pub orientation: [f64; 4],
    /// Acceleration, g.
    pub accel_g: [f64; 3],
    /// Angular velocity, deg/s (the armband's unit).
    pub gyro_deg_s: [f64; 3],
}

impl Imu {
    /// Decodes a notification: ten little-endian int16 — quaternion, accelerometer, gyroscope.
    pub fn decode(bytes: &[u8]) -> Result<Self, LengthError> {
        let packet: [u8; 20] = exactly("IMU notification", bytes)?;
        let word = |i: usize| f64::from(i16::from_le_bytes([packet[2 * i], packet[2 * i + 1]]));
        Ok(Self {
            orientation: core::array::from_fn(|i| word(i) / ORIENTATION_SCALE),
            accel_g: core::array::from_fn(|i| word(4 + i) / ACCELEROMETER_SCALE),
            gyro_deg_s: core::array::from_fn(|i| word(7 + i) / GYROSCOPE_SCALE),
        })
    }

    /// Angular velocity, rad/s: the unit of the frames.
    pub fn gyro_rad_s(&self) -> [f64; 3] {
        self.gyro_deg_s.map(f64::to_radians)
    }
}

/// The firmware version the armband reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FirmwareVersion {
    /// Major.
    pub major: u16,
    /// Minor.
    pub minor: u16,
    /// Patch.
    pub patch: u16,
    /// Hardware revision: 1 rev C, 2 rev D.
    pub hardware_rev: u16,
}

impl FirmwareVersion {
    /// Decodes a read of [`characteristic::FIRMWARE_VERSION`]: four little-endian u16.
    pub fn decode(bytes: &[u8]) -> Result<Self, LengthError> {
        let packet: [u8; 8] = exactly("firmware version", bytes)?;
        let word = |i: usize| u16::from_le_bytes([packet[2 * i], packet[2 * i + 1]]);
        Ok(Self {
            major: word(0),
            minor: word(1),
            patch: word(2),
            hardware_rev: word(3),
        })
    }
}

/// Decodes a read of the battery level: one byte, percent; a value beyond 100 is not a level.
pub fn battery_percent(bytes: &[u8]) -> Result<Option<u8>, LengthError> {
    let [level] = exactly::<1>("battery level", bytes)?;
    Ok((level <= 100).then_some(level))
}
