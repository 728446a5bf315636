//! The predictor stage: one frame in, P(MOTION) and the class posteriors ρ̃ out.
//!
//! Per frame: [`validate_frame`] → gyro speed → causal band-pass
//! (steady-state start on the first frame) → HMM forward step (or CUSUM step) → P(MOTION); and frame
//! and intention → the model's inputs ([`InputStage`]) → reducer → per-class GMM log-likelihoods →
//! ρ̃ by log-sum-exp. Nothing allocates after [`Predictor::new`].

use crate::Frame;

use crate::cusum::{Cusum, CusumState};
use crate::dsp::{Section, SosFilter, SosFilterError};
use crate::features::{FrameError, gyro_speed, validate_frame};
use crate::fsm::Intention;
use crate::gmm::{DirectionModel, MAX_CLASSES};
use crate::hmm::HmmFilter;
use crate::inputs::{InputStage, MAX_INPUTS};
use crate::model::{IntentionDetector, IntentionModel, Model};
use crate::reduce::{MAX_DIM, Reducer};

/// What the predictor says about one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePrediction {
    /// Filtered posterior of the MOTION state.
    pub p_motion: f64,
    /// The more probable HMM state.
    pub intention: Intention,
    /// The causally band-passed gyro speed the HMM observed, rad/s.
    pub intention_feature: f64,
    /// Number of classes; `posteriors[..classes]` are meaningful.
    pub classes: usize,
    /// ρ̃: normalised class posteriors of this frame alone.
    pub posteriors: [f64; MAX_CLASSES],
    /// `log Σ_l ρ_l`, the log of the un-normalised class-likelihood total.
    pub log_likelihood_total: f64,
}

/// Samples of the first value a DC-blocking [`SpeedFilter`] is run on before it starts: 0.64 s at
/// 100 Hz, over 10 time constants of a 3 Hz low-pass edge and 4 % of one of a 0.01 Hz high-pass edge.
pub const PREROLL: usize = 64;

/// The causal filter of the gyro speed that motion intention observes.
///
/// Where it starts: a filter that passes DC (a low-pass) starts in the steady state of the first
/// sample. One that blocks DC (the paper's band-pass) forgets the level of its input only over its
/// slowest time constant (~16 s for a 0.01 Hz edge), so mid-session its output at rest sits below zero
/// by the running mean of the activity. It starts as if the input had been at the training
/// recordings' mean speed for ever and at the first sample for the last [`PREROLL`] samples: its slow
/// part remembers typical activity, its fast part has settled on the present, and the first seconds
/// look like the rest the HMM was trained on rather than like motion.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedFilter {
    filter: SosFilter,
    mean_speed: f64,
    started: bool,
}

impl SpeedFilter {
    /// A filter of `sections`, with `mean_speed` (rad/s) the training mean for a DC-blocking start.
    pub fn new(sections: Vec<Section>, mean_speed: f64) -> Result<Self, SosFilterError> {
        Ok(Self {
            filter: SosFilter::new(sections)?,
            mean_speed,
            started: false,
        })
    }

    /// Filters one gyro speed, rad/s.
    #[inline]
    pub fn step(&mut self, speed: f64) -> f64 {
        if !self.started {
            if self.filter.dc_gain().abs() < 0.5 {
                self.filter.reset_to(self.mean_speed);
                for _ in 0..PREROLL {
                    self.filter.step(speed);
                }
            } else {
                self.filter.reset_to(speed);
            }
            self.started = true;
        }
        self.filter.step(speed)
    }

    /// Forgets the stream: the next value starts the filter again.
    pub fn reset(&mut self) {
        self.started = false;
    }
}

/// Motion intention online: the [`SpeedFilter`] and the model's detector (the HMM forward filter,
/// or a [`Cusum`] on the HMM's Gaussians), started in REST as the paper's sessions are.
///
/// The detector observes the filtered speed floored at the REST state's mean. Moving only ever
/// raises the gyro speed, so a value below the REST level carries no evidence of motion; yet with two
/// Gaussian states the wide MOTION state explains both tails, and dips below REST (the band-pass's
/// undershoot after a movement, the drift of its baseline, a noisy first sample) would read as
/// MOTION and put the FSM out of step with the movements.
#[derive(Debug, Clone, PartialEq)]
pub struct IntentionFilter {
    speed: SpeedFilter,
    detector: Detector,
    rest_level: f64,
}

/// The running part of an [`IntentionDetector`].
#[derive(Debug, Clone, PartialEq)]
enum Detector {
    Hmm(HmmFilter),
    Cusum(Cusum, CusumState),
}

impl IntentionFilter {
    /// The intention stage of a (validated) model's intention part.
    pub fn new(intention: &IntentionModel) -> Self {
        Self {
            speed: SpeedFilter::new(intention.sections.clone(), intention.mean_speed)
                .expect("validated models have sections"),
            detector: match intention.detector {
                IntentionDetector::Hmm => Detector::Hmm(intention.hmm.filter_from(0)),
                IntentionDetector::Cusum { threshold } => Detector::Cusum(
                    intention
                        .cusum(threshold)
                        .expect("validated models have a CUSUM that runs"),
                    CusumState::default(),
                ),
            },
            rest_level: intention.hmm.means()[0],
        }
    }

    /// Filters one gyro speed (rad/s); returns the filtered value and P(MOTION) (for a CUSUM, its
    /// progress towards a change: [`Cusum::p_motion`]).
    #[inline]
    pub fn step(&mut self, speed: f64) -> (f64, f64) {
        let feature = self.speed.step(speed);
        let x = feature.max(self.rest_level);
        let p_motion = match &mut self.detector {
            Detector::Hmm(hmm) => {
                let posterior = hmm.step(x);
                posterior[posterior.len() - 1]
            }
            Detector::Cusum(cusum, state) => {
                cusum.step(state, x);
                cusum.p_motion(state)
            }
        };
        (feature, p_motion)
    }

    /// Forgets the stream: the next value restarts the filter and the detector.
    pub fn reset(&mut self) {
        self.speed.reset();
        match &mut self.detector {
            Detector::Hmm(hmm) => hmm.reset(),
            Detector::Cusum(_, state) => state.reset(),
        }
    }
}

/// Motion direction per frame: the reducer and the per-class GMMs, giving ρ̃.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionClassifier {
    reducer: Reducer,
    direction: DirectionModel,
}

impl DirectionClassifier {
    /// A classifier from a fitted reducer and GMMs over its output.
    pub fn new(reducer: Reducer, direction: DirectionModel) -> Self {
        Self { reducer, direction }
    }

    /// Number of classes.
    pub fn classes(&self) -> usize {
        self.direction.classes()
    }

    /// Inputs per frame it reads.
    pub fn inputs(&self) -> usize {
        self.reducer.inputs()
    }

    /// The normalised class posteriors ρ̃ of one frame's inputs (`inputs[..inputs()]`) into
    /// `posteriors[..classes()]`; returns `log Σ_l ρ_l`. Does not allocate.
    #[inline]
    pub fn posteriors(&self, inputs: &[f64], posteriors: &mut [f64]) -> f64 {
        let mut features = [0.0; MAX_DIM];
        self.reducer.transform(inputs, &mut features);
        self.direction
            .class_posteriors(&features[..self.reducer.dim()], posteriors)
    }
}

/// The predictor stage.
#[derive(Debug, Clone, PartialEq)]
pub struct Predictor {
    intention: IntentionFilter,
    inputs: InputStage,
    direction: DirectionClassifier,
}

impl Predictor {
    /// A predictor for a (validated) model.
    pub fn new(model: &Model) -> Self {
        Self {
            intention: IntentionFilter::new(&model.intention),
            inputs: InputStage::new(model.features, model.sample_rate_hz),
            direction: DirectionClassifier::new(model.reducer.clone(), model.direction.clone()),
        }
    }

    /// Processes one frame. A frame with a NaN or out-of-range value is rejected with its channel and
    /// leaves the state untouched, as if it had not arrived.
    #[inline]
    pub fn step(&mut self, frame: &Frame) -> Result<FramePrediction, FrameError> {
        validate_frame(frame)?;
        let (intention_feature, p_motion) = self.intention.step(gyro_speed(frame));
        let intention = Intention::of(p_motion);
        let mut inputs = [0.0; MAX_INPUTS];
        self.inputs.step(frame, intention, &mut inputs);
        let mut posteriors = [0.0; MAX_CLASSES];
        let log_likelihood_total = self.direction.posteriors(&inputs, &mut posteriors);
        Ok(FramePrediction {
            p_motion,
            intention,
            intention_feature,
            classes: self.direction.classes(),
            posteriors,
            log_likelihood_total,
        })
    }

    /// Forgets the stream (after a gap or a restart of the source).
    pub fn reset(&mut self) {
        self.intention.reset();
        self.inputs.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsp::{FilterBand, butterworth};

    #[test]
    fn a_dc_blocking_filter_starts_at_the_rest_level_of_typical_activity() {
        let band = butterworth(
            4,
            FilterBand::BandPass {
                low: 0.01,
                high: 3.0,
            },
            100.0,
        )
        .unwrap();
        let mut sut = SpeedFilter::new(band, 0.3).unwrap();
        // At rest (0.05 rad/s) after typical activity (0.3 rad/s on average): about 0.05 − 0.3.
        let first = sut.step(0.05);
        assert!((first - (0.05 - 0.3)).abs() < 0.03, "{first}");
        let low = butterworth(4, FilterBand::LowPass { cutoff: 3.0 }, 100.0).unwrap();
        let mut sut = SpeedFilter::new(low, 0.3).unwrap();
        assert!((sut.step(0.05) - 0.05).abs() < 1e-12);
    }
}
