//! Butterworth design: analog prototype → frequency transform → bilinear transform → sections.
//!
//! Each step follows scipy.signal (`buttap`, `lp2lp_zpk`/`lp2hp_zpk`/`lp2bp_zpk`, `bilinear_zpk`,
//! `zpk2sos` with `pairing='nearest'`), so the sections agree with scipy's to rounding, not only the
//! overall response: a test holds them to scipy's coefficients.

use num_complex::Complex64;
use std::f64::consts::PI;

use super::sos::Section;

/// Which band a Butterworth filter passes. Frequencies are in Hz.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FilterBand {
    /// Passes below `cutoff`.
    LowPass {
        /// −3 dB frequency in Hz.
        cutoff: f64,
    },
    /// Passes above `cutoff`.
    HighPass {
        /// −3 dB frequency in Hz.
        cutoff: f64,
    },
    /// Passes between `low` and `high`; the filter has twice the prototype's order.
    BandPass {
        /// Lower −3 dB frequency in Hz.
        low: f64,
        /// Upper −3 dB frequency in Hz.
        high: f64,
    },
}

/// Why a Butterworth filter could not be designed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ButterworthError {
    /// The order was zero.
    #[error("Butterworth order must be at least 1")]
    ZeroOrder,
    /// The sample rate was not a positive finite number.
    #[error("sample rate {0} Hz is not positive and finite")]
    BadSampleRate(f64),
    /// A band edge was not strictly between 0 and the Nyquist frequency, or the band was empty.
    #[error(
        "band edge {edge} Hz must lie strictly between 0 and Nyquist ({nyquist} Hz), low below high"
    )]
    BadEdge {
        /// The offending edge, Hz.
        edge: f64,
        /// Half the sample rate, Hz.
        nyquist: f64,
    },
}

/// Designs a digital Butterworth filter of prototype order `order` as second-order sections.
///
/// `order` is the order of the analog low-pass prototype; a band-pass has `2·order` poles (scipy's
/// convention: `butter(4, [0.01, 3], 'bandpass', fs=100)` has 8 poles in 4 sections). The overall gain
/// sits in the first section. Band edges are pre-warped, so the −3 dB points fall exactly on them.
pub fn butterworth(
    order: usize,
    band: FilterBand,
    sample_rate_hz: f64,
) -> Result<Vec<Section>, ButterworthError> {
    if order == 0 {
        return Err(ButterworthError::ZeroOrder);
    }
    if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
        return Err(ButterworthError::BadSampleRate(sample_rate_hz));
    }
    let nyquist = sample_rate_hz / 2.0;
    let check = |edge: f64| {
        if edge.is_finite() && edge > 0.0 && edge < nyquist {
            Ok(edge / nyquist)
        } else {
            Err(ButterworthError::BadEdge { edge, nyquist })
        }
    };
    // scipy designs at fs = 2 (frequencies relative to Nyquist); the pre-warped analog edge is
    // 2·fs·tan(π·Wn/fs) = 4·tan(π·Wn/2).
    let warp = |wn: f64| 4.0 * (PI * wn / 2.0).tan();

    let (poles, k) = prototype(order);
    let zpk = match band {
        FilterBand::LowPass { cutoff } => lowpass(poles, k, warp(check(cutoff)?)),
        FilterBand::HighPass { cutoff } => highpass(poles, k, warp(check(cutoff)?)),
        FilterBand::BandPass { low, high } => {
            let (lo, hi) = (check(low)?, check(high)?);
            if lo >= hi {
                return Err(ButterworthError::BadEdge { edge: low, nyquist });
            }
            let (wl, wh) = (warp(lo), warp(hi));
            bandpass(poles, k, (wl * wh).sqrt(), wh - wl)
        }
    };
    Ok(zpk_to_sos(bilinear(zpk, 2.0)))
}

/// Zeros, poles and gain of a transfer function.
struct Zpk {
    zeros: Vec<Complex64>,
    poles: Vec<Complex64>,
    gain: f64,
}

/// Analog Butterworth prototype: no zeros, poles `−exp(iπm/2N)` for m = −N+1, −N+3, …, N−1.
fn prototype(order: usize) -> (Vec<Complex64>, f64) {
    let n = order as f64;
    let poles = (0..order)
        .map(|i| {
            let m = -(n - 1.0) + 2.0 * i as f64;
            -Complex64::from_polar(1.0, PI * m / (2.0 * n))
        })
        .collect();
    (poles, 1.0)
}

fn lowpass(poles: Vec<Complex64>, k: f64, wo: f64) -> Zpk {
    let degree = poles.len() as i32;
    Zpk {
        zeros: Vec::new(),
        poles: poles.into_iter().map(|p| p * wo).collect(),
        gain: k * wo.powi(degree),
    }
}

fn highpass(poles: Vec<Complex64>, k: f64, wo: f64) -> Zpk {
    let prod: Complex64 = poles.iter().map(|p| -p).product();
    Zpk {
        zeros: vec![Complex64::new(0.0, 0.0); poles.len()],
        gain: k * (Complex64::new(1.0, 0.0) / prod).re,
        poles: poles.into_iter().map(|p| wo / p).collect(),
    }
}

fn bandpass(poles: Vec<Complex64>, k: f64, wo: f64, bw: f64) -> Zpk {
    let degree = poles.len();
    let scaled: Vec<Complex64> = poles.iter().map(|p| p * (bw / 2.0)).collect();
    let root = |p: &Complex64| (p * p - wo * wo).sqrt();
    let mut bp: Vec<Complex64> = scaled.iter().map(|p| p + root(p)).collect();
    bp.extend(scaled.iter().map(|p| p - root(p)));
    Zpk {
        zeros: vec![Complex64::new(0.0, 0.0); degree],
        poles: bp,
        gain: k * bw.powi(degree as i32),
    }
}

/// Bilinear transform `z = (2fs + s)/(2fs − s)`; zeros at infinity map to z = −1.
fn bilinear(zpk: Zpk, fs: f64) -> Zpk {
    let fs2 = Complex64::new(2.0 * fs, 0.0);
    let degree = zpk.poles.len() - zpk.zeros.len();
    let num: Complex64 = zpk.zeros.iter().map(|z| fs2 - z).product();
    let den: Complex64 = zpk.poles.iter().map(|p| fs2 - p).product();
    let mut zeros: Vec<Complex64> = zpk.zeros.iter().map(|z| (fs2 + z) / (fs2 - z)).collect();
    zeros.extend(std::iter::repeat_n(Complex64::new(-1.0, 0.0), degree));
    Zpk {
        zeros,
        poles: zpk.poles.iter().map(|p| (fs2 + p) / (fs2 - p)).collect(),
        gain: zpk.gain * (num / den).re,
    }
}

/// scipy's relative tolerance for calling a root real (`_cplxreal`: 100·eps).
fn is_real(z: Complex64) -> bool {
    z.im.abs() <= 100.0 * f64::EPSILON * z.norm()
}

/// Splits roots into one representative of each conjugate pair (positive imaginary part, sorted by
/// real part) followed by the real roots (sorted), as scipy's `_cplxreal` does.
fn conjugate_representatives(roots: &[Complex64]) -> Vec<Complex64> {
    let mut real: Vec<Complex64> = roots
        .iter()
        .filter(|z| is_real(**z))
        .map(|z| Complex64::new(z.re, 0.0))
        .collect();
    let mut upper: Vec<Complex64> = roots
        .iter()
        .filter(|z| !is_real(**z) && z.im > 0.0)
        .copied()
        .collect();
    real.sort_by(|a, b| a.re.total_cmp(&b.re));
    upper.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    upper.extend(real);
    upper
}

/// Index of the root closest to the unit circle: the "worst" one, placed in the last section.
fn worst(roots: &[Complex64], among: impl Fn(&Complex64) -> bool) -> Option<usize> {
    roots
        .iter()
        .enumerate()
        .filter(|(_, z)| among(z))
        .min_by(|(_, a), (_, b)| (1.0 - a.norm()).abs().total_cmp(&(1.0 - b.norm()).abs()))
        .map(|(i, _)| i)
}

/// Index of the zero nearest to `to`, optionally only among real or only among complex zeros.
fn nearest(
    zeros: &[Complex64],
    to: Complex64,
    among: impl Fn(&Complex64) -> bool,
) -> Option<usize> {
    zeros
        .iter()
        .enumerate()
        .filter(|(_, z)| among(z))
        .min_by(|(_, a), (_, b)| (**a - to).norm().total_cmp(&(**b - to).norm()))
        .map(|(i, _)| i)
}

/// Second-order section from up to two zeros and two poles (`[z, conj z]` pairs give real
/// coefficients), padded at the front as scipy's `_single_zpksos` does.
fn section(zeros: &[Complex64], poles: &[Complex64]) -> Section {
    let poly = |roots: &[Complex64]| -> [f64; 3] {
        match roots {
            [] => [0.0, 0.0, 1.0],
            [r] => [0.0, 1.0, -r.re],
            [r1, r2] => [1.0, -(r1 + r2).re, (r1 * r2).re],
            _ => unreachable!("a section holds at most two roots"),
        }
    };
    Section::new(poly(zeros), poly(poles))
}

/// scipy's `zpk2sos(..., pairing='nearest')` for digital filters.
fn zpk_to_sos(zpk: Zpk) -> Vec<Section> {
    let Zpk {
        mut zeros,
        mut poles,
        gain,
    } = zpk;
    let origin = Complex64::new(0.0, 0.0);
    let n = poles.len().max(zeros.len());
    zeros.resize(n, origin);
    poles.resize(n, origin);
    let sections = n.div_ceil(2);
    if n % 2 == 1 {
        zeros.push(origin);
        poles.push(origin);
    }
    let mut z = conjugate_representatives(&zeros);
    let mut p = conjugate_representatives(&poles);
    let real = |r: &Complex64| is_real(*r);
    let complex = |r: &Complex64| !is_real(*r);
    let mut sos = vec![section(&[], &[]); sections];

    for si in (0..sections).rev() {
        let p1 = p.remove(worst(&p, |_| true).expect("poles remain for every section"));
        let real_poles_left = p.iter().filter(|r| is_real(**r)).count();
        let real_zeros_left = z.iter().filter(|r| is_real(**r)).count();
        sos[si] = if is_real(p1) && real_poles_left == 0 {
            // The last real pole pairs with the nearest real zero in a first-order section.
            let z1 = z.remove(nearest(&z, p1, real).expect("a real zero for the real pole"));
            section(&[z1, origin], &[p1, origin])
        } else if p.len() + 1 == z.len()
            && !is_real(p1)
            && real_poles_left == 1
            && real_zeros_left == 1
        {
            // One real pole and one real zero remain besides: the complex pole takes a complex zero.
            let z1 = z.remove(nearest(&z, p1, complex).expect("a complex zero remains"));
            section(&[z1, z1.conj()], &[p1, p1.conj()])
        } else {
            let p2 = if is_real(p1) {
                p.remove(worst(&p, real).expect("a second real pole"))
            } else {
                p1.conj()
            };
            match nearest(&z, p1, |_| true) {
                None => section(&[], &[p1, p2]),
                Some(i) => {
                    let z1 = z.remove(i);
                    if !is_real(z1) {
                        section(&[z1, z1.conj()], &[p1, p2])
                    } else if let Some(j) = nearest(&z, p1, real) {
                        let z2 = z.remove(j);
                        section(&[z1, z2], &[p1, p2])
                    } else {
                        section(&[z1], &[p1, p2])
                    }
                }
            }
        };
    }
    sos[0].scale_numerator(gain);
    sos
}

#[cfg(test)]
mod tests {
    use super::*;

    /// |H(e^{iω})| of a cascade at frequency `f` Hz.
    fn magnitude(sos: &[Section], f: f64, fs: f64) -> f64 {
        let w = Complex64::from_polar(1.0, -2.0 * PI * f / fs);
        sos.iter()
            .map(|s| {
                let (b, a) = (s.b(), s.a());
                ((b[0] + b[1] * w + b[2] * w * w) / (a[0] + a[1] * w + a[2] * w * w)).norm()
            })
            .product()
    }

    fn db(x: f64) -> f64 {
        20.0 * x.log10()
    }

    #[test]
    fn bandpass_is_minus_3_db_at_both_edges() {
        let sut = butterworth(
            4,
            FilterBand::BandPass {
                low: 0.01,
                high: 3.0,
            },
            100.0,
        )
        .unwrap();
        assert_eq!(sut.len(), 4);
        for edge in [0.01, 3.0] {
            assert!((db(magnitude(&sut, edge, 100.0)) + 3.0103).abs() < 1e-3);
        }
        assert!((magnitude(&sut, (0.01f64 * 3.0).sqrt(), 100.0) - 1.0).abs() < 1e-6);
        assert!(db(magnitude(&sut, 30.0, 100.0)) < -80.0);
    }

    #[test]
    fn lowpass_and_highpass_of_odd_order_work() {
        let low = butterworth(3, FilterBand::LowPass { cutoff: 10.0 }, 100.0).unwrap();
        let high = butterworth(3, FilterBand::HighPass { cutoff: 10.0 }, 100.0).unwrap();
        assert_eq!(low.len(), 2);
        for sut in [&low, &high] {
            assert!((db(magnitude(sut, 10.0, 100.0)) + 3.0103).abs() < 1e-3);
        }
        assert!((magnitude(&low, 0.0, 100.0) - 1.0).abs() < 1e-12);
        assert!((magnitude(&high, 50.0, 100.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_parameters_fail() {
        let fs = 100.0;
        assert_eq!(
            butterworth(0, FilterBand::LowPass { cutoff: 1.0 }, fs),
            Err(ButterworthError::ZeroOrder)
        );
        assert!(matches!(
            butterworth(2, FilterBand::LowPass { cutoff: 50.0 }, fs),
            Err(ButterworthError::BadEdge { .. })
        ));
        assert!(matches!(
            butterworth(
                2,
                FilterBand::BandPass {
                    low: 3.0,
                    high: 1.0
                },
                fs
            ),
            Err(ButterworthError::BadEdge { .. })
        ));
        assert!(matches!(
            butterworth(2, FilterBand::HighPass { cutoff: f64::NAN }, fs),
            Err(ButterworthError::BadEdge { .. })
        ));
        assert!(matches!(
            butterworth(2, FilterBand::HighPass { cutoff: 1.0 }, 0.0),
            Err(ButterworthError::BadSampleRate(_))
        ));
    }
}
