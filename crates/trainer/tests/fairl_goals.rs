//! FAIRL with destinations (issue #34): trips toward goals on a small road grid train a shared
//! reward head and a value head that reads the goal. Checked here: the training graph's Q toward
//! a goal is the extraction's; the goal is absorbing (Q of the move into it is r(goal)); training
//! learns policies that head for each trip's own destination; the configs that cannot learn
//! from goals are refused with the key to change.

mod common;

use std::collections::BinaryHeap;
use std::path::Path;

use burn::tensor::{Tensor, TensorData};
use fairl_mdp::{Dataset, Demonstrations, Features, Mdp, Step, Trajectory, Transitions};
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::graph;
use fairl_trainer::registry;
use fairl_trainer::session::Session;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use common::{train, write_config};

const N: usize = 6;
/// Right, up, left, down.
const MOVES: [(i64, i64); 4] = [(1, 0), (0, 1), (-1, 0), (0, -1)];

fn step(s: usize, a: usize) -> Option<usize> {
    let (x, y) = ((s % N) as i64 + MOVES[a].0, (s / N) as i64 + MOVES[a].1);
    ((0..N as i64).contains(&x) && (0..N as i64).contains(&y)).then(|| x as usize + y as usize * N)
}

/// The true reward: -1 per cell, -3 on a band of "slow road" cells (column 2, rows 1 to 4).
fn reward(s: usize) -> f64 {
    let (x, y) = (s % N, s / N);
    if x == 2 && (1..5).contains(&y) {
        -3.0
    } else {
        -1.0
    }
}

/// V*(s | g): the best total reward from s to entering g (exact, by Dijkstra on costs -r).
fn best_values(goal: usize) -> Vec<f64> {
    let mut v = vec![f64::NEG_INFINITY; N * N];
    v[goal] = 0.0;
    let mut heap = BinaryHeap::new();
    heap.push((std::cmp::Reverse(0u64), goal));
    while let Some((std::cmp::Reverse(_), s)) = heap.pop() {
        for p in 0..N * N {
            for a in 0..4 {
                if step(p, a) == Some(s) && p != goal {
                    let cand = v[s] + reward(s);
                    if cand > v[p] + 1e-12 {
                        v[p] = cand;
                        heap.push((std::cmp::Reverse((-cand * 1e6) as u64), p));
                    }
                }
            }
        }
    }
    v
}

/// Trips toward three destinations, Boltzmann-noisy (temperature 0.3) around the best route,
/// with features: the slow-road indicator, then x and y in [0, 1].
fn road_grid(trips: usize, seed: u64) -> Dataset {
    let t = Transitions::from_fn(N * N, 4, |s, a, out| {
        if let Some(n) = step(s, a) {
            out.push((n as u32, 1.0));
        }
    })
    .unwrap();
    let mdp = Mdp::new(0.95, t).unwrap();
    let scale = (N - 1) as f32;
    let data = (0..N * N)
        .flat_map(|s| {
            let slow = (reward(s) < -2.0) as u8 as f32;
            [slow, (s % N) as f32 / scale, (s / N) as f32 / scale]
        })
        .collect();
    let names = ["slow", "x", "y"].map(String::from).to_vec();
    let features = Features::new(names, data).unwrap();
    let goals = [N - 1, N * N - 1, N * (N - 1)];
    let values: Vec<Vec<f64>> = goals.iter().map(|&g| best_values(g)).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut trajectories = Vec::new();
    while trajectories.len() < trips {
        let gi = rng.random_range(0..goals.len());
        let (goal, v) = (goals[gi], &values[gi]);
        let mut s = rng.random_range(0..N * N);
        let mut steps = Vec::new();
        while s != goal && steps.len() < 4 * N {
            let q: Vec<(usize, f64)> = (0..4)
                .filter_map(|a| step(s, a).map(|n| (a, reward(n) + v[n])))
                .collect();
            let w: Vec<f64> = q.iter().map(|&(_, q)| (q / 0.3).exp()).collect();
            let mut u = rng.random::<f64>() * w.iter().sum::<f64>();
            let mut chosen = q[0].0;
            for (&(a, _), &w) in q.iter().zip(&w) {
                chosen = a;
                if u < w {
                    break;
                }
                u -= w;
            }
            steps.push(Step {
                state: s as u32,
                action: chosen as u32,
                goal: Some(goal as u32),
            });
            s = step(s, chosen).unwrap();
        }
        if s == goal && !steps.is_empty() {
            let id = trajectories.len() as u64;
            trajectories.push(Trajectory { id, steps });
        }
    }
    let truth = (0..N * N).map(reward).collect();
    Dataset::new(
        mdp,
        features,
        Demonstrations::new(trajectories),
        Some(truth),
        None,
    )
    .unwrap()
}

const CONFIG: &str = r#"
[data]
dir = "data"

[model]
kind = "mlp"
heads = "split"
hidden = [32, 32]
reward_hidden = [16]

[irl]
consistency = 1.0
consistency_states = 256

[train]
epochs = 150
learning_rate = 0.01
validation_fraction = 0.2
seed = 3

[train.early_stopping]
patience = 0
"#;

fn written(dir: &Path, data: &Dataset) -> std::path::PathBuf {
    data.write(&dir.join("data")).unwrap();
    write_config(dir, CONFIG)
}

fn session_of(dir: &Path, text: &str) -> Result<Session, String> {
    let config = fairl_trainer::ExperimentConfig::parse(text, &dir.join("exp.toml"), &[])
        .map_err(|e| e.to_string())?;
    let data = fairl_trainer::data::load(&config.data, dir, None).map_err(|e| e.to_string())?;
    Session::new(&config, data, None).map_err(|e| e.to_string())
}

/// CONFIG whose value head also reads the goal differences of x and y.
fn with_goal_differences() -> String {
    CONFIG.replace(
        "reward_hidden = [16]\n",
        "reward_hidden = [16]\nvalue_features = [\"x\", \"y\"]\ngoal_differences = true\n",
    )
}

#[test]
fn the_training_graph_and_the_extraction_agree_toward_a_goal() {
    graph_and_extraction_agree(CONFIG);
    // With model.goal_differences: the value head's first layer reads 3 + 3 + 2 + 2 columns.
    let session = graph_and_extraction_agree(&with_goal_differences());
    match &session.vr_config {
        fairl_model::VrFunctionConfig::Split(split) => {
            assert_eq!((split.d_input, split.goal_differences), (6, Some(2)));
        }
        other => panic!("{other:?}"),
    }
}

fn graph_and_extraction_agree(config: &str) -> Session {
    let tmp = tempfile::tempdir().unwrap();
    written(tmp.path(), &road_grid(30, 1));
    let session = session_of(tmp.path(), config).unwrap();
    let model = session.vr_config.init(&session.device);
    let goal = (N - 1) as u32;
    let pairs: Vec<Step> = (0..(N * N) as u32)
        .filter(|&s| s != goal)
        .map(|s| Step {
            state: s,
            action: 0,
            goal: Some(goal),
        })
        .collect();
    let t = &session.dataset.mdp.transitions;
    let data = BatchBuilder::new(N * N).build(t, &pairs);
    let batch = PairBatch::new(&data, &session.device);
    let table = session.table(&session.device);
    let q_batch: Vec<f32> = graph::q_values(&model, &table, &batch)
        .into_data()
        .try_into_vec_as::<f32>()
        .unwrap();
    let goal_table = fairl_trainer::goals::goal_table(&session.dataset.features, goal);
    let ex = fairl_model::extract::extract_toward(
        &model,
        &goal_table,
        t,
        goal,
        None,
        session.gamma,
        session.backup,
        &session.device,
        4096,
    )
    .unwrap();
    for (row, p) in pairs.iter().enumerate() {
        for a in 0..4 {
            let s = p.state as usize;
            let (qb, qe) = (q_batch[row * 4 + a], ex.q[s * 4 + a]);
            match step(s, a) {
                None => assert_eq!(qe, f32::NEG_INFINITY),
                Some(n) if n == goal as usize => {
                    // Absorbing: the move into the goal is worth its reward alone.
                    assert!((qe - ex.r[n]).abs() < 1e-6, "{qe} vs r(goal) {}", ex.r[n]);
                    assert!((qb - qe).abs() < 1e-5, "state {s} action {a}: {qb} vs {qe}");
                }
                Some(_) => assert!((qb - qe).abs() < 1e-5, "state {s} action {a}: {qb} vs {qe}"),
            }
        }
    }
    // The reward head does not read the goal: the same reward toward every destination.
    let other = fairl_trainer::goals::goal_table(&session.dataset.features, 35);
    let ex2 = fairl_model::extract::extract_toward(
        &model,
        &other,
        t,
        35,
        None,
        session.gamma,
        session.backup,
        &session.device,
        4096,
    )
    .unwrap();
    assert_eq!(ex.r, ex2.r);
    let table_ad = Tensor::<2>::from_data(
        TensorData::new(
            session.dataset.features.data().to_vec(),
            [N * N, session.dataset.features.dim()],
        ),
        &session.ad,
    );
    // And the loss is differentiable through both heads.
    let model_ad = session.vr_config.init(&session.ad);
    let batch_ad = PairBatch::new(&data, &session.ad);
    let loss = graph::loss(&model_ad, &table_ad, &batch_ad, session.motion, 0.0);
    assert!(loss.into_scalar::<f64>().is_finite());
    session
}

#[test]
fn trained_policies_head_for_each_trips_own_destination() {
    let tmp = tempfile::tempdir().unwrap();
    let config = written(tmp.path(), &road_grid(120, 2));
    let heldout = road_grid(20, 9).demos;
    Dataset::write_heldout(&tmp.path().join("data"), &heldout).unwrap();
    let summary = train(&config, &tmp.path().join("run"), &[]);
    eprintln!("pearson {:?}, routes {:?}", summary.pearson, summary.routes);
    assert!(summary.pearson.unwrap() > 0.5, "{:?}", summary.pearson);
    // The trips' own EVD, toward each destination: finite, and not below 0 past the tolerance.
    let evd = summary.evd.expect("train.evd is on by default");
    assert!(evd.is_finite() && evd > -1e-6, "{evd}");
    // The held-out trips' routes: the noisy demonstrator strays from the best route now and
    // then, so overlap, not identity, is what a good policy shows.
    let routes = summary
        .routes
        .clone()
        .expect("heldout.csv gives route metrics");
    assert_eq!((routes.trips, routes.unreached), (20, 0));
    assert!(routes.route_jaccard > 0.7, "{routes:?}");
    assert!(routes.heldout_nll.is_finite());
    let json = common::read(&tmp.path().join("run/summary.json"));
    for key in ["\"route_jaccard\"", "\"route_match\"", "\"heldout_nll\""] {
        assert!(json.contains(key), "summary.json lacks {key}");
    }
    let evaluation = fairl_trainer::evaluate::evaluate(&tmp.path().join("run"), None).unwrap();
    assert_eq!(evaluation.routes, Some(routes));
    // Toward each destination, the most likely action from every state is a move on a best
    // route (the true V* toward that goal rises along it) in at least 90% of the states.
    let session = session_of(tmp.path(), CONFIG).unwrap();
    let opened = fairl_trainer::evaluate::open_finished(&tmp.path().join("run"), None).unwrap();
    let mut method = registry::build(&opened.session).unwrap();
    drop(session);
    for goal in [N - 1, N * N - 1, N * (N - 1)] {
        let log_pi = method.goal_log_policy(&opened.model, goal as u32).unwrap();
        let v = best_values(goal);
        let mut good = 0;
        for s in (0..N * N).filter(|&s| s != goal) {
            let row = &log_pi[s * 4..s * 4 + 4];
            let best = (0..4).max_by(|&a, &b| row[a].total_cmp(&row[b])).unwrap();
            let q = |a: usize| step(s, a).map_or(f64::NEG_INFINITY, |n| reward(n) + v[n]);
            let top = (0..4).map(q).fold(f64::NEG_INFINITY, f64::max);
            good += (q(best) >= top - 1e-9) as usize;
            for (a, &logp) in row.iter().enumerate() {
                if step(s, a).is_none() {
                    assert_eq!(
                        logp,
                        f64::NEG_INFINITY,
                        "an unavailable move has probability"
                    );
                }
            }
        }
        eprintln!("toward {goal}: {good} of {} states", N * N - 1);
        assert!(
            good * 10 >= 9 * (N * N - 1),
            "toward {goal}: {good} of {}",
            N * N - 1
        );
    }
}

#[test]
fn configs_that_cannot_learn_from_goals_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    written(tmp.path(), &road_grid(10, 3));
    let joint = CONFIG
        .replace("heads = \"split\"", "heads = \"joint\"")
        .replace("reward_hidden = [16]\n", "")
        .replace("consistency = 1.0\n", "consistency = 0.0\n");
    let e = session_of(tmp.path(), &joint).err().unwrap();
    assert!(e.contains("model.heads = \"split\""), "{e}");
    let planned = format!("{CONFIG}objective = \"planned-likelihood\"\n");
    let e = session_of(tmp.path(), &planned).err().unwrap();
    assert!(e.contains("planned-likelihood"), "{e}");
    let bgi = format!(
        "[method]\nname = \"bgi\"\n{}",
        CONFIG
            .replace(
                "kind = \"mlp\"\nheads = \"split\"\nhidden = [32, 32]\nreward_hidden = [16]",
                "kind = \"linear\""
            )
            .replace(
                "consistency = 1.0\nconsistency_states = 256\n",
                "backup = \"gsoft\"\n"
            )
    );
    let e = session_of(tmp.path(), &bgi).err().unwrap();
    assert!(e.contains("goal"), "{e}");
}

#[test]
fn value_features_are_read_by_the_value_head_alone() {
    // model.value_features = ["x", "y"]: the reward head reads `slow` alone, so the reward is
    // one value per slow / not slow, whatever the cell; the value head reads all three.
    let tmp = tempfile::tempdir().unwrap();
    written(tmp.path(), &road_grid(30, 4));
    let text = CONFIG.replace(
        "reward_hidden = [16]\n",
        "reward_hidden = [16]\nvalue_features = [\"x\", \"y\"]\n",
    );
    let config = write_config(tmp.path(), &text.replace("epochs = 150", "epochs = 5"));
    train(&config, &tmp.path().join("run"), &[]);
    let learned = common::read(&tmp.path().join("run/reward.csv"));
    let values: Vec<f64> = learned
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    let slow = |s: usize| reward(s) < -2.0;
    for s in 0..N * N {
        let twin = if slow(s) { 8 } else { 0 };
        assert_eq!(
            values[s], values[twin],
            "state {s}: the reward read a value-only column"
        );
    }
    assert_ne!(values[0], values[8]);
    let bad = CONFIG.replace(
        "reward_hidden = [16]\n",
        "reward_hidden = [16]\nvalue_features = [\"z\"]\n",
    );
    let e = session_of(tmp.path(), &bad).err().unwrap();
    assert!(e.contains("`z`") && e.contains("slow, x, y"), "{e}");
    // model.goal_differences needs value-only columns, and destinations.
    let alone = CONFIG.replace(
        "reward_hidden = [16]\n",
        "reward_hidden = [16]\ngoal_differences = true\n",
    );
    let e = session_of(tmp.path(), &alone).err().unwrap();
    assert!(e.contains("model.value_features"), "{e}");
    let mut no_goals = road_grid(30, 4);
    for t in &mut no_goals.demos.trajectories {
        for step in &mut t.steps {
            step.goal = None;
        }
    }
    let other = tempfile::tempdir().unwrap();
    written(other.path(), &no_goals);
    let e = session_of(other.path(), &with_goal_differences())
        .err()
        .unwrap();
    assert!(e.contains("destinations"), "{e}");
}

#[test]
fn trips_with_destinations_keep_irl_consistency_when_choices_are_given() {
    let tmp = tempfile::tempdir().unwrap();
    written(tmp.path(), &road_grid(10, 2));
    let text = CONFIG.replace(
        "consistency = 1.0\n",
        "consistency = 1.0\nconsistency_choices = [0.3, 3.0]\n",
    );
    let session = session_of(tmp.path(), &text).unwrap();
    let fallback = session
        .fallbacks
        .iter()
        .find(|f| f.key == "irl.consistency_choices")
        .expect("the choice's fallback is named");
    assert!(fallback.because.contains("destinations"), "{fallback:?}");
    assert!(
        fallback.instead.contains("irl.consistency = 1"),
        "{fallback:?}"
    );
}
