//! SVG line plots (plotters) for benchmarks, sweep reports and curves.

use std::path::Path;

use plotters::prelude::*;

use fairl_trainer::error::TrainError;

use crate::palette::PALETTE;

/// One named line of (x, y) points.
pub struct Series {
    /// The line's label in the legend.
    pub name: String,
    /// (x, y) points in drawing order; those with a non-finite y (and on a log axis, y <= 0) are
    /// not drawn.
    pub points: Vec<(f64, f64)>,
}

/// Axis scaling of a plot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// A linear axis; [`line_plot`] pads the y range by 5 %.
    Linear,
    /// A logarithmic axis; [`line_plot`] leaves out points with y <= 0.
    Log,
}

/// Writes a line plot of `series` to `path` (SVG, 800 x 500).
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    y_scale: Scale,
    series: &[Series],
) -> Result<(), TrainError> {
    let err = |e: String| TrainError::Invalid(format!("{}: {e}", path.display()));
    let points = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in points {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let root = SVGBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .x_label_formatter(&|x| tick(*x))
                .y_label_formatter(&|y| tick(*y))
                .draw()
                .map_err(|e| err(e.to_string()))?;
            for (i, s) in series.iter().enumerate() {
                let colour = PALETTE[i % PALETTE.len()];
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|p| p.1.is_finite() && (y_scale == Scale::Linear || p.1 > 0.0))
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                    .map_err(|e| err(e.to_string()))?
                    .label(s.name.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                // A shape and a size of its own per series, hollow after the first, so that
                // series with the same values stay visible on top of each other.
                let size = 3 + 2 * (i % 3) as i32;
                let style = if i == 0 {
                    colour.filled()
                } else {
                    colour.stroke_width(2)
                };
                let drawn = match i % 4 {
                    0 => chart.draw_series(pts.into_iter().map(|p| Circle::new(p, size, style))),
                    1 => chart.draw_series(
                        pts.into_iter()
                            .map(|p| TriangleMarker::new(p, size + 1, style)),
                    ),
                    2 => chart.draw_series(pts.into_iter().map(|p| Cross::new(p, size, style))),
                    _ => {
                        chart.draw_series(pts.into_iter().map(|p| Circle::new(p, size + 2, style)))
                    }
                };
                drawn.map_err(|e| err(e.to_string()))?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(|e| err(e.to_string()))?;
        }};
    }
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70);
    match y_scale {
        Scale::Linear => {
            let pad = ((y1 - y0).abs() * 0.05).max(1e-9);
            draw!(builder
                .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
                .map_err(|e| err(e.to_string()))?)
        }
        Scale::Log => {
            let lo = if y0 > 0.0 { y0 / 2.0 } else { 1e-6 };
            let hi = if y1 > lo { y1 * 2.0 } else { lo * 10.0 };
            draw!(builder
                .build_cartesian_2d(x0..x1, (lo..hi).log_scale())
                .map_err(|e| err(e.to_string()))?)
        }
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// A tick label: at most 4 significant digits, no trailing zeros (`10`, not `10.0`; `0.0025`).
pub(crate) fn tick(v: f64) -> String {
    // A linear axis's tick at zero can come out as -5.6e-17 from the step arithmetic; no plotted
    // quantity (a correlation, a value difference, seconds) has ticks that small.
    if v.abs() < 1e-12 {
        return "0".to_string();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
    let text = format!("{v:.digits$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn ticks_are_short() {
        let cases = [
            (10.0, "10"),
            (0.58, "0.58"),
            (6400.0, "6400"),
            (0.0025, "0.0025"),
            (0.0, "0"),
            (-1.5, "-1.5"),
            (-5.551115123125783e-17, "0"),
        ];
        for (v, text) in cases {
            assert_eq!(super::tick(v), text);
        }
    }
}
