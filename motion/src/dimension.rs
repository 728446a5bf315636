//! Loops over a feature dimension known only from the model, compiled for fixed dimensions.
//!
//! The per-frame maps (the reducer's projection, the scoring of a Gaussian) cost a few dozen
//! multiply-adds each, so with the dimension a run-time variable their loop control and the
//! round trips of partial sums through memory cost more than the arithmetic. [`with_dimension!`]
//! gives the common dimensions their own copy of the code, where the compiler unrolls the loops
//! and keeps the sums in registers; the arithmetic and its order are the same in every copy.

/// Evaluates `$body` with `$d` bound to the value of `$dimension`: a constant in one copy of
/// `$body` for each dimension a Fisher projection gives (L − 1 for 2 ≤ L ≤
/// [`MAX_CLASSES`](crate::MAX_CLASSES)), a variable in one more copy for every other dimension.
/// Functions that `$body` calls must be `#[inline(always)]` for the constant to reach their loops.
macro_rules! with_dimension {
    ($dimension:expr, |$d:ident| $body:expr) => {
        with_dimension!(@arms $dimension, $d, $body, 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15)
    };
    (@arms $dimension:expr, $d:ident, $body:expr, $($fixed:literal)*) => {
        match $dimension {
            $($fixed => {
                let $d: usize = $fixed;
                $body
            })*
            $d => $body,
        }
    };
}

pub(crate) use with_dimension;

#[cfg(test)]
mod tests {
    #[test]
    fn every_dimension_reaches_the_body_with_its_value() {
        for dimension in 0..40 {
            assert_eq!(with_dimension!(dimension, |d| d * 2), dimension * 2);
        }
    }
}
