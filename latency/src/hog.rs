//! A bounded CPU hog: one thread pinned to the machine's last CPU, spinning on arithmetic until it
//! is dropped or its time is up, so a benchmark measures the chain with the other core loaded
//! and can never leave a core burning behind it. [`Affinity`] keeps the processes started meanwhile
//! off the hog's CPU — "the other core loaded" then means what it says, rather than a chain process
//! queued behind the hog for a scheduler slice (~4 ms) now and then — and the benchmark's own
//! polling on it, away from the chain.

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

/// Keeps CPUs from idling: one thread per CPU but the hog's, pinned there, spinning at idle
/// priority (`SCHED_IDLE`), so any runnable process takes the CPU at once and a message never waits
/// for a CPU to wake from idle — on this machine's virtual CPUs, ~20 µs a hop when paced. What
/// `idle=poll` or the cpuidle haltpoll governor does for a control PC's chain cores. Bounded like
/// the hog, and stopped when dropped.
#[derive(Debug)]
pub struct Warm {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<u64>>,
}

impl Warm {
    /// Spinners on every CPU this process may use but `hog`, for at most `limit`.
    pub fn start(hog: Option<usize>, limit: Duration) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let this = nix::unistd::Pid::from_raw(0);
        let cpus: Vec<usize> = nix::sched::sched_getaffinity(this).map_or_else(
            |_| Vec::new(),
            |set| {
                (0..nix::sched::CpuSet::count())
                    .filter(|&i| set.is_set(i).unwrap_or(false) && Some(i) != hog)
                    .collect()
            },
        );
        let threads = cpus
            .into_iter()
            .map(|cpu| {
                let flag = Arc::clone(&stop);
                std::thread::spawn(move || {
                    use thread_priority::unix::{
                        NormalThreadSchedulePolicy, ThreadSchedulePolicy,
                        set_thread_priority_and_policy, thread_native_id,
                    };
                    pin_to(cpu);
                    // Without SCHED_IDLE a spinner would compete with the chain: it does not run.
                    if set_thread_priority_and_policy(
                        thread_native_id(),
                        thread_priority::ThreadPriority::Min,
                        ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle),
                    )
                    .is_err()
                    {
                        return 0;
                    }
                    let until = Instant::now() + limit;
                    let mut rounds = 0u64;
                    while !flag.load(Ordering::Relaxed) && Instant::now() < until {
                        std::hint::spin_loop();
                        rounds += 1;
                    }
                    rounds
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for Warm {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

/// While it lives, the calling thread — and every process it starts, which inherits its affinity —
/// runs on the CPUs it names; dropping it restores the affinity the thread had.
#[derive(Debug)]
pub struct Affinity {
    before: Option<nix::sched::CpuSet>,
}

impl Affinity {
    /// Keeps the calling thread off `cpu`; a machine with no other CPU, or a failing call, leaves
    /// it as it was.
    pub fn away_from(cpu: usize) -> Self {
        Self::on(|i| i != cpu)
    }

    /// Keeps the calling thread on `cpu` alone, if it may run there.
    pub fn only(cpu: usize) -> Self {
        Self::on(|i| i == cpu)
    }

    fn on(allowed: impl Fn(usize) -> bool) -> Self {
        let this = nix::unistd::Pid::from_raw(0);
        let Ok(before) = nix::sched::sched_getaffinity(this) else {
            return Self { before: None };
        };
        let mut set = nix::sched::CpuSet::new();
        let mut any = false;
        for i in (0..nix::sched::CpuSet::count()).filter(|&i| allowed(i)) {
            if before.is_set(i).unwrap_or(false) && set.set(i).is_ok() {
                any = true;
            }
        }
        let pinned = any && nix::sched::sched_setaffinity(this, &set).is_ok();
        Self {
            before: pinned.then_some(before),
        }
    }

    /// Whether the thread was moved.
    pub fn moved(&self) -> bool {
        self.before.is_some()
    }
}

impl Drop for Affinity {
    fn drop(&mut self) {
        if let Some(before) = &self.before {
            let _ = nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), before);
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

    #[test]
    fn warming_spins_on_every_cpu_but_the_hogs_and_stops_when_dropped() {
        let mut sut = Warm::start(Some(usize::MAX), Duration::from_millis(100));
        let threads = std::mem::take(&mut sut.threads);
        assert_eq!(
            threads.len(),
            std::thread::available_parallelism().unwrap().get()
        );
        let rounds: Vec<u64> = threads.into_iter().map(|t| t.join().unwrap()).collect();
        assert!(rounds.iter().all(|&r| r > 0), "{rounds:?}");
        let dropped = Instant::now();
        drop(Warm::start(None, Duration::from_secs(3600)));
        assert!(dropped.elapsed() < Duration::from_secs(5));
    }

    #[test]
    fn a_thread_kept_away_from_a_cpu_runs_elsewhere_and_returns_after() {
        let this = nix::unistd::Pid::from_raw(0);
        std::thread::spawn(move || {
            let before = nix::sched::sched_getaffinity(this).unwrap();
            let cpus = (0..nix::sched::CpuSet::count())
                .filter(|&i| before.is_set(i).unwrap())
                .collect::<Vec<_>>();
            let last = *cpus.last().unwrap();
            let away = Affinity::away_from(last);
            let during = nix::sched::sched_getaffinity(this).unwrap();
            if cpus.len() > 1 {
                assert!(away.moved());
                assert!(!during.is_set(last).unwrap());
                assert!(during.is_set(cpus[0]).unwrap());
            } else {
                assert!(!away.moved(), "a single CPU is left alone");
            }
            drop(away);
            let after = nix::sched::sched_getaffinity(this).unwrap();
            assert!(cpus.iter().all(|&i| after.is_set(i).unwrap()));
            let only = Affinity::only(last);
            let during = nix::sched::sched_getaffinity(this).unwrap();
            assert!(during.is_set(last).unwrap());
            assert!(cpus.len() == 1 || !during.is_set(cpus[0]).unwrap());
            drop(only);
        })
        .join()
        .unwrap();
    }
}
