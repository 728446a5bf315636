//! The dashboard server's answers, read: what the driver asks the controller at bring-up and how
//! it decides the robot is ready. A robot is ready when it is powered with its brakes released
//! (`RUNNING`), its safety status is `NORMAL`, and, on an e-Series, the pendant has put it in
//! remote control; a CB3 has no remote mode and does not understand the question.

/// The dashboard server's port.
pub const PORT: u16 = 29999;

/// What a dashboard server says first.
pub const GREETING: &str = "Connected: Universal Robots Dashboard Server";

/// The questions asked at bring-up, in the order [`Readiness::read`] takes their answers.
pub const QUESTIONS: [&str; 4] = [
    "robotmode",
    "safetystatus",
    "programState",
    "is in remote control",
];

/// Why the robot is not ready; each says what to do on the pendant.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NotReady {
    /// Not powered, or its brakes are on.
    #[error("robot mode is {0}: power the arm on and release its brakes on the pendant")]
    Mode(String),
    /// A safety stop holds it.
    #[error("safety status is {0}: clear the stop on the pendant")]
    Safety(String),
    /// The pendant has it in local control.
    #[error("the robot is in local control: switch the pendant to remote control")]
    Local,
    /// A program of the pendant's runs or is paused: the driver would abort it.
    #[error("program {0:?} is running on the controller: stop it on the pendant")]
    Busy(String),
    /// An answer the driver cannot read.
    #[error("the dashboard answered {answer:?} to {question:?}")]
    Unreadable {
        /// The question.
        question: &'static str,
        /// What it said.
        answer: String,
    },
}

/// A robot ready for the driver.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Readiness {
    /// A program of this driver's still playing, left by a driver that died mid-move: the new
    /// driver stops it before anything else, since nothing supervises it any more.
    pub orphan: Option<String>,
}

/// The prefix of every program the driver sends ([`crate::urscript`]).
pub const PROGRAM_PREFIX: &str = "reachcast_";

impl Readiness {
    /// Reads the answers to [`QUESTIONS`], in their order.
    pub fn read(answers: &[String; 4]) -> Result<Self, NotReady> {
        let [mode, safety, program, remote] = answers.each_ref().map(|a| a.trim());
        let unreadable = |question: &'static str, answer: &str| NotReady::Unreadable {
            question,
            answer: answer.into(),
        };
        let mode = mode
            .strip_prefix("Robotmode: ")
            .ok_or_else(|| unreadable(QUESTIONS[0], mode))?;
        if mode != "RUNNING" {
            return Err(NotReady::Mode(mode.into()));
        }
        let safety = safety
            .strip_prefix("Safetystatus: ")
            .ok_or_else(|| unreadable(QUESTIONS[1], safety))?;
        if safety != "NORMAL" {
            return Err(NotReady::Safety(safety.into()));
        }
        match remote {
            "true" => {}
            "false" => return Err(NotReady::Local),
            // A CB3: no remote mode to be in.
            r if r.starts_with("could not understand") => {}
            r => return Err(unreadable(QUESTIONS[3], r)),
        }
        let (state, name) = program.split_once(' ').unwrap_or((program, ""));
        // A paused program would be aborted by the driver's first one, as a playing one would.
        let orphan = match state {
            "STOPPED" => None,
            "PLAYING" | "PAUSED" if name.starts_with(PROGRAM_PREFIX) => Some(name.to_string()),
            "PLAYING" | "PAUSED" => return Err(NotReady::Busy(name.into())),
            _ => return Err(unreadable(QUESTIONS[2], program)),
        };
        Ok(Self { orphan })
    }
}
