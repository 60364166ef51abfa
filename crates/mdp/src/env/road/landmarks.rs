//! Landmark distances: each segment's free-flow travel time from and to a few landmark
//! segments, the value-head inputs of a road dataset (`lm{i}_from`, `lm{i}_to`).
//!
//! By the triangle inequality, `max_i |d(l_i, g) - d(l_i, s)|` and `max_i |d(s, l_i) - d(g, l_i)|`
//! bound the road distance from s to g from below (A* with landmarks, Goldberg & Harrelson
//! 2005), so a value head V(s, g) that reads both segments' rows can tell two segments a few
//! metres apart but far apart by road. They come from the tags and the graph alone (free-flow
//! travel times, never the reward), and a FAIRL config names them in `model.value_features` so
//! that the reward head does not read them.
//!
//! - **Cost**: entering segment s costs its free-flow travel time in minutes plus
//!   [`EPSILON_MINUTES`], so that a segment of zero length still counts.
//! - **Landmarks**, farthest first: the first is the segment farthest (by the forward distance)
//!   from segment 0, each next one the segment whose forward distance from the nearest landmark
//!   chosen so far is largest (the lowest index on a tie). No randomness: the columns depend
//!   on the map alone.
//! - **Columns**: for landmark i, `lm{i}_from` is d(l_i, s) (Dijkstra from l_i) and `lm{i}_to`
//!   is d(s, l_i) (Dijkstra over the reversed turns), both divided by the largest distance of
//!   all the columns, so that every value lies in [0, 1].

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::network::NO_EXIT;

/// Added to every segment's travel time (minutes).
pub const EPSILON_MINUTES: f64 = 1e-3;

/// Landmarks by default (16 columns).
pub const DEFAULT_LANDMARKS: usize = 8;

/// The column names of `landmarks` landmarks: `lm0_from`, `lm0_to`, `lm1_from`, ...
pub fn landmark_names(landmarks: usize) -> Vec<String> {
    (0..landmarks)
        .flat_map(|i| [format!("lm{i}_from"), format!("lm{i}_to")])
        .collect()
}

/// Which way [`dijkstra`] runs.
#[derive(Clone, Copy, PartialEq)]
enum Way {
    /// Distances from the source: `adjacency` lists successors.
    From,
    /// Distances to the source: `adjacency` lists predecessors.
    To,
}

/// Shortest distances from (or to) `source` when entering state v costs `cost[v]`: a route
/// costs the states it enters, its last included and its first not.
fn dijkstra(source: usize, adjacency: &[Vec<u32>], cost: &[f64], way: Way) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; adjacency.len()];
    dist[source] = 0.0;
    // Distances are non-negative, so their bit patterns order as the floats do.
    let mut heap = BinaryHeap::from([Reverse((0u64, source as u32))]);
    while let Some(Reverse((bits, u))) = heap.pop() {
        let d = f64::from_bits(bits);
        if d > dist[u as usize] {
            continue;
        }
        for &v in &adjacency[u as usize] {
            // Forward, the route enters v; backward, it goes from v into u.
            let entered = if way == Way::From { v } else { u };
            let nd = d + cost[entered as usize];
            if nd < dist[v as usize] {
                dist[v as usize] = nd;
                heap.push(Reverse((nd.to_bits(), v)));
            }
        }
    }
    dist
}

/// The landmark columns (the module docs) of a network whose state s turns into `next[s]`
/// (entries [`NO_EXIT`] skipped), entering state s costing `minutes[s]` of free-flow travel:
/// `2 landmarks` columns, each with one value per state, in [`landmark_names`]' order.
/// Unreachable states (none in a strongly connected network) get 1.
pub fn landmark_columns<const A: usize>(
    next: &[[u32; A]],
    minutes: &[f64],
    landmarks: usize,
) -> Vec<Vec<f64>> {
    let n = next.len();
    if n == 0 || landmarks == 0 {
        return Vec::new();
    }
    let cost: Vec<f64> = minutes.iter().map(|t| t + EPSILON_MINUTES).collect();
    let mut forward = vec![Vec::new(); n];
    let mut reverse = vec![Vec::new(); n];
    for (s, row) in next.iter().enumerate() {
        for &t in row.iter().filter(|&&t| t != NO_EXIT) {
            forward[s].push(t);
            reverse[t as usize].push(s as u32);
        }
    }
    let farthest = |d: &[f64]| {
        // The first maximum among the finite distances (every state in a connected network).
        let mut best = 0;
        for (s, &x) in d.iter().enumerate() {
            if x.is_finite() && x > d[best] {
                best = s;
            }
        }
        best
    };
    let mut landmark = farthest(&dijkstra(0, &forward, &cost, Way::From));
    let mut nearest = vec![f64::INFINITY; n];
    let mut columns = Vec::with_capacity(2 * landmarks);
    for i in 0..landmarks {
        let (from, to) = rayon::join(
            || dijkstra(landmark, &forward, &cost, Way::From),
            || dijkstra(landmark, &reverse, &cost, Way::To),
        );
        for (m, &d) in nearest.iter_mut().zip(&from) {
            *m = m.min(d);
        }
        columns.push(from);
        columns.push(to);
        if i + 1 < landmarks {
            landmark = farthest(&nearest);
        }
    }
    let top = columns
        .iter()
        .flatten()
        .copied()
        .filter(|d| d.is_finite())
        .fold(0.0f64, f64::max);
    let scale = if top > 0.0 { 1.0 / top } else { 0.0 };
    for column in &mut columns {
        for d in column.iter_mut() {
            *d = if d.is_finite() { *d * scale } else { 1.0 };
        }
    }
    columns
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A one-way ring 0 -> 1 -> 2 -> 3 -> 0 with unit costs.
    fn ring() -> Vec<[u32; 2]> {
        vec![[1, NO_EXIT], [2, NO_EXIT], [3, NO_EXIT], [0, NO_EXIT]]
    }

    #[test]
    fn distances_follow_the_one_way_ring() {
        let cols = landmark_columns(&ring(), &[1.0; 4], 2);
        // From segment 0 the farthest is 3 (three segments entered), then from {3} the farthest
        // is 2: landmark 0 is segment 3, landmark 1 segment 2.
        let e = 1.0 + EPSILON_MINUTES;
        let top = 3.0 * e;
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
        assert!(close(&cols[0], &[e / top, 2.0 * e / top, 1.0, 0.0]));
        assert!(close(&cols[1], &[1.0, 2.0 * e / top, e / top, 0.0]));
        assert!(close(&cols[2], &[2.0 * e / top, 1.0, 0.0, e / top]));
        assert_eq!(cols.len(), 4);
        assert_eq!(
            landmark_names(2),
            ["lm0_from", "lm0_to", "lm1_from", "lm1_to"]
        );
    }

    #[test]
    fn bound_the_road_distance_from_below() {
        // A two-way line of segments with a one-way shortcut 4 -> 0: the landmark bound
        // max_i max(d(l_i, g) - d(l_i, s), d(s, l_i) - d(g, l_i)) never exceeds d(s, g).
        let next: Vec<[u32; 2]> = vec![[1, NO_EXIT], [2, 0], [3, 1], [4, 2], [3, 0]];
        let minutes = [1.0, 2.0, 0.5, 1.5, 3.0];
        let cols = landmark_columns(&next, &minutes, 3);
        let cost: Vec<f64> = minutes.iter().map(|t| t + EPSILON_MINUTES).collect();
        let forward: Vec<Vec<u32>> = next
            .iter()
            .map(|r| r.iter().copied().filter(|&t| t != NO_EXIT).collect())
            .collect();
        let all: Vec<Vec<f64>> = (0..5)
            .map(|s| dijkstra(s, &forward, &cost, Way::From))
            .collect();
        assert!(cols.iter().flatten().all(|&x| (0.0..=1.0).contains(&x)));
        let top = top_distance(&cols, &all);
        let mut tight = 0;
        for s in 0..5 {
            for g in 0..5 {
                let lower = (0..3)
                    .map(|i| {
                        let (from, to) = (&cols[2 * i], &cols[2 * i + 1]);
                        (from[g] - from[s]).max(to[s] - to[g])
                    })
                    .fold(0.0f64, f64::max)
                    * top;
                assert!(
                    lower <= all[s][g] + 1e-9,
                    "{s} -> {g}: {lower} > {}",
                    all[s][g]
                );
                tight += usize::from(s != g && (lower - all[s][g]).abs() < 1e-9);
            }
        }
        // Some pairs lie on a landmark's shortest paths, where the bound is exact.
        assert!(tight > 0);
    }

    /// The unscaled distance that the columns' 1 stands for: the largest distance from or to a
    /// landmark, read back as the ratio of a column entry to the true distance.
    fn top_distance(cols: &[Vec<f64>], all: &[Vec<f64>]) -> f64 {
        // lm0_from[s] = d(l0, s) / top for the landmark l0 (the state where lm0_from is 0).
        let l0 = cols[0].iter().position(|&x| x == 0.0).unwrap();
        let s = (0..cols[0].len()).find(|&s| cols[0][s] > 0.0).unwrap();
        all[l0][s] / cols[0][s]
    }
}
