//! The rosbag2 reader (`datasets::rosbag::read_streams`, which every `.mcap` file is read
//! through): no input panics it or makes it allocate what the input claims, and streams it
//! accepts hold what the CSV loader's do: stamps that never go back nor jump more than
//! `MAX_GAP_S`, finite values, EMG values that are int8 samples.
#![no_main]

use libfuzzer_sys::fuzz_target;
use reachcast_datasets::myo::{MAX_GAP_S, Stream};
use reachcast_datasets::rosbag::{BagTopics, read_streams};

fn holds<const N: usize>(stream: &Stream<N>, value_is_valid: impl Fn(f64) -> bool) {
    assert_eq!(stream.t.len(), stream.values.len());
    assert!(!stream.t.is_empty());
    assert!(
        stream
            .t
            .windows(2)
            .all(|w| (0.0..=MAX_GAP_S).contains(&(w[1] - w[0])))
    );
    assert!(stream.values.iter().flatten().all(|&v| value_is_valid(v)));
}

fuzz_target!(|data: &[u8]| {
    if let Ok(streams) = read_streams(data, "fuzz.mcap", &BagTopics::default()) {
        for imu in &streams.imu {
            holds(imu, f64::is_finite);
        }
        for emg in &streams.emg {
            holds(emg, |v| v.fract() == 0.0 && (-128.0..=127.0).contains(&v));
        }
    }
});
