//! The two-Myo CSV parsers (`datasets::myo::parse_imu` and `parse_emg`, which the task loader
//! reads every file through): no input panics them, and a stream they accept has one row of
//! finite values per stamp, stamps that never go back nor jump more than `MAX_GAP_S`, and EMG
//! values that are int8 samples.
#![no_main]

use libfuzzer_sys::fuzz_target;
use reachcast_datasets::myo::{parse_emg, parse_imu};
use streams::{holds, is_int8};

mod streams;

fuzz_target!(|data: &[u8]| {
    if let Ok(imu) = parse_imu(data, "fuzz_myo-imu.csv") {
        holds(&imu, f64::is_finite);
    }
    if let Ok(emg) = parse_emg(data, "fuzz_myo-emg.csv") {
        holds(&emg, is_int8);
    }
});
