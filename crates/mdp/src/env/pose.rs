//! The pose MDP of the clinical experiment (docs/clinical.md; the paper's section IV-C).
//!
//! A patient's centre of pressure (COP) is discretised on a G x G grid and paired with the
//! direction of its last move, one of the eight compass directions: G x G x 8 states (80,000 for
//! G = 100). The eight actions set the new direction: from (x, y, v) action a goes, with
//! probability one, to (x + dx_a, y + dy_a, a), each coordinate clamped to the grid. Features are
//! the normalised position and the unit direction vector.
//!
//! Coordinates are in the patient's frame: x grows to the patient's right, y forwards. State
//! index `(y * G + x) * 8 + v`, so the eight directions of a cell are adjacent.

use crate::error::InvalidSetting;
use crate::invalid;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;
use crate::demos::Demonstrations;
use crate::error::MdpError;
use crate::features::Features;
use crate::mdp::{Mdp, Transitions};

/// Number of velocity directions, which is also the number of actions.
pub const DIRECTIONS: usize = 8;

/// Unit grid steps (dx, dy) of the directions, counter-clockwise from the right: right,
/// forward-right, forward, forward-left, left, backward-left, backward, backward-right.
pub const STEPS: [(i64, i64); DIRECTIONS] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

/// Names of the directions, aligned with [`STEPS`] (the instruction names).
pub const DIRECTION_NAMES: [&str; DIRECTIONS] = [
    "right",
    "forward-right",
    "forward",
    "forward-left",
    "left",
    "backward-left",
    "backward",
    "backward-right",
];

/// Feature column names.
pub const FEATURE_NAMES: [&str; 4] = ["x", "y", "dir_x", "dir_y"];

/// Largest supported grid side: 8 G^2 states must fit in u32 with room to spare.
pub const MAX_GRID: usize = 16_384;

/// The unit vector of direction `d` (diagonals have length 1, not sqrt 2).
pub fn unit(d: usize) -> [f64; 2] {
    // From the integer step rather than cos/sin of the angle, so the axis directions are exact.
    let (dx, dy) = STEPS[d];
    let norm = ((dx * dx + dy * dy) as f64).sqrt();
    [dx as f64 / norm, dy as f64 / norm]
}

/// The direction nearest to the angle of (dx, dy), `None` for (0, 0). For a unit grid step this
/// is its index in [`STEPS`]; ties between two directions go to the counter-clockwise one.
pub fn direction_of(dx: f64, dy: f64) -> Option<usize> {
    if dx == 0.0 && dy == 0.0 || !dx.is_finite() || !dy.is_finite() {
        return None;
    }
    let sector = (dy.atan2(dx) / std::f64::consts::FRAC_PI_4).round() as i64;
    Some(sector.rem_euclid(DIRECTIONS as i64) as usize)
}

/// The cells of an 8-connected straight line from `from` (excluded) to `to` (included), each
/// with the direction of the step that reaches it: `max(|dx|, |dy|)` unit steps, so a jump over
/// several cells between two samples becomes moves the deterministic MDP can make.
pub fn line_steps(from: [usize; 2], to: [usize; 2]) -> Vec<([usize; 2], usize)> {
    let (dx, dy) = (to[0] as i64 - from[0] as i64, to[1] as i64 - from[1] as i64);
    let n = dx.abs().max(dy.abs());
    let mut out = Vec::with_capacity(n as usize);
    let mut prev = [from[0] as i64, from[1] as i64];
    for i in 1..=n {
        // Rounded fractions of the major axis: every step changes each coordinate by at most 1
        // and the major one by exactly 1, so consecutive cells are always neighbours.
        let x = from[0] as i64 + (dx as f64 * i as f64 / n as f64).round() as i64;
        let y = from[1] as i64 + (dy as f64 * i as f64 / n as f64).round() as i64;
        let d = direction_of((x - prev[0]) as f64, (y - prev[1]) as f64)
            .expect("consecutive line cells differ");
        out.push(([x as usize, y as usize], d));
        prev = [x, y];
    }
    out
}

/// A physician's instruction: one of the eight directions or a return to the centre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Instruction {
    /// Move the centre of pressure forwards (+y, [`STEPS`] index 2).
    Forward,
    /// Move backwards (-y, index 6).
    Backward,
    /// Move to the patient's left (-x, index 4).
    Left,
    /// Move to the patient's right (+x, index 0).
    Right,
    /// Move forwards and to the left (index 3).
    ForwardLeft,
    /// Move forwards and to the right (index 1).
    ForwardRight,
    /// Move backwards and to the left (index 5).
    BackwardLeft,
    /// Move backwards and to the right (index 7).
    BackwardRight,
    /// Return to the centre; the one instruction with no direction.
    Origin,
}

impl Instruction {
    /// Every instruction in the column order of the paper's Table I.
    pub const ALL: [Instruction; 9] = [
        Instruction::Forward,
        Instruction::Backward,
        Instruction::Left,
        Instruction::Right,
        Instruction::ForwardLeft,
        Instruction::ForwardRight,
        Instruction::BackwardLeft,
        Instruction::BackwardRight,
        Instruction::Origin,
    ];

    /// The canonical name (`forward-left`, `origin`, ...).
    pub fn name(&self) -> &'static str {
        match self.direction() {
            Some(d) => DIRECTION_NAMES[d],
            None => "origin",
        }
    }

    /// The instructed direction (an index into [`STEPS`]); `None` for [`Instruction::Origin`].
    pub fn direction(&self) -> Option<usize> {
        Some(match self {
            Instruction::Right => 0,
            Instruction::ForwardRight => 1,
            Instruction::Forward => 2,
            Instruction::ForwardLeft => 3,
            Instruction::Left => 4,
            Instruction::BackwardLeft => 5,
            Instruction::Backward => 6,
            Instruction::BackwardRight => 7,
            Instruction::Origin => return None,
        })
    }

    /// The instruction of direction `d` (`d < 8`).
    pub fn from_direction(d: usize) -> Instruction {
        Self::ALL[..8]
            .iter()
            .copied()
            .find(|i| i.direction() == Some(d))
            .expect("direction index below 8")
    }

    /// Parses a label leniently: case, surrounding blanks and the separators `-`, `_`, space
    /// and `/` do not matter; `front`/`top` mean forward, `back`/`bottom` backward,
    /// `centre`/`center`/`home`/`return` origin, and the two words of a diagonal may come in
    /// either order (`right backward` is backward-right).
    pub fn parse_label(label: &str) -> Option<Instruction> {
        let lower = label.trim().to_lowercase();
        let words: Vec<&str> = lower
            .split(|c: char| c == '-' || c == '_' || c == '/' || c.is_whitespace())
            .filter(|w| !w.is_empty())
            .collect();
        let axis = |w: &str| match w {
            "forward" | "forwards" | "front" | "top" | "up" | "anterior" => Some((0, 1)),
            "backward" | "backwards" | "back" | "bottom" | "down" | "posterior" => Some((0, -1)),
            "left" => Some((-1, 0)),
            "right" => Some((1, 0)),
            _ => None,
        };
        let step = match words.as_slice() {
            [w] if matches!(
                *w,
                "origin" | "centre" | "center" | "home" | "return" | "middle"
            ) =>
            {
                return Some(Instruction::Origin)
            }
            [w] => axis(w)?,
            [a, b] => {
                let (a, b) = (axis(a)?, axis(b)?);
                // One word must name the sagittal axis and the other the lateral one.
                if a.0 * b.0 != 0 || a.1 * b.1 != 0 {
                    return None;
                }
                (a.0 + b.0, a.1 + b.1)
            }
            _ => return None,
        };
        let d = STEPS.iter().position(|&s| s == step)?;
        Some(Self::from_direction(d))
    }
}

impl fmt::Display for Instruction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Instruction {
    type Err = InvalidSetting;
    fn from_str(s: &str) -> Result<Self, InvalidSetting> {
        Instruction::parse_label(s).ok_or_else(|| {
            invalid!(
                "unknown instruction `{s}`: expected one of {}",
                Instruction::ALL.map(|i| i.name()).join(", ")
            )
        })
    }
}

/// The pose MDP on a G x G grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoseMdp {
    grid: usize,
}

impl PoseMdp {
    /// A G x G x 8 pose MDP; G must lie in 2..=[`MAX_GRID`].
    pub fn new(grid: usize) -> Result<Self, MdpError> {
        if !(2..=MAX_GRID).contains(&grid) {
            return Err(MdpError::invalid(format!(
                "pose grid = {grid} must lie in 2..={MAX_GRID}"
            )));
        }
        Ok(Self { grid })
    }

    /// The grid side G.
    pub fn grid(&self) -> usize {
        self.grid
    }

    /// Number of states, 8 G^2.
    pub fn states(&self) -> usize {
        self.grid * self.grid * DIRECTIONS
    }

    /// The state of cell (x, y) with direction `d`.
    #[inline]
    pub fn index(&self, x: usize, y: usize, d: usize) -> usize {
        debug_assert!(x < self.grid && y < self.grid && d < DIRECTIONS);
        (y * self.grid + x) * DIRECTIONS + d
    }

    /// The (x, y, direction) of state `s`.
    #[inline]
    pub fn decode(&self, s: usize) -> (usize, usize, usize) {
        let cell = s / DIRECTIONS;
        (cell % self.grid, cell / self.grid, s % DIRECTIONS)
    }

    /// The state reached from `s` by action `a` (the deterministic transition).
    pub fn step(&self, s: usize, a: usize) -> usize {
        let (x, y, _) = self.decode(s);
        let (dx, dy) = STEPS[a];
        let clamp = |v: i64| v.clamp(0, self.grid as i64 - 1) as usize;
        self.index(clamp(x as i64 + dx), clamp(y as i64 + dy), a)
    }

    /// The deterministic transitions, built directly in CSR form (one successor per row).
    pub fn transitions(&self) -> Transitions {
        let (states, rows) = (self.states(), self.states() * DIRECTIONS);
        let offsets: Vec<usize> = (0..=rows).collect();
        let mut next = Vec::with_capacity(rows);
        for s in 0..states {
            for a in 0..DIRECTIONS {
                next.push(self.step(s, a) as u32);
            }
        }
        Transitions::new(states, DIRECTIONS, offsets, next, vec![1.0; rows])
            .expect("pose transitions are valid by construction")
    }

    /// The MDP (named `pose`, no `grid`: the states are cells times directions).
    pub fn mdp(&self, gamma: f64) -> Result<Mdp, MdpError> {
        let mut mdp = Mdp::new(gamma, self.transitions())?;
        mdp.name = Some("pose".into());
        Ok(mdp)
    }

    /// Features [`FEATURE_NAMES`]: x / (G - 1), y / (G - 1) and the unit direction vector.
    pub fn features(&self) -> Features {
        let scale = 1.0 / (self.grid - 1) as f64;
        let units: Vec<[f64; 2]> = (0..DIRECTIONS).map(unit).collect();
        let mut data = Vec::with_capacity(self.states() * FEATURE_NAMES.len());
        for s in 0..self.states() {
            let (x, y, d) = self.decode(s);
            data.extend([
                (x as f64 * scale) as f32,
                (y as f64 * scale) as f32,
                units[d][0] as f32,
                units[d][1] as f32,
            ]);
        }
        Features::new(FEATURE_NAMES.map(String::from).to_vec(), data)
            .expect("pose features are finite by construction")
    }

    /// A dataset of this MDP with `demos` and no ground truth.
    pub fn dataset(&self, gamma: f64, demos: Demonstrations) -> Result<Dataset, MdpError> {
        Dataset::new(self.mdp(gamma)?, self.features(), demos, None, None)
    }

    /// The ideal reward of state `s` under `instruction`: the cosine between the state's
    /// direction and the instructed one; for origin, the direction from the cell towards
    /// `centre` (in cell coordinates, fractional allowed), 0 on the centre itself.
    pub fn ideal_reward(&self, s: usize, instruction: Instruction, centre: [f64; 2]) -> f64 {
        let (x, y, d) = self.decode(s);
        let u = unit(d);
        let target = match instruction.direction() {
            Some(t) => unit(t),
            None => {
                let (vx, vy) = (centre[0] - x as f64, centre[1] - y as f64);
                let norm = vx.hypot(vy);
                if norm < 1e-9 {
                    return 0.0;
                }
                [vx / norm, vy / norm]
            }
        };
        u[0] * target[0] + u[1] * target[1]
    }

    /// The centre of the grid in cell coordinates.
    pub fn grid_centre(&self) -> [f64; 2] {
        [(self.grid - 1) as f64 / 2.0; 2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_round_trips_and_transitions_are_deterministic() {
        let p = PoseMdp::new(5).unwrap();
        assert_eq!(p.states(), 200);
        for s in 0..p.states() {
            let (x, y, d) = p.decode(s);
            assert_eq!(p.index(x, y, d), s);
        }
        let t = p.transitions();
        t.check_rows_sum_to_one(0.0).unwrap();
        // From the corner (0, 0) going backward-left stays in the cell, direction changes.
        let s = p.index(0, 0, 2);
        assert_eq!(t.successors(s, 5).0, &[p.index(0, 0, 5) as u32]);
        assert_eq!(t.successors(s, 1).0, &[p.index(1, 1, 1) as u32]);
        assert!(PoseMdp::new(1).is_err());
    }

    #[test]
    fn directions_and_lines() {
        for (d, &(dx, dy)) in STEPS.iter().enumerate() {
            assert_eq!(direction_of(dx as f64, dy as f64), Some(d));
        }
        assert_eq!(direction_of(0.0, 0.0), None);
        let path = line_steps([0, 0], [5, 2]);
        assert_eq!(path.len(), 5);
        assert_eq!(path.last().unwrap().0, [5, 2]);
        let mut prev = [0usize, 0];
        for &(c, d) in &path {
            let (dx, dy) = STEPS[d];
            assert_eq!(
                [prev[0] as i64 + dx, prev[1] as i64 + dy],
                [c[0] as i64, c[1] as i64]
            );
            prev = c;
        }
        assert!(line_steps([3, 3], [3, 3]).is_empty());
    }

    #[test]
    fn labels_parse_leniently() {
        assert_eq!(
            Instruction::parse_label(" Top Left"),
            Some(Instruction::ForwardLeft)
        );
        assert_eq!(
            Instruction::parse_label("right_backward"),
            Some(Instruction::BackwardRight)
        );
        assert_eq!(
            Instruction::parse_label("centre"),
            Some(Instruction::Origin)
        );
        assert_eq!(Instruction::parse_label("left right"), None);
        assert_eq!(Instruction::parse_label("sideways"), None);
        for i in Instruction::ALL {
            assert_eq!(i.name().parse::<Instruction>(), Ok(i));
        }
    }

    #[test]
    fn ideal_reward_is_a_cosine() {
        let p = PoseMdp::new(11).unwrap();
        let c = p.grid_centre();
        let fwd = p.index(2, 2, 2);
        assert!((p.ideal_reward(fwd, Instruction::Forward, c) - 1.0).abs() < 1e-12);
        assert!((p.ideal_reward(fwd, Instruction::Backward, c) + 1.0).abs() < 1e-12);
        assert!(p.ideal_reward(fwd, Instruction::Right, c).abs() < 1e-12);
        // At (2, 2) the centre (5, 5) lies forward-right: moving forward-right scores 1.
        let fr = p.index(2, 2, 1);
        assert!((p.ideal_reward(fr, Instruction::Origin, c) - 1.0).abs() < 1e-12);
        assert_eq!(
            p.ideal_reward(p.index(5, 5, 0), Instruction::Origin, c),
            0.0
        );
        let f = p.features();
        assert_eq!(f.row(p.index(10, 0, 4)), &[1.0, 0.0, -1.0, 0.0]);
    }
}
