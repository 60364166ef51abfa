//! The windy N x N gridworld (docs/environments.md) and the transition model shared with objectworld.

use crate::error::InvalidSetting;
use crate::invalid;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{validate_common, GridDemos, ACTIONS, MOVES};
use crate::dataset::Dataset;
use crate::error::MdpError;
use crate::features::Features;
use crate::mdp::Transitions;

/// Largest feature matrix (in values) a generator builds, so that a one-hot encoding of a huge
/// grid fails with a message instead of exhausting memory (2^28 f32 values = 1 GiB).
pub const MAX_FEATURE_VALUES: usize = 1 << 28;

/// Transitions of the windy N x N grid with the five actions of [`MOVES`].
///
/// From cell s with action a, each of the five actions' destination cells receives `wind / 5`
/// and the intended destination another `1 - wind`, so the intended move happens with
/// probability `1 - wind + wind / 5`. A move off the grid stays in place (its mass is added to
/// s). Successors are sorted by state and merged, zero probabilities are dropped.
///
/// Probabilities are stored as f32; the largest entry of each row is set to one minus the sum of
/// the others, so that every row's sum (in f64 over the stored f32 values) is within half an f32
/// ulp (about 3e-8) of 1. The CSR arrays are allocated once at their final size: a 1000 x 1000
/// grid (25 million entries) needs about 240 MB and no per-state allocation.
///
/// # Panics
/// If `n == 0`, `n * n` exceeds `u32::MAX`, or `wind` is outside [0, 1].
pub fn grid_transitions(n: usize, wind: f64) -> Transitions {
    assert!(n > 0, "grid size must be at least 1");
    assert!(
        (0.0..=1.0).contains(&wind),
        "wind = {wind} must lie in [0, 1]"
    );
    let states = n
        .checked_mul(n)
        .filter(|&s| s <= u32::MAX as usize)
        .expect("grid too large");
    let rows = states * ACTIONS;
    let mut offsets = Vec::with_capacity(rows + 1);
    let mut next_states = Vec::with_capacity(rows * ACTIONS);
    let mut probs = Vec::with_capacity(rows * ACTIONS);
    offsets.push(0);
    let noise = wind / ACTIONS as f64;
    for s in 0..states {
        let (x, y) = ((s % n) as i64, (s / n) as i64);
        let dest: [u32; ACTIONS] = MOVES.map(|(dx, dy)| {
            let (nx, ny) = (x + dx, y + dy);
            if nx >= 0 && ny >= 0 && (nx as usize) < n && (ny as usize) < n {
                (nx as usize + ny as usize * n) as u32
            } else {
                s as u32
            }
        });
        for a in 0..ACTIONS {
            // Merge the five (destination, probability) pairs into a tiny sorted row.
            let mut row = [(0u32, 0f64); ACTIONS];
            let mut len = 0;
            for (b, &d) in dest.iter().enumerate() {
                let p = noise + if b == a { 1.0 - wind } else { 0.0 };
                if p <= 0.0 {
                    continue;
                }
                match row[..len].iter_mut().find(|e| e.0 == d) {
                    Some(e) => e.1 += p,
                    None => {
                        row[len] = (d, p);
                        len += 1;
                    }
                }
            }
            let row = &mut row[..len];
            row.sort_unstable_by_key(|e| e.0);
            let largest = (0..len).fold(0, |m, i| if row[i].1 > row[m].1 { i } else { m });
            let others: f64 = (0..len)
                .filter(|&i| i != largest)
                .map(|i| row[i].1 as f32 as f64)
                .sum();
            for (i, &(d, p)) in row.iter().enumerate() {
                next_states.push(d);
                probs.push(if i == largest {
                    (1.0 - others) as f32
                } else {
                    p as f32
                });
            }
            offsets.push(next_states.len());
        }
    }
    Transitions::new(states, ACTIONS, offsets, next_states, probs)
        .expect("grid transitions are valid by construction")
}

/// Which state features a gridworld gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GridFeatures {
    /// One-hot x (`x_0 .. x_{N-1}`), one-hot y (`y_0 .. y_{N-1}`), then `x_norm`, `y_norm`:
    /// 2N + 2 columns. Too big for huge grids (validation rejects more than
    /// [`MAX_FEATURE_VALUES`] values).
    #[default]
    OneHot,
    /// Only `x_norm = x / (N - 1)` and `y_norm = y / (N - 1)` (0 when N = 1): two columns, the
    /// choice for grids of a million states.
    Coordinates,
}

impl GridFeatures {
    /// Number of feature columns on an N x N grid.
    pub fn dim(&self, n: usize) -> usize {
        match self {
            GridFeatures::OneHot => 2 * n + 2,
            GridFeatures::Coordinates => 2,
        }
    }
}

/// Settings of a gridworld dataset.
///
/// The reward is 1 on the goal cell and 0 elsewhere, or, with `random_rewards = Some(k)`, `k`
/// distinct cells drawn with the seed get rewards uniform in (0, 1] (and the rest 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridworldConfig {
    /// Side N of the grid.
    pub grid: usize,
    /// Probability mass spread uniformly over the five actions' cells.
    pub wind: f64,
    /// Discount factor.
    pub gamma: f64,
    /// Number of demonstrated trajectories.
    pub trajectories: usize,
    /// Steps per trajectory.
    pub length: usize,
    /// Goal cell `[x, y]`; `None` means the far corner `[N - 1, N - 1]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal: Option<[usize; 2]>,
    /// When set, this many random cells get random rewards instead of a single goal
    /// (`goal` must then be unset).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub random_rewards: Option<usize>,
    /// The feature encoding.
    pub features: GridFeatures,
    /// Seed of the reward cells (stream 0) and of the demonstrations (stream 1).
    pub seed: u64,
}

impl Default for GridworldConfig {
    fn default() -> Self {
        Self {
            grid: 10,
            wind: super::DEFAULT_WIND,
            gamma: crate::DEFAULT_GAMMA,
            trajectories: super::DEFAULT_TRAJECTORIES,
            length: super::DEFAULT_LENGTH,
            goal: None,
            random_rewards: None,
            features: GridFeatures::OneHot,
            seed: 0,
        }
    }
}

impl GridworldConfig {
    /// Checks every setting; the message names the offending field.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        validate_common(
            self.grid,
            self.wind,
            self.gamma,
            self.trajectories,
            self.length,
        )?;
        let states = self.grid * self.grid;
        if let Some([x, y]) = self.goal {
            if x >= self.grid || y >= self.grid {
                return Err(invalid!(
                    "goal [{x}, {y}] is outside the {0} x {0} grid",
                    self.grid
                ));
            }
        }
        if let Some(k) = self.random_rewards {
            if self.goal.is_some() {
                return Err("set either goal or random_rewards, not both".into());
            }
            if k == 0 || k > states {
                return Err(invalid!("random_rewards = {k} must lie in 1..={states}"));
            }
        }
        let values = self.features.dim(self.grid).saturating_mul(states);
        if values > MAX_FEATURE_VALUES {
            return Err(invalid!(
                "{} features for {states} states need {values} values (limit {MAX_FEATURE_VALUES}); \
                 use features = \"coordinates\"",
                self.features.dim(self.grid)
            ));
        }
        Ok(())
    }

    /// The goal cell actually used (the far corner when `goal` is unset).
    pub fn goal_cell(&self) -> [usize; 2] {
        self.goal.unwrap_or([self.grid.saturating_sub(1); 2])
    }

    /// The ground-truth reward, one value per state.
    pub fn reward(&self) -> Vec<f64> {
        let states = self.grid * self.grid;
        let mut reward = vec![0.0; states];
        match self.random_rewards {
            Some(k) => {
                let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
                for s in rand::seq::index::sample(&mut rng, states, k.min(states)) {
                    // random() is in [0, 1); 1 - u is in (0, 1] so that no chosen cell is 0.
                    reward[s] = 1.0 - rng.random::<f64>();
                }
            }
            None => {
                let [x, y] = self.goal_cell();
                reward[x + y * self.grid] = 1.0;
            }
        }
        reward
    }

    /// The grid and demonstration settings of [`super::GridDemos`].
    fn grid_demos(&self) -> GridDemos {
        GridDemos {
            grid: self.grid,
            gamma: self.gamma,
            wind: self.wind,
            trajectories: self.trajectories,
            length: self.length,
            seed: self.seed,
        }
    }

    /// Builds the dataset: MDP (named `gridworld`, with its grid), features, reward and the
    /// demonstrations of the noisy optimal demonstrator of docs/environments.md. No objects.
    pub fn generate(&self) -> Result<Dataset, MdpError> {
        self.validate()?;
        let reward = self.reward();
        let features = gridworld_features(self.grid, self.features);
        self.grid_demos()
            .dataset("gridworld", features, reward, None)
    }
}

/// Gridworld features for an N x N grid (see [`GridFeatures`] for the columns).
pub fn gridworld_features(n: usize, kind: GridFeatures) -> Features {
    let mut names = Vec::with_capacity(kind.dim(n));
    if kind == GridFeatures::OneHot {
        names.extend((0..n).map(|x| format!("x_{x}")));
        names.extend((0..n).map(|y| format!("y_{y}")));
    }
    names.push("x_norm".to_string());
    names.push("y_norm".to_string());
    let dim = names.len();
    let scale = if n > 1 { 1.0 / (n - 1) as f64 } else { 0.0 };
    let mut data = vec![0f32; n * n * dim];
    for (s, row) in data.chunks_exact_mut(dim).enumerate() {
        let (x, y) = (s % n, s / n);
        if kind == GridFeatures::OneHot {
            row[x] = 1.0;
            row[n + y] = 1.0;
        }
        row[dim - 2] = (x as f64 * scale) as f32;
        row[dim - 1] = (y as f64 * scale) as f32;
    }
    Features::new(names, data).expect("gridworld features are finite by construction")
}
