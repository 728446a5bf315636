//! Percentile plots of latency distributions, as HdrHistogram draws them: latency (log scale)
//! against the percentile, whose axis is `1 / (1 − q)` on a log scale so the tail — 99 %, 99.9 %,
//! 99.99 % — gets as much room as the body.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::FontStyle;
use reachcast_shared_types::probe::Latency;

/// The font every figure of the workspace is drawn with: plotters' bitmap backend finds no system
/// fonts without fontconfig, so the workspace ships one (DejaVu Sans, its licence beside it).
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the shipped font as `sans-serif`.
pub fn register_font() -> Result<(), PlotError> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).map_err(|_| PlotError {
        path: "the shipped font".into(),
        message: "unreadable".into(),
    })
}

/// Line colours, one per series.
pub const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("drawing {path}: {message}")]
pub struct PlotError {
    path: String,
    message: String,
}

/// The quantiles a curve is drawn through: from the median to 1 − 1e-5, evenly on the plot's axis.
fn quantiles() -> impl Iterator<Item = f64> {
    (0..=100).map(|i| 1.0 - 0.5 * 10f64.powf(-(i as f64) * 4.3 / 100.0))
}

/// The percentile at `x = 1 / (1 − q)`, with as many decimals as it has nines: 90 %, 99.9 %.
fn percentile_label(x: f64) -> String {
    let decimals = (x.log10().round() as i64 - 2).max(0) as usize;
    format!("{:.*} %", decimals, 100.0 * (1.0 - 1.0 / x))
}

/// Draws each `(name, latency)` as a percentile curve into the PNG at `path`, titled `title`.
pub fn percentile_plot(
    path: &Path,
    title: &str,
    series: &[(String, &Latency)],
) -> Result<(), PlotError> {
    let fail = |e: &dyn std::fmt::Display| PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    register_font()?;
    let us = |l: &Latency, q: f64| (l.quantile(q).as_nanos() as f64 / 1e3).max(0.01);
    let curves: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .filter(|(_, l)| l.count() > 0)
        .map(|(name, l)| {
            let points = quantiles()
                .filter(|q| (1.0 - q) * (l.count() as f64) >= 1.0 || *q <= 0.5)
                .map(|q| (1.0 / (1.0 - q), us(l, q)))
                .collect();
            (name.as_str(), points)
        })
        .collect();
    let (lo, hi) = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|&(_, y)| y))
        .fold((f64::MAX, f64::MIN), |(lo, hi), y| (lo.min(y), hi.max(y)));
    let (lo, hi) = if lo > hi {
        (0.1, 10.0)
    } else {
        (
            10f64.powf(lo.log10().floor()),
            10f64.powf(hi.log10().ceil()),
        )
    };
    let root = BitMapBackend::new(path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((2.0f64..1e5).log_scale(), (lo..hi).log_scale())
        .map_err(|e| fail(&e))?;
    chart
        .configure_mesh()
        .x_desc("percentile")
        .y_desc("latency, µs")
        .x_labels(5)
        .x_label_formatter(&|x| percentile_label(*x))
        .y_label_formatter(&|y| format!("{y}"))
        .draw()
        .map_err(|e| fail(&e))?;
    for (i, (name, points)) in curves.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                colour.stroke_width(2),
            ))
            .map_err(|e| fail(&e))?
            .label(*name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| fail(&e))?;
    root.present().map_err(|e| fail(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_percentile_plot_is_a_png_of_its_size() {
        let mut fast = Latency::new();
        let mut slow = Latency::new();
        for k in 1..=10_000u64 {
            fast.record_ns(10_000 + k);
            slow.record_ns(50_000 + 10 * k);
        }
        let path = std::env::temp_dir().join(format!("reachcast-plot-{}.png", std::process::id()));
        percentile_plot(
            &path,
            "test",
            &[("fast".into(), &fast), ("slow".into(), &slow)],
        )
        .unwrap();
        let png = std::fs::read(&path).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        // Width and height, big-endian, in the IHDR chunk.
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 1100);
        assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 700);
        std::fs::remove_file(&path).unwrap();
        assert!(quantiles().all(|q| (0.5..1.0).contains(&q)));
        let labels: Vec<String> = [2.0, 10.0, 100.0, 1e3, 1e4, 1e5]
            .into_iter()
            .map(percentile_label)
            .collect();
        assert_eq!(
            labels,
            ["50 %", "90 %", "99 %", "99.9 %", "99.99 %", "99.999 %"]
        );
    }
}
