//! A terrain world: the windy gridworld of docs/environments.md with smooth random fields as features
//! and a nonlinear reward of four of them, for scale studies up to a million states.
//!
//! Motion, state index (`x + y * N`), actions and demonstrator are objectworld's: the transitions
//! of [`super::grid_transitions`] and the noisy optimal demonstrator of the true reward.
//!
//! **Features.** `fields` columns `field0, field1, ...`. Field j is first a sum of
//! [`FIELD_TERMS`] random Fourier terms,
//!
//! ```text
//! g_j(x, y) = sum_k cos(wx_k x + wy_k y + phi_k),   wx_k, wy_k ~ N(0, 1 / l^2),   phi_k ~ U[0, 2 pi)
//! ```
//!
//! with l the length scale in cells ([`TerrainConfig::smoothness`]): the random Fourier features
//! of the squared-exponential kernel `exp(-d^2 / (2 l^2))`, so that g_j is a smooth stationary
//! random surface whose cells at distance d are correlated by about that kernel. Then it is
//! scaled to [0, 1] over the grid, `f_j = (g_j - min g_j) / (max g_j - min g_j)` (0 everywhere
//! when g_j is constant, as on a 1 x 1 grid), and stored as f32. Each term is separable,
//! `cos(a + b) = cos a cos b - sin a sin b` with `a = wx x + phi`, `b = wy y`, so a field costs
//! 4 [`FIELD_TERMS`] N trigonometric calls and 2 [`FIELD_TERMS`] N^2 multiply-adds: O(states x
//! terms) time per field, and O(states x fields) memory (the f32 matrix plus one f64 field).
//!
//! **Reward.** From the stored (f32) features of each state, so that it is exactly a function of
//! them:
//!
//! ```text
//! r = tanh(3 (f0 f1 - f2 + 0.25 + 0.5 sin(2 pi f3)))
//! ```
//!
//! The argument lies in [-1.25, 1.75], so r lies in [tanh(-3.75), tanh(5.25)], inside (-1, 1);
//! the 0.25 centres it (f0 f1 is about 0.25 and f2 about 0.5 on average). The product, the full
//! period of the sine and the tanh make it clearly nonlinear in the features. Fields 4 and above
//! are distractors that the reward ignores.

use crate::error::InvalidSetting;
use crate::invalid;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::gridworld::MAX_FEATURE_VALUES;
use super::{validate_common, GridDemos};
use crate::dataset::Dataset;
use crate::error::MdpError;
use crate::features::Features;

/// Random Fourier terms summed into each field.
pub const FIELD_TERMS: usize = 32;

/// Number of fields the reward reads (`field0` to `field3`); `fields` must be at least this.
pub const REWARD_FIELDS: usize = 4;

/// Settings of a terrain dataset (see the module docs for the features and the reward).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainConfig {
    /// Side N of the grid.
    pub grid: usize,
    /// Number of smooth feature fields (at least 4: the reward uses `field0` to `field3`).
    pub fields: usize,
    /// Length scale l of the fields, in cells (the kernel `exp(-d^2 / (2 l^2))`); 0 means the
    /// default rule l = N / 8 ([`TerrainConfig::length_scale`]).
    pub smoothness: f64,
    /// Probability mass spread uniformly over the five actions' cells; also the demonstrator's
    /// random-action probability.
    pub wind: f64,
    /// Discount factor.
    pub gamma: f64,
    /// Number of demonstrated trajectories.
    pub trajectories: usize,
    /// Steps per trajectory.
    pub length: usize,
    /// Seed of the fields (stream 0) and of the demonstrations (stream 1).
    pub seed: u64,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        Self {
            grid: 32,
            fields: 6,
            smoothness: 0.0,
            wind: super::DEFAULT_WIND,
            gamma: crate::DEFAULT_GAMMA,
            trajectories: super::DEFAULT_TRAJECTORIES,
            length: super::DEFAULT_LENGTH,
            seed: 0,
        }
    }
}

impl TerrainConfig {
    /// Checks every setting; the message names the offending field.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        validate_common(
            self.grid,
            self.wind,
            self.gamma,
            self.trajectories,
            self.length,
        )?;
        if self.fields < REWARD_FIELDS {
            return Err(invalid!(
                "fields = {} must be at least {REWARD_FIELDS} (the reward uses field0 to field3)",
                self.fields
            ));
        }
        if !(self.smoothness.is_finite() && self.smoothness >= 0.0) {
            return Err(invalid!(
                "smoothness = {} must be a finite length in cells, >= 0 (0: grid / 8)",
                self.smoothness
            ));
        }
        let states = self.grid * self.grid;
        let values = self.fields.saturating_mul(states);
        if values > MAX_FEATURE_VALUES {
            return Err(invalid!(
                "fields = {} for {states} states need {values} feature values \
                 (limit {MAX_FEATURE_VALUES})",
                self.fields
            ));
        }
        Ok(())
    }

    /// The length scale actually used: `smoothness`, or N / 8 when it is 0.
    pub fn length_scale(&self) -> f64 {
        if self.smoothness > 0.0 {
            self.smoothness
        } else {
            self.grid as f64 / 8.0
        }
    }

    /// The seeded feature fields ([`terrain_features`] at this config's length scale).
    pub fn features(&self) -> Features {
        terrain_features(self.grid, self.fields, self.length_scale(), self.seed)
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

    /// Builds the dataset: MDP (named `terrain`, with its grid), features, reward and the
    /// demonstrations of the noisy optimal demonstrator of docs/environments.md. No objects.
    pub fn generate(&self) -> Result<Dataset, MdpError> {
        self.validate()?;
        let features = self.features();
        let reward = terrain_reward(&features);
        self.grid_demos().dataset("terrain", features, reward, None)
    }
}

/// Two independent standard normal draws (Box-Muller).
fn normal_pair(rng: &mut ChaCha8Rng) -> (f64, f64) {
    // random() is in [0, 1); 1 - u is in (0, 1], so the logarithm is finite.
    let radius = (-2.0 * (1.0 - rng.random::<f64>()).ln()).sqrt();
    let (sin, cos) = (std::f64::consts::TAU * rng.random::<f64>()).sin_cos();
    (radius * cos, radius * sin)
}

/// The `fields` smooth random fields of an N x N grid (index x + y N), columns `field0, ...`,
/// each in [0, 1] (see the module docs). Drawn from stream 0 of `seed`, field after field and
/// term after term: wx and wy from one Box-Muller pair, then phi.
///
/// # Panics
/// If `smoothness` is not positive and finite, or `fields == 0`.
pub fn terrain_features(grid: usize, fields: usize, smoothness: f64, seed: u64) -> Features {
    assert!(
        smoothness.is_finite() && smoothness > 0.0,
        "smoothness = {smoothness} must be positive"
    );
    const K: usize = FIELD_TERMS;
    let n = grid;
    let names: Vec<String> = (0..fields).map(|j| format!("field{j}")).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut data = vec![0f32; n * n * fields];
    let mut field = vec![0f64; n * n];
    // cos and sin of every term's x phase at each column and of its y phase at each row, stored
    // [column or row][term] so that a cell's sum runs over contiguous memory.
    let (mut cx, mut sx) = (vec![0f64; n * K], vec![0f64; n * K]);
    let (mut cy, mut sy) = (vec![0f64; n * K], vec![0f64; n * K]);
    for j in 0..fields {
        for k in 0..K {
            let (wx, wy) = normal_pair(&mut rng);
            let (wx, wy) = (wx / smoothness, wy / smoothness);
            let phi = std::f64::consts::TAU * rng.random::<f64>();
            for i in 0..n {
                (sx[i * K + k], cx[i * K + k]) = (wx * i as f64 + phi).sin_cos();
                (sy[i * K + k], cy[i * K + k]) = (wy * i as f64).sin_cos();
            }
        }
        for (y, row) in field.chunks_exact_mut(n).enumerate() {
            let (cy, sy) = (&cy[y * K..(y + 1) * K], &sy[y * K..(y + 1) * K]);
            for (x, v) in row.iter_mut().enumerate() {
                let (cx, sx) = (&cx[x * K..(x + 1) * K], &sx[x * K..(x + 1) * K]);
                *v = (0..K).map(|k| cx[k] * cy[k] - sx[k] * sy[k]).sum();
            }
        }
        let (lo, hi) = field
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        let scale = if hi > lo { 1.0 / (hi - lo) } else { 0.0 };
        for (s, &v) in field.iter().enumerate() {
            data[s * fields + j] = ((v - lo) * scale).clamp(0.0, 1.0) as f32;
        }
    }
    Features::new(names, data).expect("terrain features are finite by construction")
}

/// The terrain reward of every state from its features (the first four columns):
/// `tanh(3 (f0 f1 - f2 + 0.25 + 0.5 sin(2 pi f3)))`, in (-1, 1) for features in [0, 1].
///
/// # Panics
/// If the features have fewer than [`REWARD_FIELDS`] columns.
pub fn terrain_reward(features: &Features) -> Vec<f64> {
    assert!(
        features.dim() >= REWARD_FIELDS,
        "the terrain reward needs {REWARD_FIELDS} feature columns, got {}",
        features.dim()
    );
    (0..features.states())
        .map(|s| {
            let f: [f64; REWARD_FIELDS] = std::array::from_fn(|j| f64::from(features.row(s)[j]));
            let z = f[0] * f[1] - f[2] + 0.25 + 0.5 * (std::f64::consts::TAU * f[3]).sin();
            (3.0 * z).tanh()
        })
        .collect()
}
