//! Choosing the supporting states S_u of the sparse GP VR function.
//!
//! Every method works on the model's (scaled) features and returns at most `count` rows with
//! pairwise distinct feature vectors: two states with the same features would only add a singular
//! direction to K_uu (the jitter would keep it finite, but it adds nothing to the model). When
//! fewer distinct candidates exist, fewer rows come back and the module pads the rest with
//! inactive rows, so its shapes (and checkpoints) never depend on the data.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use std::collections::HashSet;

use fairl_mdp::{Features, Step};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How the supporting states are chosen (`[model] inducing_method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InducingMethod {
    /// Uniformly among all states, without replacement (the paper's choice).
    #[default]
    Random,
    /// Centroids of a seeded k-means (k-means++ start, Lloyd iterations) of all states' features;
    /// the supporting inputs are the centroids themselves, not states.
    Kmeans,
    /// Uniformly among the states visited by the training demonstrations.
    Demonstrated,
    /// The states listed in `inducing_states`.
    Explicit,
}

impl InducingMethod {
    /// The config spelling of `model.inducing_method`: `random`, `kmeans`, `demonstrated` or
    /// `explicit`.
    pub fn name(&self) -> &'static str {
        match self {
            InducingMethod::Random => "random",
            InducingMethod::Kmeans => "kmeans",
            InducingMethod::Demonstrated => "demonstrated",
            InducingMethod::Explicit => "explicit",
        }
    }
}

/// The chosen supporting inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Inducing {
    /// The supporting states, in row order (`None` for k-means, whose rows are centroids).
    pub states: Option<Vec<usize>>,
    /// Their features, row-major: `[rows * dim]`.
    pub features: Vec<f32>,
    /// Feature columns per row.
    pub dim: usize,
}

impl Inducing {
    /// Number of supporting inputs: `features.len() / dim`.
    pub fn rows(&self) -> usize {
        self.features.len() / self.dim.max(1)
    }
}

/// Lloyd iterations at most; k-means stops earlier once no assignment changes.
pub const KMEANS_MAX_ITERATIONS: usize = 100;

/// Chooses at most `count` supporting inputs by `method` from `features` (already scaled),
/// seeded by `seed`. `demos` are the training pairs (for `demonstrated`), `explicit` the listed
/// states (for `explicit`, where `count` is ignored and duplicates of features are kept: the user
/// asked for them). Errors name the problem: an empty list, a state out of range, no
/// demonstrations.
pub fn select(
    method: InducingMethod,
    count: usize,
    explicit: &[usize],
    features: &Features,
    demos: &[Step],
    seed: u64,
) -> Result<Inducing, InvalidSetting> {
    let states = features.states();
    // A stream of its own, so that choosing S_u does not shift any other seeded draw.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_1D0C_u64.rotate_left(17));
    let from_states = |chosen: Vec<usize>| Inducing {
        features: chosen
            .iter()
            .flat_map(|&s| features.row(s).iter().copied())
            .collect(),
        states: Some(chosen),
        dim: features.dim(),
    };
    match method {
        InducingMethod::Explicit => {
            if explicit.is_empty() {
                return Err(
                    "inducing_method = \"explicit\" needs a non-empty inducing_states".into(),
                );
            }
            if let Some(&s) = explicit.iter().find(|&&s| s >= states) {
                return Err(invalid!(
                    "inducing_states: state {s} is out of range (the MDP has {states} states)"
                ));
            }
            Ok(from_states(explicit.to_vec()))
        }
        InducingMethod::Random => {
            let mut order: Vec<usize> = (0..states).collect();
            order.shuffle(&mut rng);
            Ok(from_states(distinct_features(features, order, count)))
        }
        InducingMethod::Demonstrated => {
            let mut seen = HashSet::new();
            let mut visited: Vec<usize> = demos
                .iter()
                .map(|p| p.state as usize)
                .filter(|&s| seen.insert(s))
                .collect();
            if visited.is_empty() {
                return Err("inducing_method = \"demonstrated\": no demonstrated states".into());
            }
            visited.shuffle(&mut rng);
            Ok(from_states(distinct_features(features, visited, count)))
        }
        InducingMethod::Kmeans => {
            let all: Vec<usize> = (0..states).collect();
            let k = distinct_features(features, all, count).len();
            Ok(Inducing {
                states: None,
                features: kmeans(features, k, &mut rng),
                dim: features.dim(),
            })
        }
    }
}

/// The first `count` states of `order` whose feature rows differ from every earlier pick.
fn distinct_features(features: &Features, order: Vec<usize>, count: usize) -> Vec<usize> {
    let mut seen = HashSet::new();
    order
        .into_iter()
        .filter(|&s| seen.insert(row_key(features.row(s))))
        .take(count)
        .collect()
}

/// Bit patterns of a row (with -0 read as 0), for exact-equality hashing.
fn row_key(row: &[f32]) -> Vec<u32> {
    row.iter().map(|&v| (v + 0.0).to_bits()).collect()
}

fn dist2(a: &[f64], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(x, &y)| (x - y as f64).powi(2)).sum()
}

/// Index of the nearest centroid of `row` and its squared distance.
fn nearest(centroids: &[Vec<f64>], row: &[f32]) -> (usize, f64) {
    centroids
        .iter()
        .enumerate()
        .map(|(c, mu)| (c, dist2(mu, row)))
        .fold(
            (0, f64::INFINITY),
            |best, x| if x.1 < best.1 { x } else { best },
        )
}

/// k-means of the feature rows: k-means++ seeding, then Lloyd iterations until no assignment
/// changes (or [`KMEANS_MAX_ITERATIONS`]). An empty cluster is moved to the row farthest from its
/// centroid. `k` must not exceed the number of distinct rows. Returns `[k * dim]` centroids.
fn kmeans(features: &Features, k: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let (n, dim) = (features.states(), features.dim());
    let row = |s: usize| features.row(s);
    let to_f64 = |r: &[f32]| r.iter().map(|&v| v as f64).collect::<Vec<f64>>();
    let mut centroids: Vec<Vec<f64>> = vec![to_f64(row(rng.random_range(0..n)))];
    let mut d2: Vec<f64> = (0..n).map(|s| dist2(&centroids[0], row(s))).collect();
    while centroids.len() < k {
        // k-means++: the next centre with probability proportional to the squared distance.
        let total: f64 = d2.iter().sum();
        let pick = if total > 0.0 {
            let mut target = rng.random_range(0.0..total);
            let mut pick = n - 1;
            for (s, &w) in d2.iter().enumerate() {
                if target < w {
                    pick = s;
                    break;
                }
                target -= w;
            }
            pick
        } else {
            rng.random_range(0..n)
        };
        centroids.push(to_f64(row(pick)));
        let c = centroids.last().expect("just pushed");
        for (s, v) in d2.iter_mut().enumerate() {
            *v = v.min(dist2(c, row(s)));
        }
    }
    let mut assignment = vec![usize::MAX; n];
    for _ in 0..KMEANS_MAX_ITERATIONS {
        let next: Vec<(usize, f64)> = (0..n)
            .into_par_iter()
            .map(|s| nearest(&centroids, row(s)))
            .collect();
        let changed = next.iter().zip(&assignment).any(|(&(c, _), &old)| c != old);
        assignment = next.iter().map(|&(c, _)| c).collect();
        if !changed {
            break;
        }
        let mut sums = vec![vec![0.0; dim]; k];
        let mut counts = vec![0usize; k];
        for (s, &c) in assignment.iter().enumerate() {
            counts[c] += 1;
            for (acc, &v) in sums[c].iter_mut().zip(row(s)) {
                *acc += v as f64;
            }
        }
        let mut taken = HashSet::new();
        for c in 0..k {
            if counts[c] > 0 {
                centroids[c] = sums[c].iter().map(|v| v / counts[c] as f64).collect();
            } else {
                // Re-seed an empty cluster at the row worst served by its centroid.
                let far = (0..n)
                    .filter(|s| !taken.contains(s))
                    .max_by(|&a, &b| next[a].1.total_cmp(&next[b].1))
                    .expect("k <= distinct rows <= n");
                taken.insert(far);
                centroids[c] = to_f64(row(far));
            }
        }
    }
    centroids
        .into_iter()
        .flat_map(|c| c.into_iter().map(|v| v as f32))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_features(n: usize) -> Features {
        // Two clusters of rows plus exact duplicates.
        let data = (0..n)
            .flat_map(|s| {
                let x = (s % 4) as f32;
                let y = if s < n / 2 { 0.0 } else { 10.0 };
                [x, y]
            })
            .collect();
        Features::new(vec!["x".into(), "y".into()], data).unwrap()
    }

    #[test]
    fn random_picks_distinct_feature_rows_deterministically() {
        let f = grid_features(40);
        let a = select(InducingMethod::Random, 64, &[], &f, &[], 3).unwrap();
        // Only 8 distinct rows exist.
        assert_eq!(a.rows(), 8);
        let keys: HashSet<_> = a.features.chunks(2).map(row_key).collect();
        assert_eq!(keys.len(), 8);
        let b = select(InducingMethod::Random, 5, &[], &f, &[], 3).unwrap();
        assert_eq!(
            b,
            select(InducingMethod::Random, 5, &[], &f, &[], 3).unwrap()
        );
        assert_ne!(
            b,
            select(InducingMethod::Random, 5, &[], &f, &[], 4).unwrap()
        );
    }

    #[test]
    fn demonstrated_uses_visited_states_only() {
        let f = grid_features(40);
        let demos: Vec<Step> = [3u32, 7, 3, 21, 30]
            .iter()
            .map(|&s| Step {
                state: s,
                action: 0,
                goal: None,
            })
            .collect();
        let got = select(InducingMethod::Demonstrated, 64, &[], &f, &demos, 0).unwrap();
        let mut states = got.states.unwrap();
        states.sort_unstable();
        // 3 and 7 share features (x = 3, first half); one of them is kept.
        assert_eq!(states.len(), 3);
        assert!(states.iter().all(|s| [3, 7, 21, 30].contains(s)));
        assert!(select(InducingMethod::Demonstrated, 4, &[], &f, &[], 0).is_err());
    }

    #[test]
    fn kmeans_finds_the_clusters_and_explicit_checks_its_list() {
        let f = grid_features(40);
        let got = select(InducingMethod::Kmeans, 2, &[], &f, &[], 1).unwrap();
        let mut ys: Vec<f32> = got.features.chunks(2).map(|c| c[1]).collect();
        ys.sort_by(f32::total_cmp);
        assert_eq!(ys, vec![0.0, 10.0]);
        assert_eq!(
            got,
            select(InducingMethod::Kmeans, 2, &[], &f, &[], 1).unwrap()
        );
        let exact = select(InducingMethod::Kmeans, 8, &[], &f, &[], 1).unwrap();
        let keys: HashSet<_> = exact.features.chunks(2).map(row_key).collect();
        assert_eq!(keys.len(), 8, "8 centroids on 8 distinct rows");
        let e = select(InducingMethod::Explicit, 64, &[5, 1], &f, &[], 0).unwrap();
        assert_eq!(e.states, Some(vec![5, 1]));
        assert_eq!(e.features, vec![1.0, 0.0, 1.0, 0.0]);
        assert!(select(InducingMethod::Explicit, 64, &[40], &f, &[], 0)
            .unwrap_err()
            .contains("out of range"));
        assert!(select(InducingMethod::Explicit, 64, &[], &f, &[], 0).is_err());
    }
}
