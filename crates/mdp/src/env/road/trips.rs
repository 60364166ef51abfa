//! Trips on a road network: origin-destination pairs driven by a Boltzmann-rational driver
//! around the optimal route to the destination.
//!
//! Destinations: `destinations` distinct states drawn uniformly (stream 1 of the seed). Each
//! trip (training trips first, then held-out ones, ids `0..trips + heldout`) draws its
//! destination uniformly among them and its origin uniformly among the other states (stream 1).
//!
//! The driver knows V*(s|g), the best total reward from s until entering g (0 at g itself):
//! one reverse Dijkstra from g over the costs -r (all positive) gives it exactly, run only as
//! far as the trips to g need (the destinations' searches run in parallel). In s it takes
//! turn a, leading to s', with probability proportional to exp(Q*(s, a|g) / noise), where
//! Q*(s, a|g) = r(s') + V*(s'|g) (noise = 0: the best turn, the lowest index on a tie). The
//! trip stops on entering g. One that has not entered g after 4 x (its shortest route's
//! steps) + 10 steps is driven again from its origin (stream 2 + trip id, so that a trip does
//! not depend on the others or on the thread that drives it), at most [`MAX_ATTEMPTS`] times.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::network::{ACTIONS, NO_EXIT};
use crate::demos::{Demonstrations, Step, Trajectory};
use crate::error::{InvalidSetting, MdpError};
use crate::invalid;

/// Drives of one trip before giving up on it (a noise so large that the driver wanders).
pub const MAX_ATTEMPTS: usize = 1000;

/// The ChaCha stream of the destinations and of every trip's origin and destination.
const OD_STREAM: u64 = 1;

/// The first ChaCha stream of the trips' drives (trip `i` uses `TRIP_STREAM + i`).
const TRIP_STREAM: u64 = 2;

/// How trips are drawn (the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct TripSettings {
    /// Training trips (`demos.csv`).
    pub trips: usize,
    /// Held-out trips (`heldout.csv`).
    pub heldout: usize,
    /// Number of distinct destinations.
    pub destinations: usize,
    /// Temperature of the driver's Boltzmann choice, in reward units (0: always optimal).
    pub noise: f64,
    /// Seed of the destinations, the origins and the drives.
    pub seed: u64,
}

impl TripSettings {
    /// Checks the counts and the noise (the network's size is checked by [`sample_trips`]).
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        if self.trips == 0 {
            return Err("trips must be at least 1".into());
        }
        if self.destinations == 0 {
            return Err("destinations must be at least 1".into());
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return Err(invalid!(
                "noise = {} must be a finite temperature >= 0 (0: optimal routes)",
                self.noise
            ));
        }
        if self.trips.checked_add(self.heldout).is_none() {
            return Err("trips + heldout overflows".into());
        }
        Ok(())
    }
}

/// The drawn trips.
#[derive(Debug, Clone, PartialEq)]
pub struct Trips {
    /// Training trips, ids `0..trips`.
    pub train: Demonstrations,
    /// Held-out trips, ids `trips..trips + heldout`.
    pub heldout: Demonstrations,
    /// The destinations, in the order drawn.
    pub destinations: Vec<u32>,
    /// Drives that missed their goal and were driven again.
    pub resampled: usize,
}

/// The optimal route costs to one destination, found lazily: a reverse Dijkstra from the goal
/// that settles states in order of their cost and stops as soon as the state asked for is
/// settled, resuming on the next question. A trip only needs the states around its route,
/// about the states nearer the goal than its origin, so most of a large map is never searched.
struct Costs<'a> {
    graph: &'a Predecessors,
    cost: &'a [f64],
    /// Smallest total cost -r of the states entered from s until entering the goal (0 at it);
    /// exact once `settled[s]`.
    dist: Vec<f64>,
    /// Steps of that route.
    hops: Vec<u32>,
    settled: Vec<bool>,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
}

impl<'a> Costs<'a> {
    /// The search from `goal`, where entering state s costs `cost[s]` (> 0).
    fn new(graph: &'a Predecessors, cost: &'a [f64], goal: u32) -> Self {
        let n = cost.len();
        let mut c = Self {
            graph,
            cost,
            dist: vec![f64::INFINITY; n],
            hops: vec![u32::MAX; n],
            settled: vec![false; n],
            heap: BinaryHeap::new(),
        };
        c.dist[goal as usize] = 0.0;
        c.hops[goal as usize] = 0;
        // Non-negative floats order as their bit patterns, which keeps the heap on integers.
        c.heap.push(Reverse((0f64.to_bits(), goal)));
        c
    }

    /// Settles states until `target` is (every state reaches the goal, so it will be).
    fn settle(&mut self, target: u32) {
        while !self.settled[target as usize] {
            let Some(Reverse((bits, s))) = self.heap.pop() else {
                return;
            };
            let s = s as usize;
            if self.settled[s] {
                continue;
            }
            self.settled[s] = true;
            let through = f64::from_bits(bits) + self.cost[s];
            let g = self.graph;
            for &p in &g.preds[g.offsets[s]..g.offsets[s + 1]] {
                let p = p as usize;
                if !self.settled[p] && through < self.dist[p] {
                    self.dist[p] = through;
                    self.hops[p] = self.hops[s] + 1;
                    self.heap.push(Reverse((through.to_bits(), p as u32)));
                }
            }
        }
    }

    /// The exact cost from `s` to the goal.
    fn dist(&mut self, s: u32) -> f64 {
        self.settle(s);
        self.dist[s as usize]
    }

    /// The steps of the cheapest route from `s`.
    fn hops(&mut self, s: u32) -> u32 {
        self.settle(s);
        self.hops[s as usize]
    }
}

/// Predecessors of every state, CSR: `preds[offsets[s]..offsets[s + 1]]` lead into s.
struct Predecessors {
    offsets: Vec<usize>,
    preds: Vec<u32>,
}

fn reverse_graph(next: &[[u32; ACTIONS]]) -> Predecessors {
    let n = next.len();
    let mut offsets = vec![0usize; n + 1];
    for row in next {
        for &t in row.iter().filter(|&&t| t != NO_EXIT) {
            offsets[t as usize + 1] += 1;
        }
    }
    for i in 0..n {
        offsets[i + 1] += offsets[i];
    }
    let mut fill = offsets.clone();
    let mut preds = vec![0u32; offsets[n]];
    for (s, row) in next.iter().enumerate() {
        for &t in row.iter().filter(|&&t| t != NO_EXIT) {
            preds[fill[t as usize]] = s as u32;
            fill[t as usize] += 1;
        }
    }
    Predecessors { offsets, preds }
}

/// A driven trip: its index, the trajectory and the drives that missed.
type Driven = (usize, Trajectory, usize);

/// Draws the trips of `settings` on the network `next` (every state reaches every other: the
/// largest strongly connected component) with the true `reward` (negative everywhere).
pub fn sample_trips(
    next: &[[u32; ACTIONS]],
    reward: &[f64],
    settings: &TripSettings,
) -> Result<Trips, MdpError> {
    settings.validate()?;
    let n = next.len();
    if n < 2 {
        return Err(MdpError::invalid("trips need at least two road segments"));
    }
    if settings.destinations > n {
        return Err(MdpError::invalid(format!(
            "destinations = {} is more than the {n} road segments",
            settings.destinations
        )));
    }
    if let Some(s) = reward.iter().position(|r| !(*r < 0.0 && r.is_finite())) {
        return Err(MdpError::invalid(format!(
            "the reward of segment {s} is {}; routes need a negative reward everywhere",
            reward[s]
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    rng.set_stream(OD_STREAM);
    let destinations: Vec<u32> = rand::seq::index::sample(&mut rng, n, settings.destinations)
        .into_iter()
        .map(|d| d as u32)
        .collect();
    let total = settings.trips + settings.heldout;
    // (destination index, origin) of every trip, then the trips of each destination.
    let mut by_goal: Vec<Vec<(usize, u32)>> = vec![Vec::new(); destinations.len()];
    for trip in 0..total {
        let k = rng.random_range(0..destinations.len());
        // Uniform over the other n - 1 states: skip the destination's index.
        let mut origin = rng.random_range(0..n as u32 - 1);
        if origin >= destinations[k] {
            origin += 1;
        }
        by_goal[k].push((trip, origin));
    }
    let graph = reverse_graph(next);
    let cost: Vec<f64> = reward.iter().map(|r| -r).collect();
    let driven: Vec<Result<Vec<Driven>, MdpError>> = by_goal
        .par_iter()
        .enumerate()
        .filter(|(_, trips)| !trips.is_empty())
        .map(|(k, trips)| {
            let goal = destinations[k];
            let mut costs = Costs::new(&graph, &cost, goal);
            trips
                .iter()
                .map(|&(trip, origin)| {
                    let (steps, misses) =
                        drive(next, reward, &mut costs, origin, goal, trip, settings)?;
                    let t = Trajectory {
                        id: trip as u64,
                        steps,
                    };
                    Ok((trip, t, misses))
                })
                .collect()
        })
        .collect();
    let mut all: Vec<Option<Trajectory>> = vec![None; total];
    let mut resampled = 0;
    for group in driven {
        for (trip, t, misses) in group? {
            all[trip] = Some(t);
            resampled += misses;
        }
    }
    let mut all: Vec<Trajectory> = all
        .into_iter()
        .map(|t| t.expect("every trip has a destination"))
        .collect();
    let heldout = all.split_off(settings.trips);
    Ok(Trips {
        train: Demonstrations::new(all),
        heldout: Demonstrations::new(heldout),
        destinations,
        resampled,
    })
}

/// Drives trip `trip` from `origin` until it enters `goal`: its steps and the number of
/// drives that missed.
fn drive(
    next: &[[u32; ACTIONS]],
    reward: &[f64],
    costs: &mut Costs,
    origin: u32,
    goal: u32,
    trip: usize,
    settings: &TripSettings,
) -> Result<(Vec<Step>, usize), MdpError> {
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    rng.set_stream(TRIP_STREAM + trip as u64);
    let cap = 4 * costs.hops(origin) as usize + 10;
    let mut steps = Vec::with_capacity(cap);
    let mut q = [f64::NEG_INFINITY; ACTIONS];
    for attempt in 0..MAX_ATTEMPTS {
        steps.clear();
        let mut s = origin;
        while steps.len() < cap {
            let row = &next[s as usize];
            let mut best = f64::NEG_INFINITY;
            for (a, &t) in row.iter().enumerate() {
                q[a] = if t == NO_EXIT {
                    f64::NEG_INFINITY
                } else {
                    reward[t as usize] - costs.dist(t)
                };
                best = best.max(q[a]);
            }
            let a = choose(&q, best, settings.noise, &mut rng);
            steps.push(Step {
                state: s,
                action: a as u32,
                goal: Some(goal),
            });
            s = row[a];
            if s == goal {
                return Ok((steps, attempt));
            }
        }
    }
    Err(MdpError::invalid(format!(
        "trip {trip} from segment {origin} missed its destination {goal} in {MAX_ATTEMPTS} \
         drives of at most {cap} steps: lower the noise"
    )))
}

/// The Boltzmann choice over `q` (-inf: unavailable) with maximum `best`; the first best when
/// `noise` is 0.
fn choose(q: &[f64; ACTIONS], best: f64, noise: f64, rng: &mut ChaCha8Rng) -> usize {
    let first_best = || {
        q.iter()
            .position(|&v| v == best)
            .expect("a state has an exit")
    };
    if noise == 0.0 {
        return first_best();
    }
    let w = q.map(|v| ((v - best) / noise).exp());
    let mut u = rng.random::<f64>() * w.iter().sum::<f64>();
    for (a, &wa) in w.iter().enumerate() {
        if wa > 0.0 {
            if u < wa {
                return a;
            }
            u -= wa;
        }
    }
    // Rounding left u at the very top: the last available action.
    w.iter().rposition(|&v| v > 0.0).unwrap_or_else(first_best)
}
