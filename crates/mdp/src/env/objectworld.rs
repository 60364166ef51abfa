//! Levine et al.'s objectworld (docs/environments.md): the windy gridworld with coloured objects.

use crate::error::InvalidSetting;
use crate::invalid;
use std::fmt;
use std::str::FromStr;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::gridworld::MAX_FEATURE_VALUES;
use super::{validate_common, GridDemos};
use crate::dataset::Dataset;
use crate::error::MdpError;
use crate::features::Features;

pub use crate::objects::Object;

/// The objectworld feature encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FeatureKind {
    /// Euclidean distances to the nearest object of each colour, 2C columns:
    /// `inner0_dist, outer0_dist, inner1_dist, outer1_dist, ...`.
    #[default]
    Continuous,
    /// Thresholded distances, 2CN binary (0/1) columns: for each colour c, for each
    /// d in 1..=N, the pair `inner{c}_lt{d}, outer{c}_lt{d}` = `[d_inner_c < d, d_outer_c < d]`.
    Discrete,
}

impl FeatureKind {
    /// Number of feature columns for `colours` colours on an N x N grid.
    pub fn dim(&self, grid: usize, colours: usize) -> usize {
        match self {
            FeatureKind::Continuous => 2 * colours,
            FeatureKind::Discrete => 2 * colours * grid,
        }
    }
}

impl fmt::Display for FeatureKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FeatureKind::Continuous => "continuous",
            FeatureKind::Discrete => "discrete",
        })
    }
}

impl FromStr for FeatureKind {
    type Err = InvalidSetting;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "continuous" => Ok(FeatureKind::Continuous),
            "discrete" => Ok(FeatureKind::Discrete),
            other => Err(invalid!(
                "unknown feature kind `{other}`: expected continuous or discrete"
            )),
        }
    }
}

/// Settings of an objectworld dataset (defaults as in docs/environments.md and Levine et al.).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectworldConfig {
    /// Side N of the grid.
    pub grid: usize,
    /// Number of objects, on distinct cells.
    pub objects: usize,
    /// Number of colours C (at least 2: the reward uses outer colours 0 and 1).
    pub colours: usize,
    /// Probability mass spread uniformly over the five actions' cells; also the demonstrator's
    /// random-action probability.
    pub wind: f64,
    /// Discount factor.
    pub gamma: f64,
    /// Number of demonstrated trajectories.
    pub trajectories: usize,
    /// Steps per trajectory.
    pub length: usize,
    /// The feature encoding.
    pub features: FeatureKind,
    /// Seed of the map (stream 0) and of the demonstrations (stream 1).
    pub seed: u64,
}

impl Default for ObjectworldConfig {
    fn default() -> Self {
        Self {
            grid: 10,
            objects: 15,
            colours: 2,
            wind: super::DEFAULT_WIND,
            gamma: crate::DEFAULT_GAMMA,
            trajectories: super::DEFAULT_TRAJECTORIES,
            length: super::DEFAULT_LENGTH,
            features: FeatureKind::Continuous,
            seed: 0,
        }
    }
}

impl ObjectworldConfig {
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
        if self.objects > states {
            return Err(invalid!(
                "objects = {} do not fit on distinct cells of a {} x {} grid",
                self.objects,
                self.grid,
                self.grid
            ));
        }
        if self.colours < 2 {
            return Err(invalid!(
                "colours = {} must be at least 2 (the reward uses outer colours 0 and 1)",
                self.colours
            ));
        }
        let dim = self.features.dim(self.grid, self.colours);
        let values = dim.saturating_mul(states);
        if values > MAX_FEATURE_VALUES {
            return Err(invalid!(
                "{dim} {} features for {states} states need {values} values \
                 (limit {MAX_FEATURE_VALUES})",
                self.features
            ));
        }
        Ok(())
    }

    /// The seeded map: objects on distinct uniform cells, then their colours.
    pub fn objects(&self) -> Vec<Object> {
        let n = self.grid;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let cells = rand::seq::index::sample(&mut rng, n * n, self.objects.min(n * n));
        cells
            .into_iter()
            .map(|c| Object {
                x: c % n,
                y: c / n,
                inner: rng.random_range(0..self.colours),
                outer: rng.random_range(0..self.colours),
            })
            .collect()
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

    /// Builds the dataset: MDP (named `objectworld`, with its grid), features, reward, objects
    /// and the demonstrations of the noisy optimal demonstrator of docs/environments.md.
    pub fn generate(&self) -> Result<Dataset, MdpError> {
        self.validate()?;
        let n = self.grid;
        let objects = self.objects();
        let reward = objectworld_reward(n, &objects);
        let features = objectworld_features(n, self.colours, &objects, self.features);
        self.grid_demos()
            .dataset("objectworld", features, reward, Some(objects))
    }
}

/// The objectworld reward of every cell of an N x N grid (index x + y N): +1 when an object of
/// outer colour 0 lies within Manhattan distance 3 (inclusive) and one of outer colour 1 within
/// Manhattan distance 2 (inclusive), -1 when only the first holds, 0 otherwise.
pub fn objectworld_reward(grid: usize, objects: &[Object]) -> Vec<f64> {
    let mut reward = vec![0.0; grid * grid];
    for (s, r) in reward.iter_mut().enumerate() {
        let (x, y) = (s % grid, s / grid);
        let near = |colour: usize, radius: usize| {
            objects
                .iter()
                .any(|o| o.outer == colour && x.abs_diff(o.x) + y.abs_diff(o.y) <= radius)
        };
        if near(0, 3) {
            *r = if near(1, 2) { 1.0 } else { -1.0 };
        }
    }
    reward
}

/// Objectworld features of every cell (see [`FeatureKind`] for the columns and their order).
///
/// d_inner_c(s) and d_outer_c(s) are the Euclidean distances from the cell to the nearest object
/// of inner (outer) colour c; a colour with no object gets sqrt(2) N. Objects whose colour is not
/// below `colours` are ignored. Distances are found by brute force over the objects, which is
/// cheap for the object counts of docs/environments.md (tens of objects).
///
/// # Panics
/// If `colours == 0` (there would be no feature column).
pub fn objectworld_features(
    grid: usize,
    colours: usize,
    objects: &[Object],
    kind: FeatureKind,
) -> Features {
    let names: Vec<String> = match kind {
        FeatureKind::Continuous => (0..colours)
            .flat_map(|c| [format!("inner{c}_dist"), format!("outer{c}_dist")])
            .collect(),
        FeatureKind::Discrete => (0..colours)
            .flat_map(|c| {
                (1..=grid).flat_map(move |d| [format!("inner{c}_lt{d}"), format!("outer{c}_lt{d}")])
            })
            .collect(),
    };
    let dim = names.len();
    let missing = std::f64::consts::SQRT_2 * grid as f64;
    // Per cell: the 2C nearest distances in the continuous order [inner0, outer0, inner1, ...].
    let mut dist = vec![0f64; 2 * colours];
    let mut best = vec![u64::MAX; 2 * colours];
    let mut data = vec![0f32; grid * grid * dim];
    for s in 0..grid * grid {
        let (x, y) = (s % grid, s / grid);
        best.fill(u64::MAX);
        for o in objects {
            let (dx, dy) = (x.abs_diff(o.x) as u64, y.abs_diff(o.y) as u64);
            let d2 = dx * dx + dy * dy;
            if o.inner < colours {
                best[2 * o.inner] = best[2 * o.inner].min(d2);
            }
            if o.outer < colours {
                best[2 * o.outer + 1] = best[2 * o.outer + 1].min(d2);
            }
        }
        for (d, &b) in dist.iter_mut().zip(&best) {
            *d = if b == u64::MAX {
                missing
            } else {
                (b as f64).sqrt()
            };
        }
        let row = &mut data[s * dim..(s + 1) * dim];
        match kind {
            FeatureKind::Continuous => {
                for (v, &d) in row.iter_mut().zip(&dist) {
                    *v = d as f32;
                }
            }
            FeatureKind::Discrete => {
                for c in 0..colours {
                    for d in 1..=grid {
                        let at = (c * grid + d - 1) * 2;
                        row[at] = f32::from(u8::from(dist[2 * c] < d as f64));
                        row[at + 1] = f32::from(u8::from(dist[2 * c + 1] < d as f64));
                    }
                }
            }
        }
    }
    Features::new(names, data).expect("objectworld features are finite by construction")
}
