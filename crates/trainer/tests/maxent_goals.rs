//! MaxEnt with destinations (issue #34): Ziebart's per-destination model against brute force and
//! finite differences, the goal as a terminal state, routes learned from trips, BGI's refusal,
//! and the unchanged bits of goal-free datasets.

mod common;

use std::borrow::Cow;

use common::{assert_close, finite_differences};
use fairl_mdp::planning_goals::{goal_log_policy, goal_soft_values};
use fairl_mdp::routes::{demonstrated_route, most_likely_route, route_jaccard};
use fairl_mdp::{Dataset, Demonstrations, Features, Mdp, Step, Trajectory, Transitions};
use fairl_trainer::baselines::bgi::TRAINING_TOLERANCE;
use fairl_trainer::baselines::visitation::{forward_backward, SoftBackward, Starts};
use fairl_trainer::baselines::{Baseline, MaxEnt, RewardObjective};
use fairl_trainer::method::Method;
use fairl_trainer::session::Session;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_vec(n: usize, lo: f64, hi: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.random_range(lo..hi)).collect()
}

/// A `side x side` grid road network: actions up, down, left, right, each available where it
/// stays on the grid, deterministic.
fn grid(side: usize) -> Transitions {
    Transitions::from_fn(side * side, 4, |s, a, row| {
        let (x, y) = (s % side, s / side);
        let next = match a {
            0 if y > 0 => Some(s - side),
            1 if y + 1 < side => Some(s + side),
            2 if x > 0 => Some(s - 1),
            3 if x + 1 < side => Some(s + 1),
            _ => None,
        };
        row.extend(next.map(|n| (n as u32, 1.0)));
    })
    .unwrap()
}

/// The action of `t` that leads from `s` to `n` (deterministic transitions).
fn action_to(t: &Transitions, s: u32, n: u32) -> u32 {
    t.actions_of(s as usize)
        .find(|&a| t.successors(s as usize, a).0.contains(&n))
        .unwrap() as u32
}

/// The trip along `route` (origin ..= goal) of a deterministic MDP.
fn trip(t: &Transitions, id: u64, route: &[u32]) -> Trajectory {
    let goal = *route.last().unwrap();
    let steps = route
        .windows(2)
        .map(|w| Step {
            state: w[0],
            action: action_to(t, w[0], w[1]),
            goal: Some(goal),
        })
        .collect();
    Trajectory { id, steps }
}

/// Sampled trips of `steps` steps on a stochastic MDP, each toward the state it ends in (when
/// that state was not visited before).
fn sampled_trips(t: &Transitions, count: usize, steps: usize, seed: u64) -> Vec<Trajectory> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut trips = Vec::new();
    while trips.len() < count {
        let mut s = rng.random_range(0..t.states()) as u32;
        let mut path = Vec::new();
        for _ in 0..steps {
            let actions: Vec<usize> = t.actions_of(s as usize).collect();
            if actions.is_empty() {
                break;
            }
            let a = actions[rng.random_range(0..actions.len())];
            let (next, probs) = t.successors(s as usize, a);
            let mut u = rng.random_range(0.0f32..1.0);
            let mut n = *next.last().unwrap();
            for (&c, &p) in next.iter().zip(probs) {
                if u < p {
                    n = c;
                    break;
                }
                u -= p;
            }
            path.push((s, a as u32));
            s = n;
        }
        if path.len() == steps && path.iter().all(|&(p, _)| p != s) {
            let steps = path
                .into_iter()
                .map(|(state, action)| Step {
                    state,
                    action,
                    goal: Some(s),
                })
                .collect();
            trips.push(Trajectory {
                id: trips.len() as u64,
                steps,
            });
        }
    }
    trips
}

/// A random stochastic MDP: 2 successors per available pair, some pairs unavailable, state 0 a
/// dead end (terminal).
fn stochastic_mdp(states: usize, seed: u64) -> Mdp {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let t = Transitions::from_fn(states, 3, |s, a, row| {
        if s == 0 || (a == 2 && s % 2 == 1) {
            return;
        }
        let picks = rand::seq::index::sample(&mut rng, states, 2);
        let p: f32 = rng.random_range(0.2f32..0.8);
        row.extend(
            picks
                .into_iter()
                .zip([p, 1.0 - p])
                .map(|(n, p)| (n as u32, p)),
        );
    })
    .unwrap();
    let mut mdp = Mdp::new(0.9, t).unwrap();
    mdp.set_terminal(vec![0]).unwrap();
    mdp
}

#[test]
fn the_gradient_matches_finite_differences_with_two_destinations() {
    // (a) a deterministic grid with two destinations, and a stochastic MDP with a dead end.
    let t = grid(4);
    let trips = vec![
        trip(&t, 0, &[0, 1, 2, 3, 7]),
        trip(&t, 1, &[4, 5, 6, 7]),
        trip(&t, 2, &[0, 4, 5, 9, 13]),
        trip(&t, 3, &[15, 14, 13]),
        trip(&t, 4, &[1, 5, 9, 13]),
    ];
    let grid_mdp = Mdp::new(0.9, t).unwrap();
    let stochastic = stochastic_mdp(9, 4);
    let sampled = sampled_trips(&stochastic.transitions, 6, 3, 5);
    for (name, mdp, trips) in [
        ("grid", &grid_mdp, &trips),
        ("stochastic", &stochastic, &sampled),
    ] {
        let mut maxent = MaxEnt::new(Cow::Borrowed(mdp), trips).with_tolerance(1e-13);
        assert!(maxent.goals().len() >= 2, "{name}: {:?}", maxent.goals());
        let reward = random_vec(mdp.states(), -1.0, 1.0, 7);
        let (nll, grad) = maxent.value_and_gradient(&reward).unwrap();
        assert!(nll.is_finite() && nll > 0.0, "{name}: {nll}");
        assert_eq!(nll.to_bits(), maxent.value(&reward).unwrap().to_bits());
        let scale = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        assert!(scale > 1e-3, "{name}: a vanishing gradient tests nothing");
        let fd = finite_differences(&reward, 1e-5, |r| maxent.value(r).unwrap());
        for (s, (g, f)) in grad.iter().zip(&fd).enumerate() {
            assert_close(*g, *f, 1e-7, 1e-5, &format!("{name}: dNLL/dr({s})"));
        }
    }
}

#[test]
fn a_goal_that_is_already_terminal_gives_the_same_objective() {
    // (b) The goal is absorbing exactly as a terminal state is: marking it terminal in the MDP
    // (its actions kept) changes no bit.
    let t = grid(4);
    let trips = vec![trip(&t, 0, &[0, 1, 2, 6]), trip(&t, 1, &[8, 9, 10, 6])];
    let plain = Mdp::new(0.9, t).unwrap();
    let mut terminal = plain.clone();
    terminal.set_terminal(vec![6]).unwrap();
    let reward = random_vec(16, -1.0, 1.0, 3);
    let (a, ga) = MaxEnt::new(Cow::Borrowed(&plain), &trips)
        .value_and_gradient(&reward)
        .unwrap();
    let (b, gb) = MaxEnt::new(Cow::Borrowed(&terminal), &trips)
        .value_and_gradient(&reward)
        .unwrap();
    assert_eq!(a.to_bits(), b.to_bits());
    assert_eq!(ga, gb);
    // A trip whose way runs through another terminal state cannot reach its goal: a clear error.
    let mut blocked = plain.clone();
    blocked.set_terminal(vec![1, 4]).unwrap();
    let err = MaxEnt::new(Cow::Borrowed(&blocked), &trips)
        .value_and_gradient(&reward)
        .unwrap_err()
        .to_string();
    assert!(err.contains("cannot lead to the trip's goal 6"), "{err}");
}

/// Tabular rewards fitted to `trips` by gradient descent on the MaxEnt objective.
fn fit(mdp: &Mdp, trips: &[Trajectory], epochs: usize, rate: f64) -> Vec<f64> {
    let mut maxent = MaxEnt::new(Cow::Borrowed(mdp), trips);
    let mut reward = vec![0.0; mdp.states()];
    let pairs: usize = trips.iter().map(|t| t.steps.len()).sum();
    for _ in 0..epochs {
        let (_, grad) = maxent.value_and_gradient(&reward).unwrap();
        for (r, g) in reward.iter_mut().zip(&grad) {
            // The gradient is per pair: scale it back to per-count steps.
            *r -= rate * pairs as f64 * g;
        }
    }
    reward
}

#[test]
fn training_toward_destinations_recovers_the_demonstrated_routes() {
    // (c) 6 x 6 grid with random road costs; trips follow the cheapest routes toward two
    // destinations. Tabular MaxEnt rewards fitted to them give the same routes back.
    let side = 6;
    let t = grid(side);
    let states = side * side;
    let cost = random_vec(states, 0.2, 2.0, 21);
    let mut cheapest = vec![0.0; states * 4];
    for s in 0..states {
        for a in 0..4 {
            cheapest[s * 4 + a] = match t.successors(s, a).0 {
                [n] => -cost[*n as usize],
                _ => f64::NEG_INFINITY,
            };
        }
    }
    let origins = [0u32, 5, 30, 12, 3, 20, 33, 18];
    let mut trips = Vec::new();
    for goal in [35u32, 2] {
        for &o in origins.iter().filter(|&&o| o != goal) {
            let route = most_likely_route(&t, &cheapest, o, goal, 100).unwrap();
            trips.push(trip(&t, trips.len() as u64, &route));
        }
    }
    let mdp = Mdp::new(0.95, t).unwrap();
    let reward = fit(&mdp, &trips, 200, 0.1);
    let mut matched = 0;
    let mut jaccard = 0.0;
    for tr in &trips {
        let goal = tr.goal().unwrap();
        let values = goal_soft_values(&mdp, &reward, goal, 1e-10, 100_000).unwrap();
        assert!(values.converged);
        let lp = goal_log_policy(&mdp, &reward, &values.values, goal).unwrap();
        let want = demonstrated_route(tr).unwrap();
        let got = most_likely_route(&mdp.transitions, &lp, want[0], goal, 100).unwrap();
        matched += usize::from(got == want);
        jaccard += route_jaccard(&got, &want);
    }
    let n = trips.len();
    assert_eq!(
        matched,
        n,
        "routes matched: {matched} of {n} (mean Jaccard {})",
        jaccard / n as f64
    );
}

/// The grid as a dataset with one-hot features and `trips`.
fn grid_dataset(side: usize, trips: Vec<Trajectory>) -> Dataset {
    let states = side * side;
    let names = (0..states).map(|s| format!("cell{s}")).collect();
    let mut data = vec![0.0f32; states * states];
    for s in 0..states {
        data[s * states + s] = 1.0;
    }
    Dataset {
        mdp: Mdp::new(0.9, grid(side)).unwrap(),
        features: Features::new(names, data).unwrap(),
        demos: Demonstrations::new(trips),
        reward: None,
        objects: None,
    }
}

const MAXENT: &str = "[data.generate]\nenv = \"gridworld\"\ngrid = 4\n\
    [method]\nname = \"maxent\"\n[model]\nkind = \"linear\"\n\
    [irl]\nbackup = \"logsumexp\"\nmotion = \"maxent-reward\"\n\
    [train]\nepochs = 2\n[train.early_stopping]\npatience = 0\n";

const BGI: &str = "[data.generate]\nenv = \"gridworld\"\ngrid = 4\n\
    [method]\nname = \"bgi\"\n[model]\nkind = \"linear\"\n\
    [irl]\nbackup = \"gsoft\"\nk = 5.0\nconfidence = 2.0\n";

fn goal_trips() -> Vec<Trajectory> {
    let t = grid(4);
    let routes: [&[u32]; 6] = [
        &[0, 1, 2, 3, 7],
        &[4, 5, 6, 7],
        &[12, 8, 9, 10, 11, 7],
        &[0, 4, 8, 12, 13],
        &[3, 2, 6, 10, 14, 13],
        &[15, 14, 13],
    ];
    routes
        .iter()
        .enumerate()
        .map(|(i, r)| trip(&t, i as u64, r))
        .collect()
}

#[test]
fn maxent_trains_on_goal_datasets_and_bgi_refuses_them() {
    // (d) and the harness: the session accepts destinations for MaxEnt only.
    let err = match Session::new(&common::config(BGI), grid_dataset(4, goal_trips()), None) {
        Ok(_) => panic!("bgi accepted a goal dataset"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.contains("`goal` column") && err.contains("bgi"),
        "{err}"
    );
    let s = Session::new(&common::config(MAXENT), grid_dataset(4, goal_trips()), None).unwrap();
    let mut baseline = Baseline::new(&s).unwrap();
    let model = s.vr_config.init(&s.device);
    let policy = baseline.goal_log_policy(&model, 7).unwrap();
    assert_eq!(policy.len(), 16 * 4);
    let route = most_likely_route(&s.dataset.mdp.transitions, &policy, 0, 7, 50).unwrap();
    assert_eq!((route[0], *route.last().unwrap()), (0, 7));
    assert!(baseline.goal_log_policy(&model, 99).is_none());
    let nll = baseline.nll(&model, &s.train_pairs);
    assert!(nll.is_finite() && nll > 0.0, "{nll}");
    // Pairs grouped by goal: each group's policy scores its own pairs.
    let mut want = 0.0;
    for goal in [7u32, 13] {
        let lp = baseline.goal_log_policy(&model, goal).unwrap();
        want -= s
            .train_pairs
            .iter()
            .filter(|p| p.goal == Some(goal))
            .map(|p| lp[p.state as usize * 4 + p.action as usize])
            .sum::<f64>();
    }
    assert_close(nll, want / s.train_pairs.len() as f64, 1e-12, 1e-12, "nll");
    assert!(baseline.selection_nll(&model).is_finite() || s.valid_demos.trajectories.is_empty());
    let ad_model = s.vr_config.init(&s.ad);
    let (value, _) = baseline.objective_and_gradients(&ad_model).unwrap();
    assert!(value.is_finite() && value > 0.0);
}

#[test]
fn goal_free_bits_are_unchanged() {
    // (e) The goal-free objective through the grouped code path equals the formulas of the
    // model before destinations, bit for bit, and neither depends on the number of threads.
    let mdp = stochastic_mdp(12, 8);
    let mut trips = sampled_trips(&mdp.transitions, 7, 4, 9);
    trips.extend(sampled_trips(&mdp.transitions, 3, 2, 10));
    for t in &mut trips {
        t.steps.iter_mut().for_each(|s| s.goal = None);
    }
    let reward = random_vec(12, -1.0, 1.0, 2);
    let starts = Starts::from_trajectories(&trips);
    let pass = forward_backward(&mdp.transitions, &reward, &starts);
    let mut empirical = vec![0.0; 12];
    for step in trips.iter().flat_map(|t| &t.steps) {
        empirical[step.state as usize] += 1.0;
    }
    let mut arrivals = empirical.clone();
    for t in &trips {
        arrivals[t.steps[0].state as usize] -= 1.0;
    }
    let pairs = starts.total_states();
    let collected: f64 = arrivals.iter().zip(&reward).map(|(&c, &r)| c * r).sum();
    let want_nll = -(collected - pass.start_value) / pairs;
    let want_grad: Vec<f64> = empirical
        .iter()
        .zip(&pass.counts)
        .map(|(&e, &x)| -(e - x) / pairs)
        .collect();
    let back = SoftBackward::new(&mdp.transitions, &reward, starts.max_steps());
    let mut start_value = 0.0;
    for k in (0..=starts.max_steps()).rev() {
        for &(s, c) in starts.with_steps(k) {
            start_value += c * back.value(k)[s as usize];
        }
    }
    let want_value = -(collected - start_value) / pairs;
    for threads in [1, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (nll, grad, value) = pool.install(|| {
            let mut maxent = MaxEnt::new(Cow::Borrowed(&mdp), &trips);
            let (nll, grad) = maxent.value_and_gradient(&reward).unwrap();
            (nll, grad, maxent.value(&reward).unwrap())
        });
        assert_eq!(nll.to_bits(), want_nll.to_bits(), "{threads} threads");
        assert_eq!(value.to_bits(), want_value.to_bits(), "{threads} threads");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&grad), bits(&want_grad), "{threads} threads");
    }
}

#[test]
fn goal_bits_do_not_depend_on_the_number_of_threads() {
    let t = grid(5);
    let mdp = Mdp::new(0.9, t.clone()).unwrap();
    let trips: Vec<Trajectory> = [
        &[0u32, 1, 2, 7][..],
        &[10, 11, 12, 7],
        &[24, 23, 18, 13, 8],
        &[20, 15, 10, 5, 6, 7, 8],
        &[3, 4, 9, 14],
    ]
    .iter()
    .enumerate()
    .map(|(i, r)| trip(&t, i as u64, r))
    .collect();
    let reward = random_vec(25, -1.0, 1.0, 4);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            MaxEnt::new(Cow::Borrowed(&mdp), &trips)
                .value_and_gradient(&reward)
                .unwrap()
        })
    };
    let (a, ga) = run(1);
    let (b, gb) = run(4);
    assert_eq!(a.to_bits(), b.to_bits());
    assert_eq!(ga, gb);
}

/// The cost of one MaxEnt epoch on a 141 x 141 grid (19,881 states) with 50 destinations of 4
/// trips each, at the training tolerance: `cargo test --release -p fairl-trainer --test
/// maxent_goals -- --ignored --nocapture`.
#[test]
#[ignore]
fn cost_per_epoch_on_a_20k_state_grid() {
    let side = 141;
    let t = grid(side);
    let states = side * side;
    let cost = random_vec(states, 0.2, 2.0, 5);
    let mut cheapest = vec![f64::NEG_INFINITY; states * 4];
    for s in 0..states {
        for a in t.actions_of(s) {
            cheapest[s * 4 + a] = -cost[t.successors(s, a).0[0] as usize];
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut trips = Vec::new();
    for _ in 0..50 {
        let goal = rng.random_range(0..states) as u32;
        for _ in 0..4 {
            let origin = rng.random_range(0..states) as u32;
            if origin != goal {
                let route = most_likely_route(&t, &cheapest, origin, goal, 10_000).unwrap();
                trips.push(trip(&t, trips.len() as u64, &route));
            }
        }
    }
    let pairs: usize = trips.iter().map(|t| t.steps.len()).sum();
    let reward: Vec<f64> = cost.iter().map(|c| -c * 0.5).collect();
    for (gamma, threads) in [(0.9, 1), (0.9, 2), (0.99, 2)] {
        let mdp = Mdp::new(gamma, t.clone()).unwrap();
        {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            // The tolerance of training (Baseline::new).
            let mut maxent =
                MaxEnt::new(Cow::Borrowed(&mdp), &trips).with_tolerance(TRAINING_TOLERANCE);
            let start = std::time::Instant::now();
            let (nll, _) = pool.install(|| maxent.value_and_gradient(&reward).unwrap());
            println!(
                "gamma {gamma}, {threads} threads: {:.2?} per epoch ({} trips, {pairs} pairs, \
                 nll {nll:.4})",
                start.elapsed(),
                trips.len()
            );
        }
    }
}

#[test]
fn maxent_and_deep_maxent_train_a_goal_dataset_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let mut trips = goal_trips();
    // Ten trips, so that early stopping holds some out.
    let more = goal_trips().into_iter().map(|mut t| {
        t.id += 10;
        t
    });
    trips.extend(more);
    grid_dataset(4, trips).write(&data).unwrap();
    for method in [
        "name = \"maxent\"\n[model]\nkind = \"linear\"",
        "name = \"deep-maxent\"\n[model]\nkind = \"mlp\"\nhidden = [8]",
    ] {
        let text = format!(
            "[data]\ndir = \"{}\"\n[method]\n{method}\n\
             [irl]\nbackup = \"logsumexp\"\nmotion = \"maxent-reward\"\n[train]\nepochs = 3\n",
            data.display()
        );
        let dir = tempfile::tempdir().unwrap();
        let config = common::write_config(dir.path(), &text);
        common::train(&config, &dir.path().join("run"), &[]);
        let json = common::read(&dir.path().join("run/summary.json"));
        let summary: serde_json::Value = serde_json::from_str(&json).unwrap();
        for key in ["train_nll", "valid_nll"] {
            let nll = summary[key].as_f64();
            assert!(
                nll.is_some_and(|x| x.is_finite() && x > 0.0),
                "{method}: {key} in {json}"
            );
        }
    }
}
