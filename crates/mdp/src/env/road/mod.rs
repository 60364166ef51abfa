//! Road networks (issue #34): an MDP whose states are directed road segments and whose actions
//! are turns, from an OpenStreetMap extract ([`RoadConfig`], `fairl generate road`) or a
//! synthetic city grid ([`CityConfig`], `fairl generate city`). docs/environments.md ("Road
//! networks") is the reference; in short:
//!
//! - **States**: every way is split at its junctions (nodes that occur twice or more among
//!   the drivable ways, and way ends); each piece gives one state per allowed direction
//!   (`oneway`, roundabouts, motorways: [`tags::parse_oneway`]).
//! - **Actions**: the 8 turn classes of [`network::turn_class`] at the segment's end node. Two
//!   exits in one class: the one nearer the class centre keeps it, the other moves to the
//!   nearest free class. U-turns (onto the same road, reversed) only at a dead end.
//!   Deterministic transitions.
//! - Only the largest strongly connected component is kept, so every segment reaches every
//!   other and no state is a dead end of the MDP.
//! - **Features** ([`FEATURE_NAMES`] after the class one-hot) and a negative **reward**
//!   ([`reward`]); **trips** with destinations ([`trips`]).

pub mod city;
pub mod geometry;
pub mod landmarks;
pub mod network;
pub mod osm;
pub mod tags;
pub mod trips;

pub use city::CityConfig;
pub use geometry::{read_geometry, write_geometry, GEOMETRY_FILE};
pub use landmarks::{landmark_columns, landmark_names, DEFAULT_LANDMARKS};
pub use network::{RoadGraph, RoadNetwork, ACTIONS, NO_EXIT, TURN_NAMES};
pub use osm::{read_osm, RoadConfig};
pub use tags::{Direction, RoadClass, RoadWay};
pub use trips::{sample_trips, TripSettings, Trips};

use crate::dataset::Dataset;
use crate::demos::Demonstrations;
use crate::error::MdpError;
use crate::features::Features;
use crate::mdp::{Mdp, Transitions};

/// The discount of road datasets by default: routes are hundreds of steps long, and 0.9 would
/// make a planner blind beyond a few dozen segments.
pub const DEFAULT_GAMMA: f64 = 0.99;
/// Training trips by default.
pub const DEFAULT_TRIPS: usize = 500;
/// Held-out trips by default.
pub const DEFAULT_HELDOUT: usize = 100;
/// Destinations by default.
pub const DEFAULT_DESTINATIONS: usize = 50;
/// The driver's Boltzmann temperature by default, in reward units (a typical segment costs
/// about 1).
pub const DEFAULT_NOISE: f64 = 0.5;

/// The feature columns after the `class_*` one-hot columns ([`RoadClass::ALL`]): speed limit
/// (km/h / 100), lanes in the direction of travel, length (km), free-flow travel time
/// (minutes), number of available turns, and the midpoint's x and y scaled to [0, 1] over the
/// map; then the landmark columns ([`landmarks`]), if any.
pub const FEATURE_NAMES: [&str; 7] = [
    "maxspeed",
    "lanes",
    "length",
    "travel_time",
    "exits",
    "x",
    "y",
];

/// Segments shorter than this count as this long for travel times (metres), so that two nodes
/// at one position do not make a free segment.
pub const MIN_LENGTH: f64 = 1.0;

/// Free-flow travel time of each state, seconds: `max(length, MIN_LENGTH) / maxspeed`.
pub fn travel_times(net: &RoadNetwork) -> Vec<f64> {
    net.length
        .iter()
        .zip(&net.maxspeed)
        .map(|(&l, &v)| l.max(MIN_LENGTH) / (v / 3.6))
        .collect()
}

/// The feature matrix: `class_<name>` for each of [`RoadClass::ALL`], then [`FEATURE_NAMES`],
/// then the columns of `landmarks` landmarks ([`landmark_names`]).
pub fn road_features(net: &RoadNetwork, landmarks: usize) -> Features {
    let mut names: Vec<String> = RoadClass::ALL
        .iter()
        .map(|c| format!("class_{}", c.name()))
        .collect();
    names.extend(FEATURE_NAMES.iter().map(|n| n.to_string()));
    names.extend(landmark_names(landmarks));
    let dim = names.len();
    let time = travel_times(net);
    let minutes: Vec<f64> = time.iter().map(|t| t / 60.0).collect();
    let columns = landmark_columns(&net.next, &minutes, landmarks);
    let range = |axis: usize| {
        let (lo, hi) = net
            .midpoint
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[axis]), hi.max(p[axis]))
            });
        let scale = if hi > lo { 1.0 / (hi - lo) } else { 0.0 };
        (lo, scale)
    };
    let ((x0, sx), (y0, sy)) = (range(0), range(1));
    let mut data = Vec::with_capacity(net.states() * dim);
    for (s, &t) in time.iter().enumerate() {
        data.extend(
            RoadClass::ALL
                .iter()
                .map(|&c| f32::from(u8::from(c == net.class[s]))),
        );
        let mid = net.midpoint[s];
        data.extend(
            [
                net.maxspeed[s] / 100.0,
                net.lanes[s],
                net.length[s] / 1000.0,
                t / 60.0,
                net.exits(s).count() as f64,
                ((mid[0] - x0) * sx).clamp(0.0, 1.0),
                ((mid[1] - y0) * sy).clamp(0.0, 1.0),
            ]
            .map(|v| v as f32),
        );
        data.extend(columns.iter().map(|c| c[s] as f32));
    }
    Features::new(names, data).expect("road features are finite by construction")
}

/// Weight of the short-segment cost (a junction's delay, which dominates short segments).
pub const SHORT_COST: f64 = 0.3;
/// Length scale of the short-segment cost, metres.
pub const SHORT_LENGTH: f64 = 50.0;
/// Extra cost of a multi-lane road with a low limit (busy urban arterials: lights, crossings).
pub const SLOW_WIDE_COST: f64 = 0.4;

/// The ground-truth reward of every state, strictly negative:
///
/// ```text
/// r(s) = -(t(s) / t_med) w(class(s)) - 0.3 exp(-L(s) / 50 m) - 0.4 [lanes(s) >= 2 and maxspeed(s) <= 50 km/h]
/// ```
///
/// with t the free-flow travel time ([`travel_times`]), t_med its median over the states (the
/// element of rank floor(n / 2)), w [`RoadClass::cost_weight`] and L the length in metres.
pub fn reward(net: &RoadNetwork) -> Vec<f64> {
    let time = travel_times(net);
    let mut sorted = time.clone();
    let mid = sorted.len() / 2;
    let median = *sorted.select_nth_unstable_by(mid, f64::total_cmp).1;
    (0..net.states())
        .map(|s| {
            let slow_wide = net.lanes[s] >= 2.0 && net.maxspeed[s] <= 50.0;
            -(time[s] / median) * net.class[s].cost_weight()
                - SHORT_COST * (-net.length[s] / SHORT_LENGTH).exp()
                - SLOW_WIDE_COST * f64::from(u8::from(slow_wide))
        })
        .collect()
}

/// The deterministic transitions of the network: turn class a of state s leads to
/// `next[s][a]`; a class without an exit is unavailable.
pub fn road_transitions(net: &RoadNetwork) -> Result<Transitions, MdpError> {
    let n = net.states();
    let mut offsets = Vec::with_capacity(n * ACTIONS + 1);
    let mut next_states = Vec::with_capacity(n * 3);
    offsets.push(0);
    for row in &net.next {
        for &t in row {
            if t != NO_EXIT {
                next_states.push(t);
            }
            offsets.push(next_states.len());
        }
    }
    let probs = vec![1.0; next_states.len()];
    Transitions::new(n, ACTIONS, offsets, next_states, probs)
}

/// A generated road dataset: the [`Dataset`] (training trips in its demonstrations), the
/// held-out trips, the segments' geometry and what the generator did.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadDataset {
    /// MDP, features, training trips and true reward.
    pub dataset: Dataset,
    /// Trips kept out of training (`heldout.csv`).
    pub heldout: Demonstrations,
    /// `[x0, y0, x1, y1]` of every state, metres (`geometry.csv`).
    pub geometry: Vec<[f64; 4]>,
    /// How the network was built.
    pub stats: network::NetworkStats,
    /// The trips' destinations.
    pub destinations: Vec<u32>,
    /// Drives that missed their destination and were driven again.
    pub resampled: usize,
}

impl RoadDataset {
    /// The dataset of `net` named `name`: transitions, features (with `landmarks` landmarks'
    /// columns), reward and the trips of `trips`, with discount `gamma`.
    pub fn new(
        net: RoadNetwork,
        name: &str,
        gamma: f64,
        landmarks: usize,
        trips: &TripSettings,
    ) -> Result<Self, MdpError> {
        let mut mdp = Mdp::new(gamma, road_transitions(&net)?)?;
        mdp.name = Some(name.into());
        if landmarks > net.states() {
            return Err(MdpError::invalid(format!(
                "landmarks = {landmarks}: the network has {} segments; choose at most that many",
                net.states()
            )));
        }
        let features = road_features(&net, landmarks);
        let reward = reward(&net);
        let drawn = sample_trips(&net.next, &reward, trips)?;
        let dataset = Dataset::new(mdp, features, drawn.train, Some(reward), None)?;
        Ok(Self {
            dataset,
            heldout: drawn.heldout,
            geometry: net.geometry,
            stats: net.stats,
            destinations: drawn.destinations,
            resampled: drawn.resampled,
        })
    }

    /// Writes the dataset, `heldout.csv` (when there are held-out trips) and `geometry.csv`
    /// into `dir`.
    pub fn write(&self, dir: &std::path::Path) -> Result<(), MdpError> {
        self.dataset.write(dir)?;
        write_road_files(dir, &self.heldout, &self.geometry)
    }

    /// The dataset and the files beside it (the training loop embeds both in a run directory
    /// when `[data.generate]` names a road environment).
    pub fn into_parts(self) -> (Dataset, RoadFiles) {
        let files = RoadFiles {
            heldout: self.heldout,
            geometry: self.geometry,
        };
        (self.dataset, files)
    }

    /// One line for the generator: segments, dropped segments, actions, trips, held-out trips,
    /// destinations and resampled drives.
    pub fn summary_line(&self) -> String {
        let s = &self.stats;
        format!(
            "{} segments ({} directed segments, {} dropped outside the largest strongly \
             connected component, {} dead ends, {} exits moved to a free turn class, {} lost), \
             {} actions, {} trips ({} steps), {} heldout, {} destinations, {} drives resampled",
            self.dataset.mdp.states(),
            s.directed,
            s.dropped,
            s.dead_ends,
            s.shifted,
            s.discarded,
            self.dataset.mdp.actions(),
            self.dataset.demos.len(),
            self.dataset.demos.steps(),
            self.heldout.len(),
            self.destinations.len(),
            self.resampled
        )
    }
}

/// What a road dataset directory holds beside the [`Dataset`]'s files.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadFiles {
    /// Trips kept out of training (`heldout.csv`).
    pub heldout: Demonstrations,
    /// `[x0, y0, x1, y1]` of every state, metres (`geometry.csv`).
    pub geometry: Vec<[f64; 4]>,
}

impl RoadFiles {
    /// Writes `heldout.csv` (when there are held-out trips) and `geometry.csv` into `dir`, a
    /// dataset directory already written.
    pub fn write(&self, dir: &std::path::Path) -> Result<(), MdpError> {
        write_road_files(dir, &self.heldout, &self.geometry)
    }
}

fn write_road_files(
    dir: &std::path::Path,
    heldout: &Demonstrations,
    geometry: &[[f64; 4]],
) -> Result<(), MdpError> {
    if !heldout.is_empty() {
        Dataset::write_heldout(dir, heldout)?;
    }
    write_geometry(dir, geometry)
}

/// Checks the discount of a road config.
pub(crate) fn validate_gamma(gamma: f64) -> Result<(), crate::error::InvalidSetting> {
    if !(0.0..1.0).contains(&gamma) {
        return Err(crate::invalid!("gamma = {gamma} must lie in [0, 1)"));
    }
    Ok(())
}
