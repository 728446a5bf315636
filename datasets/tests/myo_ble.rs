//! The Myo's Bluetooth protocol held to the decoders and commands of dl-myo 1.1.8
//! (`tools/reference/generate_myo.py`, fixture `myo_ble.json`), and never a panic on bytes of the
//! wrong length.

use proptest::prelude::*;
use reachcast_datasets::myo::ble::{
    Command, FirmwareVersion, Imu, battery_percent, characteristic, emg, uuid,
};
use serde_json::Value;

fn fixture() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tools/reference/fixtures/myo_ble.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn bytes(hex: &Value) -> Vec<u8> {
    let hex = hex.as_str().unwrap();
    (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
        .collect()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn imu_and_emg_notifications_decode_as_dl_myo_decodes_them() {
    let fixture = fixture();
    let imu = fixture["imu"].as_array().unwrap();
    assert_eq!(imu.len(), 100);
    for case in imu {
        let got = Imu::decode(&bytes(&case["bytes"])).unwrap();
        // Both divide the same integers by the same powers of two: exact.
        assert_eq!(got.orientation.to_vec(), floats(&case["orientation_wxyz"]));
        assert_eq!(got.accel_g.to_vec(), floats(&case["accelerometer_g"]));
        assert_eq!(got.gyro_deg_s.to_vec(), floats(&case["gyroscope_deg_s"]));
        let rad = got.gyro_rad_s();
        for (r, d) in rad.iter().zip(got.gyro_deg_s) {
            assert!((r - d * core::f64::consts::PI / 180.0).abs() < 1e-12);
        }
    }
    let emg_cases = fixture["emg"].as_array().unwrap();
    assert_eq!(emg_cases.len(), 100);
    for case in emg_cases {
        let got = emg(&bytes(&case["bytes"])).unwrap();
        let want: Vec<Vec<i64>> = case["samples"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| {
                s.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_i64().unwrap())
                    .collect()
            })
            .collect();
        let got: Vec<Vec<i64>> = got
            .iter()
            .map(|s| s.iter().map(|&x| i64::from(x)).collect())
            .collect();
        assert_eq!(got, want);
    }
    for case in fixture["firmware_versions"].as_array().unwrap() {
        let got = FirmwareVersion::decode(&bytes(&case["bytes"])).unwrap();
        let field = |k: &str| case[k].as_u64().unwrap() as u16;
        assert_eq!(
            got,
            FirmwareVersion {
                major: field("major"),
                minor: field("minor"),
                patch: field("patch"),
                hardware_rev: field("hardware_rev"),
            }
        );
    }
}

#[test]
fn commands_are_the_bytes_dl_myo_writes() {
    let fixture = fixture();
    let commands = &fixture["commands"];
    for (command, name) in [
        (Command::RawStreams, "raw_emg_imu_data_no_classifier"),
        (Command::NoStreams, "nothing"),
        (Command::NeverSleep, "never_sleep"),
        (Command::NormalSleep, "normal_sleep"),
        (Command::VibrateShort, "vibrate_short"),
    ] {
        assert_eq!(command.bytes(), bytes(&commands[name]), "{name}");
    }
    assert_eq!(
        uuid(characteristic::IMU),
        "d5060402-a904-deb9-4748-2c7f4a124842"
    );
    assert_eq!(
        characteristic::EMG.map(uuid)[3],
        "d5060405-a904-deb9-4748-2c7f4a124842"
    );
    assert_eq!(battery_percent(&[87]), Ok(Some(87)));
    assert_eq!(battery_percent(&[101]), Ok(None));
}

proptest! {
    /// A notification of any other length is an error naming what it should have been.
    #[test]
    fn wrong_lengths_are_errors_never_panics(data in proptest::collection::vec(any::<u8>(), 0..64)) {
        let n = data.len();
        prop_assert_eq!(Imu::decode(&data).is_ok(), n == 20);
        prop_assert_eq!(emg(&data).is_ok(), n == 16);
        prop_assert_eq!(FirmwareVersion::decode(&data).is_ok(), n == 8);
        prop_assert_eq!(battery_percent(&data).is_ok(), n == 1);
        if let Err(e) = Imu::decode(&data) {
            prop_assert!(e.to_string().contains("IMU notification"));
            prop_assert_eq!((e.got, e.expected), (n, 20));
        }
    }

    /// Every IMU packet decodes within the int16 range over its scale.
    #[test]
    fn every_imu_packet_is_within_its_scales(data in proptest::array::uniform20(any::<u8>())) {
        let imu = Imu::decode(&data).unwrap();
        prop_assert!(imu.orientation.iter().all(|q| q.abs() <= 2.0));
        prop_assert!(imu.accel_g.iter().all(|a| a.abs() <= 16.0));
        prop_assert!(imu.gyro_deg_s.iter().all(|g| g.abs() <= 2048.0));
    }
}
