//! Digital filters for the 100 Hz sensor streams.
//!
//! Filters are designed and run as cascades of second-order sections (SOS). The 0.01-3 Hz band-pass
//! at 100 Hz that motion intention relies on has poles within 2·10⁻³ of the unit circle: in
//! transfer-function `(b, a)` form the rounding of the polynomial coefficients alone moves the
//! response by several percent, in sections it is exact to rounding.
//!
//! - [`butterworth`] designs low-, high- and band-pass filters of any order, as scipy's
//!   `butter(..., output='sos')` does (same pole/zero pairing and section order).
//! - [`check_stable`] holds every pole strictly inside the unit circle.
//! - [`SosFilter`] runs a cascade causally, one sample at a time, without allocating: the online path.
//! - [`sosfiltfilt`] runs it forward and backward with scipy's default odd padding: the offline,
//!   zero-phase path used for ground-truth segmentation.
//! - [`moving_average`] is the centred moving mean of the segmentation.

mod butterworth;
mod moving_average;
mod sos;

pub use butterworth::{ButterworthError, FilterBand, butterworth};
pub use moving_average::moving_average;
pub use sos::{
    Section, SosFilter, SosFilterError, UnstableSection, check_stable, sosfilt, sosfiltfilt,
};
