//! `fairl generate`: benchmark datasets.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use fairl_mdp::env;
use fairl_mdp::env::gridworld::{GridFeatures, GridworldConfig};
use fairl_mdp::env::objectworld::{FeatureKind, ObjectworldConfig};
use fairl_mdp::env::road::{CityConfig, RoadConfig, RoadDataset};
use fairl_mdp::env::terrain::TerrainConfig;

#[derive(Subcommand, Debug)]
pub enum GenerateCommand {
    /// Objectworld (Levine et al. 2011): a windy grid with coloured objects; the reward depends on
    /// the distance to objects of outer colours 0 and 1.
    Objectworld(ObjectworldArgs),
    /// A windy gridworld with a goal cell (reward 1) or random sparse rewards.
    Gridworld(GridworldArgs),
    /// A windy grid whose features are smooth random fields in [0, 1] and whose reward is a
    /// nonlinear rule of four of them (default grid 32).
    Terrain(TerrainArgs),
    /// A road network from an OpenStreetMap extract: states are directed road segments,
    /// actions the 8 turn classes, trips with destinations (demos.csv with a goal column,
    /// heldout.csv, geometry.csv).
    Road(RoadArgs),
    /// A synthetic city: an N x N grid of junctions with arterials, one-way streets and missing
    /// links, as a road network (see `road`).
    City(CityArgs),
}

/// The trip and output flags of the road environments (`road`, `city`).
#[derive(Args, Debug)]
pub struct TripArgs {
    /// Training trips (demos.csv).
    #[arg(long, default_value_t = fairl_mdp::env::road::DEFAULT_TRIPS)]
    pub trips: usize,
    /// Held-out trips (heldout.csv), to the same destinations.
    #[arg(long, default_value_t = fairl_mdp::env::road::DEFAULT_HELDOUT)]
    pub heldout: usize,
    /// Number of distinct destinations, drawn uniformly among the segments.
    #[arg(long, default_value_t = fairl_mdp::env::road::DEFAULT_DESTINATIONS)]
    pub destinations: usize,
    /// The driver's Boltzmann temperature in reward units (0: optimal routes).
    #[arg(long, default_value_t = fairl_mdp::env::road::DEFAULT_NOISE)]
    pub noise: f64,
    /// Discount factor in [0, 1).
    #[arg(long, default_value_t = fairl_mdp::env::road::DEFAULT_GAMMA)]
    pub gamma: f64,
    /// Seed of the map (city), the destinations, the origins and the drives.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Landmarks whose free-flow travel times from and to every segment become the feature
    /// columns lm{i}_from and lm{i}_to, inputs of FAIRL's value head (configs/road.toml's
    /// model.value_features); 0: none.
    #[arg(long, default_value_t = fairl_mdp::env::road::DEFAULT_LANDMARKS)]
    pub landmarks: usize,
    /// Dataset directory to write (created; an existing non-empty one needs --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the files of an existing dataset directory.
    #[arg(long)]
    pub force: bool,
}

#[derive(Args, Debug)]
pub struct RoadArgs {
    /// The OpenStreetMap .osm.pbf extract (fairl ships crates/mdp/data/osm/helsinki.osm.pbf).
    #[arg(long)]
    pub osm: PathBuf,
    #[command(flatten)]
    pub trips: TripArgs,
}

#[derive(Args, Debug)]
pub struct CityArgs {
    /// Junctions per side: an N x N grid (500: about 875,000 directed segments with the default fractions).
    #[arg(long, default_value_t = CityConfig::default().blocks)]
    pub blocks: usize,
    /// Distance between neighbouring junctions, metres.
    #[arg(long, default_value_t = CityConfig::default().block_size)]
    pub block_size: f64,
    /// Largest random shift of a junction along each axis, metres.
    #[arg(long, default_value_t = CityConfig::default().jitter)]
    pub jitter: f64,
    /// Every k-th row and column is an arterial (primary, 50 or 60 km/h, 2 lanes; 0: none).
    #[arg(long, default_value_t = CityConfig::default().arterial_every)]
    pub arterial_every: usize,
    /// Probability that a residential street is one-way (random direction).
    #[arg(long, default_value_t = CityConfig::default().oneway_fraction)]
    pub oneway_fraction: f64,
    /// Probability that a residential link is removed.
    #[arg(long, default_value_t = CityConfig::default().removed_fraction)]
    pub removed_fraction: f64,
    #[command(flatten)]
    pub trips: TripArgs,
}

/// Flags shared by every environment.
#[derive(Args, Debug)]
pub struct CommonArgs {
    /// Side N of the N x N grid [default: 10; terrain: 32] (each environment's own default).
    #[arg(long)]
    pub grid: Option<usize>,
    /// Wind: the probability mass spread over the five moves' cells, and the demonstrator's
    /// random-action probability.
    #[arg(long, default_value_t = env::DEFAULT_WIND)]
    pub wind: f64,
    /// Discount factor in [0, 1).
    #[arg(long, default_value_t = fairl_mdp::DEFAULT_GAMMA)]
    pub gamma: f64,
    /// Number of demonstrated trajectories.
    #[arg(long, default_value_t = env::DEFAULT_TRAJECTORIES)]
    pub trajectories: usize,
    /// Steps per trajectory.
    #[arg(long, default_value_t = env::DEFAULT_LENGTH)]
    pub length: usize,
    /// Seed of the map and the demonstrations.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Dataset directory to write (created; an existing non-empty one needs --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the files of an existing dataset directory.
    #[arg(long)]
    pub force: bool,
}

#[derive(Args, Debug)]
pub struct ObjectworldArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Number of objects, placed on distinct random cells.
    #[arg(long, default_value_t = ObjectworldConfig::default().objects)]
    pub objects: usize,
    /// Number of colours (inner and outer colours are drawn from 0..colours).
    #[arg(long, default_value_t = ObjectworldConfig::default().colours)]
    pub colours: usize,
    /// Feature encoding: continuous (distance to the nearest object of each colour) or discrete
    /// (thresholded distances).
    #[arg(long, default_value = "continuous")]
    pub features: FeatureKind,
}

#[derive(Args, Debug)]
pub struct GridworldArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Goal cell X,Y with reward 1 (default: the far corner N-1,N-1).
    #[arg(long, value_parser = parse_cell, conflicts_with = "random_rewards")]
    pub goal: Option<[usize; 2]>,
    /// Instead of a goal: this many random cells get rewards uniform in (0, 1].
    #[arg(long)]
    pub random_rewards: Option<usize>,
    /// Feature encoding: one-hot (one-hot x and y plus normalised coordinates) or coordinates
    /// (normalised x and y only; for very large grids).
    #[arg(long, default_value = "one-hot", value_parser = parse_grid_features)]
    pub features: GridFeatures,
}

#[derive(Args, Debug)]
pub struct TerrainArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Number of smooth feature fields (at least 4; the reward uses the first four).
    #[arg(long, default_value_t = TerrainConfig::default().fields)]
    pub fields: usize,
    /// Length scale of the fields in cells (0: grid / 8).
    #[arg(long, default_value_t = TerrainConfig::default().smoothness)]
    pub smoothness: f64,
}

fn parse_cell(s: &str) -> Result<[usize; 2], String> {
    let (x, y) = s
        .split_once(',')
        .ok_or_else(|| format!("expected X,Y, got `{s}`"))?;
    let p = |v: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|_| format!("`{v}` is not a cell index"))
    };
    Ok([p(x)?, p(y)?])
}

fn parse_grid_features(s: &str) -> Result<GridFeatures, String> {
    match s {
        "one-hot" => Ok(GridFeatures::OneHot),
        "coordinates" => Ok(GridFeatures::Coordinates),
        other => Err(format!(
            "unknown gridworld features `{other}`: expected one-hot or coordinates"
        )),
    }
}

pub fn run(cmd: GenerateCommand) -> anyhow::Result<ExitCode> {
    let (dataset, common) = match cmd {
        GenerateCommand::Road(a) => {
            let t = &a.trips;
            let config = RoadConfig {
                osm: a.osm.clone(),
                gamma: t.gamma,
                trips: t.trips,
                heldout: t.heldout,
                destinations: t.destinations,
                noise: t.noise,
                landmarks: t.landmarks,
                seed: t.seed,
            };
            config.validate().map_err(anyhow::Error::msg)?;
            check_out(&t.out, t.force)?;
            return write_road(&config.build()?, &t.out);
        }
        GenerateCommand::City(a) => {
            let t = &a.trips;
            let config = CityConfig {
                blocks: a.blocks,
                block_size: a.block_size,
                jitter: a.jitter,
                arterial_every: a.arterial_every,
                oneway_fraction: a.oneway_fraction,
                removed_fraction: a.removed_fraction,
                gamma: t.gamma,
                trips: t.trips,
                heldout: t.heldout,
                destinations: t.destinations,
                noise: t.noise,
                landmarks: t.landmarks,
                seed: t.seed,
            };
            config.validate().map_err(anyhow::Error::msg)?;
            check_out(&t.out, t.force)?;
            return write_road(&config.build()?, &t.out);
        }
        GenerateCommand::Objectworld(a) => {
            let c = &a.common;
            let config = ObjectworldConfig {
                grid: c.grid.unwrap_or(ObjectworldConfig::default().grid),
                objects: a.objects,
                colours: a.colours,
                wind: c.wind,
                gamma: c.gamma,
                trajectories: c.trajectories,
                length: c.length,
                features: a.features,
                seed: c.seed,
            };
            config.validate().map_err(anyhow::Error::msg)?;
            (config.generate()?, a.common)
        }
        GenerateCommand::Gridworld(a) => {
            let c = &a.common;
            let config = GridworldConfig {
                grid: c.grid.unwrap_or(GridworldConfig::default().grid),
                wind: c.wind,
                gamma: c.gamma,
                trajectories: c.trajectories,
                length: c.length,
                goal: a.goal,
                random_rewards: a.random_rewards,
                features: a.features,
                seed: c.seed,
            };
            config.validate().map_err(anyhow::Error::msg)?;
            (config.generate()?, a.common)
        }
        GenerateCommand::Terrain(a) => {
            let c = &a.common;
            let config = TerrainConfig {
                grid: c.grid.unwrap_or(TerrainConfig::default().grid),
                fields: a.fields,
                smoothness: a.smoothness,
                wind: c.wind,
                gamma: c.gamma,
                trajectories: c.trajectories,
                length: c.length,
                seed: c.seed,
            };
            config.validate().map_err(anyhow::Error::msg)?;
            (config.generate()?, a.common)
        }
    };
    let out = &common.out;
    check_out(out, common.force)?;
    dataset.write(out)?;
    let s = dataset.summary();
    println!(
        "wrote {}: {} states, {} actions, {} trajectories, {} steps",
        out.display(),
        s.states,
        s.actions,
        s.trajectories,
        s.steps
    );
    Ok(ExitCode::SUCCESS)
}

/// Refuses an existing non-empty `out` unless `force`.
fn check_out(out: &std::path::Path, force: bool) -> anyhow::Result<()> {
    if out.exists()
        && std::fs::read_dir(out)
            .with_context(|| out.display().to_string())?
            .next()
            .is_some()
        && !force
    {
        bail!(
            "{} already exists and is not empty; choose another --out or pass --force",
            out.display()
        );
    }
    Ok(())
}

/// Writes a road dataset (with heldout.csv and geometry.csv) and prints its summary line.
fn write_road(data: &RoadDataset, out: &std::path::Path) -> anyhow::Result<ExitCode> {
    data.write(out)?;
    println!("wrote {}: {}", out.display(), data.summary_line());
    Ok(ExitCode::SUCCESS)
}
