//! The sensor process's handler: one session's frames out, paced or in lock-step with the chain.

use core::time::Duration;

use reachcast_motion::Frame;
use reachcast_motion::online::Stamp;
use reachcast_shared_types::messages::{FsmStatus, SensorFrame};
use reachcast_shared_types::seam::FrameOrigin;
use reachcast_shared_types::serve::{
    Flow, Handler, Outlet, Ports, Publish, Receive, Serve, Source,
};
use reachcast_shared_types::transport::{Topic, TransportError, Waited, wait_until};

/// How long lock-step waits for the FSM's status of a frame before sending the next frame anyway:
/// a rejected frame gets no status. (Under a lock-step sensor the predictor and fsm run without
/// timeouts of silence, so the wait changes nothing downstream.)
pub const ACK_TIMEOUT: Duration = Duration::from_millis(100);

/// How long the sensor waits for the rest of the chain to come up.
pub const CHAIN_TIMEOUT: Duration = Duration::from_secs(20);

/// Waits until the chain can take frames: the predictor subscribed and, in lock-step (with
/// `acks`, the FSM's statuses), the FSM publishing. History is 0, so a frame sent earlier would be
/// lost.
pub fn wait_for_chain(
    frames: &dyn Outlet<SensorFrame>,
    acks: Option<&dyn Source<FsmStatus>>,
) -> Waited {
    wait_until(CHAIN_TIMEOUT, || {
        frames.receivers() > 0 && acks.is_none_or(|a| a.senders() > 0)
    })
}

/// The sensor process's serve loop. Paced (no `acks`), a tick every `period` and nothing else: a
/// paced sensor does not subscribe to the FSM's statuses, which spares it a wake-up and the FSM a
/// notification per frame. In lock-step, the FSM's statuses and a deadline of [`ACK_TIMEOUT`].
pub fn sensor_loop<'a, H: Receive<FsmStatus>>(
    acks: Option<&'a dyn Source<FsmStatus>>,
    period: Duration,
) -> Serve<'a, H> {
    match acks {
        None => Serve::new().interval(period),
        Some(acks) => Serve::new().input(acks).deadline(ACK_TIMEOUT),
    }
}

/// When the next frame goes out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// One frame per tick of the serve loop's interval (the session's frame period).
    Paced,
    /// The next frame once the FSM's status of the last one is back, or after [`ACK_TIMEOUT`] (the
    /// serve loop's deadline).
    LockStep,
}

/// Publishes one session's frames, stamped with a stream id of this run and the time each goes
/// out, and stops after the last (in lock-step, once its status is back or timed out).
#[derive(Debug)]
pub struct SensorHandler<'a, F> {
    frames: &'a [Frame],
    stream: u64,
    pacing: Pacing,
    next: usize,
    total: usize,
    out: F,
}

impl<'a, F: Publish<SensorFrame>> SensorHandler<'a, F> {
    /// The frames of one session as the stream `stream`, an id of this run (a new value starts a
    /// new stream for the predictor).
    pub fn new(frames: &'a [Frame], stream: u64, pacing: Pacing, out: F) -> Self {
        Self {
            frames,
            stream,
            pacing,
            next: 0,
            total: frames.len(),
            out,
        }
    }

    /// Sends `total` frames in all, starting the session over after its last frame as often as it
    /// takes (a benchmark's long stream; the frame numbers go on counting). Both ends of a
    /// session are at rest, so the seam is a pause like any other.
    pub fn cycled(mut self, total: usize) -> Self {
        self.total = if self.frames.is_empty() { 0 } else { total };
        self
    }

    /// Frames sent so far.
    pub fn sent(&self) -> usize {
        self.next
    }

    /// Where the frames went.
    pub fn output(&self) -> &F {
        &self.out
    }

    /// Sends the next frame, if any is left; stops when none is.
    fn send_next(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        if self.next >= self.total {
            return Ok(Flow::Stop);
        }
        let values = &self.frames[self.next % self.frames.len()];
        let origin = FrameOrigin {
            stamp: Stamp {
                stream: self.stream,
                seq: self.next as u64,
            },
            t_sensor_ns: now_ns,
        };
        self.out.publish(SensorFrame::new(origin, *values))?;
        self.next += 1;
        Ok(if self.pacing == Pacing::Paced && self.next == self.total {
            Flow::Stop
        } else {
            Flow::Continue
        })
    }
}

impl<F> Ports for SensorHandler<'_, F> {
    const PUBLISHES: &'static [&'static str] = &[SensorFrame::NAME];
    const SUBSCRIBES: &'static [&'static str] = &[FsmStatus::NAME];
}

impl<F: Publish<SensorFrame>> Handler for SensorHandler<'_, F> {
    fn start(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        match self.pacing {
            Pacing::LockStep => self.send_next(now_ns),
            Pacing::Paced => Ok(Flow::Continue),
        }
    }

    fn tick(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        match self.pacing {
            Pacing::Paced => self.send_next(now_ns),
            Pacing::LockStep => Ok(Flow::Continue),
        }
    }

    /// No status for [`ACK_TIMEOUT`]: the frame was rejected or lost; go on.
    fn silence(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        match self.pacing {
            Pacing::LockStep => self.send_next(now_ns),
            Pacing::Paced => Ok(Flow::Continue),
        }
    }
}

impl<F: Publish<SensorFrame>> Receive<FsmStatus> for SensorHandler<'_, F> {
    fn receive(&mut self, status: &FsmStatus, now_ns: u64) -> Result<Flow, TransportError> {
        let acked = status.stream == self.stream
            && status
                .seq
                .checked_add(1)
                .is_some_and(|n| n >= self.next as u64);
        if self.pacing == Pacing::LockStep && acked {
            self.send_next(now_ns)
        } else {
            Ok(Flow::Continue)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(n: usize) -> Vec<Frame> {
        (0..n)
            .map(|i| {
                let mut f = [0.0; 28];
                f[0] = i as f64;
                f
            })
            .collect()
    }

    fn status_of(frame: &SensorFrame) -> FsmStatus {
        FsmStatus::new(frame.origin(), 0, &reachcast_tests::resting_step())
    }

    #[test]
    fn paced_sends_one_frame_per_tick_and_stops_after_the_last() {
        let frames = frames(3);
        let mut sut = SensorHandler::new(&frames, 9, Pacing::Paced, Vec::new());
        assert_eq!(sut.start(0).unwrap(), Flow::Continue);
        assert!(sut.output().is_empty());
        assert_eq!(sut.tick(10).unwrap(), Flow::Continue);
        assert_eq!(sut.silence(15).unwrap(), Flow::Continue);
        let ack = status_of(&sut.output()[0]);
        assert_eq!(sut.receive(&ack, 16).unwrap(), Flow::Continue);
        assert_eq!(sut.tick(20).unwrap(), Flow::Continue);
        assert_eq!(sut.tick(30).unwrap(), Flow::Stop);
        let sent = sut.output();
        assert_eq!(sent.iter().map(|f| f.seq).collect::<Vec<_>>(), [0, 1, 2]);
        assert_eq!(
            sent.iter().map(|f| f.t_sensor_ns).collect::<Vec<_>>(),
            [10, 20, 30]
        );
        assert!(sent.iter().all(|f| f.stream == 9));
        assert_eq!(sent[2].values[0], 2.0);
    }

    #[test]
    fn a_cycled_session_starts_over_and_numbers_on() {
        let frames = frames(3);
        let mut sut = SensorHandler::new(&frames, 9, Pacing::Paced, Vec::new()).cycled(7);
        let flows: Vec<Flow> = (0..7).map(|t| sut.tick(t).unwrap()).collect();
        assert_eq!(flows[..6], [Flow::Continue; 6]);
        assert_eq!(flows[6], Flow::Stop);
        let sent = sut.output();
        assert_eq!(
            sent.iter().map(|f| f.seq).collect::<Vec<_>>(),
            [0, 1, 2, 3, 4, 5, 6]
        );
        assert_eq!(
            sent.iter().map(|f| f.values[0]).collect::<Vec<_>>(),
            [0.0, 1.0, 2.0, 0.0, 1.0, 2.0, 0.0]
        );
        let mut empty = SensorHandler::new(&[], 9, Pacing::Paced, Vec::new()).cycled(7);
        assert_eq!(empty.tick(0).unwrap(), Flow::Stop);
    }

    #[test]
    fn lock_step_waits_for_the_status_of_the_last_frame_or_its_timeout() {
        let frames = frames(3);
        let mut sut = SensorHandler::new(&frames, 9, Pacing::LockStep, Vec::new());
        assert_eq!(sut.start(0).unwrap(), Flow::Continue);
        assert_eq!(sut.sent(), 1);
        // Ticks and statuses of another stream or an older frame do not move it on.
        assert_eq!(sut.tick(1).unwrap(), Flow::Continue);
        let mut other = status_of(&sut.output()[0]);
        other.stream = 8;
        sut.receive(&other, 2).unwrap();
        assert_eq!(sut.sent(), 1);
        let ack = status_of(&sut.output()[0]);
        sut.receive(&ack, 3).unwrap();
        assert_eq!(sut.sent(), 2);
        sut.receive(&ack, 4).unwrap();
        assert_eq!(sut.sent(), 2, "a repeated status sends nothing");
        // Frame 1 was rejected: no status; the timeout sends frame 2.
        assert_eq!(sut.silence(5).unwrap(), Flow::Continue);
        assert_eq!(sut.sent(), 3);
        let last = status_of(&sut.output()[2]);
        assert_eq!(sut.receive(&last, 6).unwrap(), Flow::Stop);
        assert_eq!(sut.sent(), 3);
    }
}
