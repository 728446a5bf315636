//! What every stream a recording's front end accepts holds, for the fuzz targets of the two-Myo
//! CSV files and of rosbags: one row of values per stamp, finite stamps that never go back nor
//! jump more than `MAX_GAP_S`, and values `value_is_valid` accepts.

use reachcast_datasets::myo::{MAX_GAP_S, Stream};

pub fn holds<const N: usize>(stream: &Stream<N>, value_is_valid: impl Fn(f64) -> bool) {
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

/// A raw EMG sample: an int8.
pub fn is_int8(v: f64) -> bool {
    v.fract() == 0.0 && (-128.0..=127.0).contains(&v)
}
