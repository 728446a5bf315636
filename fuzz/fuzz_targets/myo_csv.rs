//! The two-Myo CSV parsers (`datasets::myo::parse_imu` and `parse_emg`, which the task loader
//! reads every file through): no input panics them, and a stream they accept has one row of
//! finite values per stamp, stamps that never go back nor jump more than `MAX_GAP_S`, and EMG
//! values that are int8 samples.
#![no_main]

use libfuzzer_sys::fuzz_target;
use reachcast_datasets::myo::{MAX_GAP_S, Stream, parse_emg, parse_imu};

fn holds<const N: usize>(stream: &Stream<N>, value_is_valid: impl Fn(f64) -> bool) {
    assert_eq!(stream.t.len(), stream.values.len());
    assert!(stream.t.iter().all(|t| t.is_finite()));
    assert!(
        stream
            .t
            .windows(2)
            .all(|w| (0.0..=MAX_GAP_S).contains(&(w[1] - w[0])))
    );
    assert!(stream.values.iter().flatten().all(|&v| value_is_valid(v)));
}

fuzz_target!(|data: &[u8]| {
    if let Ok(imu) = parse_imu(data, "fuzz_myo-imu.csv") {
        holds(&imu, f64::is_finite);
    }
    if let Ok(emg) = parse_emg(data, "fuzz_myo-emg.csv") {
        holds(&emg, |v| v.fract() == 0.0 && (-128.0..=127.0).contains(&v));
    }
});
