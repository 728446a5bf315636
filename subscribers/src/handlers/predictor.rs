//! The predictor process: frames in, predictions out.

use reachcast_motion::model::Model;
use reachcast_motion::online::{PREDICTOR_TIMEOUT, PredictionStage};
use reachcast_shared_types::messages::{Prediction, SensorFrame};
use reachcast_shared_types::process::Throttle;
use reachcast_shared_types::serve::{Flow, Handler, Ports, Publish, Receive, Serve, Source};
use reachcast_shared_types::transport::{Topic, TransportError};

/// The predictor process's serve loop: its frames, and [`PREDICTOR_TIMEOUT`] of silence unless the
/// sensor replays in lock-step (then a pause is the chain's own, not the stream's).
pub fn predictor_loop<'a, H: Receive<SensorFrame>>(
    frames: &'a dyn Source<SensorFrame>,
    lock_step: bool,
) -> Serve<'a, H> {
    super::stage_loop(frames, PREDICTOR_TIMEOUT, lock_step)
}

/// The [`PredictionStage`] of a model, publishing a prediction for every frame it accepts. A
/// rejected frame is logged and gets no prediction: the FSM sees the gap.
#[derive(Debug)]
pub struct PredictorHandler<P> {
    stage: PredictionStage,
    epoch: u64,
    rejected: Throttle,
    out: P,
}

impl<P: Publish<Prediction>> PredictorHandler<P> {
    /// The predictor of `model`; `epoch` identifies this instance (it must change when the
    /// process restarts, e.g. its start time).
    pub fn new(model: &Model, epoch: u64, out: P) -> Self {
        Self {
            stage: PredictionStage::new(model),
            epoch,
            rejected: Throttle::default(),
            out,
        }
    }

    /// Where its predictions went.
    pub fn output(&self) -> &P {
        &self.out
    }

    /// Frames rejected so far.
    pub fn rejected(&self) -> u64 {
        self.rejected.occurrences()
    }
}

impl<P> Ports for PredictorHandler<P> {
    const PUBLISHES: &'static [&'static str] = &[Prediction::NAME];
    const SUBSCRIBES: &'static [&'static str] = &[SensorFrame::NAME];
}

impl<P: Publish<Prediction>> Handler for PredictorHandler<P> {
    fn silence(&mut self, _now_ns: u64) -> Result<Flow, TransportError> {
        self.stage.lose_stream();
        Ok(Flow::Continue)
    }
}

impl<P: Publish<Prediction>> Receive<SensorFrame> for PredictorHandler<P> {
    fn receive(&mut self, frame: &SensorFrame, now_ns: u64) -> Result<Flow, TransportError> {
        let origin = frame.origin();
        match self.stage.step(origin.stamp, &frame.values) {
            Ok(prediction) => {
                self.out
                    .publish(Prediction::new(origin, self.epoch, now_ns, &prediction))?;
            }
            Err(e) => self
                .rejected
                .warn(|| format!("predictor: frame {} rejected: {e}", origin.stamp.seq)),
        }
        Ok(Flow::Continue)
    }
}
