//! A bounded CPU hog: one thread pinned to the machine's last CPU, spinning on arithmetic until it
//! is dropped or its time is up, so a benchmark measures the chain with the other core loaded
//! and can never leave a core burning behind it.

use std::hint::black_box;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A running hog; dropping it stops it.
#[derive(Debug)]
pub struct Hog {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<u64>>,
    cpu: Option<usize>,
}

impl Hog {
    /// Starts a hog that stops by itself after `limit`.
    pub fn start(limit: Duration) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let cpu = std::thread::available_parallelism()
            .ok()
            .map(|n| n.get() - 1);
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            if let Some(cpu) = cpu {
                pin_to(cpu);
            }
            let until = Instant::now() + limit;
            let mut x = 1u64;
            let mut rounds = 0u64;
            while !flag.load(Ordering::Relaxed) && Instant::now() < until {
                for _ in 0..10_000 {
                    x = black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
                rounds += 1;
            }
            rounds
        });
        Self {
            stop,
            thread: Some(thread),
            cpu,
        }
    }

    /// The CPU it is pinned to, if pinning worked out.
    pub fn cpu(&self) -> Option<usize> {
        self.cpu
    }
}

impl Drop for Hog {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Pins the calling thread to `cpu`; a failure leaves it free (the hog still loads a core).
fn pin_to(cpu: usize) {
    let mut set = nix::sched::CpuSet::new();
    if set.set(cpu).is_ok() {
        let _ = nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hog_burns_a_core_and_stops_when_dropped_or_its_time_is_up() {
        let t0 = Instant::now();
        let mut sut = Hog::start(Duration::from_millis(200));
        let rounds = sut.thread.take().unwrap().join().unwrap();
        let ran = t0.elapsed();
        assert!(rounds > 0);
        assert!(ran >= Duration::from_millis(200), "{ran:?}");
        assert!(ran < Duration::from_secs(5), "{ran:?}");
        let dropped = Instant::now();
        drop(Hog::start(Duration::from_secs(3600)));
        assert!(dropped.elapsed() < Duration::from_secs(5));
    }
}
