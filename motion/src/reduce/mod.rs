//! Feature reduction: from a frame's inputs (its 28 channels, and the derived features of a
//! [`FeatureSet`](crate::inputs::FeatureSet)) to the few features the direction GMMs model.
//!
//! Six reducers, the five the paper compares and the IMU channels alone, all fitted on training
//! folds only and applied per sample without allocating:
//!
//! | kind | inputs | map |
//! |---|---|---|
//! | `none` | all | standardised (zero mean, unit variance) |
//! | `pca` | all | [`Pca`] keeping the components that explain 90 % of the variance |
//! | `pca-nmf` | 16 sEMG + 12 IMU and derived | [`Nmf`] synergies of the sEMG envelopes (rank by VAF), then [`Pca`] of the rest |
//! | `fda` | all | [`FisherProjection`] to `C = L − 1` dimensions |
//! | `fda-imu` | 12 IMU and derived | [`FisherProjection`] to `C = L − 1` dimensions |
//! | `imu` | 12 IMU and derived | standardised |
//!
//! The derived features are inertial (rotations integrated from the gyro, the time since the
//! onset the gyro gave), so they join the IMU.

mod fisher;
mod nmf;
mod pca;

pub use fisher::FisherProjection;
pub use nmf::{Nmf, NmfParams, NmfRank, NmfValidParams, multiplicative_updates};
pub use pca::{Pca, PcaComponents};

use crate::inputs::MAX_INPUTS;
use crate::{CHANNELS, EMG_CHANNELS, IMU_CHANNELS};
use nalgebra::{DMatrix, DVector};

use crate::dimension::with_dimension;
use crate::limits::{MAX_LEVEL, MAX_WEIGHT, within};
use crate::linalg::{LinalgError, mean_and_covariance};

/// The most output features a reducer produces (all inputs, unreduced).
pub const MAX_DIM: usize = MAX_INPUTS;

/// Which reducer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReducerKind {
    /// Standardised channels.
    None,
    /// PCA of all channels.
    Pca,
    /// NMF of the sEMG envelopes next to PCA of the IMU.
    PcaNmf,
    /// Fisher projection of all channels.
    Fda,
    /// Fisher projection of the IMU channels.
    FdaImu,
    /// Standardised IMU channels: on recordings whose sEMG envelopes name the target less than
    /// the arm's motion does, the envelopes' 16 dimensions only dilute the mixtures.
    Imu,
}

impl ReducerKind {
    /// All six.
    pub const ALL: [ReducerKind; 6] = [
        ReducerKind::None,
        ReducerKind::Pca,
        ReducerKind::PcaNmf,
        ReducerKind::Fda,
        ReducerKind::FdaImu,
        ReducerKind::Imu,
    ];

    /// The five the paper compares, in its order of presentation: what `evaluate` reports and
    /// `train --reducer auto` chooses among. `imu` is taken by name.
    pub const COMPARED: [ReducerKind; 5] = [
        ReducerKind::None,
        ReducerKind::Pca,
        ReducerKind::PcaNmf,
        ReducerKind::Fda,
        ReducerKind::FdaImu,
    ];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            ReducerKind::None => "none",
            ReducerKind::Pca => "pca",
            ReducerKind::PcaNmf => "pca-nmf",
            ReducerKind::Fda => "fda",
            ReducerKind::FdaImu => "fda-imu",
            ReducerKind::Imu => "imu",
        }
    }
}

/// A reducer name that is none of [`ReducerKind::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown reducer '{0}'; expected one of {known}",
    known = ReducerKind::ALL.map(ReducerKind::name).join(", ")
)]
pub struct UnknownReducer(pub String);

impl core::str::FromStr for ReducerKind {
    type Err = UnknownReducer;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownReducer(s.to_string()))
    }
}

/// Why a reducer could not be fitted, or a fitted one (read from a model file) is malformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReduceError {
    /// A parameter is out of range.
    #[error("reducer parameter: {0}")]
    BadParameter(&'static str),
    /// Too few samples for the fit.
    #[error("reducer needs at least {need} samples, got {got}")]
    NotEnoughSamples {
        /// Samples needed.
        need: usize,
        /// Samples given.
        got: usize,
    },
    /// A channel has the same value in every sample, so it cannot be standardised.
    #[error(
        "channel {channel} is constant over the training data; check the sensor or pick another reducer"
    )]
    ConstantChannel {
        /// Channel index in the frame.
        channel: usize,
    },
    /// The data has no variance at all.
    #[error("the training data has no variance")]
    NoVariance,
    /// The rows and labels differ in number.
    #[error("{labels} labels for {samples} samples; give one label per sample")]
    LabelCount {
        /// Labels given.
        labels: usize,
        /// Samples given.
        samples: usize,
    },
    /// A label is not below the class count.
    #[error("label {label} for {classes} classes; labels run from 0 to classes − 1")]
    LabelOutOfRange {
        /// The label.
        label: usize,
        /// The class count.
        classes: usize,
    },
    /// A class has no sample.
    #[error("class {class} has no training sample")]
    EmptyClass {
        /// The class index.
        class: usize,
    },
    /// The regularised within-class scatter is still singular.
    #[error("within-class scatter is singular; raise the Fisher regularisation")]
    SingularWithinClass,
    /// NMF input must be non-negative and finite.
    #[error("sample {sample}, channel {channel}: NMF input must be finite and non-negative")]
    NegativeInput {
        /// Row.
        sample: usize,
        /// Column within the NMF block.
        channel: usize,
    },
    /// The synergies are linearly dependent.
    #[error("NMF synergies are linearly dependent; lower the rank")]
    SingularSynergies,
    /// A fixed NMF rank above the channels it factorises.
    #[error("NMF rank {rank} exceeds the {channels} channels it factorises; lower the rank")]
    RankAboveChannels {
        /// The rank asked for.
        rank: usize,
        /// Channels in the NMF block.
        channels: usize,
    },
    /// A fitted reducer without any block.
    #[error("blocks: the reducer has no block")]
    NoBlock,
    /// A block that selects no channel.
    #[error("blocks[{block}].channels: the block selects no channel")]
    EmptyBlock {
        /// The block.
        block: usize,
    },
    /// A block selects a channel outside the reducer's inputs, or one channel twice.
    #[error(
        "blocks[{block}].channels: channel {channel} is outside the reducer's {inputs} inputs or selected twice"
    )]
    BlockChannel {
        /// The block.
        block: usize,
        /// The channel index.
        channel: usize,
        /// The reducer's inputs.
        inputs: usize,
    },
    /// Inputs of a width no feature set has: fewer than a frame's channels, or more than the
    /// per-frame buffers hold.
    #[error("inputs: {0} per frame, reducers take {CHANNELS} to {MAX_INPUTS}")]
    Inputs(usize),
    /// A block's map does not take the channels it selects.
    #[error("blocks[{block}].map does not take the block's {channels} channels")]
    BlockShape {
        /// The block.
        block: usize,
        /// Channels the block selects.
        channels: usize,
    },
    /// A value of a block's map that is not finite or beyond its plausible bound (see
    /// [`crate::limits`]).
    #[error("blocks[{block}].map.{field}: {value:?} is not finite within ±{bound:e}")]
    BlockValue {
        /// The block.
        block: usize,
        /// The field of the map (`offset`, `weights`, `components`, …).
        field: &'static str,
        /// The offending value.
        value: f64,
        /// Its bound.
        bound: f64,
    },
    /// More output features than the per-frame buffers hold.
    #[error("the reducer outputs {features} features, at most {MAX_DIM} are supported")]
    TooManyFeatures {
        /// Features it outputs.
        features: usize,
    },
    /// A matrix decomposition failed.
    #[error("reducer: {0}")]
    Linalg(#[from] LinalgError),
}

/// Checks that there is one label per row, each below `classes`, and that every class has a sample.
pub(crate) fn check_labels(
    rows: usize,
    labels: &[usize],
    classes: usize,
) -> Result<(), ReduceError> {
    if labels.len() != rows {
        return Err(ReduceError::LabelCount {
            labels: labels.len(),
            samples: rows,
        });
    }
    let mut count = vec![0usize; classes];
    for &label in labels {
        *count
            .get_mut(label)
            .ok_or(ReduceError::LabelOutOfRange { label, classes })? += 1;
    }
    match count.iter().position(|&c| c == 0) {
        Some(class) => Err(ReduceError::EmptyClass { class }),
        None => Ok(()),
    }
}

/// Unchecked reducer parameters; see [`ReducerParams::check`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReducerParams {
    /// Which reducer.
    pub kind: ReducerKind,
    /// PCA components (`pca`, and the IMU part of `pca-nmf`).
    pub pca: PcaComponents,
    /// NMF parameters (`pca-nmf`).
    pub nmf: NmfParams,
    /// Fisher regularisation ε, relative to the mean within-class variance (`fda`, `fda-imu`).
    pub fisher_regularisation: f64,
}

impl ReducerParams {
    /// The paper's settings for a reducer kind: PCA to 90 % variance, NMF rank to 90 % VAF,
    /// Fisher regularisation 1e-8 (small enough to leave a well-posed projection unchanged to 1e-7).
    pub fn new(kind: ReducerKind) -> Self {
        Self {
            kind,
            pca: PcaComponents::Variance(0.9),
            nmf: NmfParams::default(),
            fisher_regularisation: 1e-8,
        }
    }

    /// Checks the parameters of every part, whichever `kind` uses them: PCA components, NMF rank
    /// and iterations, Fisher regularisation.
    pub fn check(&self) -> Result<ReducerValidParams, ReduceError> {
        self.pca.check()?;
        self.nmf.check()?;
        fisher::check_regularisation(self.fisher_regularisation)?;
        Ok(ReducerValidParams(*self))
    }

    /// Checks the parameters and fits on inputs (rows of `x`, `n × width`, the frame's 28
    /// channels first) with class labels `0..classes`.
    pub fn fit(
        &self,
        x: &DMatrix<f64>,
        labels: &[usize],
        classes: usize,
    ) -> Result<Reducer, ReduceError> {
        self.check()?.fit(x, labels, classes)
    }
}

/// Checked [`ReducerParams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReducerValidParams(ReducerParams);

impl ReducerValidParams {
    /// The parameters, as given.
    pub fn params(&self) -> &ReducerParams {
        &self.0
    }

    /// Fits on inputs (rows of `x`, `n × width`, the frame's 28 channels first) with class labels
    /// `0..classes`.
    pub fn fit(
        &self,
        x: &DMatrix<f64>,
        labels: &[usize],
        classes: usize,
    ) -> Result<Reducer, ReduceError> {
        let params = &self.0;
        let inputs = x.ncols();
        if !(CHANNELS..=MAX_INPUTS).contains(&inputs) {
            return Err(ReduceError::Inputs(inputs));
        }
        check_labels(x.nrows(), labels, classes)?;
        let all: Vec<usize> = (0..inputs).collect();
        let inertial: Vec<usize> = IMU_CHANNELS
            .iter()
            .copied()
            .chain(CHANNELS..inputs)
            .collect();
        let blocks = match params.kind {
            ReducerKind::None => vec![Block::standardised(x, all)?],
            ReducerKind::Pca => vec![Block::pca(x, all, params.pca)?],
            ReducerKind::PcaNmf => vec![
                Block::nmf(x, EMG_CHANNELS.to_vec(), &NmfValidParams(params.nmf))?,
                Block::pca(x, inertial, params.pca)?,
            ],
            ReducerKind::Fda => vec![Block::fisher(
                x,
                all,
                labels,
                classes,
                params.fisher_regularisation,
            )?],
            ReducerKind::FdaImu => vec![Block::fisher(
                x,
                inertial,
                labels,
                classes,
                params.fisher_regularisation,
            )?],
            ReducerKind::Imu => vec![Block::standardised(x, inertial)?],
        };
        Ok(Reducer {
            kind: params.kind,
            inputs,
            blocks,
        })
    }
}

/// A map from a subset of channels to a few features.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(from = "MapFile", into = "MapFile")]
enum Map {
    /// `y = (x − offset)·weights`, weights `inputs × outputs`.
    Linear {
        offset: DVector<f64>,
        weights: DMatrix<f64>,
        /// `weights` row by row, so that [`linear`] reads the weights of each input contiguously:
        /// derived from `weights` on construction and on load, never stored.
        rows: Vec<f64>,
    },
    /// NMF activations.
    Nmf(Nmf),
}

impl Map {
    /// `y = (x − offset)·weights`.
    fn linear(offset: DVector<f64>, weights: DMatrix<f64>) -> Self {
        let rows = weights.transpose().as_slice().to_vec();
        Map::Linear {
            offset,
            weights,
            rows,
        }
    }
}

/// What is stored of a [`Map`]: its parameters only.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
enum MapFile {
    Linear {
        offset: DVector<f64>,
        weights: DMatrix<f64>,
    },
    Nmf(Nmf),
}

impl From<MapFile> for Map {
    fn from(file: MapFile) -> Self {
        match file {
            MapFile::Linear { offset, weights } => Map::linear(offset, weights),
            MapFile::Nmf(nmf) => Map::Nmf(nmf),
        }
    }
}

impl From<Map> for MapFile {
    fn from(map: Map) -> Self {
        match map {
            Map::Linear {
                offset, weights, ..
            } => MapFile::Linear { offset, weights },
            Map::Nmf(nmf) => MapFile::Nmf(nmf),
        }
    }
}

/// One map applied to its channels.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Block {
    channels: Vec<usize>,
    map: Map,
}

impl Block {
    fn standardised(x: &DMatrix<f64>, channels: Vec<usize>) -> Result<Self, ReduceError> {
        let (mean, cov) = mean_and_covariance(&x.select_columns(&channels));
        let mut scale = DMatrix::zeros(channels.len(), channels.len());
        for (i, &c) in channels.iter().enumerate() {
            let sd = cov[(i, i)].sqrt();
            if sd <= 1e-12 * mean[i].abs().max(1.0) {
                return Err(ReduceError::ConstantChannel { channel: c });
            }
            scale[(i, i)] = 1.0 / sd;
        }
        Ok(Self {
            channels,
            map: Map::linear(mean, scale),
        })
    }

    fn pca(
        x: &DMatrix<f64>,
        channels: Vec<usize>,
        keep: PcaComponents,
    ) -> Result<Self, ReduceError> {
        let pca = Pca::fit(&x.select_columns(&channels), keep)?;
        Ok(Self {
            channels,
            map: Map::linear(pca.mean().clone(), pca.components().transpose()),
        })
    }

    fn nmf(
        x: &DMatrix<f64>,
        channels: Vec<usize>,
        params: &NmfValidParams,
    ) -> Result<Self, ReduceError> {
        let nmf = params
            .fit(&x.select_columns(&channels))
            .map_err(|e| match e {
                ReduceError::NegativeInput { sample, channel } => ReduceError::NegativeInput {
                    sample,
                    channel: channels[channel],
                },
                other => other,
            })?;
        Ok(Self {
            channels,
            map: Map::Nmf(nmf),
        })
    }

    fn fisher(
        x: &DMatrix<f64>,
        channels: Vec<usize>,
        labels: &[usize],
        classes: usize,
        regularisation: f64,
    ) -> Result<Self, ReduceError> {
        let fda = FisherProjection::fit(
            &x.select_columns(&channels),
            labels,
            classes,
            regularisation,
        )?;
        Ok(Self {
            map: Map::linear(DVector::zeros(channels.len()), fda.scalings().clone()),
            channels,
        })
    }

    fn dim(&self) -> usize {
        match &self.map {
            Map::Linear { weights, .. } => weights.ncols(),
            Map::Nmf(nmf) => nmf.rank(),
        }
    }

    fn apply(&self, inputs: &[f64], out: &mut [f64]) {
        let mut input = [0.0; MAX_INPUTS];
        for (i, &c) in self.channels.iter().enumerate() {
            input[i] = inputs[c];
        }
        let input = &input[..self.channels.len()];
        match &self.map {
            Map::Linear { offset, rows, .. } => {
                let offset = offset.as_slice();
                with_dimension!(self.dim(), |d| linear(input, offset, rows, &mut out[..d]));
            }
            Map::Nmf(nmf) => nmf.activations(input, out),
        }
    }

    /// Checks the block at index `block` of a reducer of `inputs` inputs: distinct channels among
    /// them, a map of their count and plausible values (see [`crate::limits`]). `apply` indexes
    /// nothing else.
    fn validate(&self, block: usize, inputs: usize) -> Result<(), ReduceError> {
        let n = self.channels.len();
        if n == 0 {
            return Err(ReduceError::EmptyBlock { block });
        }
        for (i, &channel) in self.channels.iter().enumerate() {
            if channel >= inputs || self.channels[..i].contains(&channel) {
                return Err(ReduceError::BlockChannel {
                    block,
                    channel,
                    inputs,
                });
            }
        }
        let shape_fits = match &self.map {
            Map::Linear {
                offset, weights, ..
            } => offset.len() == n && weights.nrows() == n,
            Map::Nmf(nmf) => nmf.takes(n),
        };
        if !shape_fits {
            return Err(ReduceError::BlockShape { block, channels: n });
        }
        let values: Vec<(&'static str, &[f64], f64)> = match &self.map {
            Map::Linear {
                offset, weights, ..
            } => vec![
                ("offset", offset.as_slice(), MAX_LEVEL),
                ("weights", weights.as_slice(), MAX_WEIGHT),
            ],
            Map::Nmf(nmf) => vec![
                ("components", nmf.components().as_slice(), MAX_LEVEL),
                ("gram", nmf.gram().as_slice(), MAX_WEIGHT),
                (
                    "pseudo_inverse",
                    nmf.pseudo_inverse().as_slice(),
                    MAX_WEIGHT,
                ),
            ],
        };
        for (field, values, bound) in values {
            if let Some(&value) = values.iter().find(|v| !within(**v, bound)) {
                return Err(ReduceError::BlockValue {
                    block,
                    field,
                    value,
                    bound,
                });
            }
        }
        Ok(())
    }
}

/// `out = (input − offset)·weights` for `weights` given `rows`, row by row (`input.len()` rows
/// of `out.len()`); inlined where `out.len()` is a constant ([`crate::dimension`]).
///
/// Input by input into every output at once: each output adds its terms in input order, as its own
/// dot product would, but the outputs are independent sums that stay in registers.
#[inline(always)]
fn linear(input: &[f64], offset: &[f64], rows: &[f64], out: &mut [f64]) {
    if out.is_empty() {
        return;
    }
    let mut sums = [0.0; MAX_DIM];
    let sums = &mut sums[..out.len()];
    for ((x, m), row) in input.iter().zip(offset).zip(rows.chunks_exact(out.len())) {
        let centred = x - m;
        for (s, w) in sums.iter_mut().zip(row) {
            *s += centred * w;
        }
    }
    out.copy_from_slice(sums);
}

/// A fitted reducer: per-sample `transform` from a frame's `inputs()` inputs to `dim()` features.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Reducer {
    kind: ReducerKind,
    /// Inputs per frame; files from before feature sets hold the 28 channels and omit it.
    #[serde(default = "frame_channels")]
    inputs: usize,
    blocks: Vec<Block>,
}

fn frame_channels() -> usize {
    CHANNELS
}

impl Reducer {
    /// Which reducer this is.
    pub fn kind(&self) -> ReducerKind {
        self.kind
    }

    /// Inputs per frame it reads.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Number of output features.
    pub fn dim(&self) -> usize {
        self.blocks.iter().map(Block::dim).sum()
    }

    /// Checks every block (channels, shapes, plausible values) and the output count (for models read
    /// from disk).
    pub fn validate(&self) -> Result<(), ReduceError> {
        if !(CHANNELS..=MAX_INPUTS).contains(&self.inputs) {
            return Err(ReduceError::Inputs(self.inputs));
        }
        if self.blocks.is_empty() {
            return Err(ReduceError::NoBlock);
        }
        for (index, block) in self.blocks.iter().enumerate() {
            block.validate(index, self.inputs)?;
        }
        if self.dim() > MAX_DIM {
            return Err(ReduceError::TooManyFeatures {
                features: self.dim(),
            });
        }
        Ok(())
    }

    /// Reduces one frame's inputs (`inputs[..inputs()]`) into `out[..dim()]`, without allocating.
    #[inline]
    pub fn transform(&self, inputs: &[f64], out: &mut [f64]) {
        let mut at = 0;
        for block in &self.blocks {
            let d = block.dim();
            block.apply(inputs, &mut out[at..at + d]);
            at += d;
        }
    }

    /// Reduces every row of `x` (`n × inputs()`) to an `n × dim()` matrix.
    pub fn transform_rows(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let mut out = DMatrix::zeros(x.nrows(), self.dim());
        let mut row = [0.0; MAX_INPUTS];
        let mut y = [0.0; MAX_DIM];
        for i in 0..x.nrows() {
            row.iter_mut()
                .zip(x.row(i).iter())
                .for_each(|(f, v)| *f = *v);
            self.transform(&row, &mut y);
            for (j, v) in y[..self.dim()].iter().enumerate() {
                out[(i, j)] = *v;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// Four classes of frames: class means differ in a few IMU and sEMG channels; sEMG stays positive.
    fn frames(per_class: usize, seed: u64) -> (DMatrix<f64>, Vec<usize>) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut x = DMatrix::zeros(4 * per_class, CHANNELS);
        let mut labels = Vec::new();
        for i in 0..4 * per_class {
            let class = i % 4;
            labels.push(class);
            for c in 0..CHANNELS {
                let noise = rng.random::<f64>() - 0.5;
                x[(i, c)] = if EMG_CHANNELS.contains(&c) {
                    5.0 + 3.0 * ((c + class) % 4) as f64 + 2.0 * noise.abs() * (1 + c % 3) as f64
                } else {
                    0.3 * ((c * 7 + class * 3) % 5) as f64 + noise
                };
            }
        }
        (x, labels)
    }

    #[test]
    fn every_reducer_fits_and_transforms_rows_like_frames() {
        let (x, labels) = frames(40, 1);
        for kind in ReducerKind::ALL {
            let sut = ReducerParams::new(kind).fit(&x, &labels, 4).unwrap();
            sut.validate().unwrap();
            let expected_dim = match kind {
                ReducerKind::None => 28,
                ReducerKind::Imu => 12,
                ReducerKind::Fda | ReducerKind::FdaImu => 3,
                _ => sut.dim(),
            };
            assert_eq!(sut.dim(), expected_dim, "{kind:?}");
            assert!(sut.dim() >= 1 && sut.dim() <= MAX_DIM);
            let rows = sut.transform_rows(&x);
            let mut frame = [0.0; CHANNELS];
            frame
                .iter_mut()
                .zip(x.row(5).iter())
                .for_each(|(f, v)| *f = *v);
            let mut out = [0.0; MAX_DIM];
            sut.transform(&frame, &mut out);
            for j in 0..sut.dim() {
                assert_eq!(out[j], rows[(5, j)], "{kind:?}");
            }
            assert!(rows.iter().all(|v| v.is_finite()), "{kind:?}");
            assert_eq!(kind.name().parse::<ReducerKind>(), Ok(kind));
        }
    }

    #[test]
    fn derived_inputs_join_every_reducer_and_the_imu_blocks() {
        let (x, labels) = frames(40, 6);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(6);
        let wide = DMatrix::from_fn(x.nrows(), MAX_INPUTS, |i, c| {
            if c < CHANNELS {
                x[(i, c)]
            } else {
                rng.random::<f64>() + 0.5 * ((c + labels[i]) % 3) as f64
            }
        });
        for kind in ReducerKind::ALL {
            let sut = ReducerParams::new(kind).fit(&wide, &labels, 4).unwrap();
            sut.validate().unwrap();
            assert_eq!(sut.inputs(), MAX_INPUTS);
            let derived: Vec<usize> = sut
                .blocks
                .iter()
                .flat_map(|b| b.channels.iter().copied())
                .filter(|&c| c >= CHANNELS)
                .collect();
            assert_eq!(
                derived,
                (CHANNELS..MAX_INPUTS).collect::<Vec<_>>(),
                "{kind:?}"
            );
        }
        let imu = ReducerParams::new(ReducerKind::FdaImu)
            .fit(&wide, &labels, 4)
            .unwrap();
        assert_eq!(imu.blocks[0].channels.len(), 12 + MAX_INPUTS - CHANNELS);
        let standardised = ReducerParams::new(ReducerKind::Imu)
            .fit(&wide, &labels, 4)
            .unwrap();
        assert_eq!(standardised.dim(), 12 + MAX_INPUTS - CHANNELS);
        assert_eq!(standardised.blocks[0].channels, imu.blocks[0].channels);
        let none = ReducerParams::new(ReducerKind::None)
            .fit(&wide, &labels, 4)
            .unwrap();
        assert_eq!(none.dim(), MAX_INPUTS);
        for columns in [CHANNELS - 1, MAX_INPUTS + 1] {
            let x = DMatrix::from_element(x.nrows(), columns, 1.0);
            assert_eq!(
                ReducerParams::new(ReducerKind::None).fit(&x, &labels, 4),
                Err(ReduceError::Inputs(columns))
            );
        }
    }

    #[test]
    fn standardised_features_have_unit_variance() {
        let (x, labels) = frames(30, 2);
        let sut = ReducerParams::new(ReducerKind::None)
            .fit(&x, &labels, 4)
            .unwrap();
        let (mean, cov) = mean_and_covariance(&sut.transform_rows(&x));
        assert!(mean.amax() < 1e-9);
        assert!((0..CHANNELS).all(|i| (cov[(i, i)] - 1.0).abs() < 1e-9));
        let imu = ReducerParams::new(ReducerKind::Imu)
            .fit(&x, &labels, 4)
            .unwrap()
            .transform_rows(&x);
        for (j, &c) in IMU_CHANNELS.iter().enumerate() {
            let column = x.column(c);
            let sd = column.variance().sqrt();
            for i in 0..x.nrows() {
                assert!((imu[(i, j)] - (x[(i, c)] - column.mean()) / sd).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn degenerate_training_data_is_refused_with_its_cause() {
        let (mut x, labels) = frames(30, 3);
        assert!(matches!(
            ReducerParams::new(ReducerKind::Fda).fit(&x, &labels, 5),
            Err(ReduceError::EmptyClass { class: 4 })
        ));
        assert!(matches!(
            ReducerParams::new(ReducerKind::Fda).fit(&x, &labels[1..], 4),
            Err(ReduceError::LabelCount {
                labels: 119,
                samples: 120
            })
        ));
        assert!(matches!(
            ReducerParams::new(ReducerKind::Fda).fit(&x, &labels, 3),
            Err(ReduceError::LabelOutOfRange {
                label: 3,
                classes: 3
            })
        ));
        x.column_mut(9).fill(2.0);
        assert_eq!(
            ReducerParams::new(ReducerKind::None).fit(&x, &labels, 4),
            Err(ReduceError::ConstantChannel { channel: 9 })
        );
        // A constant channel is harmless where the method tolerates it: the Fisher projection is
        // regularised, and PCA and NMF simply give it no weight.
        for kind in [ReducerKind::Fda, ReducerKind::Pca, ReducerKind::PcaNmf] {
            let sut = ReducerParams::new(kind).fit(&x, &labels, 4).unwrap();
            assert!(
                sut.transform_rows(&x).iter().all(|v| v.is_finite()),
                "{kind:?}"
            );
        }
        x[(3, 8)] = -1.0;
        assert_eq!(
            ReducerParams::new(ReducerKind::PcaNmf).fit(&x, &labels, 4),
            Err(ReduceError::NegativeInput {
                sample: 3,
                channel: 8
            })
        );
    }

    #[test]
    fn invalid_pca_components_are_refused_for_every_kind() {
        for kind in ReducerKind::ALL {
            let params = ReducerParams {
                pca: PcaComponents::Variance(1.5),
                ..ReducerParams::new(kind)
            };
            assert_eq!(
                params.check(),
                Err(ReduceError::BadParameter(
                    "PCA keeps a variance fraction in (0, 1)"
                )),
                "{kind:?}"
            );
        }
    }

    #[test]
    fn invalid_nmf_params_are_refused() {
        let params = ReducerParams {
            nmf: NmfParams {
                max_iter: 0,
                ..NmfParams::default()
            },
            ..ReducerParams::new(ReducerKind::PcaNmf)
        };
        assert_eq!(
            params.check(),
            Err(ReduceError::BadParameter("NMF max_iter must be at least 1"))
        );
    }

    #[test]
    fn a_negative_or_infinite_fisher_regularisation_is_refused() {
        for fisher_regularisation in [-1e-8, f64::INFINITY] {
            let params = ReducerParams {
                fisher_regularisation,
                ..ReducerParams::new(ReducerKind::Fda)
            };
            assert_eq!(
                params.check(),
                Err(ReduceError::BadParameter(
                    "Fisher regularisation must be finite and ≥ 0"
                ))
            );
        }
        assert!(ReducerParams::new(ReducerKind::Fda).check().is_ok());
    }

    #[test]
    fn an_unknown_reducer_name_is_refused_with_the_known_ones() {
        let err = "lda".parse::<ReducerKind>().unwrap_err();
        assert_eq!(err, UnknownReducer("lda".into()));
        assert!(
            err.to_string()
                .contains("none, pca, pca-nmf, fda, fda-imu, imu")
        );
    }

    #[test]
    fn a_malformed_reducer_from_a_file_is_refused() {
        let (x, labels) = frames(30, 5);
        let fitted = ReducerParams::new(ReducerKind::Fda)
            .fit(&x, &labels, 4)
            .unwrap();
        let mut empty = fitted.clone();
        empty.blocks.clear();
        assert_eq!(empty.validate(), Err(ReduceError::NoBlock));
        let mut outside = fitted.clone();
        outside.blocks[0].channels[0] = CHANNELS;
        assert_eq!(
            outside.validate(),
            Err(ReduceError::BlockChannel {
                block: 0,
                channel: CHANNELS,
                inputs: CHANNELS
            })
        );
        let mut twice = fitted.clone();
        twice.blocks[0].channels[3] = twice.blocks[0].channels[2];
        assert!(matches!(
            twice.validate(),
            Err(ReduceError::BlockChannel { block: 0, .. })
        ));
        let mut short = fitted.clone();
        short.blocks[0].channels.pop();
        assert_eq!(
            short.validate(),
            Err(ReduceError::BlockShape {
                block: 0,
                channels: 27
            })
        );
        let mut absurd = fitted.clone();
        if let Map::Linear { weights, .. } = &mut absurd.blocks[0].map {
            weights[(4, 0)] = 1e308;
        }
        let err = absurd.validate().unwrap_err();
        assert_eq!(
            err,
            ReduceError::BlockValue {
                block: 0,
                field: "weights",
                value: 1e308,
                bound: MAX_WEIGHT
            }
        );
        assert!(
            err.to_string().starts_with("blocks[0].map.weights: 1e308"),
            "{err}"
        );
        let mut wide = fitted;
        let block = wide.blocks[0].clone();
        wide.blocks = vec![block; 16];
        assert_eq!(
            wide.validate(),
            Err(ReduceError::TooManyFeatures { features: 48 })
        );
    }

    #[test]
    fn fisher_with_fewer_samples_than_dimensions_stays_finite_or_says_why() {
        // 3 samples per class in 28 dimensions: S_W is singular without regularisation.
        let (x, labels) = frames(3, 4);
        let unregularised = ReducerParams {
            fisher_regularisation: 0.0,
            ..ReducerParams::new(ReducerKind::Fda)
        };
        assert_eq!(
            unregularised.fit(&x, &labels, 4),
            Err(ReduceError::SingularWithinClass)
        );
        let sut = ReducerParams::new(ReducerKind::Fda)
            .fit(&x, &labels, 4)
            .unwrap();
        assert!(sut.transform_rows(&x).iter().all(|v| v.is_finite()));
    }
}
