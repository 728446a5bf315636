//! The floor under any chain of processes on this machine: a timestamp passed through `--hops`
//! processes by pipes and nothing else — no iceoryx2, no model, no probe — sent every `--gap-us`
//! (10 000: the session's 100 Hz). What it prints is the least a paced chain of that many hops can
//! take here, for processes that block (`read`) or that spin (non-blocking `read`, yielding).
//!
//! ```text
//! taskset -c 0 cargo run --release -p reachcast-latency --example relay_floor -- --hops 3
//! taskset -c 0 cargo run --release -p reachcast-latency --example relay_floor -- --hops 3 --spin
//! ```
//! (`taskset -c 0`: every process on one CPU, as the chain runs with the other core loaded.)

use std::io::{Read, Write};
use std::os::fd::AsFd;
use std::process::{Command, Stdio};
use std::time::Duration;

use clap::Parser;
use nix::fcntl::{FcntlArg, OFlag, fcntl};
use reachcast_shared_types::transport::now_ns;

#[derive(Parser, Debug)]
struct Args {
    /// Processes a timestamp passes through after its sender.
    #[arg(long, default_value_t = 3)]
    hops: usize,
    /// Between two timestamps, µs.
    #[arg(long, default_value_t = 10_000)]
    gap_us: u64,
    /// Timestamps sent.
    #[arg(long, default_value_t = 2_000)]
    count: usize,
    /// Relays spin on a non-blocking read, yielding, instead of blocking.
    #[arg(long)]
    spin: bool,
    /// Internal: run as relay (`relay`) or as the last process (`sink`).
    #[arg(long, hide = true)]
    role: Option<String>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    match args.role.as_deref() {
        Some("relay") => relay(args.spin, false),
        Some("sink") => relay(args.spin, true),
        _ => send(&args),
    }
}

/// Starts the relays and the sink, piped one into the next, and sends them timestamps.
fn send(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let exe = std::env::current_exe()?;
    let mut children = Vec::new();
    let mut upstream: Option<std::process::ChildStdout> = None;
    let mut first_stdin = None;
    for k in 0..args.hops.max(1) {
        let last = k + 1 == args.hops.max(1);
        let mut command = Command::new(&exe);
        command
            .arg("--role")
            .arg(if last { "sink" } else { "relay" });
        if args.spin {
            command.arg("--spin");
        }
        command.stdin(match upstream.take() {
            Some(out) => Stdio::from(out),
            None => Stdio::piped(),
        });
        command.stdout(if last {
            Stdio::inherit()
        } else {
            Stdio::piped()
        });
        let mut child = command.spawn()?;
        if k == 0 {
            first_stdin = child.stdin.take();
        }
        upstream = child.stdout.take();
        children.push(child);
    }
    let mut out = first_stdin.ok_or("no pipe to the first relay")?;
    for _ in 0..args.count {
        std::thread::sleep(Duration::from_micros(args.gap_us));
        out.write_all(&now_ns().to_le_bytes())?;
    }
    drop(out);
    for mut child in children {
        child.wait()?;
    }
    Ok(())
}

/// Passes every timestamp on; the sink instead keeps how old each is, and prints the percentiles.
fn relay(spin: bool, sink: bool) -> Result<(), Box<dyn std::error::Error>> {
    let mut input = std::io::stdin().lock();
    if spin {
        let flags = OFlag::from_bits_truncate(fcntl(input.as_fd(), FcntlArg::F_GETFL)?);
        fcntl(input.as_fd(), FcntlArg::F_SETFL(flags | OFlag::O_NONBLOCK))?;
    }
    let mut output = std::io::stdout().lock();
    let mut ages = Vec::new();
    let mut stamp = [0u8; 8];
    loop {
        match input.read_exact(&mut stamp) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::yield_now();
                continue;
            }
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(e.into()),
        }
        if sink {
            ages.push(now_ns().saturating_sub(u64::from_le_bytes(stamp)));
        } else {
            output.write_all(&stamp)?;
            output.flush()?;
        }
    }
    if sink && !ages.is_empty() {
        ages.sort_unstable();
        let at = |q: f64| ages[((ages.len() - 1) as f64 * q) as usize] as f64 / 1e3;
        println!(
            "{} timestamps, {}: sender → last process p50 {:.1} µs, p90 {:.1}, p99 {:.1}, max {:.1}",
            ages.len(),
            if spin { "spinning" } else { "blocking" },
            at(0.5),
            at(0.9),
            at(0.99),
            at(1.0)
        );
    }
    Ok(())
}
