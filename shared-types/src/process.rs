//! How every reachcast process reports (repeated warnings, its end) and the options every pipeline
//! process takes (its transport, its probe).

use std::process::ExitCode;

use crate::probe::{Probe, ProbeError};
use crate::serve::{Ended, Handler, Serve};
use crate::transport::{TransportError, now_ns};

/// Prints a failed process's error as `name: error: …` (its `Display`, which names cause and place)
/// and turns the result into the exit code: 0, or 1 on error.
pub fn exit_code<E: core::fmt::Display>(name: &str, result: Result<(), E>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// A repeated warning printed the first few times and then every thousandth, so a stream of bad
/// input is visible without flooding the log.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Throttle {
    occurrences: u64,
}

impl Throttle {
    /// Counts one occurrence and prints `message()` (with the count) if this one is shown.
    pub fn warn(&mut self, message: impl FnOnce() -> String) {
        self.occurrences += 1;
        if self.occurrences <= 5 || self.occurrences.is_multiple_of(1000) {
            eprintln!("{} (occurrence {})", message(), self.occurrences);
        }
    }

    /// Occurrences so far.
    pub fn occurrences(&self) -> u64 {
        self.occurrences
    }
}

/// How a process's messages travel, and whether it measures them: the options every pipeline
/// process takes.
#[derive(Debug, Clone, PartialEq, Eq, clap::Args)]
pub struct WireArgs {
    /// How messages travel: iceoryx2 shared memory, or Unix datagram sockets (the same structs;
    /// for comparison).
    #[arg(long, value_enum, default_value_t = Transport::Iceoryx2)]
    pub transport: Transport,
    /// Spin this many µs for a message before each blocking wait and around the time each input's
    /// next message is due (at most 1000; iceoryx2 only): spares the wake-up of a message that
    /// follows closely or comes on schedule, and holds a core meanwhile.
    #[arg(long, value_name = "US")]
    pub spin_us: Option<u64>,
    /// Record the latencies of every message and wake-up into an HDR interval log in this folder
    /// (`<process>-<pid>.hlog`).
    #[arg(long, value_name = "DIR")]
    pub probe: Option<std::path::PathBuf>,
}

/// A pipeline transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// iceoryx2 shared memory with event notifications.
    Iceoryx2,
    /// Unix datagram sockets ([`crate::uds`]).
    Uds,
}

impl WireArgs {
    /// The spin before each blocking wait, if any.
    pub fn spin(&self) -> Option<core::time::Duration> {
        self.spin_us.map(core::time::Duration::from_micros)
    }

    /// The probe of process `name`, if latencies are recorded.
    pub fn probe(&self, name: &str) -> Result<Option<Probe>, ProbeError> {
        self.probe
            .as_deref()
            .map(|dir| Probe::create(dir, name, now_ns()))
            .transpose()
    }

    /// Serves `handler` as these options say: spinning before each blocking wait if asked, and
    /// recording into the probe of process `name` if asked, whose log is finished (its last
    /// interval and the process's CPU time) when serving ends.
    pub fn run<H: Handler>(
        &self,
        name: &str,
        serve: Serve<'_, H>,
        handler: &mut H,
    ) -> Result<Ended, TransportError> {
        let mut probe = self.probe(name)?;
        let ended = serve.spin(self.spin()).probe(probe.as_mut()).run(handler)?;
        if let Some(probe) = probe {
            probe.finish(now_ns())?;
        }
        Ok(ended)
    }
}
