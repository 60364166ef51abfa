//! Variable action sets (issue #34) in training: a walled gridworld, whose border cells lack the
//! moves that would leave the grid and whose goal is a dead end (a terminal state without
//! actions), trains with FAIRL and every baseline; the baselines' gradients match finite
//! differences on it; no learned policy gives an unavailable action probability; and an action
//! index available nowhere trains to the same bits as the dataset without it.

mod common;

use std::borrow::Cow;
use std::fs;
use std::path::Path;

use fairl_mdp::demos::{Demonstrations, Trajectory};
use fairl_mdp::env::{grid_transitions, MOVES};
use fairl_mdp::planning::{greedy_policy_from_values, value_iteration};
use fairl_mdp::sampling::{sample_trajectories, SamplerConfig};
use fairl_mdp::{Backup, Dataset, Features, Mdp, Step, Transitions};
use fairl_trainer::baselines::{MaxEnt, RewardObjective};
use fairl_trainer::registry;
use fairl_trainer::session::Session;

use common::{assert_close, check_bgi_gradients, finite_differences, read, train, write_config};

const N: usize = 5;

/// `t` with the action rows where `keep(s, a)` is false left out (unavailable), and, with
/// `pad_at`, one more action index there that no state has.
fn reshaped(
    t: &Transitions,
    keep: impl Fn(usize, usize) -> bool,
    pad_at: Option<usize>,
) -> Transitions {
    let actions = t.actions() + pad_at.is_some() as usize;
    Transitions::from_fn(t.states(), actions, |s, a, row| {
        let a = match pad_at {
            Some(at) if a == at => return,
            Some(at) if a > at => a - 1,
            _ => a,
        };
        if keep(s, a) {
            let (next, p) = t.successors(s, a);
            row.extend(next.iter().copied().zip(p.iter().copied()));
        }
    })
    .unwrap()
}

/// An N x N windy grid with the reward (x + y) / (2 (N - 1)), features (x, y) / (N - 1) and a
/// goal indicator, and 40 demonstrations of its optimal policy with 10% random actions. With
/// `walls`, a move off the grid is unavailable and the goal (the far corner) is a dead end.
fn grid_dataset(walls: bool) -> Dataset {
    let goal = N * N - 1;
    let full = grid_transitions(N, 0.2);
    let t = if walls {
        reshaped(
            &full,
            |s, a| {
                let (x, y) = ((s % N) as i64 + MOVES[a].0, (s / N) as i64 + MOVES[a].1);
                s != goal && (0..N as i64).contains(&x) && (0..N as i64).contains(&y)
            },
            None,
        )
    } else {
        full
    };
    let mut mdp = Mdp::new(0.9, t).unwrap();
    mdp.grid = Some([N, N]);
    if walls {
        mdp.set_terminal(vec![goal as u32]).unwrap();
    }
    let scale = (N - 1) as f64;
    let reward: Vec<f64> = (0..N * N)
        .map(|s| ((s % N) + (s / N)) as f64 / (2.0 * scale))
        .collect();
    let data: Vec<f32> = (0..N * N)
        .flat_map(|s| {
            let goal = (s == goal) as u8 as f32;
            [
                (s % N) as f32 / scale as f32,
                (s / N) as f32 / scale as f32,
                goal,
            ]
        })
        .collect();
    let features = Features::new(vec!["x".into(), "y".into(), "goal".into()], data).unwrap();
    let vi = value_iteration(&mdp, &reward, Backup::Max, 1e-10, 10_000);
    let policy = greedy_policy_from_values(&mdp, &reward, &vi.values);
    let cfg = SamplerConfig {
        trajectories: 40,
        length: 8,
        random_action_prob: 0.1,
        start_states: Some((0..goal as u32).collect()),
        seed: 3,
    };
    let demos = sample_trajectories(&mdp, &policy, &cfg);
    Dataset::new(mdp, features, demos, Some(reward), None).unwrap()
}

/// `data` with one more action index, `at`, available nowhere (the demonstrations' actions
/// renumbered around it).
fn padded(data: &Dataset, at: usize) -> Dataset {
    let mut mdp = data.mdp.clone();
    mdp.transitions = reshaped(&data.mdp.transitions, |_, _| true, Some(at));
    let shift = |a: u32| a + (a as usize >= at) as u32;
    let trajectories = data
        .demos
        .trajectories
        .iter()
        .map(|t| Trajectory {
            id: t.id,
            steps: t
                .steps
                .iter()
                .map(|s| Step {
                    action: shift(s.action),
                    ..*s
                })
                .collect(),
        })
        .collect();
    let (features, reward) = (data.features.clone(), data.reward.clone());
    Dataset::new(
        mdp,
        features,
        Demonstrations::new(trajectories),
        reward,
        None,
    )
    .unwrap()
}

/// `[method]`, `[model]`, `[irl]` and `[train]` overrides of every method trained here.
const METHODS: [(&str, &str); 7] = [
    ("fairl (the defaults: split heads, cross-validated)", ""),
    (
        "fairl joint, max, noisy, planned",
        "[model]\nheads = \"joint\"\nhidden = [8]\n[irl]\nbackup = \"max\"\n\
         motion = \"noisy-boltzmann-q\"\nnoise = 0.2\n\
         [train.early_stopping]\nobjective = \"planned-likelihood\"\n",
    ),
    (
        "fairl joint, pnorm, lmdp",
        "[model]\nheads = \"joint\"\nhidden = [8]\n[irl]\nbackup = \"pnorm\"\nk = 40.0\n\
         motion = \"lmdp-value\"\n",
    ),
    (
        "maxent",
        "[method]\nname = \"maxent\"\n[model]\nkind = \"linear\"\n\
         [irl]\nbackup = \"logsumexp\"\nmotion = \"maxent-reward\"\n",
    ),
    (
        "deep-maxent",
        "[method]\nname = \"deep-maxent\"\n[model]\nkind = \"mlp\"\nhidden = [8, 8]\n\
         [irl]\nbackup = \"logsumexp\"\nmotion = \"maxent-reward\"\n",
    ),
    (
        "bgi gsoft",
        "[method]\nname = \"bgi\"\n[model]\nkind = \"linear\"\n\
         [irl]\nbackup = \"gsoft\"\nk = 5.0\nconfidence = 2.0\n",
    ),
    (
        "bgi pnorm",
        "[method]\nname = \"bgi\"\n[model]\nkind = \"mlp\"\nhidden = [8]\n\
         [irl]\nbackup = \"pnorm\"\nk = 40.0\n",
    ),
];

/// Writes `data` to `dir/data` and a config of `method` over it with `epochs` (20 by default).
fn setup(dir: &Path, data: &Dataset, method: &str) -> std::path::PathBuf {
    data.write(&dir.join("data")).unwrap();
    let text =
        format!("[data]\ndir = \"data\"\n{method}\n[train]\nepochs = 20\nlearning_rate = 0.02\n");
    write_config(dir, &text)
}

/// The values of column `column` of a csv file with a header.
fn column(path: &Path, column: usize) -> Vec<f64> {
    read(path)
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(column).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn every_method_trains_on_a_walled_grid_with_a_dead_end() {
    let data = grid_dataset(true);
    let t = &data.mdp.transitions;
    assert!(t.unavailable_pairs() > 4 * N && t.action_count(N * N - 1) == 0);
    for (name, method) in METHODS {
        let tmp = tempfile::tempdir().unwrap();
        let config = setup(tmp.path(), &data, method);
        let out = tmp.path().join("run");
        let summary = train(&config, &out, &[]);
        let pearson = summary.pearson.unwrap();
        assert!(pearson.is_finite(), "{name}: pearson {pearson}");
        for file in ["reward.csv", "value.csv"] {
            let values = column(&out.join(file), 1);
            assert_eq!(values.len(), N * N);
            assert!(values.iter().all(|v| v.is_finite()), "{name}: {file}");
        }
        // Q is -inf exactly where the action is unavailable: no policy of it gives that action
        // probability, and every other entry is finite.
        let q = column(&out.join("q.csv"), 2);
        assert_eq!(q.len(), N * N * t.actions());
        for (i, &q) in q.iter().enumerate() {
            let available = t.available(i / t.actions(), i % t.actions());
            assert_eq!(q.is_finite(), available, "{name}: Q entry {i} = {q}");
            assert!(
                available || q == f64::NEG_INFINITY,
                "{name}: Q entry {i} = {q}"
            );
        }
    }
}

#[test]
fn fairl_gives_an_unavailable_action_no_probability() {
    let data = grid_dataset(true);
    let tmp = tempfile::tempdir().unwrap();
    let config = setup(tmp.path(), &data, METHODS[1].1);
    let prepared = fairl_trainer::run::prepare(&config, &[], None).unwrap();
    let s = Session::new(&prepared.config, prepared.dataset, None).unwrap();
    let mut method = registry::build(&s).unwrap();
    let model = s.vr_config.init(&s.device);
    // Cell 0 (x = 0, y = 0) cannot move left (action 2) or up (action 3).
    let pair = |action: u32| Step {
        state: 0,
        action,
        goal: None,
    };
    for a in [0, 1, 4] {
        let nll = method.nll(&model, &[pair(a)]);
        assert!(nll.is_finite() && nll > 0.0, "action {a}: {nll}");
    }
    for a in [2, 3] {
        // log p is MASKED = -1e30: p = exp(log p) is exactly 0.
        let nll = method.nll(&model, &[pair(a)]);
        assert!(
            nll >= 1e29 && (-nll as f32).exp() == 0.0,
            "action {a}: {nll}"
        );
    }
}

fn random_reward(seed: u64) -> Vec<f64> {
    (0..N * N)
        .map(|s| ((s as f64 + 0.5) * (seed as f64 + 1.7)).sin())
        .collect()
}

#[test]
fn baseline_gradients_match_finite_differences_with_variable_action_sets() {
    let data = grid_dataset(true);
    let reward = random_reward(1);
    let mut maxent = MaxEnt::new(Cow::Borrowed(&data.mdp), &data.demos.trajectories);
    let (nll, grad) = maxent.value_and_gradient(&reward).unwrap();
    assert!(nll.is_finite() && grad.iter().all(|g| g.is_finite()));
    let fd = finite_differences(&reward, 1e-5, |r| maxent.value_and_gradient(r).unwrap().0);
    for (s, (g, f)) in grad.iter().zip(&fd).enumerate() {
        assert_close(*g, *f, 1e-8, 1e-6, &format!("maxent dNLL/dr({s})"));
    }
    assert_eq!(maxent.value(&reward).unwrap(), nll);
    let pairs: Vec<Step> = data.demos.pairs().collect();
    check_bgi_gradients(&data.mdp, &pairs, &reward, &random_reward(7));
}

/// The masked path of every method computes what the unmasked one does: a dataset and its copy
/// with an action index available nowhere train to the same bits.
#[test]
fn an_action_index_available_nowhere_trains_to_the_same_bits() {
    let data = grid_dataset(false);
    assert!(data.mdp.transitions.all_available());
    for (i, (name, method)) in METHODS.iter().enumerate() {
        let at = i % (data.mdp.actions() + 1);
        let tmp = tempfile::tempdir().unwrap();
        let (plain, wide) = (tmp.path().join("plain"), tmp.path().join("wide"));
        for (dir, data) in [(&plain, data.clone()), (&wide, padded(&data, at))] {
            fs::create_dir_all(dir).unwrap();
            let config = setup(dir, &data, method);
            train(&config, &dir.join("run"), &["train.epochs=6"]);
        }
        for file in ["reward.csv", "value.csv"] {
            assert_eq!(
                read(&plain.join("run").join(file)),
                read(&wide.join("run").join(file)),
                "{name}, padded at {at}: {file}"
            );
        }
    }
}
