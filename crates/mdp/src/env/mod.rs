//! Synthetic environments of docs/environments.md: the windy gridworld, Levine's objectworld, the
//! terrain world (smooth random fields as features, a nonlinear reward of them) and road
//! networks ([`road`]: OpenStreetMap extracts and synthetic cities, states are road segments).
//!
//! The first three live on an N x N grid with state index `x + y * N` and the five actions of
//! [`MOVES`]. Each environment has a serde config (embeddable in TOML experiment files) whose
//! `generate()` builds a complete [`crate::Dataset`]: MDP, features, ground-truth reward and
//! demonstrations of a noisy optimal demonstrator.

pub mod gridworld;
pub mod objectworld;
pub mod pose;
pub mod road;
pub mod terrain;

pub use gridworld::{grid_transitions, GridFeatures, GridworldConfig};
pub use objectworld::{FeatureKind, Object, ObjectworldConfig};
pub use terrain::TerrainConfig;

use crate::dataset::Dataset;
use crate::error::InvalidSetting;
use crate::error::MdpError;
use crate::features::Features;
use crate::invalid;
use crate::mdp::Mdp;
use crate::planning::{greedy_policy_from_values, value_iteration};
use crate::sampling::{sample_trajectories_with_rng, SamplerConfig};
use crate::{Backup, Demonstrations};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// `[data.generate]` of an experiment config, `fairl.generate` in Python: an environment's
/// settings, with `env` naming it. Adding an environment adds its variant here (and its
/// `fairl generate` subcommand); everything that generates a dataset goes through this.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "env", rename_all = "lowercase")]
pub enum GenerateConfig {
    /// `env = "objectworld"`: an objectworld dataset ([`ObjectworldConfig`]).
    Objectworld(ObjectworldConfig),
    /// `env = "gridworld"`: a gridworld dataset ([`GridworldConfig`]).
    Gridworld(GridworldConfig),
    /// `env = "terrain"`: a terrain dataset ([`TerrainConfig`]).
    Terrain(TerrainConfig),
    /// `env = "road"`: a road network from an OpenStreetMap extract (`osm = "path"`,
    /// [`road::RoadConfig`]). [`GenerateConfig::generate`] gives the dataset alone;
    /// [`GenerateConfig::generate_with_files`] also the held-out trips and the geometry.
    Road(road::RoadConfig),
    /// `env = "city"`: a synthetic city grid ([`road::CityConfig`]), as `Road`.
    City(road::CityConfig),
}

impl GenerateConfig {
    /// Checks the environment's settings, naming the key at fault.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        match self {
            Self::Objectworld(c) => c.validate(),
            Self::Gridworld(c) => c.validate(),
            Self::Terrain(c) => c.validate(),
            Self::Road(c) => c.validate(),
            Self::City(c) => c.validate(),
        }
    }

    /// Generates the dataset: MDP, features, ground-truth reward and demonstrations.
    pub fn generate(&self) -> Result<Dataset, MdpError> {
        match self {
            Self::Objectworld(c) => c.generate(),
            Self::Gridworld(c) => c.generate(),
            Self::Terrain(c) => c.generate(),
            Self::Road(c) => c.generate(),
            Self::City(c) => c.generate(),
        }
    }

    /// [`GenerateConfig::generate`], with the files a road environment writes beside the
    /// dataset (`heldout.csv`, `geometry.csv`; `None` for the grid environments).
    pub fn generate_with_files(&self) -> Result<(Dataset, Option<road::RoadFiles>), MdpError> {
        let road = match self {
            Self::Road(c) => c.build()?,
            Self::City(c) => c.build()?,
            _ => return Ok((self.generate()?, None)),
        };
        let (dataset, files) = road.into_parts();
        Ok((dataset, Some(files)))
    }
}

/// The wind every grid environment takes by default: the probability mass spread over the five
/// moves' cells, and the demonstrator's random-action probability.
pub const DEFAULT_WIND: f64 = 0.3;

/// Demonstrated trajectories by default, in every grid environment.
pub const DEFAULT_TRAJECTORIES: usize = 20;

/// Steps per demonstrated trajectory by default, in every grid environment.
pub const DEFAULT_LENGTH: usize = 8;

/// Number of grid actions.
pub const ACTIONS: usize = 5;

/// Displacement (dx, dy) of each action: right, up, left, down, stay.
pub const MOVES: [(i64, i64); ACTIONS] = [(1, 0), (0, 1), (-1, 0), (0, -1), (0, 0)];

/// Human-readable action names, aligned with [`MOVES`].
pub const ACTION_NAMES: [&str; ACTIONS] = ["right", "up", "left", "down", "stay"];

/// Convergence tolerance (sup norm) of the value iteration behind the demonstrator.
pub const DEMO_TOLERANCE: f64 = 1e-8;

/// Iteration cap of the value iteration behind the demonstrator.
pub const DEMO_MAX_ITERATIONS: usize = 10_000;

/// The ChaCha stream used for demonstrations, so that the map (stream 0) of a seed does not
/// change when only the number or length of trajectories changes.
pub(crate) const DEMO_STREAM: u64 = 1;

/// Demonstrations of the demonstrator of docs/environments.md: greedy for max-backup value iteration on the true
/// reward, a uniformly random action with probability `wind`, uniform start cells.
pub(crate) fn demonstrate(
    mdp: &Mdp,
    reward: &[f64],
    trajectories: usize,
    length: usize,
    wind: f64,
    seed: u64,
) -> Demonstrations {
    let vi = value_iteration(
        mdp,
        reward,
        Backup::Max,
        DEMO_TOLERANCE,
        DEMO_MAX_ITERATIONS,
    );
    let policy = greedy_policy_from_values(mdp, reward, &vi.values);
    let cfg = SamplerConfig {
        trajectories,
        length,
        random_action_prob: wind,
        start_states: None,
        seed,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(DEMO_STREAM);
    sample_trajectories_with_rng(mdp, &policy, &cfg, &mut rng)
}

/// The settings every grid environment's `generate` shares: the windy N x N grid and the
/// demonstrations on it.
pub(crate) struct GridDemos {
    pub grid: usize,
    pub gamma: f64,
    pub wind: f64,
    pub trajectories: usize,
    pub length: usize,
    pub seed: u64,
}

impl GridDemos {
    /// The dataset named `name`: the grid MDP of [`grid_transitions`], `features`, the true
    /// `reward`, `objects` (objectworld's), and [`demonstrate`]'s trajectories of that reward.
    pub(crate) fn dataset(
        &self,
        name: &str,
        features: Features,
        reward: Vec<f64>,
        objects: Option<Vec<Object>>,
    ) -> Result<Dataset, MdpError> {
        let n = self.grid;
        let mut mdp = Mdp::new(self.gamma, grid_transitions(n, self.wind))?;
        mdp.grid = Some([n, n]);
        mdp.name = Some(name.into());
        let demos = demonstrate(
            &mdp,
            &reward,
            self.trajectories,
            self.length,
            self.wind,
            self.seed,
        );
        Dataset::new(mdp, features, demos, Some(reward), objects)
    }
}

/// Checks the settings shared by the grid environments.
pub(crate) fn validate_common(
    grid: usize,
    wind: f64,
    gamma: f64,
    trajectories: usize,
    length: usize,
) -> Result<(), InvalidSetting> {
    if grid == 0 {
        return Err("grid must be at least 1".into());
    }
    match grid.checked_mul(grid) {
        Some(s) if s <= u32::MAX as usize && s.checked_mul(ACTIONS * ACTIONS).is_some() => {}
        _ => {
            return Err(invalid!(
                "grid = {grid} is too large (more than 2^32 states)"
            ))
        }
    }
    if !(0.0..=1.0).contains(&wind) {
        return Err(invalid!("wind = {wind} must lie in [0, 1]"));
    }
    if !(0.0..1.0).contains(&gamma) {
        return Err(invalid!("gamma = {gamma} must lie in [0, 1)"));
    }
    if trajectories == 0 {
        return Err("trajectories must be at least 1".into());
    }
    if length == 0 {
        return Err("length must be at least 1".into());
    }
    Ok(())
}
