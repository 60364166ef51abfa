//! OpenStreetMap input: the drivable ways of an `.osm.pbf` extract as a [`RoadGraph`], and
//! [`RoadConfig`], the settings of `fairl generate road`.
//!
//! Ways are kept by [`RoadWay::from_tags`] (drivable `highway` classes, not areas, not closed
//! to motor vehicles). Nodes are projected to metres by an equirectangular projection around
//! the centre of the used nodes' bounding box: `x = R (lon - lon0) cos(lat0)`,
//! `y = R (lat - lat0)`, R = 6,371,008.8 m (error well below 1% over a city). A way that
//! refers to nodes missing from the extract (clipped at its border) is split there into the
//! runs of nodes that are present.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use osmpbf::{Element, ElementReader};
use serde::{Deserialize, Serialize};

use super::network::{RoadGraph, RoadNetwork};
use super::tags::RoadWay;
use super::trips::TripSettings;
use super::RoadDataset;
use crate::dataset::Dataset;
use crate::error::{InvalidSetting, MdpError};

/// The mean Earth radius, metres.
pub const EARTH_RADIUS: f64 = 6_371_008.8;

/// The extract shipped with fairl (relative to the repository root).
pub const SHIPPED_EXTRACT: &str = "crates/mdp/data/osm/helsinki.osm.pbf";

/// What to do about an unreadable extract.
fn hint() -> String {
    format!(
        "pass an OpenStreetMap .osm.pbf extract (for example {SHIPPED_EXTRACT}, or one from \
         https://download.geofabrik.de)"
    )
}

/// Reads the drivable road graph of the `.osm.pbf` file at `path`. Errors name the file: it
/// cannot be opened or decoded, or it has no drivable way.
pub fn read_osm(path: &Path) -> Result<RoadGraph, MdpError> {
    let fail = |what: String| MdpError::dataset(path, None, format!("{what}; {}", hint()));
    if !path.is_file() {
        let what = if path.exists() {
            "is not a file"
        } else {
            "does not exist"
        };
        return Err(fail(what.into()));
    }
    let open = || {
        ElementReader::from_path(path)
            .map_err(|e| fail(format!("cannot open it as an OpenStreetMap PBF file: {e}")))
    };
    // Pass 1: the drivable ways with their node ids.
    let mut ways: Vec<(Vec<i64>, RoadWay)> = Vec::new();
    open()?
        .for_each(|element| {
            if let Element::Way(w) = element {
                let tags: Vec<(&str, &str)> = w.tags().collect();
                if let Some(way) = RoadWay::from_tags(Vec::new(), &tags) {
                    ways.push((w.refs().collect(), way));
                }
            }
        })
        .map_err(|e| {
            fail(format!(
                "cannot decode it as an OpenStreetMap PBF file: {e}"
            ))
        })?;
    if ways.is_empty() {
        return Err(fail(
            "it has no drivable way (highway=primary, residential, ...)".into(),
        ));
    }
    // Pass 2: the positions of the nodes those ways use.
    let mut wanted: HashMap<i64, Option<(f64, f64)>> = HashMap::new();
    for (refs, _) in &ways {
        for &r in refs {
            wanted.insert(r, None);
        }
    }
    open()?
        .for_each(|element| {
            let (id, lat, lon) = match element {
                Element::Node(n) => (n.id(), n.lat(), n.lon()),
                Element::DenseNode(n) => (n.id(), n.lat(), n.lon()),
                _ => return,
            };
            if let Some(slot) = wanted.get_mut(&id) {
                *slot = Some((lat, lon));
            }
        })
        .map_err(|e| {
            fail(format!(
                "cannot decode it as an OpenStreetMap PBF file: {e}"
            ))
        })?;
    // Compact node indices in id order, so the graph does not depend on hashing.
    let mut ids: Vec<(i64, (f64, f64))> = wanted
        .into_iter()
        .filter_map(|(id, p)| p.map(|p| (id, p)))
        .collect();
    ids.sort_unstable_by_key(|&(id, _)| id);
    if ids.is_empty() {
        return Err(fail(
            "its drivable ways refer to no node it contains".into(),
        ));
    }
    let (mut lat_lo, mut lat_hi, mut lon_lo, mut lon_hi) = (90f64, -90f64, 180f64, -180f64);
    for &(_, (lat, lon)) in &ids {
        (lat_lo, lat_hi) = (lat_lo.min(lat), lat_hi.max(lat));
        (lon_lo, lon_hi) = (lon_lo.min(lon), lon_hi.max(lon));
    }
    let (lat0, lon0) = ((lat_lo + lat_hi) / 2.0, (lon_lo + lon_hi) / 2.0);
    let kx = EARTH_RADIUS * lat0.to_radians().cos();
    let nodes: Vec<[f64; 2]> = ids
        .iter()
        .map(|&(_, (lat, lon))| {
            [
                kx * (lon - lon0).to_radians(),
                EARTH_RADIUS * (lat - lat0).to_radians(),
            ]
        })
        .collect();
    let index: HashMap<i64, u32> = ids
        .iter()
        .enumerate()
        .map(|(i, &(id, _))| (id, i as u32))
        .collect();
    let mut graph = RoadGraph {
        nodes,
        ways: Vec::with_capacity(ways.len()),
    };
    for (refs, way) in ways {
        for run in refs.split(|r| !index.contains_key(r)) {
            if run.len() >= 2 {
                let mut w = way.clone();
                w.nodes = run.iter().map(|r| index[r]).collect();
                graph.ways.push(w);
            }
        }
    }
    Ok(graph)
}

/// Settings of a road dataset from an OpenStreetMap extract (`env = "road"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadConfig {
    /// The `.osm.pbf` extract (relative paths from the working directory).
    pub osm: PathBuf,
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
    /// Seed of the destinations, origins and drives.
    pub seed: u64,
}

impl Default for RoadConfig {
    fn default() -> Self {
        Self {
            osm: PathBuf::new(),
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

impl RoadConfig {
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
        if self.osm.as_os_str().is_empty() {
            return Err(
                format!("osm must name an .osm.pbf extract (e.g. {SHIPPED_EXTRACT})").into(),
            );
        }
        super::validate_gamma(self.gamma)?;
        self.trip_settings().validate()
    }

    /// Reads the extract and builds the dataset, held-out trips and geometry (MDP name `road`).
    pub fn build(&self) -> Result<RoadDataset, MdpError> {
        self.validate()?;
        let net = RoadNetwork::build(read_osm(&self.osm)?)?;
        RoadDataset::new(
            net,
            "road",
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
