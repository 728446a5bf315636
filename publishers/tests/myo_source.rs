//! `sensor --source myo` where no armband can be reached: a clear error and exit 1, never a
//! panic. On this kind of machine there is no Bluetooth at all; on one with an adapter and no
//! armband in range, the scan's error says so instead.

use std::process::Command;

fn sensor_myo() -> (Option<i32>, String) {
    let run = Command::new(env!("CARGO_BIN_EXE_sensor"))
        .args([
            "--source",
            "myo",
            "--upper",
            "Myo U",
            "--forearm",
            "aa:bb:cc:dd:ee:ff",
        ])
        .args(["--scan-s", "1"])
        .output()
        .expect("the sensor runs");
    (
        run.status.code(),
        String::from_utf8_lossy(&run.stderr).into_owned(),
    )
}

#[cfg(feature = "myo-ble")]
#[test]
fn without_bluetooth_or_armbands_the_live_source_says_what_is_missing() {
    let (code, said) = sensor_myo();
    assert_eq!(code, Some(1), "{said}");
    assert!(!said.contains("panicked"), "{said}");
    // "no Bluetooth: …" or "no Bluetooth adapter …" here; "no armband …" on a machine with one.
    assert!(
        said.contains("no Bluetooth") || said.contains("no armband"),
        "{said}"
    );
}

#[cfg(not(feature = "myo-ble"))]
#[test]
fn a_sensor_built_without_bluetooth_says_how_to_build_one_with_it() {
    let (code, said) = sensor_myo();
    assert_eq!(code, Some(1), "{said}");
    assert!(said.contains("--features myo-ble"), "{said}");
}
