//! From COP samples to pose-MDP demonstrations: the grid, the moves between successive distinct
//! cells, and one set of trajectories per (session, instruction) segment.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use fairl_mdp::env::pose::{direction_of, line_steps, Instruction, PoseMdp};
use fairl_mdp::{Step, Trajectory};
use serde::{Deserialize, Serialize};

use crate::config::{Centre, GridConfig};
use crate::read::Recording;
use fairl_trainer::error::TrainError;

/// The map from patient-frame COP coordinates to grid cells.
///
/// Cell i of an axis covers `[min + i cell, min + (i + 1) cell)`; in "grid coordinates" the
/// centre of cell i is at i. A box taken from the data is square (equal cell sides), so the eight
/// grid directions are the eight compass directions of the COP.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridMap {
    /// Cells per side G.
    pub size: usize,
    /// Lower corner (right, forward) of the box.
    pub min: [f64; 2],
    /// Side of a cell along each axis.
    pub cell: [f64; 2],
}

impl GridMap {
    /// A square box around `points`, widened by `margin` of the range on each side. A box with no
    /// extent (a single point) gets a unit side, so that every point maps to a cell.
    pub fn fit(size: usize, points: impl IntoIterator<Item = [f64; 2]>, margin: f64) -> GridMap {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if !lo[0].is_finite() {
            (lo, hi) = ([0.0; 2], [0.0; 2]);
        }
        let mut side = (hi[0] - lo[0]).max(hi[1] - lo[1]) * (1.0 + 2.0 * margin);
        if side <= 0.0 {
            side = 1.0;
        }
        let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        GridMap {
            size,
            min: [mid[0] - side / 2.0, mid[1] - side / 2.0],
            cell: [side / size as f64; 2],
        }
    }

    /// The fixed box `[right_min, right_max, forward_min, forward_max]`.
    pub fn fixed(size: usize, b: [f64; 4]) -> GridMap {
        GridMap {
            size,
            min: [b[0], b[2]],
            cell: [(b[1] - b[0]) / size as f64, (b[3] - b[2]) / size as f64],
        }
    }

    /// Upper corner of the box.
    pub fn max(&self) -> [f64; 2] {
        [
            self.min[0] + self.cell[0] * self.size as f64,
            self.min[1] + self.cell[1] * self.size as f64,
        ]
    }

    /// The cell of `p`, and whether `p` lay outside the box (and was clamped to its border).
    pub fn cell_of(&self, p: [f64; 2]) -> ([usize; 2], bool) {
        let mut out = [0; 2];
        let mut clamped = false;
        for k in 0..2 {
            let i = ((p[k] - self.min[k]) / self.cell[k]).floor();
            let top = (self.size - 1) as f64;
            clamped |= !(0.0..=top).contains(&i);
            out[k] = i.clamp(0.0, top) as usize;
        }
        (out, clamped)
    }

    /// `p` in grid coordinates (cell centres at integers).
    pub fn to_grid(&self, p: [f64; 2]) -> [f64; 2] {
        [0, 1].map(|k| (p[k] - self.min[k]) / self.cell[k] - 0.5)
    }

    /// Grid coordinates back to COP coordinates.
    pub fn to_cop(&self, g: [f64; 2]) -> [f64; 2] {
        [0, 1].map(|k| self.min[k] + (g[k] + 0.5) * self.cell[k])
    }
}

/// The grid map of every recording under `[grid] bounds`: one shared map, or one per session.
pub fn grid_maps(config: &GridConfig, recordings: &[Recording]) -> Vec<GridMap> {
    use crate::config::Bounds;
    let points = |r: &Recording| r.samples.iter().map(|s| s.pos).collect::<Vec<_>>();
    match &config.bounds {
        Bounds::Fixed(b) => vec![GridMap::fixed(config.size, *b); recordings.len()],
        Bounds::Named(n) if n == "session" => recordings
            .iter()
            .map(|r| GridMap::fit(config.size, points(r), config.margin))
            .collect(),
        Bounds::Named(_) => {
            let all = recordings.iter().flat_map(points);
            vec![GridMap::fit(config.size, all, config.margin); recordings.len()]
        }
    }
}

/// One move on the grid: the cell it reaches, the COP's direction, and the instruction and line
/// of the sample where it was observed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    /// The cell the move reaches, `[x, y]` on the grid.
    pub cell: [usize; 2],
    /// The direction of the move, an index into [`fairl_mdp::env::pose::STEPS`].
    pub dir: usize,
    /// The instruction in force at the sample where the move was observed; `None` when none was.
    pub label: Option<Instruction>,
    /// The 1-based line of that sample in its file.
    pub line: usize,
}

/// The positions of `rec` smoothed by a centred moving average `width` wide (in time units; the
/// number of samples comes from the median sample interval; 0 = none), so that measurement noise
/// on a cell border does not make spurious moves.
pub fn smoothed(rec: &Recording, width: f64) -> Vec<[f64; 2]> {
    let n = rec.samples.len();
    let mut dts: Vec<f64> = rec
        .samples
        .windows(2)
        .map(|w| w[1].time - w[0].time)
        .filter(|&d| d > 0.0)
        .collect();
    dts.sort_by(f64::total_cmp);
    let half = match dts.get(dts.len() / 2) {
        Some(&dt) if width > 0.0 => ((width / dt / 2.0).round() as usize).min(n),
        _ => 0,
    };
    let mut prefix = vec![[0.0f64; 2]; n + 1];
    for (i, s) in rec.samples.iter().enumerate() {
        prefix[i + 1] = [prefix[i][0] + s.pos[0], prefix[i][1] + s.pos[1]];
    }
    (0..n)
        .map(|i| {
            let (lo, hi) = (i.saturating_sub(half), (i + half + 1).min(n));
            let k = (hi - lo) as f64;
            [0, 1].map(|j| (prefix[hi][j] - prefix[lo][j]) / k)
        })
        .collect()
}

/// The moves of a recording between successive distinct cells, and the number of samples
/// clamped to the grid's border.
///
/// A move's direction is that of the COP displacement from where it entered the previous cell to
/// where it enters the new one, not that of the cell step: a diagonal movement crosses cell
/// borders one axis at a time, so the cell steps form a staircase of straight moves, while the
/// displacement between entry points follows the movement. A jump over several cells becomes a
/// straight 8-connected line of cells, all with the jump's direction.
pub fn moves(rec: &Recording, positions: &[[f64; 2]], map: &GridMap) -> (Vec<Move>, usize) {
    let mut out = Vec::new();
    let mut clamped = 0;
    let mut current: Option<([usize; 2], [f64; 2])> = None;
    for (s, &p) in rec.samples.iter().zip(positions) {
        let (cell, outside) = map.cell_of(p);
        clamped += outside as usize;
        match current {
            Some((from, _)) if from == cell => continue,
            Some((from, entry)) => {
                // Distinct cells of a clamped point can share its position: fall back to the step.
                let (dx, dy) = (p[0] - entry[0], p[1] - entry[1]);
                let step = [
                    cell[0] as f64 - from[0] as f64,
                    cell[1] as f64 - from[1] as f64,
                ];
                let dir = direction_of(dx / map.cell[0], dy / map.cell[1])
                    .or_else(|| direction_of(step[0], step[1]))
                    .expect("distinct cells");
                for (c, _) in line_steps(from, cell) {
                    out.push(Move {
                        cell: c,
                        dir,
                        label: s.label,
                        line: s.line,
                    });
                }
            }
            None => {}
        }
        current = Some((cell, p));
    }
    (out, clamped)
}

/// The demonstrations of one (session, instruction).
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// The file of the recording the segment comes from.
    pub file: PathBuf,
    /// Session id (`1u`, `1s`, ...).
    pub session: String,
    /// The instruction every pair of the segment was made under.
    pub instruction: Instruction,
    /// Runs of consecutive pairs under this instruction, ids 0, 1, ...
    pub trajectories: Vec<Trajectory>,
    /// Distinct states reached by the moves made under this instruction, sorted: the states the
    /// score is computed over.
    pub visited: Vec<u32>,
    /// First and last line of the samples behind the segment's moves.
    pub lines: (usize, usize),
}

impl Segment {
    /// Number of (state, action) pairs.
    pub fn pairs(&self) -> usize {
        self.trajectories.iter().map(|t| t.steps.len()).sum()
    }
    /// `1u/forward`, for messages and folder names.
    pub fn name(&self) -> String {
        format!("{}/{}", self.session, self.instruction)
    }
}

/// Splits the moves of a recording into segments, in the column order of Table I.
///
/// Each move m > 0 gives the pair (state after move m - 1, direction of move m), which belongs to
/// the instruction in force when move m was observed: the response to the current instruction
/// from where the patient was. Consecutive pairs of one instruction form a trajectory. (The
/// likelihood uses only the pairs; the recorded next cell may differ from the model's
/// deterministic successor, e.g. a diagonal movement reaches a side neighbour first.)
pub fn segments(rec: &Recording, moves: &[Move], pose: &PoseMdp) -> Vec<Segment> {
    struct Acc {
        trajectories: Vec<Trajectory>,
        visited: BTreeSet<u32>,
        lines: (usize, usize),
        /// Index of the last move appended, to tell a continuing run from a new one.
        last: usize,
    }
    let mut acc: BTreeMap<Instruction, Acc> = BTreeMap::new();
    for m in 1..moves.len() {
        let Some(label) = moves[m].label else {
            continue;
        };
        let (prev, next) = (&moves[m - 1], &moves[m]);
        let state = pose.index(prev.cell[0], prev.cell[1], prev.dir) as u32;
        let arrival = pose.index(next.cell[0], next.cell[1], next.dir) as u32;
        let step = Step {
            state,
            action: next.dir as u32,
            goal: None,
        };
        let a = acc.entry(label).or_insert_with(|| Acc {
            trajectories: Vec::new(),
            visited: BTreeSet::new(),
            lines: (prev.line, next.line),
            last: usize::MAX,
        });
        if a.last != m - 1 {
            let id = a.trajectories.len() as u64;
            a.trajectories.push(Trajectory {
                id,
                steps: Vec::new(),
            });
        }
        a.trajectories.last_mut().expect("pushed").steps.push(step);
        a.visited.insert(arrival);
        a.lines.1 = next.line;
        a.last = m;
    }
    Instruction::ALL
        .iter()
        .filter_map(|i| acc.remove(i).map(|a| (*i, a)))
        .map(|(instruction, a)| Segment {
            file: rec.file.clone(),
            session: rec.session.clone(),
            instruction,
            trajectories: a.trajectories,
            visited: a.visited.into_iter().collect(),
            lines: a.lines,
        })
        .collect()
}

/// The centre `origin` points to, in grid coordinates of `map`.
pub fn centre(config: &GridConfig, rec: &Recording, map: &GridMap) -> [f64; 2] {
    match &config.centre {
        Centre::Fixed(c) => map.to_grid(*c),
        Centre::Named(n) if n == "zero" => map.to_grid([0.0, 0.0]),
        Centre::Named(n) if n == "grid" => [(map.size - 1) as f64 / 2.0; 2],
        // "start": the cell of the first sample, where the patient sat before the first
        // instruction.
        Centre::Named(_) => match rec.samples.first() {
            Some(s) => {
                let (c, _) = map.cell_of(s.pos);
                [c[0] as f64, c[1] as f64]
            }
            None => [(map.size - 1) as f64 / 2.0; 2],
        },
    }
}

/// The error for a recording without any move between cells.
pub fn no_movement(rec: &Recording, map: &GridMap) -> TrainError {
    let (first, last) = (
        rec.samples.first().map(|s| s.line).unwrap_or(0),
        rec.samples.last().map(|s| s.line).unwrap_or(0),
    );
    let cell = rec
        .samples
        .first()
        .map(|s| map.cell_of(s.pos).0)
        .unwrap_or([0, 0]);
    rec.error(
        None,
        format!(
            "session `{}` (lines {first}-{last}): no movement: the COP never leaves grid cell \
             ({}, {}) of the {g} x {g} grid",
            rec.session,
            cell[0],
            cell[1],
            g = map.size
        ),
    )
}
