//! The trip EVD (issue #34): 0 when the learned reward is the true one (or any positive multiple
//! of it), positive when it sends trips the wrong way, and weighted by each destination's trips.

use fairl_mdp::trip_metrics::trip_value_difference;
use fairl_mdp::{Mdp, Transitions};

/// A corridor of 6 cells, action 0 right and 1 left (none past the ends); cells 2 and 3 cost 5,
/// the others 1.
fn corridor() -> (Mdp, Vec<f64>) {
    let t = Transitions::from_fn(6, 2, |s, a, out| match a {
        0 if s < 5 => out.push((s as u32 + 1, 1.0)),
        1 if s > 0 => out.push((s as u32 - 1, 1.0)),
        _ => {}
    })
    .unwrap();
    let truth = vec![-1.0, -1.0, -5.0, -5.0, -1.0, -1.0];
    (Mdp::new(0.9, t).unwrap(), truth)
}

#[test]
fn the_true_reward_and_its_multiples_lose_nothing() {
    let (mdp, truth) = corridor();
    let goals = [(0, 3), (5, 1)];
    assert_eq!(
        trip_value_difference(&mdp, &truth, &truth, &goals).unwrap(),
        0.0
    );
    let scaled: Vec<f64> = truth.iter().map(|r| 2.5 * r).collect();
    assert!(
        trip_value_difference(&mdp, &truth, &scaled, &goals)
            .unwrap()
            .abs()
            < 1e-6
    );
}

#[test]
fn a_reward_that_points_away_from_the_goal_loses() {
    let (mdp, truth) = corridor();
    // Rewarding the expensive cells makes the learned policy stay there instead of heading for
    // the goal at cell 0: the trips pay the true cost far longer.
    let wrong = vec![-1.0, -1.0, 5.0, 5.0, -1.0, -1.0];
    let toward_0 = trip_value_difference(&mdp, &truth, &wrong, &[(0, 1)]).unwrap();
    assert!(toward_0 > 1.0, "{toward_0}");
    let toward_5 = trip_value_difference(&mdp, &truth, &wrong, &[(5, 1)]).unwrap();
    // Weighted by trips: three toward 0 and one toward 5.
    let both = trip_value_difference(&mdp, &truth, &wrong, &[(0, 3), (5, 1)]).unwrap();
    assert!((both - (3.0 * toward_0 + toward_5) / 4.0).abs() < 1e-9);
    assert!(trip_value_difference(&mdp, &truth, &wrong, &[(9, 1)]).is_err());
}
