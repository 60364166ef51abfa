//! Route metrics (issue #34): the most likely route of a policy toward a destination, and how
//! much of a demonstrated route it shares.
//!
//! A route is a state sequence that includes both ends: the origin first and the goal last. A
//! demonstrated trip's route is its steps' states followed by its goal
//! ([`demonstrated_route`]), since the trip ends on entering the goal and takes no step there.
//! [`route_jaccard`] compares the *sets* of states (the road segments a route uses, whatever the
//! order or repetitions) and [`route_match`] the exact sequences.

use std::cmp::Reverse;
use std::collections::{BTreeSet, BinaryHeap};

use crate::demos::Trajectory;
use crate::mdp::Transitions;

/// A cost and a state, ordered by cost (total order on f64) and then by state: the heap pops the
/// cheapest entry, and the lowest state among equal costs.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry(f64, u32);

impl Eq for Entry {}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0).then(self.1.cmp(&other.1))
    }
}

/// The most likely route from `origin` to `goal` under the policy `log_policy` (`log pi(a|s)`,
/// row-major `[states * actions]`, `-inf` for an action never taken): the state sequence
/// `origin ..= goal` that maximises the product over its steps of `pi(a|s) P(s'|s,a)` for the
/// best action `a` of each step (for deterministic transitions, of the policy's probabilities
/// alone).
///
/// Found by Dijkstra's algorithm on the costs `-log pi(a|s) - log P(s'|s,a) >= 0` (a cost
/// rounded below 0 counts as 0). Ties go to the lowest state index: among equally cheap
/// frontier states the lowest is settled first, and among equally cheap predecessors the
/// lowest is kept, so the route does not depend on the order of the transitions' rows. No state
/// is left after reaching `goal`, so the goal's row of `log_policy` is never read.
///
/// `max_steps` bounds the number of steps (transitions) of the route: states reached by the
/// cheapest route to them in `max_steps` steps are not expanded further. When the unconstrained
/// most likely route has at most `max_steps` steps, the result is that route.
///
/// `None` when `goal` cannot be reached within `max_steps` through actions and successors of
/// non-zero probability, and for input that does not fit `transitions` (a table of another
/// length, a state out of range). `Some(vec![goal])` when `origin == goal`.
pub fn most_likely_route(
    transitions: &Transitions,
    log_policy: &[f64],
    origin: u32,
    goal: u32,
    max_steps: usize,
) -> Option<Vec<u32>> {
    let (states, actions) = (transitions.states(), transitions.actions());
    if log_policy.len() != states * actions || origin as usize >= states || goal as usize >= states
    {
        return None;
    }
    if origin == goal {
        return Some(vec![goal]);
    }
    let mut cost = vec![f64::INFINITY; states];
    let mut steps = vec![usize::MAX; states];
    let mut previous = vec![u32::MAX; states];
    let mut settled = vec![false; states];
    let mut heap = BinaryHeap::new();
    cost[origin as usize] = 0.0;
    steps[origin as usize] = 0;
    heap.push(Reverse(Entry(0.0, origin)));
    while let Some(Reverse(Entry(c, s))) = heap.pop() {
        let su = s as usize;
        if settled[su] {
            continue;
        }
        settled[su] = true;
        if s == goal {
            break;
        }
        if steps[su] >= max_steps {
            continue;
        }
        for a in transitions.actions_of(su) {
            let lp = log_policy[su * actions + a];
            if lp.is_nan() || lp == f64::NEG_INFINITY {
                continue;
            }
            let (next, probs) = transitions.successors(su, a);
            for (&n, &p) in next.iter().zip(probs) {
                let nu = n as usize;
                if p <= 0.0 || settled[nu] {
                    continue;
                }
                let step = (-lp - (p as f64).ln()).max(0.0);
                let candidate = c + step;
                let better = candidate < cost[nu] || (candidate == cost[nu] && s < previous[nu]);
                if better {
                    cost[nu] = candidate;
                    steps[nu] = steps[su] + 1;
                    previous[nu] = s;
                    heap.push(Reverse(Entry(candidate, n)));
                }
            }
        }
    }
    if !settled[goal as usize] {
        return None;
    }
    let mut route = vec![goal];
    let mut s = goal;
    while s != origin {
        s = previous[s as usize];
        route.push(s);
    }
    route.reverse();
    Some(route)
}

/// The route of a demonstrated trip: its steps' states, then its goal (the trip ends on entering
/// it). `None` for a trip without a goal or without steps.
pub fn demonstrated_route(trajectory: &Trajectory) -> Option<Vec<u32>> {
    let goal = trajectory.goal()?;
    let mut route: Vec<u32> = trajectory.steps.iter().map(|s| s.state).collect();
    route.push(goal);
    Some(route)
}

/// Jaccard index of the sets of states of two routes, `|A ∩ B| / |A ∪ B|` in [0, 1]: the share
/// of road segments they have in common, origins and goals included. 1 for two empty routes.
pub fn route_jaccard(a: &[u32], b: &[u32]) -> f64 {
    let a: BTreeSet<u32> = a.iter().copied().collect();
    let b: BTreeSet<u32> = b.iter().copied().collect();
    let union = a.union(&b).count();
    if union == 0 {
        return 1.0;
    }
    a.intersection(&b).count() as f64 / union as f64
}

/// Whether two routes are the same state sequence.
pub fn route_match(a: &[u32], b: &[u32]) -> bool {
    a == b
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demos::Step;

    /// Two routes from 0 to 3: through 1 (action 0) or through 2 (action 1); 1 and 2 lead on to
    /// 3 with either action. State 4 is an island.
    fn diamond() -> Transitions {
        Transitions::from_fn(5, 2, |s, a, row| match s {
            0 => row.push((if a == 0 { 1 } else { 2 }, 1.0)),
            1 | 2 => row.push((3, 1.0)),
            _ => row.push((s as u32, 1.0)),
        })
        .unwrap()
    }

    fn policy(p_first: f64) -> Vec<f64> {
        let mut lp = vec![0.5f64.ln(); 10];
        lp[0] = p_first.ln();
        lp[1] = (1.0 - p_first).ln();
        lp
    }

    #[test]
    fn the_preferred_route_wins() {
        let t = diamond();
        assert_eq!(
            most_likely_route(&t, &policy(0.8), 0, 3, 10),
            Some(vec![0, 1, 3])
        );
        assert_eq!(
            most_likely_route(&t, &policy(0.2), 0, 3, 10),
            Some(vec![0, 2, 3])
        );
        // A tie goes to the lowest state.
        assert_eq!(
            most_likely_route(&t, &policy(0.5), 0, 3, 10),
            Some(vec![0, 1, 3])
        );
        assert_eq!(most_likely_route(&t, &policy(0.5), 3, 3, 0), Some(vec![3]));
    }

    #[test]
    fn stochastic_successors_count() {
        // From 0 one action: 1 with probability 0.3 and 2 with 0.7, then on to 3.
        let t = Transitions::from_fn(4, 1, |s, _, row| match s {
            0 => row.extend([(1, 0.3), (2, 0.7)]),
            _ => row.push((3, 1.0)),
        })
        .unwrap();
        let lp = vec![0.0; 4];
        assert_eq!(most_likely_route(&t, &lp, 0, 3, 5), Some(vec![0, 2, 3]));
    }

    #[test]
    fn an_unreachable_goal_is_none() {
        let t = diamond();
        assert_eq!(most_likely_route(&t, &policy(0.8), 0, 4, 10), None);
        // Too few steps.
        assert_eq!(most_likely_route(&t, &policy(0.8), 0, 3, 1), None);
        // Through an action of probability 0 only.
        let mut lp = policy(1.0);
        lp[1] = f64::NEG_INFINITY;
        lp[2] = f64::NEG_INFINITY;
        lp[3] = f64::NEG_INFINITY;
        assert_eq!(most_likely_route(&t, &lp, 0, 3, 10), None);
        // Input of another shape.
        assert_eq!(most_likely_route(&t, &lp[..4], 0, 3, 10), None);
        assert_eq!(most_likely_route(&t, &policy(0.8), 0, 9, 10), None);
    }

    #[test]
    fn jaccard_by_hand() {
        assert_eq!(route_jaccard(&[0, 1, 3], &[0, 1, 3]), 1.0);
        // {0, 1, 3} and {0, 2, 3}: 2 shared of 4.
        assert_eq!(route_jaccard(&[0, 1, 3], &[0, 2, 3]), 0.5);
        // Sets: repetitions and order do not count.
        assert_eq!(route_jaccard(&[0, 1, 1, 3], &[3, 1, 0]), 1.0);
        assert_eq!(route_jaccard(&[0, 1], &[2, 3, 4]), 0.0);
        assert_eq!(route_jaccard(&[], &[]), 1.0);
        assert!(route_match(&[0, 1, 3], &[0, 1, 3]));
        assert!(!route_match(&[0, 1, 3], &[3, 1, 0]));
    }

    #[test]
    fn a_demonstrated_route_ends_at_its_goal() {
        let steps = [(0, 0), (1, 1)]
            .map(|(state, action)| Step {
                state,
                action,
                goal: Some(3),
            })
            .to_vec();
        let trip = Trajectory { id: 7, steps };
        assert_eq!(demonstrated_route(&trip), Some(vec![0, 1, 3]));
        let free = Trajectory {
            id: 8,
            steps: vec![Step::new(0, 0)],
        };
        assert_eq!(demonstrated_route(&free), None);
    }
}
