//! SVG plots of a session: its COP trajectory coloured by instruction, and the learned reward of
//! each segment over the grid.

use std::path::Path;

use fairl_mdp::env::pose::{direction_of, Instruction, PoseMdp, DIRECTIONS};
use plotters::prelude::*;

use crate::read::Recording;
use crate::segments::GridMap;
use fairl_plot::{viridis, PALETTE};
use fairl_trainer::error::TrainError;

/// Grey for samples without an instruction; instructions take the shared palette in Table I
/// order, skipping its grey.
const INSTRUCTION_COLOURS: [RGBColor; 9] = [
    PALETTE[0], PALETTE[1], PALETTE[2], PALETTE[3], PALETTE[4], PALETTE[5], PALETTE[6], PALETTE[8],
    PALETTE[9],
];
const NO_INSTRUCTION: RGBColor = RGBColor(170, 170, 170);

fn colour(label: Option<Instruction>) -> RGBColor {
    match label {
        Some(i) => INSTRUCTION_COLOURS[Instruction::ALL.iter().position(|&j| j == i).unwrap_or(0)],
        None => NO_INSTRUCTION,
    }
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Invalid(format!("{}: cannot draw the plot: {e}", path.display()))
}

/// The COP trajectory of `rec` in the patient frame, one colour per instruction.
pub fn trajectory(path: &Path, rec: &Recording, map: &GridMap) -> Result<(), TrainError> {
    let err = |e: &dyn std::fmt::Display| plot_err(path, e);
    let root = SVGBackend::new(path, (720, 720)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (lo, hi) = (map.min, map.max());
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("session {}: centre of pressure", rec.session),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(lo[0]..hi[0], lo[1]..hi[1])
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("right")
        .y_desc("forward")
        .draw()
        .map_err(|e| err(&e))?;
    // Runs of samples under one label; each run starts at the previous run's last point so that
    // the path stays connected.
    let mut labelled = [false; 10];
    let mut start = 0;
    let samples = &rec.samples;
    while start < samples.len() {
        let label = samples[start].label;
        let mut end = start;
        while end + 1 < samples.len() && samples[end + 1].label == label {
            end += 1;
        }
        let from = start.saturating_sub(1);
        let points: Vec<(f64, f64)> = samples[from..=end]
            .iter()
            .map(|s| (s.pos[0], s.pos[1]))
            .collect();
        let c = colour(label);
        let series = chart
            .draw_series(LineSeries::new(points, c.stroke_width(2)))
            .map_err(|e| err(&e))?;
        let slot = label
            .and_then(|i| Instruction::ALL.iter().position(|&j| j == i))
            .unwrap_or(9);
        if !labelled[slot] {
            labelled[slot] = true;
            let name = label.map(|i| i.name()).unwrap_or("no instruction");
            series.label(name).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
            });
        }
        start = end + 1;
    }
    if let Some(first) = samples.first() {
        chart
            .draw_series(std::iter::once(Circle::new(
                (first.pos[0], first.pos[1]),
                5,
                BLACK.filled(),
            )))
            .map_err(|e| err(&e))?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 9, y), 4, BLACK.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// One panel of [`rewards`].
pub struct RewardPanel<'a> {
    /// The instruction of the segment, named in the panel's caption.
    pub instruction: Instruction,
    /// The learned reward of every state.
    pub reward: &'a [f32],
    /// The states visited under the instruction (drawn as dots).
    pub visited: &'a [u32],
    /// The segment's score, shown in the caption (`score n/a` when it is not finite, such as the
    /// NaN of an undefined score).
    pub score: f64,
}

/// The direction whose reward a panel shows at cell (x, y): the instructed one, or for origin
/// the one pointing to the centre (any, on the centre itself).
fn shown_direction(i: Instruction, x: usize, y: usize, centre: [f64; 2]) -> usize {
    i.direction()
        .unwrap_or_else(|| direction_of(centre[0] - x as f64, centre[1] - y as f64).unwrap_or(0))
}

/// For each segment of a session, the learned reward of moving as instructed at each cell
/// (averaged over blocks of cells so that at most `max_cells` blocks span a side), scaled to the
/// panel's range, with the visited cells as dots.
pub fn rewards(
    path: &Path,
    session: &str,
    pose: &PoseMdp,
    map: &GridMap,
    centre: [f64; 2],
    panels: &[RewardPanel],
    max_cells: usize,
) -> Result<(), TrainError> {
    let err = |e: &dyn std::fmt::Display| plot_err(path, e);
    let cols = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(cols);
    let root =
        SVGBackend::new(path, (380 * cols as u32, 400 * rows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root
        .titled(
            &format!("session {session}: learned reward of moving as instructed (yellow = high)"),
            ("sans-serif", 20),
        )
        .map_err(|e| err(&e))?;
    let g = pose.grid();
    let block = g.div_ceil(max_cells.max(1));
    let blocks = g.div_ceil(block);
    let (lo, hi) = (map.min, map.max());
    for (panel, area) in panels.iter().zip(root.split_evenly((rows, cols))) {
        let mut values = vec![0f64; blocks * blocks];
        for by in 0..blocks {
            for bx in 0..blocks {
                let (mut sum, mut n) = (0.0, 0);
                for y in by * block..((by + 1) * block).min(g) {
                    for x in bx * block..((bx + 1) * block).min(g) {
                        let d = shown_direction(panel.instruction, x, y, centre);
                        sum += panel.reward[pose.index(x, y, d)] as f64;
                        n += 1;
                    }
                }
                values[by * blocks + bx] = sum / n.max(1) as f64;
            }
        }
        let (vmin, vmax) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let span = if vmax > vmin { vmax - vmin } else { 1.0 };
        let score = if panel.score.is_finite() {
            format!("score {:.3}", panel.score)
        } else {
            "score n/a".into()
        };
        let mut chart = ChartBuilder::on(&area)
            .caption(
                format!("{}: {score}", panel.instruction),
                ("sans-serif", 16),
            )
            .margin(8)
            .x_label_area_size(25)
            .y_label_area_size(40)
            .build_cartesian_2d(lo[0]..hi[0], lo[1]..hi[1])
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(5)
            .y_labels(5)
            .draw()
            .map_err(|e| err(&e))?;
        let rects = (0..blocks * blocks).map(|k| {
            let (bx, by) = (k % blocks, k / blocks);
            let a = map.to_cop([(bx * block) as f64 - 0.5, (by * block) as f64 - 0.5]);
            let b = map.to_cop([
                (((bx + 1) * block).min(g)) as f64 - 0.5,
                (((by + 1) * block).min(g)) as f64 - 0.5,
            ]);
            let c = viridis((values[k] - vmin) / span);
            Rectangle::new([(a[0], a[1]), (b[0], b[1])], c.filled())
        });
        chart.draw_series(rects).map_err(|e| err(&e))?;
        let mut cells: Vec<usize> = panel
            .visited
            .iter()
            .map(|&s| s as usize / DIRECTIONS)
            .collect();
        cells.dedup();
        cells.sort_unstable();
        cells.dedup();
        let dots = cells.into_iter().map(|c| {
            let p = map.to_cop([(c % g) as f64, (c / g) as f64]);
            Circle::new((p[0], p[1]), 2, WHITE.filled())
        });
        chart.draw_series(dots).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}
