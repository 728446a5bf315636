//! What a process records of the times its messages carry: HDR histograms, an interval log of
//! them, and its own CPU time.
//!
//! Durations are nanoseconds in HDR histograms (3 significant digits, 1 ns to 10 s), so a p99.9
//! over millions of steps costs a few hundred kilobytes and no sorting. A [`Probe`] keeps one
//! histogram per metric (`sensor-frame.hop`, `wake`, …) for the current second and writes it to
//! the process's interval log — the HdrHistogram V2 log format (`Tag=<metric>,<start>,<length>,
//! <max>,<base64 V2 deflate histogram>`), so HdrHistogram's own log processors and plotters read
//! it — once per second and when the process ends, with the process's CPU time from `/proc` beside
//! it ([`ProcessTimes`]). The metric names and what they measure are the serve loop's
//! ([`crate::serve`]).

use std::fmt;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use hdrhistogram::Histogram;
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};

/// The largest duration a [`Latency`] tells apart, ns: longer ones count as this.
pub const HIGHEST_NS: u64 = 10_000_000_000;

/// A latency histogram of one stage or hop.
#[derive(Debug, Clone)]
pub struct Latency {
    histogram: Histogram<u64>,
}

impl Default for Latency {
    fn default() -> Self {
        Self::new()
    }
}

impl Latency {
    /// An empty histogram covering 1 ns to 10 s.
    pub fn new() -> Self {
        Self {
            histogram: Histogram::new_with_bounds(1, HIGHEST_NS, 3).expect("valid bounds"),
        }
    }

    /// Records one duration (saturating at 10 s).
    pub fn record(&mut self, d: Duration) {
        self.record_ns(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
    }

    /// Records one duration in nanoseconds (saturating at 10 s).
    pub fn record_ns(&mut self, ns: u64) {
        self.histogram.saturating_record(ns.min(HIGHEST_NS));
    }

    /// Adds every duration of `other`.
    pub fn add(&mut self, other: &Latency) {
        self.histogram
            .add(&other.histogram)
            .expect("same bounds, and a u64 count does not overflow");
    }

    /// Number of recorded durations.
    pub fn count(&self) -> u64 {
        self.histogram.len()
    }

    /// The duration at quantile `q` (0-1).
    pub fn quantile(&self, q: f64) -> Duration {
        Duration::from_nanos(self.histogram.value_at_quantile(q))
    }

    /// The histogram itself.
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.histogram
    }

    /// A histogram read back from a log, re-bucketed to this type's bounds (values above 10 s
    /// count as 10 s).
    pub fn from_histogram(h: &Histogram<u64>) -> Self {
        let mut latency = Self::new();
        for v in h.iter_recorded() {
            latency.histogram.saturating_record_n(
                h.highest_equivalent(v.value_iterated_to()).min(HIGHEST_NS),
                v.count_at_value(),
            );
        }
        latency
    }

    /// The headline percentiles.
    pub fn summary(&self) -> Summary {
        Summary {
            count: self.count(),
            p50: self.quantile(0.5),
            p90: self.quantile(0.9),
            p99: self.quantile(0.99),
            p999: self.quantile(0.999),
            max: Duration::from_nanos(self.histogram.max()),
        }
    }

    fn reset(&mut self) {
        self.histogram.reset();
    }
}

/// Percentiles of a [`Latency`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Summary {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50: Duration,
    /// 90th percentile.
    pub p90: Duration,
    /// 99th percentile.
    pub p99: Duration,
    /// 99.9th percentile.
    pub p999: Duration,
    /// Largest.
    pub max: Duration,
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let us = |d: Duration| d.as_secs_f64() * 1e6;
        write!(
            f,
            "n={} p50={:.2}µs p90={:.2}µs p99={:.2}µs p99.9={:.2}µs max={:.2}µs",
            self.count,
            us(self.p50),
            us(self.p90),
            us(self.p99),
            us(self.p999),
            us(self.max)
        )
    }
}

/// One of a probe's metrics, as [`Probe::metric`] gave it out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Metric(usize);

/// Why a probe could not write its log.
#[derive(Debug, thiserror::Error)]
pub enum ProbeError {
    /// The log could not be created or written.
    #[error("latency log {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: io::Error,
    },
    /// A metric's name cannot be a log tag (it has a comma or white space).
    #[error("metric {0:?} cannot tag a log line: no commas or white space")]
    Name(String),
}

/// A process's latency recorder: histograms of its metrics, written as an interval log.
///
/// Recording is a histogram increment; writing an interval (serialising and compressing a dozen
/// histograms, a few milliseconds) is a thread's of its own at idle priority (`SCHED_IDLE`), which
/// runs only when the CPU has nothing else to do, so the process it measures never waits for it
/// — written inline, the writes alone raised the chain's p99 fivefold. The recorder hands the
/// writer the finished interval's histograms and takes back the set it emptied: two sets in all,
/// both made when the metrics are, so recording never allocates. While the writer is still busy with one interval, the next
/// goes on recording (it spans longer).
pub struct Probe {
    path: PathBuf,
    names: Vec<String>,
    metrics: Vec<Latency>,
    spare: Option<Vec<Latency>>,
    jobs: std::sync::mpsc::Sender<Job>,
    emptied: std::sync::mpsc::Receiver<Vec<Latency>>,
    writer: Option<std::thread::JoinHandle<Result<(), ProbeError>>>,
    started_ns: u64,
    interval_ns: u64,
    interval_start_ns: u64,
}

impl fmt::Debug for Probe {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Probe")
            .field("path", &self.path)
            .field("metrics", &self.metrics.len())
            .finish()
    }
}

/// What the writer thread is given.
enum Job {
    /// A metric was registered: the next index's tag.
    Metric(String),
    /// An interval to write, its histograms by metric index (they come back emptied).
    Interval {
        start: Duration,
        length: Duration,
        histograms: Vec<Latency>,
    },
    /// A comment line.
    Comment(String),
}

/// How long one interval of the log spans.
pub const INTERVAL: Duration = Duration::from_secs(1);

impl Probe {
    /// A probe logging to `<dir>/<process>-<pid>.hlog` (the folder is created), starting at
    /// `now_ns` (CLOCK_MONOTONIC).
    pub fn create(dir: &Path, process: &str, now_ns: u64) -> Result<Self, ProbeError> {
        let path = dir.join(format!("{process}-{}.hlog", std::process::id()));
        let io = |source| ProbeError::Io {
            path: path.clone(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        let mut log = BufWriter::new(File::create(&path).map_err(io)?);
        let mut serializer = V2DeflateSerializer::new();
        let wall = SystemTime::now();
        IntervalLogWriterBuilder::new()
            .add_comment(&format!(
                "reachcast {process} (pid {}): latencies in ns, one interval a second",
                std::process::id()
            ))
            .with_start_time(wall)
            .with_base_time(wall)
            .begin_log_with(&mut log, &mut serializer)
            .map_err(io)?;
        writeln!(
            log,
            "\"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\"Interval_Compressed_Histogram\""
        )
        .map_err(io)?;
        let (jobs, work) = std::sync::mpsc::channel();
        let (give_back, emptied) = std::sync::mpsc::channel();
        let writer_path = path.clone();
        let writer = std::thread::Builder::new()
            .name(format!("{process}-probe"))
            .spawn(move || write_log(&writer_path, log, serializer, &work, &give_back))
            .map_err(io)?;
        Ok(Self {
            path,
            names: Vec::new(),
            metrics: Vec::new(),
            spare: Some(Vec::new()),
            jobs,
            emptied,
            writer: Some(writer),
            started_ns: now_ns,
            interval_ns: INTERVAL.as_nanos() as u64,
            interval_start_ns: now_ns,
        })
    }

    /// The log's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Registers the metric called `name`, or finds it: a name without commas or white space.
    pub fn metric(&mut self, name: &str) -> Result<Metric, ProbeError> {
        if Tag::new(name).is_none() || name.is_empty() {
            return Err(ProbeError::Name(name.into()));
        }
        if let Some(i) = self.names.iter().position(|n| n == name) {
            return Ok(Metric(i));
        }
        self.send(Job::Metric(name.into()))?;
        self.names.push(name.into());
        self.metrics.push(Latency::new());
        if let Some(spare) = &mut self.spare {
            spare.push(Latency::new());
        }
        Ok(Metric(self.metrics.len() - 1))
    }

    /// Records `ns` into `metric`; allocation-free.
    pub fn record(&mut self, metric: Metric, ns: u64) {
        self.metrics[metric.0].record_ns(ns);
    }

    /// Hands the current interval to the writer if it is over at `now_ns` (a second has passed
    /// since it began) and the writer has an emptied set to give back.
    pub fn tick(&mut self, now_ns: u64) -> Result<(), ProbeError> {
        if now_ns.saturating_sub(self.interval_start_ns) < self.interval_ns {
            return Ok(());
        }
        // The second set, made with the metrics, then whichever the writer gave back.
        let Some(mut fresh) = self.spare.take().or_else(|| self.emptied.try_recv().ok()) else {
            // The writer is busy: this interval goes on.
            return Ok(());
        };
        fresh.resize_with(self.metrics.len(), Latency::new);
        std::mem::swap(&mut fresh, &mut self.metrics);
        self.hand_over(fresh, now_ns)
    }

    /// Writes the last interval and the process's CPU time, and closes the log once the writer
    /// is done.
    pub fn finish(mut self, now_ns: u64) -> Result<PathBuf, ProbeError> {
        let last = std::mem::take(&mut self.metrics);
        self.hand_over(last, now_ns)?;
        if let Ok(times) = ProcessTimes::of_self() {
            self.send(Job::Comment(format!("[ProcessTimes: {times}]")))?;
        }
        let writer = self.writer.take().expect("finish is called once");
        let (jobs, _) = std::sync::mpsc::channel();
        drop(std::mem::replace(&mut self.jobs, jobs));
        writer.join().map_err(|_| ProbeError::Io {
            path: self.path.clone(),
            source: io::Error::other("the log's writer panicked"),
        })??;
        Ok(self.path.clone())
    }

    fn hand_over(&mut self, histograms: Vec<Latency>, now_ns: u64) -> Result<(), ProbeError> {
        let start = Duration::from_nanos(self.interval_start_ns - self.started_ns);
        let length = Duration::from_nanos(now_ns.saturating_sub(self.interval_start_ns));
        self.interval_start_ns = now_ns;
        self.send(Job::Interval {
            start,
            length,
            histograms,
        })
    }

    fn send(&self, job: Job) -> Result<(), ProbeError> {
        self.jobs.send(job).map_err(|_| ProbeError::Io {
            path: self.path.clone(),
            source: io::Error::other("the log's writer has stopped"),
        })
    }
}

/// The writer thread: at idle priority, writes each interval it is given and gives the emptied
/// histograms back, until the probe hangs up.
fn write_log(
    path: &Path,
    mut log: BufWriter<File>,
    mut serializer: V2DeflateSerializer,
    work: &std::sync::mpsc::Receiver<Job>,
    give_back: &std::sync::mpsc::Sender<Vec<Latency>>,
) -> Result<(), ProbeError> {
    use thread_priority::unix::{
        NormalThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy,
        thread_native_id,
    };
    // Without SCHED_IDLE (another OS) the writer still works, at normal priority.
    let _ = set_thread_priority_and_policy(
        thread_native_id(),
        thread_priority::ThreadPriority::Min,
        ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle),
    );
    let io = |source| ProbeError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut names: Vec<String> = Vec::new();
    for job in work {
        match job {
            Job::Metric(name) => names.push(name),
            Job::Comment(text) => writeln!(log, "#{text}").map_err(io)?,
            Job::Interval {
                start,
                length,
                mut histograms,
            } => {
                let mut writer = IntervalLogWriterBuilder::new()
                    .begin_log_with(&mut log, &mut serializer)
                    .map_err(io)?;
                for (name, latency) in names.iter().zip(&mut histograms) {
                    if latency.count() == 0 {
                        continue;
                    }
                    writer
                        .write_histogram(latency.histogram(), start, length, Tag::new(name))
                        .map_err(|e| io(io::Error::other(e.to_string())))?;
                    latency.reset();
                }
                // Whole intervals on disk: a benchmark follows the log while the process runs.
                log.flush().map_err(io)?;
                let _ = give_back.send(histograms);
            }
        }
    }
    log.flush().map_err(io)
}

/// One interval of a [`ProbeLog`].
#[derive(Debug, Clone)]
pub struct Interval {
    /// The metric.
    pub metric: String,
    /// When it began, from the log's start.
    pub start: Duration,
    /// How long it spans.
    pub length: Duration,
    /// What it recorded.
    pub latency: Latency,
}

/// A probe's interval log read back.
#[derive(Debug, Clone)]
pub struct ProbeLog {
    /// The process, from the file's name (`<process>-<pid>.hlog`).
    pub process: String,
    /// Every interval, in the log's order.
    pub intervals: Vec<Interval>,
    /// The process's CPU time when it ended, if it ended cleanly.
    pub times: Option<ProcessTimes>,
}

impl ProbeLog {
    /// Reads the log at `path`.
    pub fn read(path: &Path) -> Result<Self, ProbeError> {
        let invalid = |what: String| ProbeError::Io {
            path: path.to_path_buf(),
            source: io::Error::new(io::ErrorKind::InvalidData, what),
        };
        let text = std::fs::read(path).map_err(|source| ProbeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let process = path
            .file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.rsplit_once('-'))
            .map(|(name, _pid)| name.to_string())
            .ok_or_else(|| invalid("the name is not <process>-<pid>.hlog".into()))?;
        Self::parse(&process, &text).map_err(invalid)
    }

    /// Reads the log text (whole lines) of `process`; an error says what is wrong where.
    pub fn parse(process: &str, text: &[u8]) -> Result<Self, String> {
        use base64::Engine;
        use hdrhistogram::serialization::Deserializer;
        use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};

        let mut deserializer = Deserializer::new();
        let mut intervals = Vec::new();
        for entry in IntervalLogIterator::new(text) {
            let entry = entry.map_err(|e| format!("{e:?}"))?;
            let LogEntry::Interval(h) = entry else {
                continue;
            };
            let bytes = base64::engine::general_purpose::STANDARD
                .decode(h.encoded_histogram())
                .map_err(|e| format!("interval at {:?}: {e}", h.start_timestamp()))?;
            let histogram: Histogram<u64> = deserializer
                .deserialize(&mut bytes.as_slice())
                .map_err(|e| format!("interval at {:?}: {e:?}", h.start_timestamp()))?;
            intervals.push(Interval {
                metric: h.tag().map_or("", |t| t.as_str()).to_string(),
                start: h.start_timestamp(),
                length: h.duration(),
                latency: Latency::from_histogram(&histogram),
            });
        }
        let times = std::str::from_utf8(text)
            .ok()
            .and_then(|t| t.lines().find_map(|l| l.strip_prefix("#[ProcessTimes: ")))
            .and_then(|l| ProcessTimes::parse(l.trim_end_matches(']')));
        Ok(Self {
            process: process.into(),
            intervals,
            times,
        })
    }

    /// Each metric's intervals added up.
    pub fn totals(&self) -> std::collections::BTreeMap<String, Latency> {
        let mut totals = std::collections::BTreeMap::<String, Latency>::new();
        for interval in &self.intervals {
            totals
                .entry(interval.metric.clone())
                .or_default()
                .add(&interval.latency);
        }
        totals
    }
}

/// CPU time and scheduling of one process, from `/proc/<pid>/stat`, `schedstat` and `status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ProcessTimes {
    /// Time in user mode, ns (in clock ticks of 10 ms, from `stat`).
    pub user_ns: u64,
    /// Time in the kernel, ns (in clock ticks, from `stat`).
    pub system_ns: u64,
    /// Time on a CPU, ns (exact, from `schedstat`).
    pub on_cpu_ns: u64,
    /// Time runnable but waiting for a CPU, ns (`schedstat`).
    pub run_queue_ns: u64,
    /// Times it was scheduled onto a CPU (`schedstat`).
    pub timeslices: u64,
    /// Times it gave up the CPU by waiting (`status`): its wake-ups.
    pub voluntary_switches: u64,
    /// Times it was preempted (`status`).
    pub involuntary_switches: u64,
}

/// The times of two instances of a process, added.
impl core::ops::AddAssign for ProcessTimes {
    fn add_assign(&mut self, t: Self) {
        self.user_ns += t.user_ns;
        self.system_ns += t.system_ns;
        self.on_cpu_ns += t.on_cpu_ns;
        self.run_queue_ns += t.run_queue_ns;
        self.timeslices += t.timeslices;
        self.voluntary_switches += t.voluntary_switches;
        self.involuntary_switches += t.involuntary_switches;
    }
}

/// Clock ticks per second of `/proc/<pid>/stat` (`sysconf(_SC_CLK_TCK)`, 100 on Linux).
const TICKS_PER_SECOND: u64 = 100;

impl ProcessTimes {
    /// This process's times.
    pub fn of_self() -> io::Result<Self> {
        Self::of(Path::new("/proc/self"))
    }

    /// The times of the process whose `/proc` folder is `proc`.
    pub fn of(proc: &Path) -> io::Result<Self> {
        let bad = || io::Error::new(io::ErrorKind::InvalidData, "unexpected /proc format");
        let stat = std::fs::read_to_string(proc.join("stat"))?;
        // The command name is in parentheses and may hold spaces: count fields after its end.
        let fields: Vec<&str> = stat
            .rsplit_once(')')
            .ok_or_else(bad)?
            .1
            .split_whitespace()
            .collect();
        let tick = |i: usize| -> io::Result<u64> {
            let ticks: u64 = fields.get(i).ok_or_else(bad)?.parse().map_err(|_| bad())?;
            Ok(ticks * (1_000_000_000 / TICKS_PER_SECOND))
        };
        // Fields 14 and 15 of stat (utime, stime) are the 12th and 13th after the name.
        let (user_ns, system_ns) = (tick(11)?, tick(12)?);
        let schedstat = std::fs::read_to_string(proc.join("schedstat"))?;
        let mut sched = schedstat.split_whitespace().map(|v| v.parse::<u64>());
        let mut next = || sched.next().ok_or_else(bad)?.map_err(|_| bad());
        let (on_cpu_ns, run_queue_ns, timeslices) = (next()?, next()?, next()?);
        let status = std::fs::read_to_string(proc.join("status"))?;
        let switches = |key: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(key))
                .and_then(|v| v.trim().parse().ok())
                .unwrap_or(0)
        };
        Ok(Self {
            user_ns,
            system_ns,
            on_cpu_ns,
            run_queue_ns,
            timeslices,
            voluntary_switches: switches("voluntary_ctxt_switches:"),
            involuntary_switches: switches("nonvoluntary_ctxt_switches:"),
        })
    }

    /// Reads the `key=value` form [`Display`](fmt::Display) writes.
    pub fn parse(text: &str) -> Option<Self> {
        let mut times = Self::default();
        for pair in text.split_whitespace() {
            let (key, value) = pair.split_once('=')?;
            let value: u64 = value.parse().ok()?;
            match key {
                "user_ns" => times.user_ns = value,
                "system_ns" => times.system_ns = value,
                "on_cpu_ns" => times.on_cpu_ns = value,
                "run_queue_ns" => times.run_queue_ns = value,
                "timeslices" => times.timeslices = value,
                "voluntary_switches" => times.voluntary_switches = value,
                "involuntary_switches" => times.involuntary_switches = value,
                _ => return None,
            }
        }
        Some(times)
    }
}

impl fmt::Display for ProcessTimes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "user_ns={} system_ns={} on_cpu_ns={} run_queue_ns={} timeslices={} voluntary_switches={} involuntary_switches={}",
            self.user_ns,
            self.system_ns,
            self.on_cpu_ns,
            self.run_queue_ns,
            self.timeslices,
            self.voluntary_switches,
            self.involuntary_switches
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution_are_within_0_1_percent() {
        let mut sut = Latency::new();
        for us in 1..=1000 {
            sut.record(Duration::from_micros(us));
        }
        let s = sut.summary();
        assert_eq!(s.count, 1000);
        // Three significant digits: within 0.1 %.
        assert!((s.p50.as_secs_f64() * 1e6 - 500.0).abs() <= 0.5, "{s}");
        assert!((s.p99.as_secs_f64() * 1e6 - 990.0).abs() <= 1.0, "{s}");
        assert!((s.max.as_secs_f64() * 1e6 - 1000.0).abs() <= 1.0, "{s}");
        sut.record(Duration::from_secs(100));
        assert!(
            (sut.summary().max.as_secs_f64() - 10.0).abs() < 0.01,
            "saturates at 10 s"
        );
    }

    #[test]
    fn the_log_holds_each_interval_under_its_tag_and_reads_back_whole() {
        let dir = std::env::temp_dir().join(format!("reachcast-probe-{}", std::process::id()));
        let mut sut = Probe::create(&dir, "predictor", 0).unwrap();
        let hop = sut.metric("sensor-frame.hop").unwrap();
        let wake = sut.metric("wake").unwrap();
        assert_eq!(sut.metric("wake").unwrap(), wake);
        assert!(sut.metric("has space").is_err());
        assert!(sut.metric("a,b").is_err());
        for ns in 1..=500 {
            sut.record(hop, ns * 1000);
        }
        sut.record(wake, 7_000);
        sut.tick(500_000_000).unwrap(); // Half a second: nothing written yet.
        sut.tick(1_000_000_000).unwrap();
        for ns in 501..=1000 {
            sut.record(hop, ns * 1000);
        }
        let path = sut.finish(1_500_000_000).unwrap();

        let log = ProbeLog::read(&path).unwrap();
        assert_eq!(log.process, "predictor");
        let tags: Vec<_> = log.intervals.iter().map(|i| i.metric.as_str()).collect();
        assert_eq!(tags, ["sensor-frame.hop", "wake", "sensor-frame.hop"]);
        assert_eq!(log.intervals[0].start, Duration::ZERO);
        assert_eq!(log.intervals[2].start, Duration::from_secs(1));
        assert_eq!(log.intervals[2].length, Duration::from_millis(500));
        let whole = &log.totals()["sensor-frame.hop"];
        assert_eq!(whole.count(), 1000);
        assert!((whole.quantile(0.5).as_secs_f64() * 1e6 - 500.0).abs() <= 0.5);
        let times = log.times.unwrap();
        assert!(times.on_cpu_ns > 0 && times.timeslices > 0, "{times}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_log_that_is_not_one_is_refused() {
        let path = std::env::temp_dir().join(format!("reachcast-probe-bad-{}", std::process::id()));
        std::fs::write(&path, "Tag=x,0.0,1.0,5.0,not base64!\n").unwrap();
        assert!(ProbeLog::read(&path).is_err());
        std::fs::remove_file(&path).unwrap();
    }
}
