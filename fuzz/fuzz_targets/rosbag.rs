//! The rosbag2 reader (`datasets::rosbag::read_streams`, which every `.mcap` file is read
//! through): no input panics it or makes it allocate what the input claims, and streams it
//! accepts hold what the CSV loader's do: stamps that never go back nor jump more than
//! `MAX_GAP_S`, finite values, EMG values that are int8 samples.
#![no_main]

use libfuzzer_sys::fuzz_target;
use reachcast_datasets::rosbag::{BagTopics, read_streams};
use streams::{holds, is_int8};

mod streams;

fuzz_target!(|data: &[u8]| {
    if let Ok(streams) = read_streams(data, "fuzz.mcap", &BagTopics::default()) {
        for imu in &streams.imu {
            assert!(!imu.t.is_empty());
            holds(imu, f64::is_finite);
        }
        for emg in &streams.emg {
            assert!(!emg.t.is_empty());
            holds(emg, is_int8);
        }
    }
});
