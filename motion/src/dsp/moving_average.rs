//! Centred moving mean.

/// Centred moving mean over `window` samples, shrinking the window at the ends (as MATLAB's
/// `movmean`), so the first and last seconds of a session keep their level instead of being pulled
/// towards zero by padding. Sample `i` averages `x[i − ⌊w/2⌋ ..= i + ⌈w/2⌉ − 1]`, clipped to the signal;
/// for odd `w` that is symmetric, for even `w` it leans one sample into the past (numpy's
/// `convolve(x, ones(w)/w, 'same')` uses the same window but zero-pads).
///
/// A window of 0 or 1 returns the signal unchanged.
pub fn moving_average(x: &[f64], window: usize) -> Vec<f64> {
    if window <= 1 {
        return x.to_vec();
    }
    let mut prefix = Vec::with_capacity(x.len() + 1);
    prefix.push(0.0);
    let mut acc = 0.0;
    for &v in x {
        acc += v;
        prefix.push(acc);
    }
    let (before, after) = (window / 2, window.div_ceil(2) - 1);
    (0..x.len())
        .map(|i| {
            let lo = i.saturating_sub(before);
            let hi = (i + after + 1).min(x.len());
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_shrinks_at_the_ends() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(moving_average(&x, 3), vec![1.5, 2.0, 3.0, 4.0, 4.5]);
        // even window: [i-2, i+1]
        assert_eq!(moving_average(&x, 4), vec![1.5, 2.0, 2.5, 3.5, 4.0]);
        assert_eq!(moving_average(&x, 1), x.to_vec());
        assert!(moving_average(&[], 10).is_empty());
    }
}
