//! The sensor process's handler for a simulated subject who follows the recorder's cues: a frame
//! every tick, and a movement after each cue to reach or to go home.

use reachcast_datasets::record::{Prompt, Scheduled};
use reachcast_datasets::simulate::cued::{CuedSubject, Goal};
use reachcast_motion::online::Stamp;
use reachcast_shared_types::messages::{Cue, SensorFrame};
use reachcast_shared_types::seam::FrameOrigin;
use reachcast_shared_types::serve::{Flow, Handler, Ports, Publish, Receive};
use reachcast_shared_types::transport::{Topic, TransportError};

/// Publishes the frames of a [`CuedSubject`], one per tick, until the process is stopped; a cue
/// that does not decode or names a target the subject does not have is reported and not followed.
#[derive(Debug)]
pub struct CuedSensorHandler<F> {
    subject: CuedSubject,
    stream: u64,
    out: F,
}

impl<F: Publish<SensorFrame>> CuedSensorHandler<F> {
    /// `subject`'s frames as the stream `stream`.
    pub fn new(subject: CuedSubject, stream: u64, out: F) -> Self {
        Self {
            subject,
            stream,
            out,
        }
    }

    /// The subject, with the movements it made.
    pub fn subject(&self) -> &CuedSubject {
        &self.subject
    }

    /// Where the frames went.
    pub fn output(&self) -> &F {
        &self.out
    }
}

impl<F> Ports for CuedSensorHandler<F> {
    const PUBLISHES: &'static [&'static str] = &[SensorFrame::NAME];
    const SUBSCRIBES: &'static [&'static str] = &[Cue::NAME];
}

impl<F: Publish<SensorFrame>> Handler for CuedSensorHandler<F> {
    fn tick(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        let origin = FrameOrigin {
            stamp: Stamp {
                stream: self.stream,
                seq: self.subject.frames() as u64,
            },
            t_sensor_ns: now_ns,
        };
        let values = self.subject.next_frame();
        self.out.publish(SensorFrame::new(origin, values))?;
        Ok(Flow::Continue)
    }
}

impl<F: Publish<SensorFrame>> Receive<Cue> for CuedSensorHandler<F> {
    fn receive(&mut self, cue: &Cue, _now_ns: u64) -> Result<Flow, TransportError> {
        let goal = match Scheduled::try_from(cue).map(|s| s.prompt) {
            Ok(Prompt::Go { target }) => Goal::Target(target),
            Ok(Prompt::Home) => Goal::Home,
            Ok(Prompt::Ready { .. } | Prompt::Done) => return Ok(Flow::Continue),
            Err(e) => {
                eprintln!("sensor: a cue not followed: {e}");
                return Ok(Flow::Continue);
            }
        };
        if let Err(e) = self.subject.cue(goal) {
            eprintln!("sensor: a cue not followed: {e}");
        }
        Ok(Flow::Continue)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cue(prompt: Prompt) -> Cue {
        Cue::new(&Scheduled {
            frame: 0,
            trial: 0,
            prompt,
        })
    }

    #[test]
    fn a_frame_per_tick_and_a_movement_per_cue_to_move() {
        let mut sut = CuedSensorHandler::new(CuedSubject::new(2, 4).unwrap(), 5, Vec::new());
        for t in 0..3 {
            assert_eq!(sut.tick(t).unwrap(), Flow::Continue);
        }
        let ready = cue(Prompt::Ready {
            target: 1,
            seconds: 1,
        });
        sut.receive(&ready, 3).unwrap();
        assert!(
            sut.subject().moves().is_empty(),
            "a countdown moves nothing"
        );
        sut.receive(&cue(Prompt::Go { target: 1 }), 3).unwrap();
        sut.receive(&cue(Prompt::Go { target: 6 }), 3).unwrap();
        sut.receive(&cue(Prompt::Home), 3).unwrap();
        let goals: Vec<Goal> = sut.subject().moves().iter().map(|m| m.goal).collect();
        assert_eq!(goals, [Goal::Target(1), Goal::Home]);
        assert!(sut.subject().moves().iter().all(|m| m.cued == 3));
        let sent = sut.output();
        assert_eq!(sent.iter().map(|f| f.seq).collect::<Vec<_>>(), [0, 1, 2]);
        assert!(sent.iter().all(|f| f.stream == 5));
        assert_eq!(sent[2].t_sensor_ns, 2);
    }
}
