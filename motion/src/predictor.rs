//! The predictor stage: one frame in, P(MOTION) and the class posteriors ρ̃ out.
//!
//! Per frame: [`validate_frame`](crate::features::validate_frame) → gyro speed → causal band-pass
//! (steady-state start on the first frame) → HMM forward step → P(MOTION); and frame → reducer →
//! per-class GMM log-likelihoods → ρ̃ by log-sum-exp. Nothing allocates after [`Predictor::new`].

use reachcast_shared_types::Frame;

use crate::dsp::SosFilter;
use crate::features::{FrameError, gyro_speed, validate_frame};
use crate::fsm::Intention;
use crate::gmm::{DirectionModel, MAX_CLASSES};
use crate::hmm::HmmFilter;
use crate::model::Model;
use crate::reduce::{MAX_DIM, Reducer};

/// What the predictor says about one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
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

/// Motion intention online: the causal band-pass and the HMM forward filter.
#[derive(Debug, Clone, PartialEq)]
pub struct IntentionFilter {
    band_pass: SosFilter,
    hmm: HmmFilter,
    started: bool,
}

impl IntentionFilter {
    /// The intention stage of a model.
    pub fn new(model: &Model) -> Self {
        Self {
            band_pass: model.intention.band_pass(),
            hmm: model.intention.hmm.filter_from(0),
            started: false,
        }
    }

    /// Filters one gyro speed (rad/s); returns the band-passed value and P(MOTION). The filter starts
    /// in the steady state of the first value and the HMM in REST, as the paper's sessions do.
    #[inline]
    pub fn step(&mut self, speed: f64) -> (f64, f64) {
        if !self.started {
            self.band_pass.reset_to(speed);
            self.started = true;
        }
        let feature = self.band_pass.step(speed);
        let posterior = self.hmm.step(feature);
        (feature, posterior[posterior.len() - 1])
    }

    /// Forgets the stream: the next value restarts the filter and the HMM.
    pub fn reset(&mut self) {
        self.started = false;
        self.hmm.reset();
    }
}

/// The predictor stage.
#[derive(Debug, Clone, PartialEq)]
pub struct Predictor {
    intention: IntentionFilter,
    reducer: Reducer,
    direction: DirectionModel,
}

impl Predictor {
    /// A predictor for a (validated) model.
    pub fn new(model: &Model) -> Self {
        Self {
            intention: IntentionFilter::new(model),
            reducer: model.reducer.clone(),
            direction: model.direction.clone(),
        }
    }

    /// Processes one frame. A frame with a NaN or out-of-range value is rejected with its channel and
    /// leaves the state untouched, as if it had not arrived.
    #[inline]
    pub fn step(&mut self, frame: &Frame) -> Result<Prediction, FrameError> {
        validate_frame(frame)?;
        let (intention_feature, p_motion) = self.intention.step(gyro_speed(frame));
        let mut features = [0.0; MAX_DIM];
        self.reducer.transform(frame, &mut features);
        let classes = self.direction.classes();
        let mut log_likelihoods = [0.0; MAX_CLASSES];
        self.direction
            .log_likelihoods(&features[..self.reducer.dim()], &mut log_likelihoods);
        let mut posteriors = [0.0; MAX_CLASSES];
        let log_likelihood_total =
            DirectionModel::posteriors(&log_likelihoods[..classes], &mut posteriors);
        Ok(Prediction {
            p_motion,
            intention: if p_motion > 0.5 {
                Intention::Motion
            } else {
                Intention::Rest
            },
            intention_feature,
            classes,
            posteriors,
            log_likelihood_total,
        })
    }

    /// Forgets the stream (after a gap or a restart of the source).
    pub fn reset(&mut self) {
        self.intention.reset();
    }
}
