//! The rosbag2 readers (`datasets::rosbag::read_streams`, which every recorded `.mcap` file is
//! read through, and `rosbag::export::read_export`, which reads the files `reachcast export`
//! writes): no input panics them or makes them allocate what the input claims; streams accepted
//! hold what the CSV loader's do: stamps that never go back nor jump more than `MAX_GAP_S`,
//! finite values, EMG values that are int8 samples; a session accepted is a valid one.
#![no_main]

use libfuzzer_sys::fuzz_target;
use reachcast_datasets::rosbag::export::read_export;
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
    if let Ok(Some((session, _))) = read_export(data, "fuzz.mcap") {
        assert_eq!(session.validate(), Ok(()));
        assert!(session.frames.iter().flatten().all(|x| x.is_finite()));
    }
});
