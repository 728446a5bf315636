//! `reachcast plot-session`: the channels of a session with its offline segmentation drawn over them.

use std::path::PathBuf;

use clap::Args;
use plotters::prelude::*;
use reachcast_datasets::format::read_session;
use reachcast_datasets::rosbag::is_bag;
use reachcast_datasets::{Session, open_with};

use crate::data::BagArgs;
use reachcast_evaluation::movements::segmentation_for;
use reachcast_motion::segmentation::{Segmentation, SegmentationParams};
use reachcast_motion::{Armband, Frame};

use reachcast_latency::plot::{COLOURS, register_font};

/// Options of `reachcast plot-session`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// A session file (`*.session.csv`), a rosbag2 file (`*.mcap`), or a folder of recordings
    /// (session files, two-Myo CSVs or rosbags).
    path: PathBuf,
    /// With a folder: which of its sessions (0-based, in file or task order).
    #[arg(long, default_value_t = 0)]
    index: usize,
    /// Start of the plotted window, s.
    #[arg(long, default_value_t = 0.0)]
    from: f64,
    /// End of the plotted window, s (default: the end of the session).
    #[arg(long)]
    to: Option<f64>,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
    /// How rosbag2 files are read.
    #[command(flatten)]
    bag: BagArgs,
}

const MOTION_SHADE: RGBColor = RGBColor(255, 226, 190);

/// A recorded trial's cue to reach, and its cue back home.
const GO_CUE: RGBColor = RGBColor(30, 150, 60);
const HOME_CUE: RGBColor = RGBColor(120, 120, 120);

/// Runs `plot-session`.
pub fn run(args: &PlotArgs) -> Result<(), Box<dyn std::error::Error>> {
    let (session, params) = if args.path.is_dir() || is_bag(&args.path) {
        let dataset = open_with(&args.path, &args.bag.topics())?;
        let count = dataset.sessions.len();
        let session = dataset
            .sessions
            .into_iter()
            .nth(args.index)
            .ok_or_else(|| {
                format!(
                    "{}: --index {} but it holds {count} sessions",
                    args.path.display(),
                    args.index
                )
            })?;
        (session, segmentation_for(dataset.format))
    } else {
        (read_session(&args.path)?, SegmentationParams::default())
    };
    let segmentation = params.segment(&session.frames)?;
    register_font()?;
    draw(&session, &segmentation, args)?;
    println!(
        "{}: {} frames, {} movements found; written to {}",
        args.path.display(),
        session.frames.len(),
        segmentation.movements().len(),
        args.out.display()
    );
    Ok(())
}

/// One panel: a title, a unit and its channels.
struct Panel {
    title: String,
    unit: &'static str,
    lines: Vec<(String, Vec<f64>)>,
}

/// The named channels `range` of every frame.
fn channels(
    frames: &[Frame],
    range: std::ops::Range<usize>,
    names: &[&str],
) -> Vec<(String, Vec<f64>)> {
    range
        .zip(names)
        .map(|(c, name)| (name.to_string(), frames.iter().map(|f| f[c]).collect()))
        .collect()
}

fn draw(
    session: &Session,
    segmentation: &Segmentation,
    args: &PlotArgs,
) -> Result<(), Box<dyn std::error::Error>> {
    let rate = session.sample_rate_hz;
    let end = args
        .to
        .unwrap_or(session.duration_s())
        .min(session.duration_s());
    let (a, b) = ((args.from * rate).max(0.0) as usize, (end * rate) as usize);
    if a >= b {
        return Err(format!("empty window {}..{end} s", args.from).into());
    }
    let frames = &session.frames[a..b];
    let t: Vec<f64> = (a..b).map(|i| i as f64 / rate).collect();
    let speed: Vec<f64> = frames
        .iter()
        .map(reachcast_motion::features::gyro_speed)
        .collect();
    let mut panels = vec![Panel {
        title: "summed gyro speed, band-passed, and threshold 1".into(),
        unit: "rad/s",
        lines: vec![
            ("speed".into(), speed),
            ("band-passed".into(), segmentation.filtered[a..b].to_vec()),
            ("threshold 1".into(), vec![segmentation.threshold; b - a]),
        ],
    }];
    let xyz = ["x", "y", "z"];
    let electrodes = ["1", "2", "3", "4", "5", "6", "7", "8"];
    for band in Armband::ALL {
        let name = match band {
            Armband::UpperArm => "upper arm",
            Armband::Forearm => "forearm",
        };
        panels.push(Panel {
            title: format!("{name} gyro"),
            unit: "rad/s",
            lines: channels(frames, band.gyro(), &xyz),
        });
        panels.push(Panel {
            title: format!("{name} acceleration"),
            unit: "g",
            lines: channels(frames, band.accel(), &xyz),
        });
        panels.push(Panel {
            title: format!("{name} sEMG envelopes"),
            unit: "counts",
            lines: channels(frames, band.emg(), &electrodes),
        });
    }
    let spans: Vec<(f64, f64)> = segmentation
        .movements()
        .into_iter()
        .filter(|m| m.end > a && m.start < b)
        .map(|m| (m.start.max(a) as f64 / rate, m.end.min(b) as f64 / rate))
        .collect();

    // A recorded session's cues: the go (with its target) and the call back home, in view.
    let (t0, t1) = (a as f64 / rate, b as f64 / rate);
    let cues: Vec<(f64, f64, &str)> = session
        .trials
        .iter()
        .filter_map(|trial| {
            let cued = trial.cued.as_ref()?;
            let name = session.classes.get(trial.class).map_or("?", String::as_str);
            Some((cued.start as f64 / rate, cued.end as f64 / rate, name))
        })
        .filter(|&(go, home, _)| home >= t0 && go <= t1)
        .collect();

    let root =
        BitMapBackend::new(&args.out, (1600, 180 * panels.len() as u32 + 60)).into_drawing_area();
    root.fill(&WHITE)?;
    let (header, body) = root.split_vertically(60);
    // A session file's movement class was checked against its class names when it was read, and
    // the two-Myo loader gives each task its own name; `get` keeps any other session from panicking.
    let classes = if let Some(c) = session.movement_class {
        let name = session.classes.get(c).map_or("?", String::as_str);
        format!("every movement: {name}")
    } else {
        format!("{} trials", session.trials.len())
    };
    let legend = if cues.is_empty() {
        String::new()
    } else {
        "; green: go, grey: back home".into()
    };
    header.titled(
        &format!(
            "{} session {} — {classes}; shaded: MOTION by the offline segmentation ({} movements in view){legend}",
            session.subject,
            session.session,
            spans.len()
        ),
        ("sans-serif", 22),
    )?;
    for (panel, area) in panels.iter().zip(body.split_evenly((panels.len(), 1))) {
        let (lo, hi) = panel
            .lines
            .iter()
            .flat_map(|(_, v)| v.iter())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        let pad = ((hi - lo) * 0.05).max(1e-3);
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(6)
            .x_label_area_size(22)
            .y_label_area_size(60)
            .build_cartesian_2d(t[0]..t[t.len() - 1], (lo - pad)..(hi + pad))?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .y_desc(panel.unit)
            .label_style(("sans-serif", 12))
            .draw()?;
        chart.draw_series(spans.iter().map(|&(s, e)| {
            Rectangle::new([(s, lo - pad), (e, hi + pad)], MOTION_SHADE.filled())
        }))?;
        let (bottom, top) = (lo - pad, hi + pad);
        let in_view = |t: f64| (t0..=t1).contains(&t);
        chart.draw_series(cues.iter().flat_map(|&(go, home, _)| {
            [(go, GO_CUE), (home, HOME_CUE)]
                .into_iter()
                .filter(move |&(t, _)| in_view(t))
                .map(move |(t, colour)| {
                    PathElement::new(vec![(t, bottom), (t, top)], colour.stroke_width(2))
                })
        }))?;
        chart.draw_series(cues.iter().filter(|&&(go, _, _)| in_view(go)).map(
            |&(go, _, name)| {
                Text::new(
                    name.to_string(),
                    (go, top),
                    ("sans-serif", 13).into_font().color(&GO_CUE),
                )
            },
        ))?;
        for (k, (name, values)) in panel.lines.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(
                    t.iter().copied().zip(values.iter().copied()),
                    colour.stroke_width(1),
                ))?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .label_font(("sans-serif", 11))
            .draw()?;
    }
    root.present()?;
    Ok(())
}
