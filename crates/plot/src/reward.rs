//! `reward.svg`: the learned reward of a run on a grid dataset as a heatmap, beside the true
//! reward when the dataset has one, with the demonstrated states marked and the run's pearson
//! and EVD in the title. `fairl train` writes it; `fairl plot RUN` redraws it.

use std::path::{Path, PathBuf};

use fairl_mdp::Dataset;
use plotters::prelude::*;

use crate::palette::viridis;
use fairl_trainer::data;
use fairl_trainer::error::TrainError;
use fairl_trainer::output::{read_state_column, write_atomic, Summary};
use fairl_trainer::run::{self, SUMMARY_FILE};

/// The file a run's reward picture is written to.
pub const FILE: &str = "reward.svg";

/// At most this many blocks of cells along a side; larger grids are averaged over square
/// blocks of cells so that the picture stays readable (and the file small).
const MAX_BLOCKS: usize = 100;

/// Road maps of more segments are not drawn: a million segments make an SVG of about 50 MB,
/// which no viewer shows usefully.
pub const MAX_MAP_SEGMENTS: usize = 200_000;

/// What [`write()`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Drawn {
    /// The picture, at this path.
    Written(PathBuf),
    /// The run's dataset has no `grid` (its states are not cells of a rectangle) and no road
    /// geometry (`geometry.csv`).
    NoGrid,
    /// A road network of this many segments, more than [`MAX_MAP_SEGMENTS`].
    TooLarge(usize),
}

/// Draws `RUN/reward.svg` for the finished run `run_dir` (atomically; an older picture is
/// replaced), or says that its dataset has no grid.
pub fn write(run_dir: &Path) -> Result<Drawn, TrainError> {
    let opened = run::open(run_dir)?;
    let summary_path = run_dir.join(SUMMARY_FILE);
    if !summary_path.is_file() {
        return Err(TrainError::run_dir(
            run_dir,
            "has not finished; run `fairl resume` on it first",
        ));
    }
    let dataset = data::load(&opened.config.data, run_dir, None)?;
    let Some(grid) = dataset.mdp.grid else {
        return road_map(run_dir, &opened.config.data, &dataset, &summary_path);
    };
    let states = dataset.mdp.states();
    let learned = read_state_column(&run_dir.join("reward.csv"), states)?;
    let summary = Summary::read(&summary_path)?;
    let path = run_dir.join(FILE);
    let svg = render(&path, &dataset, grid, &learned, &summary)?;
    write_atomic(&path, svg.as_bytes())?;
    Ok(Drawn::Written(path))
}

/// A road network's `reward.svg` (a dataset with `geometry.csv`, `fairl generate road`): the
/// segments coloured by the learned reward beside the true one, with the first held-out trips'
/// demonstrated and predicted routes ([`crate::road_map`]); [`Drawn::NoGrid`] for a dataset
/// with neither a grid nor a geometry.
fn road_map(
    run_dir: &Path,
    config: &fairl_trainer::config::DataConfig,
    dataset: &Dataset,
    summary_path: &Path,
) -> Result<Drawn, TrainError> {
    let Some(dir) = config.dir.as_deref() else {
        return Ok(Drawn::NoGrid);
    };
    let dir = if dir.is_relative() {
        run_dir.join(dir)
    } else {
        dir.to_path_buf()
    };
    let Some(geometry) = fairl_mdp::env::road::read_geometry(&dir)? else {
        return Ok(Drawn::NoGrid);
    };
    if geometry.len() > MAX_MAP_SEGMENTS {
        return Ok(Drawn::TooLarge(geometry.len()));
    }
    let learned = read_state_column(&run_dir.join("reward.csv"), dataset.mdp.states())?;
    let summary = Summary::read(summary_path)?;
    let routes: Vec<crate::road_map::RouteDrawing> = summary
        .routes
        .iter()
        .flat_map(|r| &r.route_examples)
        .map(|(demonstrated, predicted)| crate::road_map::RouteDrawing {
            demonstrated: demonstrated.clone(),
            predicted: predicted.clone(),
        })
        .collect();
    let path = run_dir.join(FILE);
    crate::road_map::draw_road_map(
        &path,
        &geometry,
        &learned,
        dataset.reward.as_deref(),
        &routes,
    )?;
    Ok(Drawn::Written(path))
}

/// The SVG text; `path` only names the file in errors.
fn render(
    path: &Path,
    dataset: &Dataset,
    [width, height]: [usize; 2],
    learned: &[f64],
    summary: &Summary,
) -> Result<String, TrainError> {
    let err = |e: &dyn std::fmt::Display| {
        TrainError::Invalid(format!("{}: cannot draw the plot: {e}", path.display()))
    };
    let mut demonstrated = vec![false; dataset.mdp.states()];
    for step in dataset.demos.pairs() {
        demonstrated[step.state as usize] = true;
    }
    let mut panels = vec![("learned reward", learned)];
    if let Some(truth) = dataset.reward.as_deref() {
        panels.push(("true reward", truth));
    }
    let mut title = format!("{}: {}", summary.method, metrics_text(summary));
    title.push_str("   (dots: demonstrated states)");
    let columns = panels.len();
    let size = (560 * columns as u32, 560);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let root = root
            .titled(&title, ("sans-serif", 20))
            .map_err(|e| err(&e))?;
        let grid = Grid::new(width, height);
        for ((name, values), area) in panels.into_iter().zip(root.split_evenly((1, columns))) {
            let blocks = grid.average(values);
            let (map, bar) = area.split_horizontally(470);
            let range = finite_range(&blocks);
            heatmap(&map, name, &grid, &blocks, range, &demonstrated).map_err(|e| err(&e))?;
            colour_bar(&bar, range).map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

/// `pearson 0.371, EVD 0.772`, or what is known.
fn metrics_text(s: &Summary) -> String {
    match (s.pearson, s.evd) {
        (Some(p), Some(e)) => format!("pearson {p:.3}, EVD {e:.3}"),
        (Some(p), None) => format!("pearson {p:.3}"),
        _ => "no true reward to compare with".into(),
    }
}

/// A `width x height` grid of states (index x + y * width), drawn in square blocks of `block`
/// cells per side.
struct Grid {
    width: usize,
    height: usize,
    block: usize,
}

impl Grid {
    fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            block: width.max(height).div_ceil(MAX_BLOCKS).max(1),
        }
    }

    /// Blocks along x and y.
    fn blocks(&self) -> (usize, usize) {
        (
            self.width.div_ceil(self.block),
            self.height.div_ceil(self.block),
        )
    }

    /// The mean of `values` (one per state) over each block, row-major over blocks.
    fn average(&self, values: &[f64]) -> Vec<f64> {
        let (bw, bh) = self.blocks();
        let mut sums = vec![(0.0, 0usize); bw * bh];
        for y in 0..self.height {
            for x in 0..self.width {
                let cell = &mut sums[(y / self.block) * bw + x / self.block];
                cell.0 += values[x + y * self.width];
                cell.1 += 1;
            }
        }
        sums.into_iter().map(|(s, n)| s / n.max(1) as f64).collect()
    }
}

/// The smallest and largest finite value (0..1 when there is none, a unit span around a
/// constant).
fn finite_range(values: &[f64]) -> (f64, f64) {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, hi + 0.5)
    }
}

/// An integer tick label, or none between integers.
fn integer_tick(v: f64) -> String {
    if (v - v.round()).abs() < 1e-6 {
        format!("{}", v.round() as i64)
    } else {
        String::new()
    }
}

/// One heatmap: cells coloured by `blocks` over `range`, row 0 at the top (as the grid is
/// usually printed), demonstrated cells marked with a dot.
fn heatmap<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    name: &str,
    grid: &Grid,
    blocks: &[f64],
    (lo, hi): (f64, f64),
    demonstrated: &[bool],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (w, h) = (grid.width as f64, grid.height as f64);
    let mut chart = ChartBuilder::on(area)
        .caption(name, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(45)
        .build_cartesian_2d(-0.5..w - 0.5, -0.5..h - 0.5)?;
    // Plotters puts y = 0 at the bottom: row y is drawn at height - 1 - y.
    let flip = |y: f64| h - 1.0 - y;
    let row_label = |v: &f64| integer_tick(flip(*v));
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (column)")
        .y_desc("y (row)")
        .x_labels(grid.width.min(11))
        .y_labels(grid.height.min(11))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .x_label_formatter(&|v| integer_tick(*v))
        .y_label_formatter(&row_label)
        .draw()?;
    let (bw, _) = grid.blocks();
    let b = grid.block as f64;
    let span = hi - lo;
    chart.draw_series(blocks.iter().enumerate().map(|(k, &v)| {
        let (bx, by) = ((k % bw) as f64, (k / bw) as f64);
        let x0 = bx * b - 0.5;
        let x1 = ((bx + 1.0) * b).min(w) - 0.5;
        let y0 = flip(((by + 1.0) * b).min(h) - 1.0) - 0.5;
        let y1 = flip(by * b) + 0.5;
        Rectangle::new([(x0, y0), (x1, y1)], viridis((v - lo) / span).filled())
    }))?;
    let dots = demonstrated
        .iter()
        .enumerate()
        .filter(|(_, &d)| d)
        .map(|(s, _)| ((s % grid.width) as f64, flip((s / grid.width) as f64)));
    let radius = if grid.width.max(grid.height) > 40 {
        1
    } else {
        3
    };
    chart.draw_series(
        dots.clone()
            .map(|p| Circle::new(p, radius + 1, BLACK.filled())),
    )?;
    chart.draw_series(dots.map(|p| Circle::new(p, radius, WHITE.filled())))?;
    Ok(())
}

/// A vertical colour bar for `range`, labelled with its values.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    (lo, hi): (f64, f64),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(38)
        .margin_bottom(50)
        .margin_left(4)
        .right_y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_style(("sans-serif", 14))
        .y_label_formatter(&|v| crate::lines::tick(*v))
        .draw()?;
    const STEPS: usize = 64;
    let step = (hi - lo) / STEPS as f64;
    chart.draw_series((0..STEPS).map(|i| {
        let a = lo + i as f64 * step;
        Rectangle::new(
            [(0.0, a), (1.0, a + step)],
            viridis((i as f64 + 0.5) / STEPS as f64).filled(),
        )
    }))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_average_their_cells() {
        let grid = Grid::new(250, 2);
        assert_eq!(grid.block, 3);
        assert_eq!(grid.blocks(), (84, 1));
        let values: Vec<f64> = (0..500).map(|s| (s % 250) as f64).collect();
        let blocks = grid.average(&values);
        assert_eq!(blocks[0], 1.0);
        assert_eq!(blocks[83], 249.0);
    }

    #[test]
    fn ranges_ignore_non_finite_values_and_widen_constants() {
        assert_eq!(finite_range(&[1.0, f64::NAN, 3.0]), (1.0, 3.0));
        assert_eq!(finite_range(&[2.0, 2.0]), (1.5, 2.5));
        assert_eq!(finite_range(&[f64::NAN]), (0.0, 1.0));
    }
}
