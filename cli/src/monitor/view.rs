//! Drawing the [`Board`]: the FSM's state across the top in its colour, then what drives it — the
//! HMM's P(MOTION), the class posteriors, the accumulated evidence against the two thresholds —
//! the robot, and the latency of each stage.

use std::time::Instant;

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Gauge, LineGauge, Paragraph, Row, Table};
use reachcast_motion::evidence::SumCriterion;
use reachcast_motion::fsm::{FsmState, Intention};
use reachcast_shared_types::seam::{Pose, RobotFault, RobotState};

use super::board::{Board, Stage, WINDOW};

/// A state's name on the screen and its colour.
pub fn state_label(state: FsmState) -> (&'static str, Color) {
    match state {
        FsmState::Home => ("HOME", Color::Green),
        FsmState::EvidenceAccumulation => ("EVIDENCE ACCUMULATION", Color::Yellow),
        FsmState::SendCommand => ("SEND COMMAND", Color::Magenta),
        FsmState::OnTarget => ("ON TARGET", Color::Cyan),
        FsmState::BackMovement => ("BACK MOVEMENT", Color::Blue),
    }
}

fn short(state: FsmState) -> &'static str {
    match state {
        FsmState::Home => "H",
        FsmState::EvidenceAccumulation => "EA",
        FsmState::SendCommand => "SC",
        FsmState::OnTarget => "OT",
        FsmState::BackMovement => "BM",
    }
}

fn fault_name(fault: RobotFault) -> &'static str {
    match fault {
        RobotFault::ProtectiveStop => "protective stop",
        RobotFault::EmergencyStop => "emergency stop",
        RobotFault::Safety => "safety stop",
        RobotFault::Power => "power off",
        RobotFault::Disconnected => "controller disconnected",
        RobotFault::Timeout => "controller silent",
    }
}

fn duration(ns: u64) -> String {
    if ns >= 10_000_000 {
        format!("{:.0} ms", ns as f64 / 1e6)
    } else if ns >= 1_000_000 {
        format!("{:.2} ms", ns as f64 / 1e6)
    } else {
        format!("{:.1} µs", ns as f64 / 1e3)
    }
}

/// Draws the whole board; `title` names the launch.
pub fn draw(frame: &mut Frame, board: &Board, title: &str, now: Instant) {
    let [banner, middle, latency] = Layout::vertical([
        Constraint::Length(3),
        Constraint::Min(12),
        Constraint::Length(Stage::ALL.len() as u16 + 3),
    ])
    .areas(frame.area());
    draw_banner(frame, banner, board, title, now);
    let [history, signals] =
        Layout::horizontal([Constraint::Length(34), Constraint::Min(40)]).areas(middle);
    draw_history(frame, history, board, now);
    draw_signals(frame, signals, board);
    draw_latency(frame, latency, board);
}

fn draw_banner(frame: &mut Frame, area: Rect, board: &Board, title: &str, now: Instant) {
    let (name, colour) = board
        .state
        .map_or(("waiting for the FSM", Color::DarkGray), state_label);
    let robot = match board.robot {
        None => Span::raw("robot: —"),
        Some(r) => {
            let pose = |p: Pose| match p {
                Pose::Home => "home".to_string(),
                Pose::Target(t) => board
                    .classes
                    .get(t)
                    .cloned()
                    .unwrap_or_else(|| t.to_string()),
            };
            match (r.state, r.fault) {
                (RobotState::Faulted, fault) => Span::styled(
                    format!("robot: FAULTED ({})", fault.map_or("unknown", fault_name)),
                    Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
                ),
                (RobotState::AtPose, _) => Span::raw(format!("robot: at {}", pose(r.pose))),
                (RobotState::Moving, _) => Span::raw(format!("robot: moving → {}", pose(r.pose))),
                (RobotState::Holding, _) => Span::styled(
                    format!("robot: holding short of {}", pose(r.pose)),
                    Style::new().fg(Color::Yellow),
                ),
            }
        }
    };
    let rate = board
        .frames_per_second()
        .map_or("— frames/s".to_string(), |f| format!("{f:.0} frames/s"));
    let silent = board
        .silent_for(now)
        .filter(|d| d.as_secs_f64() > 1.0)
        .map(|d| {
            Span::styled(
                format!("   nothing for {:.0} s", d.as_secs_f64()),
                Style::new().fg(Color::Red),
            )
        })
        .unwrap_or_default();
    let faults = [
        (board.undecodable, "messages that do not decode"),
        (
            board.other_model,
            "predictions of another model: is --model the launch's?",
        ),
    ]
    .iter()
    .filter(|(count, _)| *count > 0)
    .map(|(count, what)| Span::styled(format!("   {count} {what}"), Style::new().fg(Color::Red)))
    .collect::<Vec<_>>();
    let mut line = Line::from(vec![
        Span::styled(
            format!(" {name} "),
            Style::new()
                .fg(Color::Black)
                .bg(colour)
                .add_modifier(Modifier::BOLD),
        ),
        Span::raw("   "),
        robot,
        Span::raw(format!("   {rate}")),
        silent,
    ]);
    line.spans.extend(faults);
    frame.render_widget(
        Paragraph::new(line)
            .block(Block::bordered().title(format!(" reachcast monitor — {title} "))),
        area,
    );
}

fn draw_history(frame: &mut Frame, area: Rect, board: &Board, now: Instant) {
    let lines: Vec<Line> = board
        .history
        .iter()
        .map(|t| {
            let ago = now.duration_since(t.read).as_secs_f64();
            let command = t
                .target
                .and_then(|c| board.classes.get(c))
                .map(|c| format!("  ⇒ {c}"))
                .unwrap_or_default();
            Line::from(vec![
                Span::raw(format!("{ago:5.1} s  ")),
                Span::styled(short(t.from), Style::new().fg(state_label(t.from).1)),
                Span::raw(" → "),
                Span::styled(short(t.to), Style::new().fg(state_label(t.to).1)),
                Span::raw(command).bold(),
            ])
        })
        .collect();
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(" transitions (ago) ")),
        area,
    );
}

fn draw_signals(frame: &mut Frame, area: Rect, board: &Board) {
    let classes = board.classes.len() as u16;
    let [intention, posteriors, evidence] = Layout::vertical([
        Constraint::Length(3),
        Constraint::Length(classes + 2),
        Constraint::Min(classes + 4),
    ])
    .areas(area);
    let (p_motion, moving) = board.prediction.map_or((0.0, false), |p| {
        (p.p_motion, p.intention == Intention::Motion)
    });
    frame.render_widget(
        Gauge::default()
            .block(Block::bordered().title(" P(MOTION) "))
            .gauge_style(Style::new().fg(if moving { Color::Yellow } else { Color::Green }))
            .ratio(p_motion.clamp(0.0, 1.0))
            .label(format!(
                "{p_motion:.2}  {}",
                if moving { "MOTION" } else { "REST" }
            )),
        intention,
    );
    let posterior = |c: usize| board.prediction.map_or(0.0, |p| p.posteriors[c]);
    bars(
        frame,
        posteriors,
        " class posteriors ρ̃ of this frame ",
        &board.classes,
        posterior,
        Color::White,
    );
    let [per_class, criteria] =
        Layout::vertical([Constraint::Length(classes + 2), Constraint::Length(2)]).areas(evidence);
    let title = if board.evidence_whole {
        " accumulated evidence α̃ ".to_string()
    } else {
        " accumulated evidence α̃ (some samples missed) ".to_string()
    };
    bars(
        frame,
        per_class,
        &title,
        &board.classes,
        |c| board.evidence[c],
        Color::Yellow,
    );
    let rule = board.rule;
    let [ratio, sum] = Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)])
        .areas(criteria);
    frame.render_widget(
        LineGauge::default()
            .ratio((board.ratio / rule.ratio_threshold.max(1e-9)).clamp(0.0, 1.0))
            .label(format!(
                "C_r {:.2} / th_r {:.2}",
                board.ratio, rule.ratio_threshold
            ))
            .filled_style(Style::new().fg(Color::Magenta)),
        ratio,
    );
    let unit = match rule.sum_criterion {
        SumCriterion::SampleCount => "samples",
        SumCriterion::LikelihoodMass => "",
    };
    frame.render_widget(
        LineGauge::default()
            .ratio(
                (board.sum / rule.sum_threshold.max(1e-9))
                    .clamp(0.0, 1.0)
                    .max(0.0),
            )
            .label(if board.sum.is_nan() {
                format!("C_s ? / th_s {:.0} {unit}", rule.sum_threshold)
            } else {
                format!(
                    "C_s {:.0} / th_s {:.0} {unit}",
                    board.sum, rule.sum_threshold
                )
            })
            .filled_style(Style::new().fg(Color::Magenta)),
        sum,
    );
}

/// One labelled bar per class, the largest in bold.
fn bars(
    frame: &mut Frame,
    area: Rect,
    title: &str,
    classes: &[String],
    value: impl Fn(usize) -> f64,
    colour: Color,
) {
    let block = Block::bordered().title(title.to_string());
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let best = (0..classes.len()).max_by(|&a, &b| value(a).total_cmp(&value(b)));
    let rows = Layout::vertical(vec![Constraint::Length(1); classes.len()]).split(inner);
    for (c, name) in classes.iter().enumerate() {
        let Some(&row) = rows.get(c) else { break };
        let v = value(c).clamp(0.0, 1.0);
        let style = if Some(c) == best {
            Style::new().fg(colour).add_modifier(Modifier::BOLD)
        } else {
            Style::new().fg(colour)
        };
        frame.render_widget(
            LineGauge::default()
                .ratio(v)
                .label(format!("{name:<2} {v:.2}"))
                .filled_style(style),
            row,
        );
    }
}

fn draw_latency(frame: &mut Frame, area: Rect, board: &Board) {
    let rows: Vec<Row> = Stage::ALL
        .iter()
        .map(|&stage| match board.latency(stage) {
            Some((count, p50, p99, p999)) => Row::new(vec![
                stage.name().to_string(),
                count.to_string(),
                duration(p50),
                duration(p99),
                duration(p999),
            ]),
            None => Row::new(vec![stage.name().to_string(), "0".into()]),
        })
        .collect();
    let table = Table::new(
        rows,
        [
            Constraint::Length(24),
            Constraint::Length(8),
            Constraint::Length(10),
            Constraint::Length(10),
            Constraint::Length(10),
        ],
    )
    .header(Row::new(["stage", "count", "p50", "p99", "p99.9"]).bold())
    .block(
        Block::default()
            .borders(Borders::ALL)
            .title(format!(" latency over the last {} s ", WINDOW.as_secs())),
    );
    frame.render_widget(table, area);
}
