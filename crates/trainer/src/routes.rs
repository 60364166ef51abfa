//! Route metrics of held-out trips with destinations (issue #34): the dataset's `heldout.csv`,
//! trips that training never saw, each followed from its origin to its goal under the method's
//! learned policy toward that goal ([`crate::method::Method::goal_log_policy`]).
//!
//! For each trip the predicted route is the most likely one under that policy
//! ([`fairl_mdp::routes::most_likely_route`]), compared with the demonstrated route (its steps'
//! states, then its goal) by the Jaccard overlap of their segments and by exact match. A trip
//! whose goal the policy cannot reach counts as overlap 0 and no match. The held-out NLL is the
//! method's own per-pair NLL of the trips' pairs.

use std::collections::BTreeMap;
use std::path::Path;

use fairl_mdp::routes::{demonstrated_route, most_likely_route, route_jaccard, route_match};
use fairl_mdp::{Dataset, Demonstrations, Step};
use fairl_model::VrFunction;
use serde::{Deserialize, Serialize};

use crate::error::TrainError;
use crate::method::Method;

/// The route metrics of a run, written into `summary.json` and printed by `fairl evaluate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RouteMetrics {
    /// Held-out trips scored.
    pub trips: usize,
    /// Mean Jaccard overlap of the segments of predicted and demonstrated routes, in [0, 1].
    pub route_jaccard: f64,
    /// The share of trips whose predicted route is exactly the demonstrated one.
    pub route_match: f64,
    /// Trips whose goal the learned policy does not reach from the origin.
    pub unreached: usize,
    /// Mean NLL of the held-out trips' (state, action) pairs.
    pub heldout_nll: f64,
    /// The first few held-out trips' (demonstrated, predicted) routes as state lists, for the
    /// map of `reward.svg` (the predicted one empty when the goal is unreached).
    #[serde(default)]
    pub route_examples: Vec<(Vec<u32>, Vec<u32>)>,
}

/// One trip's score: Jaccard overlap, exact match, the demonstrated and the predicted route.
type TripScore = (f64, bool, Vec<u32>, Vec<u32>);

/// How many trips' routes [`RouteMetrics::route_examples`] keeps.
pub const EXAMPLE_ROUTES: usize = 4;

/// The held-out trips of the dataset in `dir` (its `heldout.csv`, read against `dataset`); `None`
/// without a directory, without the file, or for a dataset without destinations.
pub fn heldout_trips(
    dataset: &Dataset,
    dir: Option<&Path>,
) -> Result<Option<Demonstrations>, TrainError> {
    let Some(dir) = dir else { return Ok(None) };
    if !dataset.demos.has_goals() {
        return Ok(None);
    }
    Ok(dataset.read_heldout(dir)?)
}

/// The route metrics of `model` under `method` on `heldout`; `None` when the method has no
/// policy toward a destination.
pub fn route_metrics(
    method: &mut dyn Method,
    model: &VrFunction,
    dataset: &Dataset,
    heldout: &Demonstrations,
) -> Option<RouteMetrics> {
    let transitions = &dataset.mdp.transitions;
    let mut by_goal: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (i, trip) in heldout.trajectories.iter().enumerate() {
        if let Some(goal) = trip.goal() {
            by_goal.entry(goal).or_default().push(i);
        }
    }
    let n = heldout.trajectories.len();
    let mut scored: Vec<Option<TripScore>> = vec![None; n];
    for (&goal, trips) in &by_goal {
        let log_pi = method.goal_log_policy(model, goal)?;
        for &i in trips {
            let trip = &heldout.trajectories[i];
            let shown = demonstrated_route(trip).expect("a trip with a goal and steps");
            let origin = trip.steps[0].state;
            let predicted =
                most_likely_route(transitions, &log_pi, origin, goal, transitions.states())
                    .unwrap_or_default();
            let jaccard = if predicted.is_empty() {
                0.0
            } else {
                route_jaccard(&predicted, &shown)
            };
            scored[i] = Some((jaccard, route_match(&predicted, &shown), shown, predicted));
        }
    }
    let scored: Vec<_> = scored.into_iter().flatten().collect();
    if scored.is_empty() {
        return None;
    }
    let pairs: Vec<Step> = heldout.pairs().collect();
    let count = scored.len() as f64;
    Some(RouteMetrics {
        trips: scored.len(),
        route_jaccard: scored.iter().map(|s| s.0).sum::<f64>() / count,
        route_match: scored.iter().filter(|s| s.1).count() as f64 / count,
        unreached: scored.iter().filter(|s| s.3.is_empty()).count(),
        heldout_nll: method.nll(model, &pairs),
        route_examples: scored
            .into_iter()
            .take(EXAMPLE_ROUTES)
            .map(|(_, _, shown, predicted)| (shown, predicted))
            .collect(),
    })
}
