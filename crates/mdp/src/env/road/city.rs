//! A synthetic city (`env = "city"`, `fairl generate city`): an N x N grid of junctions with
//! arterial roads, one-way residential streets and missing links, made into a road dataset
//! by the same rules as an OpenStreetMap extract.
//!
//! From stream 0 of the seed, in this order:
//!
//! 1. Junction (i, j), i, j in 0..N, at `(i b + dx, j b + dy)`, b = `block_size`, dx and dy
//!    uniform in [-jitter, jitter] (row by row, i fastest).
//! 2. Streets: rows j = 0..N (along x), then columns i = 0..N (along y). Every
//!    `arterial_every`-th street (index divisible by it; 0: none) is an arterial: `primary`,
//!    2 lanes each way, a limit of 50 or 60 km/h (one draw each). The others are `residential`
//!    (30 km/h, 1 lane); each is one-way with probability `oneway_fraction`, in a random
//!    direction (two draws each).
//! 3. Every block-long link of a residential street is removed with probability
//!    `removed_fraction` (one draw per link, rows then columns; arterials stay whole).
//!
//! An N x N grid has 2 N (N - 1) links, so at most 4 N (N - 1) directed segments (N = 500:
//! 998,000) before one-way streets, removed links and the largest-component rule.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::network::{RoadGraph, RoadNetwork};
use super::tags::{Direction, RoadClass, RoadWay};
use super::trips::TripSettings;
use super::RoadDataset;
use crate::dataset::Dataset;
use crate::error::{InvalidSetting, MdpError};
use crate::invalid;

/// Settings of a synthetic city (the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CityConfig {
    /// N: junctions per side.
    pub blocks: usize,
    /// Distance between neighbouring junctions, metres.
    pub block_size: f64,
    /// Largest random shift of a junction along each axis, metres (below half a block).
    pub jitter: f64,
    /// Every this-many-th row and column is an arterial (0: none).
    pub arterial_every: usize,
    /// Probability that a residential street is one-way.
    pub oneway_fraction: f64,
    /// Probability that a residential link is removed.
    pub removed_fraction: f64,
    /// Discount factor.
    pub gamma: f64,
    /// Training trips (`demos.csv`).
    pub trips: usize,
    /// Held-out trips (`heldout.csv`).
    pub heldout: usize,
    /// Number of distinct destinations.
    pub destinations: usize,
    /// The driver's Boltzmann temperature, reward units.
    pub noise: f64,
    /// Landmarks whose travel times become value-head feature columns
    /// ([`super::landmarks`]; 0: none).
    pub landmarks: usize,
    /// Seed of the map (stream 0), the destinations and origins (1) and the drives (2 + trip).
    pub seed: u64,
}

impl Default for CityConfig {
    fn default() -> Self {
        Self {
            blocks: 20,
            block_size: 100.0,
            jitter: 10.0,
            arterial_every: 5,
            oneway_fraction: 0.2,
            removed_fraction: 0.05,
            gamma: super::DEFAULT_GAMMA,
            trips: super::DEFAULT_TRIPS,
            heldout: super::DEFAULT_HELDOUT,
            destinations: super::DEFAULT_DESTINATIONS,
            noise: super::DEFAULT_NOISE,
            landmarks: super::DEFAULT_LANDMARKS,
            seed: 0,
        }
    }
}

impl CityConfig {
    /// The trip settings.
    pub fn trip_settings(&self) -> TripSettings {
        TripSettings {
            trips: self.trips,
            heldout: self.heldout,
            destinations: self.destinations,
            noise: self.noise,
            seed: self.seed,
        }
    }

    /// Checks every setting; the message names the offending field.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        if self.blocks < 2 {
            return Err(invalid!("blocks = {} must be at least 2", self.blocks));
        }
        // 4 N (N - 1) directed segments must fit a u32 state index.
        if self.blocks > 30_000 {
            return Err(invalid!(
                "blocks = {} is too large (at most 30000: 3.6e9 segments)",
                self.blocks
            ));
        }
        if !(self.block_size.is_finite() && self.block_size > 0.0) {
            return Err(invalid!(
                "block_size = {} must be a positive length in metres",
                self.block_size
            ));
        }
        if !(self.jitter.is_finite() && self.jitter >= 0.0 && self.jitter < self.block_size / 2.0) {
            return Err(invalid!(
                "jitter = {} must lie in [0, block_size / 2) metres",
                self.jitter
            ));
        }
        for (key, p) in [
            ("oneway_fraction", self.oneway_fraction),
            ("removed_fraction", self.removed_fraction),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(invalid!("{key} = {p} must lie in [0, 1]"));
            }
        }
        super::validate_gamma(self.gamma)?;
        self.trip_settings().validate()
    }

    /// The city's road graph (the module docs).
    pub fn graph(&self) -> RoadGraph {
        let n = self.blocks;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let b = self.block_size;
        let shift = |rng: &mut ChaCha8Rng| {
            if self.jitter > 0.0 {
                rng.random_range(-self.jitter..=self.jitter)
            } else {
                0.0
            }
        };
        let mut nodes = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                let (dx, dy) = (shift(&mut rng), shift(&mut rng));
                nodes.push([i as f64 * b + dx, j as f64 * b + dy]);
            }
        }
        // Streets: rows then columns; (arterial, direction, speed).
        let streets: Vec<(bool, Direction, f64)> = (0..2 * n)
            .map(|k| {
                let index = k % n;
                if self.arterial_every > 0 && index.is_multiple_of(self.arterial_every) {
                    let speed = if rng.random_bool(0.5) { 60.0 } else { 50.0 };
                    (true, Direction::Both, speed)
                } else {
                    let oneway = rng.random_bool(self.oneway_fraction);
                    let forward = rng.random_bool(0.5);
                    let d = match (oneway, forward) {
                        (false, _) => Direction::Both,
                        (true, true) => Direction::Forward,
                        (true, false) => Direction::Backward,
                    };
                    (false, d, RoadClass::Residential.default_speed())
                }
            })
            .collect();
        let mut ways = Vec::new();
        for (k, &(arterial, direction, speed)) in streets.iter().enumerate() {
            let index = k % n;
            let node = |t: usize| -> u32 {
                if k < n {
                    (index * n + t) as u32 // row `index`, column t
                } else {
                    (t * n + index) as u32 // column `index`, row t
                }
            };
            // One way per run of consecutive links still present.
            let mut run = vec![node(0)];
            for t in 1..n {
                let removed = !arterial && rng.random_bool(self.removed_fraction);
                if removed {
                    if run.len() >= 2 {
                        ways.push(self.way(std::mem::take(&mut run), arterial, direction, speed));
                    }
                    run = vec![node(t)];
                } else {
                    run.push(node(t));
                }
            }
            if run.len() >= 2 {
                ways.push(self.way(run, arterial, direction, speed));
            }
        }
        RoadGraph { nodes, ways }
    }

    fn way(&self, nodes: Vec<u32>, arterial: bool, direction: Direction, speed: f64) -> RoadWay {
        let class = if arterial {
            RoadClass::Primary
        } else {
            RoadClass::Residential
        };
        let mut way = RoadWay::new(nodes, class, direction);
        way.maxspeed = speed;
        if arterial {
            (way.lanes_forward, way.lanes_backward) = (2.0, 2.0);
        }
        way
    }

    /// Builds the city, its dataset, held-out trips and geometry (MDP name `city`).
    pub fn build(&self) -> Result<RoadDataset, MdpError> {
        self.validate()?;
        let net = RoadNetwork::build(self.graph())?;
        RoadDataset::new(
            net,
            "city",
            self.gamma,
            self.landmarks,
            &self.trip_settings(),
        )
    }

    /// The dataset alone (training trips; no held-out trips or geometry).
    pub fn generate(&self) -> Result<Dataset, MdpError> {
        Ok(self.build()?.dataset)
    }
}
