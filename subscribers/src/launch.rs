//! The launch graph: which processes run, what each publishes and subscribes, with which arguments.
//!
//! One TOML file describes a launch; the repository's `config/pipeline.toml` is the pipeline, and
//! it is compiled in ([`LaunchConfig::pipeline`]), so `./launch.sh`, `reachcast demo`,
//! `replay-eval` and the tests all start the same graph, each with its own overrides (model file,
//! sensor arguments, isolation):
//!
//! ```toml
//! [vars]                      # `{name}` in arguments is replaced by the value
//! model = "target/reachcast-demo/model.json"
//!
//! [isolation]                 # optional; default: a prefix and root path of this launch's own
//! prefix = "reachcast_"       # letters, digits, '_', '-', '.'
//! root = "/run/user/1000/reachcast" # optional; default $XDG_RUNTIME_DIR/reachcast or
//!                             # /tmp/reachcast-<uid>; the user's own, mode 0700
//!
//! [restart]                   # optional
//! initial_backoff_ms = 100    # first restart after this (≥ 50); doubles while a process keeps dying
//! max_backoff_ms = 2000       # up to this (≤ 60000)
//! max_start_failures = 5      # the same early exit this often in a row ends the launch
//!
//! [robot]                     # optional: the cell's UR arm (`reachcast_ur::cell`), read by
//! register = 24               # robot-driver --robot ur --cell {launch_file}; `{launch_file}`
//! [robot.poses]               # is every loaded launch file's own path
//! home = [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
//! targets = [[0.5, -1.3, 1.5, -1.8, -1.5708, 0.0]]
//! speed = 0.5
//! acceleration = 1.0
//!
//! [[process]]
//! name = "predictor"
//! program = "predictor"       # optional, default: the name. Without a folder: the workspace's
//!                             # binary, next to the running executable; with one: relative to
//!                             # the launch file's folder
//! args = ["--model", "{model}"]
//! publishes = ["prediction"]  # topics, by name (sensor-frame, prediction, fsm-status, …)
//! subscribes = ["sensor-frame"]
//! restart = true              # default
//! finish = false              # true: the launch ends when this process exits successfully
//! ```
//!
//! [`LaunchConfig::check`] holds the graph together before anything starts: known topics, one
//! publisher per topic, a publisher for every subscribed topic, unique names, every `{var}` set,
//! a valid isolation and a restart policy in its bounds. Unknown keys are refused when the file is
//! read, so a typo never silently changes the launch.

use std::collections::BTreeMap;
use std::net::IpAddr;
use std::path::{Path, PathBuf};

use reachcast_shared_types::isolation::{Isolation, IsolationError};
use reachcast_shared_types::transport::TOPICS;
use reachcast_ur::cell::{Cell, CellError};

/// The pipeline's launch file, `config/pipeline.toml`.
pub const PIPELINE: &str = include_str!("../../config/pipeline.toml");

/// The launch file of a cell with a UR10, `config/ur10.toml`.
pub const UR10: &str = include_str!("../../config/ur10.toml");

/// The sensor PC's launch file of a cell on two hosts, `config/two-hosts/sensor-pc.toml`.
pub const SENSOR_PC: &str = include_str!("../../config/two-hosts/sensor-pc.toml");

/// The robot PC's launch file of a cell on two hosts, `config/two-hosts/robot-pc.toml`.
pub const ROBOT_PC: &str = include_str!("../../config/two-hosts/robot-pc.toml");

/// The variable every loaded launch file sets to its own path (unless its `[vars]` do), so a
/// process can read a table of it: `--cell {launch_file}`.
pub const LAUNCH_FILE: &str = "launch_file";

/// A file with only a `[robot]` table.
#[derive(serde::Deserialize, serde::Serialize)]
struct WithRobot {
    robot: Option<Cell>,
}

/// Writes `cell` as the `[robot]` table of a file at `path`, for `robot-driver --cell`.
pub fn write_robot(path: &Path, cell: &Cell) -> Result<(), LaunchError> {
    let text = toml::to_string(&WithRobot {
        robot: Some(cell.clone()),
    })
    .expect("cells serialise");
    std::fs::write(path, text).map_err(|source| LaunchError::Read {
        path: path.display().to_string(),
        source,
    })
}

/// The `[robot]` table of the file at `path` — a launch file, or any TOML file with one.
pub fn robot_of(path: &Path) -> Result<Cell, LaunchError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| LaunchError::Read {
        path: origin.clone(),
        source,
    })?;
    let parsed: WithRobot = toml::from_str(&text).map_err(|source| LaunchError::Parse {
        origin: origin.clone(),
        source,
    })?;
    parsed.robot.ok_or(LaunchError::NoRobot(origin))
}

/// The shortest first back-off a launch file may set: below it a process that cannot start would
/// be restarted hundreds of times a second.
pub const MIN_BACKOFF_MS: u64 = 50;

/// The longest back-off a launch file may set: a process is never left down for longer.
pub const MAX_BACKOFF_MS: u64 = 60_000;

/// Restart back-off, and when to stop restarting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestartPolicy {
    /// Delay of the first restart, ms; at least [`MIN_BACKOFF_MS`].
    pub initial_backoff_ms: u64,
    /// Largest delay, ms; from `initial_backoff_ms` to [`MAX_BACKOFF_MS`].
    pub max_backoff_ms: u64,
    /// A process that exits the same way this many times in a row, each time before it ran 10 s,
    /// is not restarted again and the launch ends: it cannot start, and retrying would only repeat
    /// its error. At least 1.
    #[serde(default = "RestartPolicy::default_start_failures")]
    pub max_start_failures: u32,
}

impl RestartPolicy {
    fn default_start_failures() -> u32 {
        5
    }
}

impl Default for RestartPolicy {
    fn default() -> Self {
        Self {
            initial_backoff_ms: 100,
            max_backoff_ms: 2000,
            max_start_failures: Self::default_start_failures(),
        }
    }
}

/// One process of the launch.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessConfig {
    /// Its name in reports; also its program's when `program` is not given.
    pub name: String,
    /// The executable, if not the workspace's binary called `name`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub program: Option<PathBuf>,
    /// Its arguments; `{var}` is replaced by the launch's variable `var`.
    #[serde(default)]
    pub args: Vec<String>,
    /// Topics it publishes (required, `[]` for none, so the graph is never checked empty).
    pub publishes: Vec<String>,
    /// Topics it subscribes to (required, `[]` for none).
    pub subscribes: Vec<String>,
    /// Restart it when it exits.
    #[serde(default = "yes")]
    pub restart: bool,
    /// End the launch when it exits successfully.
    #[serde(default)]
    pub finish: bool,
}

fn yes() -> bool {
    true
}

/// A launch file.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchConfig {
    /// Values of the `{var}`s in arguments.
    #[serde(default)]
    pub vars: BTreeMap<String, String>,
    /// Where the launch's iceoryx2 files go; a private place of this launch's own if not given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub isolation: Option<Isolation>,
    /// Restart policy.
    #[serde(default)]
    pub restart: RestartPolicy,
    /// The cell's robot, for `robot-driver --robot ur --cell FILE`, which reads this table of
    /// the file; checked with the launch, before anything starts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<Cell>,
    /// Topics published by the program that starts the launch rather than by one of its
    /// processes: the recorder's `cue` under `reachcast record`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outside: Vec<String>,
    /// The processes, in start order.
    pub process: Vec<ProcessConfig>,
    /// The launch file's folder: where programs with a folder are found.
    #[serde(skip)]
    base: Option<PathBuf>,
}

/// Why a launch cannot be read, checked or started.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// The launch file could not be read.
    #[error("{path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The text is not a launch file.
    #[error("{origin}: {source}")]
    Parse {
        /// The file, or what the text is.
        origin: String,
        /// What is wrong, with line and column.
        #[source]
        source: toml::de::Error,
    },
    /// Nothing to start.
    #[error("the launch has no [[process]]")]
    NoProcess,
    /// Two processes with one name.
    #[error("two processes are called {0}; give each its own name")]
    DuplicateProcess(String),
    /// An override names a process the launch does not have.
    #[error("the launch has no process {name} (it has {known})")]
    UnknownProcess {
        /// The name asked for.
        name: String,
        /// The names it has.
        known: String,
    },
    /// A topic name that is not one of the pipeline's.
    #[error("{process} {direction} {topic:?}, which is not a topic; the topics are {}", TOPICS.join(", "))]
    UnknownTopic {
        /// The process.
        process: String,
        /// "publishes" or "subscribes to".
        direction: &'static str,
        /// The name given.
        topic: String,
    },
    /// A topic with two publishers: the second would be refused at run time.
    #[error(
        "{topic} is published by {first} and by {second}; each topic has exactly one publisher"
    )]
    TwoPublishers {
        /// The topic.
        topic: String,
        /// Its first publisher.
        first: String,
        /// Another.
        second: String,
    },
    /// A subscribed topic nobody publishes: the subscriber would wait for ever.
    #[error(
        "{subscriber} subscribes to {topic}, which no process of the launch publishes; add its publisher or remove the subscription"
    )]
    NoPublisher {
        /// The topic.
        topic: String,
        /// A process that subscribes to it.
        subscriber: String,
    },
    /// An argument names a variable the launch does not set.
    #[error("{process}: argument {arg:?} uses {{{var}}}, which [vars] does not set")]
    UnsetVar {
        /// The process.
        process: String,
        /// The argument.
        arg: String,
        /// The variable.
        var: String,
    },
    /// The `[robot]` table is not a cell that can be driven.
    #[error("{origin}: {source}")]
    Cell {
        /// The file.
        origin: String,
        /// What is wrong.
        #[source]
        source: CellError,
    },
    /// A file without the `[robot]` table asked for.
    #[error("{0} has no [robot] table: the cell's taught poses and ports go there")]
    NoRobot(String),
    /// The isolation is not valid, or cannot be claimed.
    #[error(transparent)]
    Isolation(#[from] IsolationError),
    /// A restart policy out of its bounds.
    #[error(
        "[restart] initial_backoff_ms = {initial}, max_backoff_ms = {max}, max_start_failures = {failures}: use {MIN_BACKOFF_MS} ≤ initial ≤ max ≤ {MAX_BACKOFF_MS} and at least 1 failure"
    )]
    Backoff {
        /// The first back-off, ms.
        initial: u64,
        /// The largest, ms.
        max: u64,
        /// The start failures.
        failures: u32,
    },
    /// A process kept failing the same way at its start: the launch ends.
    #[error(
        "{name} exited {times} times in a row within 10 s of its start ({status}); it is not restarted again: its own message above says why"
    )]
    GaveUp {
        /// The process.
        name: String,
        /// How it exited, each time.
        status: String,
        /// How many times.
        times: u32,
    },
    /// A program is not there: nothing was started.
    #[error(
        "{name}: {program} does not exist; build the processes first: cargo build --release --workspace (or ./launch.sh)"
    )]
    MissingProgram {
        /// The process.
        name: String,
        /// Its program.
        program: String,
    },
    /// A process could not be started.
    #[error("starting {name} ({program}): {source}")]
    Spawn {
        /// The process.
        name: String,
        /// Its program.
        program: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
}

/// Where the workspace's process binaries are: next to the running executable (all of the
/// workspace's binaries land in one target folder; a test runs from its `deps` subfolder).
pub fn binaries_dir() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .map(|dir| {
            if dir.ends_with("deps") {
                dir.parent().map_or(dir.clone(), Path::to_path_buf)
            } else {
                dir
            }
        })
        .unwrap_or_else(|| PathBuf::from("."))
}

impl LaunchConfig {
    /// The pipeline, `config/pipeline.toml` as compiled in.
    pub fn pipeline() -> Self {
        Self::parse(PIPELINE, "config/pipeline.toml")
            .expect("config/pipeline.toml is a launch file")
    }

    /// Parses a launch file's text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, LaunchError> {
        toml::from_str(text).map_err(|source| LaunchError::Parse {
            origin: origin.into(),
            source,
        })
    }

    /// Reads a launch file; programs with a folder are taken relative to its folder.
    pub fn load(path: &Path) -> Result<Self, LaunchError> {
        let text = std::fs::read_to_string(path).map_err(|source| LaunchError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let mut config = Self::parse(&text, &path.display().to_string())?;
        config.base = Some(path.parent().unwrap_or(Path::new(".")).to_path_buf());
        if !config.vars.contains_key(LAUNCH_FILE) {
            config.set_var(LAUNCH_FILE, path.display().to_string());
        }
        Ok(config)
    }

    /// The launch as a launch file.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("launch configurations serialise")
    }

    /// The two hosts' launch files, `config/two-hosts/{sensor,robot}-pc.toml`, as compiled in.
    pub fn two_hosts() -> [Self; 2] {
        [
            (SENSOR_PC, "config/two-hosts/sensor-pc.toml"),
            (ROBOT_PC, "config/two-hosts/robot-pc.toml"),
        ]
        .map(|(text, origin)| Self::parse(text, origin).expect("a launch file"))
    }

    /// `config/ur10.toml` as compiled in.
    pub fn ur10() -> Self {
        Self::parse(UR10, "config/ur10.toml").expect("config/ur10.toml is a launch file")
    }

    /// Has the robot-driver drive the UR at `host`, with the cell of the `[robot]` table in
    /// `cell_file`, instead of the stand-in.
    pub fn drive_ur(&mut self, host: IpAddr, cell_file: &Path) -> Result<(), LaunchError> {
        let driver = self.process_mut("robot-driver")?;
        driver.args.extend([
            "--robot".into(),
            "ur".into(),
            "--host".into(),
            host.to_string(),
            "--cell".into(),
            cell_file.display().to_string(),
        ]);
        Ok(())
    }

    /// The process called `name`, to override its settings.
    pub fn process_mut(&mut self, name: &str) -> Result<&mut ProcessConfig, LaunchError> {
        let known = self
            .process
            .iter()
            .map(|p| p.name.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        self.process
            .iter_mut()
            .find(|p| p.name == name)
            .ok_or(LaunchError::UnknownProcess {
                name: name.into(),
                known,
            })
    }

    /// Sets the variable `name` (`{name}` in arguments).
    pub fn set_var(&mut self, name: &str, value: impl Into<String>) {
        self.vars.insert(name.into(), value.into());
    }

    /// The isolation the launch runs in: the file's, or a private one of this process's.
    pub fn isolation(&self) -> Isolation {
        self.isolation
            .clone()
            .unwrap_or_else(|| Isolation::private("launch"))
    }

    /// Checks the graph and the arguments; see the module's documentation.
    pub fn check(&self) -> Result<(), LaunchError> {
        if self.process.is_empty() {
            return Err(LaunchError::NoProcess);
        }
        if let Some(isolation) = &self.isolation {
            isolation.validate()?;
        }
        if let Some(cell) = &self.robot {
            // The target count is checked against the model by the driver.
            cell.validate(cell.poses.targets.len())
                .map_err(|source| LaunchError::Cell {
                    origin: "[robot]".into(),
                    source,
                })?;
        }
        let r = self.restart;
        if !(MIN_BACKOFF_MS <= r.initial_backoff_ms
            && r.initial_backoff_ms <= r.max_backoff_ms
            && r.max_backoff_ms <= MAX_BACKOFF_MS
            && r.max_start_failures >= 1)
        {
            return Err(LaunchError::Backoff {
                initial: r.initial_backoff_ms,
                max: r.max_backoff_ms,
                failures: r.max_start_failures,
            });
        }
        let mut publisher: BTreeMap<&str, &str> = BTreeMap::new();
        for topic in &self.outside {
            if !TOPICS.contains(&topic.as_str()) {
                return Err(LaunchError::UnknownTopic {
                    process: "outside".into(),
                    direction: "publishes",
                    topic: topic.clone(),
                });
            }
            publisher.insert(topic, "outside");
        }
        for (i, p) in self.process.iter().enumerate() {
            if self.process[..i].iter().any(|q| q.name == p.name) {
                return Err(LaunchError::DuplicateProcess(p.name.clone()));
            }
            for (topics, direction) in [
                (&p.publishes, "publishes"),
                (&p.subscribes, "subscribes to"),
            ] {
                if let Some(topic) = topics.iter().find(|t| !TOPICS.contains(&t.as_str())) {
                    return Err(LaunchError::UnknownTopic {
                        process: p.name.clone(),
                        direction,
                        topic: topic.clone(),
                    });
                }
            }
            for topic in &p.publishes {
                if let Some(first) = publisher.insert(topic, &p.name) {
                    return Err(LaunchError::TwoPublishers {
                        topic: topic.clone(),
                        first: first.into(),
                        second: p.name.clone(),
                    });
                }
            }
            self.args(p)?;
        }
        for p in &self.process {
            if let Some(topic) = p
                .subscribes
                .iter()
                .find(|t| !publisher.contains_key(t.as_str()))
            {
                return Err(LaunchError::NoPublisher {
                    topic: topic.clone(),
                    subscriber: p.name.clone(),
                });
            }
        }
        Ok(())
    }

    /// The program of a process: see the module's documentation.
    pub fn program(&self, process: &ProcessConfig) -> PathBuf {
        let program = process
            .program
            .clone()
            .unwrap_or_else(|| PathBuf::from(&process.name));
        match (&self.base, program.components().count()) {
            (_, 1) => binaries_dir().join(program),
            (Some(base), _) if program.is_relative() => base.join(program),
            _ => program,
        }
    }

    /// The arguments of a process with the variables replaced. A variable is `{name}` with a name
    /// of letters, digits and `_`; other braces (JSON, say) are left alone.
    pub fn args(&self, process: &ProcessConfig) -> Result<Vec<String>, LaunchError> {
        process
            .args
            .iter()
            .map(|arg| {
                let mut out = String::new();
                let mut rest = arg.as_str();
                while let Some(open) = rest.find('{') {
                    out.push_str(&rest[..open]);
                    let after = &rest[open + 1..];
                    let name_len = after
                        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                        .unwrap_or(after.len());
                    let name = &after[..name_len];
                    if name.is_empty() || !after[name_len..].starts_with('}') {
                        out.push('{');
                        rest = after;
                        continue;
                    }
                    let value = self.vars.get(name).ok_or_else(|| LaunchError::UnsetVar {
                        process: process.name.clone(),
                        arg: arg.clone(),
                        var: name.into(),
                    })?;
                    out.push_str(value);
                    rest = &after[name_len + 1..];
                }
                out.push_str(rest);
                Ok(out)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pipeline_launch_file_is_a_whole_graph() {
        let pipeline = LaunchConfig::pipeline();
        pipeline.check().unwrap();
        let names: Vec<&str> = pipeline.process.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["robot-driver", "fsm", "predictor", "sensor"]);
        let predictor = &pipeline.process[2];
        assert_eq!(
            pipeline.args(predictor).unwrap(),
            ["--model", "target/reachcast-demo/model.json"]
        );
        assert_eq!(
            pipeline.program(predictor),
            binaries_dir().join("predictor")
        );
        let again = LaunchConfig::parse(&pipeline.to_toml(), "written").unwrap();
        assert_eq!(again, pipeline);
    }

    #[test]
    fn a_broken_graph_is_refused_before_anything_starts() {
        let broken = |edit: &dyn Fn(&mut LaunchConfig)| {
            let mut config = LaunchConfig::pipeline();
            edit(&mut config);
            config.check().unwrap_err().to_string()
        };
        let error = broken(&|c| c.process.retain(|p| p.name != "predictor"));
        assert!(
            error
                .contains("fsm subscribes to prediction, which no process of the launch publishes"),
            "{error}"
        );
        let error = broken(&|c| c.process[0].publishes.push("prediction".into()));
        assert!(
            error.contains("prediction is published by robot-driver and by predictor"),
            "{error}"
        );
        let error = broken(&|c| c.process[1].subscribes.push("predictions".into()));
        assert!(
            error.contains("fsm subscribes to \"predictions\", which is not a topic"),
            "{error}"
        );
        let error = broken(&|c| {
            let copy = c.process[1].clone();
            c.process.push(copy);
        });
        assert!(error.contains("two processes are called fsm"), "{error}");
        let error = broken(&|c| {
            c.vars.clear();
        });
        assert!(
            error.contains("argument \"{model}\" uses {model}, which [vars] does not set"),
            "{error}"
        );
        let error = broken(&|c| c.process.clear());
        assert!(error.contains("no [[process]]"), "{error}");
        let mut config = LaunchConfig::pipeline();
        let error = config.process_mut("camera").unwrap_err().to_string();
        assert!(
            error.contains("no process camera (it has robot-driver, fsm, predictor, sensor)"),
            "{error}"
        );
        let error = LaunchConfig::parse("[[process]]\nname = \"a\"\nargz = []\n", "typo.toml")
            .unwrap_err()
            .to_string();
        assert!(
            error.starts_with("typo.toml:") && error.contains("argz"),
            "{error}"
        );
    }

    #[test]
    fn a_topic_published_outside_the_launch_counts_once_and_must_be_a_topic() {
        let mut config = LaunchConfig::pipeline();
        config
            .process_mut("sensor")
            .unwrap()
            .subscribes
            .push("cue".into());
        let error = config.check().unwrap_err().to_string();
        assert!(error.contains("sensor subscribes to cue"), "{error}");
        config.outside = vec!["cue".into()];
        config.check().unwrap();
        config
            .process_mut("fsm")
            .unwrap()
            .publishes
            .push("cue".into());
        let error = config.check().unwrap_err().to_string();
        assert!(
            error.contains("cue is published by outside and by fsm"),
            "{error}"
        );
        config.outside = vec!["cues".into()];
        let error = config.check().unwrap_err().to_string();
        assert!(error.contains("\"cues\", which is not a topic"), "{error}");
    }

    #[test]
    fn programs_are_the_workspace_binaries_or_paths_from_the_launch_file() {
        let dir = std::env::temp_dir().join(format!("reachcast-launch-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("launch.toml");
        std::fs::write(
            &file,
            "[vars]\nx = \"1\"\n[[process]]\nname = \"a\"\nprogram = \"bin/a\"\nargs = [\"--x={x}\", \"{\\\"json\\\": {}}\"]\npublishes = []\nsubscribes = []\n[[process]]\nname = \"b\"\npublishes = []\nsubscribes = []\n",
        )
        .unwrap();
        let config = LaunchConfig::load(&file).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        config.check().unwrap();
        assert_eq!(config.program(&config.process[0]), dir.join("bin/a"));
        assert_eq!(config.program(&config.process[1]), binaries_dir().join("b"));
        assert_eq!(
            config.args(&config.process[0]).unwrap(),
            ["--x=1", "{\"json\": {}}"]
        );
    }
}
