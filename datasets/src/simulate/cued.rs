//! A simulated subject who reaches when told: the person of [`simulate_subject`]'s subject 0 for
//! a seed, with the armbands put on for a session of their own, who rests until a cue, then moves
//! to the cued target (or home) after a human reaction time. What a recorder's cues drive when no
//! armband is worn, so the record → train → run loop runs end to end on the simulator.
//!
//! [`simulate_subject`]: super::simulate_subject

use std::ops::Range;

use rand::RngExt;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use reachcast_motion::Frame;

use super::arm::Vec2;
use super::{
    Body, FRAME_RATE_HZ, Person, Phase, SimulateError, Stretch, Timeline, bow, near_home,
    target_from,
};

/// Reaction time to a cue that names one of several targets (a choice reaction), s: normal with
/// this mean and standard deviation, clipped to [`REACTION_RANGE_S`].
pub const REACTION_S: (f64, f64) = (0.35, 0.05);

/// The shortest and longest reaction, s. The shortest is longer than the EMG's lead on the
/// movement plus a difference step, so a cue never changes what a frame already sent measured.
pub const REACTION_RANGE_S: Range<f64> = 0.2..0.6;

/// Where a movement goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Goal {
    /// The target of this class.
    Target(usize),
    /// Back home.
    Home,
}

/// A cue the subject cannot follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("target {class} of a subject who reaches to {classes} targets")]
pub struct NoSuchTarget {
    /// The class cued.
    pub class: usize,
    /// The subject's targets.
    pub classes: usize,
}

/// A movement the subject made or is making, in frames.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Move {
    /// Where it went.
    pub goal: Goal,
    /// The frame of the cue that caused it.
    pub cued: usize,
    /// Its frames, from the onset of the hand's motion.
    pub frames: Range<usize>,
}

/// A subject who follows cues; see the module's documentation.
#[derive(Debug, Clone)]
pub struct CuedSubject {
    person: Person,
    body: Body,
    rng: Xoshiro256PlusPlus,
    classes: usize,
    /// What the hand has done and is yet to do, ending with an open rest where it last went.
    timeline: Timeline,
    at: Vec2,
    moves: Vec<Move>,
    frame: usize,
}

impl CuedSubject {
    /// Subject 0 of the population of `seed`, reaching to `classes` targets (4 or 8), at rest at
    /// home.
    pub fn new(seed: u64, classes: usize) -> Result<Self, SimulateError> {
        if classes != 4 && classes != 8 {
            return Err(SimulateError::Classes(classes));
        }
        let (person, mut rng) = Person::of(0, seed);
        // A stream of draws of its own, 2¹⁹² steps on: none of the seed's simulated sessions
        // shares its strap, noise or movements.
        rng.long_jump();
        let person = person.restrapped(&mut rng);
        let body = Body::new(person.clone(), &mut rng);
        let at = person.home;
        let mut subject = Self {
            person,
            body,
            rng,
            classes,
            timeline: Timeline {
                t: 0.0,
                stretches: Vec::new(),
            },
            at,
            moves: Vec::new(),
            frame: 0,
        };
        subject.rest_from_now_on();
        Ok(subject)
    }

    /// The next frame, 1 / [`FRAME_RATE_HZ`] after the last.
    pub fn next_frame(&mut self) -> Frame {
        let frame = self.body.frame(
            self.frame,
            &self.timeline.stretches,
            f64::INFINITY,
            &mut self.rng,
        );
        self.frame += 1;
        frame
    }

    /// Frames made so far: the index of the next.
    pub fn frames(&self) -> usize {
        self.frame
    }

    /// The movements so far, and those cued but not yet begun, in time order.
    pub fn moves(&self) -> &[Move] {
        &self.moves
    }

    /// A cue, now (at the next frame): the subject reacts, after a reaction time and once any
    /// movement under way is over, with a minimum-jerk movement to `goal`. Returns the frames the
    /// movement will take.
    pub fn cue(&mut self, goal: Goal) -> Result<Range<usize>, NoSuchTarget> {
        let to = match goal {
            Goal::Target(class) if class >= self.classes => {
                return Err(NoSuchTarget {
                    class,
                    classes: self.classes,
                });
            }
            // The targets are fixed on the bench, laid out around the home point.
            Goal::Target(class) => {
                target_from(self.person.home, class, self.classes, &mut self.rng)
            }
            Goal::Home => near_home(self.person.home, &mut self.rng),
        };
        let (mean, sd) = REACTION_S;
        let reaction = Normal::new(mean, sd)
            .expect("σ > 0")
            .sample(&mut self.rng)
            .clamp(REACTION_RANGE_S.start, REACTION_RANGE_S.end);
        let now = self.frame as f64 / FRAME_RATE_HZ;
        // The open rest ends at the onset, which is after the hand last came to rest.
        self.timeline.stretches.pop();
        let onset = now.max(self.timeline.t) + reaction;
        let at = self.at;
        self.timeline.push(
            onset - self.timeline.t,
            Phase::Rest {
                at,
                isometric: None,
            },
        );
        let seconds = self.person.duration_s * self.rng.random_range(0.9..1.1);
        let curvature = bow(self.person.curvature_m, &mut self.rng);
        let frames = self
            .timeline
            .movement(at, to, seconds, curvature, &mut self.rng);
        self.at = to;
        self.rest_from_now_on();
        self.moves.push(Move {
            goal,
            cued: self.frame,
            frames: frames.clone(),
        });
        Ok(frames)
    }

    /// An open rest where the hand last went: the end of the timeline until the next cue.
    fn rest_from_now_on(&mut self) {
        self.timeline.stretches.push(Stretch {
            start: self.timeline.t,
            end: f64::INFINITY,
            phase: Phase::Rest {
                at: self.at,
                isometric: None,
            },
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gyro_energy(frame: &Frame) -> f64 {
        use reachcast_motion::Armband;
        Armband::ALL
            .iter()
            .map(|b| frame[b.gyro()].iter().map(|v| v * v).sum::<f64>())
            .sum()
    }

    #[test]
    fn rests_until_cued_then_moves_after_a_reaction_time() {
        let mut sut = CuedSubject::new(3, 4).unwrap();
        let rest: Vec<Frame> = (0..300).map(|_| sut.next_frame()).collect();
        let moving = sut.cue(Goal::Target(2)).unwrap();
        let reaction = (moving.start - 300) as f64 / FRAME_RATE_HZ;
        assert!(
            REACTION_RANGE_S.contains(&reaction),
            "reaction {reaction} s"
        );
        let after: Vec<Frame> = (0..moving.end + 200 - 300)
            .map(|_| sut.next_frame())
            .collect();
        let peak_rest = rest[100..].iter().map(gyro_energy).fold(0.0, f64::max);
        let during = &after[moving.start - 300..moving.end - 300];
        let mean_moving = during.iter().map(gyro_energy).sum::<f64>() / during.len() as f64;
        assert!(
            mean_moving > 20.0 * peak_rest,
            "moving {mean_moving}, resting at most {peak_rest}"
        );
        let settled = &after[after.len() - 100..];
        assert!(settled.iter().map(gyro_energy).fold(0.0, f64::max) < 4.0 * peak_rest.max(1e-3));
        assert_eq!(
            sut.moves(),
            [Move {
                goal: Goal::Target(2),
                cued: 300,
                frames: moving
            }]
        );
    }

    #[test]
    fn a_cue_during_a_movement_waits_for_its_end_and_a_wrong_target_is_refused() {
        let mut sut = CuedSubject::new(3, 8).unwrap();
        let out = sut.cue(Goal::Target(7)).unwrap();
        let back = sut.cue(Goal::Home).unwrap();
        assert!(back.start > out.end, "{out:?} then {back:?}");
        assert_eq!(
            sut.cue(Goal::Target(8)),
            Err(NoSuchTarget {
                class: 8,
                classes: 8
            })
        );
        assert_eq!(sut.moves().len(), 2);
        assert!(CuedSubject::new(3, 5).is_err());
    }

    #[test]
    fn the_same_seed_and_cues_give_the_same_frames() {
        let run = || {
            let mut sut = CuedSubject::new(9, 4).unwrap();
            let mut frames = Vec::new();
            for (at, goal) in [(50, Goal::Target(1)), (250, Goal::Home)] {
                while sut.frames() < at {
                    frames.push(sut.next_frame());
                }
                sut.cue(goal).unwrap();
            }
            frames.extend((0..200).map(|_| sut.next_frame()));
            frames
        };
        assert_eq!(run(), run());
    }
}
