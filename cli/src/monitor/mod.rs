//! `reachcast monitor`: a live terminal view of a running launch.
//!
//! The monitor joins the launch's isolation like any other process but reads its topics with
//! [`Watcher`](reachcast_shared_types::transport::Watcher)s — subscribers without a listener —
//! ten times a second: no process notifies it, nothing waits for it, so the chain runs as it
//! would without it. What it shows is in [`board`]; how, in [`view`].

pub mod board;
pub mod view;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use clap::Args;
use iceoryx2::prelude::ipc;
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyModifiers};
use reachcast_motion::model::Model;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::messages::{FsmStatus, Prediction, RobotStatus};
use reachcast_shared_types::transport::{TransportError, Watcher, node, watcher};
use reachcast_subscribers::launch::LaunchConfig;

use board::Board;

/// Options of `reachcast monitor`.
#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// The running launch's file: its `[isolation]` and its `model` variable. Without it, the
    /// isolation of `REACHCAST_IOX_PREFIX` and `REACHCAST_IOX_ROOT` (the defaults of
    /// config/pipeline.toml when unset).
    #[arg(long)]
    launch: Option<PathBuf>,
    /// The launch's model, for its class names and thresholds (default: the launch's `model`
    /// variable).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Instead of the live view: watch for this many seconds, print the view once as text, and
    /// exit (for a log, or a terminal that is not one).
    #[arg(long, value_name = "SECONDS")]
    snapshot: Option<f64>,
}

/// How often the monitor reads and redraws.
const REFRESH: Duration = Duration::from_millis(100);

/// The size of a snapshot, in characters: what the view is laid out for.
const SNAPSHOT: (u16, u16) = (100, 34);

/// The monitor's ports.
struct Watching {
    predictions: Watcher<ipc::Service, Prediction>,
    statuses: Watcher<ipc::Service, FsmStatus>,
    robot: Watcher<ipc::Service, RobotStatus>,
}

impl Watching {
    /// Everything that came since the last read, onto the board: predictions first, so the FSM
    /// status of a frame finds the prediction it stepped on.
    fn read(&self, board: &mut Board) -> Result<(), TransportError> {
        let now = Instant::now();
        board.expire(now);
        self.predictions.read(|p| board.prediction(p, now))?;
        self.statuses.read(|s| board.status(s, now))?;
        self.robot.read(|r| board.robot(r, now))?;
        Ok(())
    }
}

/// The isolation of the running launch of `file`, and its `model` variable: what a process that
/// joins a launch from outside (the monitor, the recorder) needs. A launch file without an
/// `[isolation]` table runs in a private place of its own that no one else can find.
pub fn joined(file: &Path) -> Result<(Isolation, Option<PathBuf>), Box<dyn std::error::Error>> {
    let launch = LaunchConfig::load(file)?;
    let isolation = launch.isolation.clone().ok_or_else(|| {
        format!(
            "{}: no [isolation] table, so the launch runs in a private place of its own that no other process can join; give the launch file an [isolation]",
            file.display()
        )
    })?;
    Ok((isolation, launch.vars.get("model").map(PathBuf::from)))
}

/// Runs `monitor`.
pub fn run(args: &MonitorArgs) -> Result<(), Box<dyn std::error::Error>> {
    let (isolation, launch_model) = match &args.launch {
        Some(file) => joined(file)?,
        None => (Isolation::from_env(), None),
    };
    let model_path = args
        .model
        .clone()
        .or(launch_model)
        .ok_or("no model: name it with --model (or a launch file whose [vars] set model)")?;
    let model = Model::load(&model_path)?;
    if let Some(seconds) = args.snapshot
        && !(seconds.is_finite() && (0.0..=3600.0).contains(&seconds))
    {
        return Err(format!("--snapshot {seconds}: from 0 to 3600 s").into());
    }
    let node = node::<ipc::Service>("monitor", &isolation)?;
    let watching = Watching {
        predictions: watcher(&node)?,
        statuses: watcher(&node)?,
        robot: watcher(&node)?,
    };
    let mut board = Board::new(model.classes.clone(), model.rule, Instant::now());
    let title = format!("{} in {}", isolation.prefix, isolation.root);
    match args.snapshot {
        Some(seconds) => {
            let until = Instant::now() + Duration::from_secs_f64(seconds);
            while Instant::now() < until {
                std::thread::sleep(REFRESH);
                watching.read(&mut board)?;
            }
            print!("{}", snapshot(&board, &title));
            Ok(())
        }
        None => live(&watching, &mut board, &title),
    }
}

/// The live view, until q, Esc or Ctrl-C.
fn live(
    watching: &Watching,
    board: &mut Board,
    title: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut terminal = ratatui::init();
    let result = (|| -> Result<(), Box<dyn std::error::Error>> {
        loop {
            watching.read(board)?;
            terminal.draw(|frame| view::draw(frame, board, title, Instant::now()))?;
            if event::poll(REFRESH)?
                && let Event::Key(key) = event::read()?
            {
                let ctrl_c =
                    key.code == KeyCode::Char('c') && key.modifiers.contains(KeyModifiers::CONTROL);
                if ctrl_c || matches!(key.code, KeyCode::Char('q') | KeyCode::Esc) {
                    return Ok(());
                }
            }
        }
    })();
    ratatui::restore();
    result
}

/// The view as text, one line per row.
pub fn snapshot(board: &Board, title: &str) -> String {
    let (width, height) = SNAPSHOT;
    let mut terminal = Terminal::new(TestBackend::new(width, height)).expect("a test backend");
    terminal
        .draw(|frame| view::draw(frame, board, title, Instant::now()))
        .expect("a test backend draws");
    let buffer = terminal.backend().buffer();
    let mut text = String::new();
    for y in 0..height {
        let row: String = (0..width).map(|x| buffer[(x, y)].symbol()).collect();
        text.push_str(row.trim_end());
        text.push('\n');
    }
    text
}
