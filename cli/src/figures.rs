//! Figures of the evaluation report: accuracy along the movement, the threshold grid as heat maps,
//! and the grid's accuracy-time front.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use reachcast_evaluation::grid::{CellStats, Grid, Selection};
use reachcast_evaluation::peer::PeerReport;
use reachcast_evaluation::report::{CURVE_PERCENTS, ClassSetReport};
use reachcast_latency::plot::COLOURS;

/// Accuracy vs % of the movement, one line per reducer with a ±1 std band across subjects.
pub fn accuracy_curves(
    report: &ClassSetReport,
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::new(path, (1000, 620)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: accuracy along the movement (mean ± std over {} subjects, 5-fold CV)",
                report.name,
                report.subjects.len()
            ),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(5.0..100.0, 0.0..100.0)?;
    chart
        .configure_mesh()
        .x_desc("% of the movement")
        .y_desc("accuracy [%]")
        .label_style(("sans-serif", 14))
        .draw()?;
    let x: Vec<f64> = CURVE_PERCENTS.iter().map(|&p| f64::from(p)).collect();
    for (k, curve) in report.curves.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let band: Vec<(f64, f64)> = x
            .iter()
            .zip(curve.mean.iter().zip(&curve.std))
            .map(|(&x, (m, s))| (x, 100.0 * (m + s).min(1.0)))
            .chain(
                x.iter()
                    .zip(curve.mean.iter().zip(&curve.std))
                    .rev()
                    .map(|(&x, (m, s))| (x, 100.0 * (m - s).max(0.0))),
            )
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            band,
            colour.mix(0.12).filled(),
        )))?;
        chart
            .draw_series(LineSeries::new(
                x.iter().zip(&curve.mean).map(|(&x, m)| (x, 100.0 * m)),
                colour.stroke_width(2),
            ))?
            .label(curve.reducer.name())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3))
            });
        chart.draw_series(
            x.iter()
                .zip(&curve.mean)
                .map(|(&x, m)| Circle::new((x, 100.0 * m), 3, colour.filled())),
        )?;
    }
    legend(&mut chart)?;
    root.present()?;
    Ok(())
}

/// The series' labels in the lower right corner, where both figures' lines leave room.
fn legend<'a>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
) -> Result<(), Box<dyn std::error::Error>> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

/// A colour on a blue → yellow ramp for `t` in 0-1.
fn ramp(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(lerp(40.0, 250.0), lerp(50.0, 230.0), lerp(120.0, 40.0))
}

/// One value of the grid as a heat map: th_s across, th_r up, the value in each cell's colour and text.
pub fn heat_map(
    grid: &Grid,
    cells: &[Vec<CellStats>],
    value: impl Fn(&CellStats) -> f64,
    title: &str,
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let values: Vec<Vec<f64>> = cells
        .iter()
        .map(|row| row.iter().map(&value).collect())
        .collect();
    let (lo, hi) = values
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let root = BitMapBackend::new(path, (1300, 720)).into_drawing_area();
    root.fill(&WHITE)?;
    let (nr, ns) = (grid.ratios.len(), grid.sums.len());
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..ns as f64, 0.0..nr as f64)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("th_s [samples]")
        .y_desc("th_r")
        .x_labels(ns)
        .y_labels(nr)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            if (x - x.floor() - 0.5).abs() < 0.01 || i >= ns {
                String::new()
            } else {
                format!("{:.0}", grid.sums[i])
            }
        })
        .y_label_formatter(&|y| {
            let i = y.floor() as usize;
            if i >= nr {
                String::new()
            } else {
                format!("{:.2}", grid.ratios[i])
            }
        })
        .label_style(("sans-serif", 12))
        .draw()?;
    for (r, row) in values.iter().enumerate() {
        for (s, &v) in row.iter().enumerate() {
            let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
            let (x, y) = (s as f64, r as f64);
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x, y), (x + 1.0, y + 1.0)],
                ramp(t).filled(),
            )))?;
            let text = if hi <= 1.0 + 1e-9 && lo >= 0.0 && title.contains('%') {
                format!("{:.0}", 100.0 * v)
            } else {
                format!("{v:.0}")
            };
            chart.draw_series(std::iter::once(Text::new(
                text,
                (x + 0.15, y + 0.75),
                ("sans-serif", 10)
                    .into_font()
                    .color(&if t > 0.6 { BLACK } else { WHITE }),
            )))?;
        }
    }
    root.present()?;
    Ok(())
}

/// Accuracy against mean time to decision: every cell of the first subject's FDA grid, its front,
/// the chosen cell, and the scikit-learn peer's front and choice on the same folds when it ran.
pub fn front(
    report: &ClassSetReport,
    chosen: &Selection,
    peer: Option<&PeerReport>,
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let cells: Vec<&CellStats> = report.first_subject_grid.iter().flatten().collect();
    let peer_front: Vec<(f64, f64)> = peer
        .iter()
        .flat_map(|p| &p.front)
        .map(|c| (1e3 * c.time_s, 100.0 * c.accuracy))
        .collect();
    let slowest = cells
        .iter()
        .map(|c| 1e3 * c.time_s)
        .chain(peer_front.iter().map(|p| p.0))
        .fold(100.0, f64::max);
    let root = BitMapBackend::new(path, (1000, 620)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{} — {}, FDA: accuracy against time to decision, every (th_r, th_s)",
                report.name, report.subjects[0]
            ),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..1.05 * slowest, 0.0..100.0)?;
    chart
        .configure_mesh()
        .x_desc("mean time from onset to decision [ms]")
        .y_desc("cross-validated accuracy [%]")
        .label_style(("sans-serif", 14))
        .draw()?;
    let grey = BLACK.mix(0.25);
    chart
        .draw_series(
            cells
                .iter()
                .map(|c| Circle::new((1e3 * c.time_s, 100.0 * c.accuracy), 2, grey.filled())),
        )?
        .label("a grid cell")
        .legend(move |(x, y)| Circle::new((x + 9, y), 3, grey.filled()));
    let ours = COLOURS[0];
    let step = |points: &[(f64, f64)]| -> Vec<(f64, f64)> {
        // A front is a staircase: each cell's accuracy holds until the next, slower one.
        let mut line = Vec::new();
        for (i, &(t, a)) in points.iter().enumerate() {
            if i > 0 {
                line.push((t, points[i - 1].1));
            }
            line.push((t, a));
        }
        line
    };
    let front: Vec<(f64, f64)> = report
        .first_subject_front
        .iter()
        .map(|c| (1e3 * c.time_s, 100.0 * c.accuracy))
        .collect();
    chart
        .draw_series(LineSeries::new(step(&front), ours.stroke_width(2)))?
        .label("reachcast front")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], ours.stroke_width(3)));
    let c = chosen.cell;
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            (1e3 * c.time_s, 100.0 * c.accuracy),
            9,
            ours.filled(),
        )))?
        .label(format!(
            "chosen: th_r {:.2}, th_s {:.0} → {:.1} % in {:.0} ms",
            c.ratio_threshold,
            c.sum_threshold,
            100.0 * c.accuracy,
            1e3 * c.time_s
        ))
        .legend(move |(x, y)| TriangleMarker::new((x + 9, y), 6, ours.filled()));
    if let Some(peer) = peer {
        let theirs = COLOURS[1];
        chart
            .draw_series(LineSeries::new(step(&peer_front), theirs.stroke_width(2)))?
            .label("scikit-learn, same folds")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], theirs.stroke_width(3))
            });
        let p = peer.selection.cell;
        chart
            .draw_series(std::iter::once(TriangleMarker::new(
                (1e3 * p.time_s, 100.0 * p.accuracy),
                9,
                theirs.filled(),
            )))?
            .label(format!(
                "its choice: {:.1} % in {:.0} ms",
                100.0 * p.accuracy,
                1e3 * p.time_s
            ))
            .legend(move |(x, y)| TriangleMarker::new((x + 9, y), 6, theirs.filled()));
    }
    if let Some(b) = chosen.max_decision_s {
        let b = 1e3 * b;
        chart
            .draw_series(DashedLineSeries::new(
                [(b, 0.0), (b, 100.0)],
                6,
                4,
                BLACK.mix(0.6).stroke_width(1),
            ))?
            .label(format!("budget {b:.0} ms"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.6)));
    }
    legend(&mut chart)?;
    root.present()?;
    Ok(())
}
