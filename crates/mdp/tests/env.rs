//! Gridworld, objectworld and terrain: transitions, reward, features, configs and determinism.

use fairl_mdp::env::gridworld::{gridworld_features, GridFeatures, GridworldConfig};
use fairl_mdp::env::objectworld::{
    objectworld_features, objectworld_reward, FeatureKind, Object, ObjectworldConfig,
};
use fairl_mdp::env::terrain::{terrain_features, terrain_reward, TerrainConfig};
use fairl_mdp::env::{grid_transitions, ACTIONS};
use fairl_mdp::planning::{greedy_policy_from_values, value_iteration};
use fairl_mdp::Backup;

fn prob(t: &fairl_mdp::Transitions, s: usize, a: usize, to: usize) -> f64 {
    let (next, p) = t.successors(s, a);
    next.iter()
        .zip(p)
        .filter(|(&n, _)| n as usize == to)
        .map(|(_, &p)| p as f64)
        .sum()
}

#[test]
fn rows_sum_to_one_everywhere_for_several_winds() {
    for &wind in &[0.0, 0.1, 0.3, 0.5, 0.77, 1.0] {
        for n in [1, 2, 3, 7] {
            let t = grid_transitions(n, wind);
            assert_eq!((t.states(), t.actions()), (n * n, ACTIONS));
            for s in 0..n * n {
                for a in 0..ACTIONS {
                    let (next, p) = t.successors(s, a);
                    let sum: f64 = p.iter().map(|&p| p as f64).sum();
                    assert!(
                        (sum - 1.0).abs() < 1e-7,
                        "n={n} wind={wind} s={s} a={a}: {sum}"
                    );
                    assert!(
                        next.windows(2).all(|w| w[0] < w[1]),
                        "successors sorted, merged"
                    );
                    assert!(p.iter().all(|&p| p > 0.0), "no zero entries");
                }
            }
        }
    }
}

#[test]
fn interior_border_and_corner_probabilities() {
    let (n, w) = (4, 0.3);
    let t = grid_transitions(n, w);
    let idx = |x: usize, y: usize| x + y * n;
    let (main, side) = (1.0 - w + w / 5.0, w / 5.0);
    // Interior (1, 1), action right: the intended cell gets 1 - w + w/5, the four others w/5.
    let s = idx(1, 1);
    assert!((prob(&t, s, 0, idx(2, 1)) - main).abs() < 1e-7);
    for to in [idx(1, 2), idx(0, 1), idx(1, 0), s] {
        assert!((prob(&t, s, 0, to) - side).abs() < 1e-7);
    }
    assert_eq!(t.successors(s, 0).0.len(), 5);
    // Corner (0, 0), action left: left and down fall off the grid and stay, as does stay.
    let s = idx(0, 0);
    assert!((prob(&t, s, 2, s) - (main + 2.0 * side)).abs() < 1e-7);
    assert!((prob(&t, s, 2, idx(1, 0)) - side).abs() < 1e-7);
    assert!((prob(&t, s, 2, idx(0, 1)) - side).abs() < 1e-7);
    assert_eq!(t.successors(s, 2).0.len(), 3);
    // Top border (2, 3), action up: off the grid, so s keeps the intended mass and stay's w/5.
    let s = idx(2, 3);
    assert!((prob(&t, s, 1, s) - (main + side)).abs() < 1e-7);
    // Far corner (3, 3), action down: intended move happens.
    let s = idx(3, 3);
    assert!((prob(&t, s, 3, idx(3, 2)) - main).abs() < 1e-7);
    assert!((prob(&t, s, 3, s) - 3.0 * side).abs() < 1e-7);
}

#[test]
fn no_wind_is_deterministic() {
    let t = grid_transitions(3, 0.0);
    assert_eq!(t.nnz(), 9 * 5);
    assert_eq!(t.successors(4, 0), (&[5u32][..], &[1.0f32][..]));
    assert_eq!(t.successors(2, 0), (&[2u32][..], &[1.0f32][..]));
}

/// A 5 x 5 map worked by hand: objects at (0,0) outer 0, (4,4) outer 1, (1,0) outer 1 / inner 0.
fn small_map() -> Vec<Object> {
    vec![
        Object {
            x: 0,
            y: 0,
            inner: 1,
            outer: 0,
        },
        Object {
            x: 4,
            y: 4,
            inner: 1,
            outer: 1,
        },
        Object {
            x: 1,
            y: 0,
            inner: 0,
            outer: 1,
        },
    ]
}

#[test]
fn objectworld_reward_by_hand() {
    let n = 5;
    let r = objectworld_reward(n, &small_map());
    let at = |x: usize, y: usize| r[x + y * n];
    // (0,0): outer0 at distance 0, outer1 (1,0) at 1 -> +1.
    assert_eq!(at(0, 0), 1.0);
    // (3,0): outer0 at 3 (inclusive), outer1 (1,0) at 2 (inclusive) -> +1.
    assert_eq!(at(3, 0), 1.0);
    // (0,3): outer0 at 3, nearest outer1 (1,0) at 4, (4,4) at 5 -> -1.
    assert_eq!(at(0, 3), -1.0);
    // (2,2): outer0 at 4 -> 0 although outer1 (4,4) is at 4 and (1,0) at 3.
    assert_eq!(at(2, 2), 0.0);
    // (4,4): outer1 at 0 but no outer0 within 3 -> 0.
    assert_eq!(at(4, 4), 0.0);
    // (1,2): outer0 at 3, outer1 (1,0) at 2 -> +1.
    assert_eq!(at(1, 2), 1.0);
    // (2,2) neighbourhood counts: exactly the cells with outer0 within 3.
    let plus = r.iter().filter(|&&v| v == 1.0).count();
    let minus = r.iter().filter(|&&v| v == -1.0).count();
    let within3 = (0..n * n).filter(|s| s % n + s / n <= 3).count();
    assert_eq!(plus + minus, within3);
}

#[test]
fn continuous_features_by_hand_with_missing_colour() {
    let n = 5;
    // Three colours: colour 2 has no object, so its distances are sqrt(2) * 5.
    let f = objectworld_features(n, 3, &small_map(), FeatureKind::Continuous);
    let names: Vec<&str> = f.names().iter().map(String::as_str).collect();
    assert_eq!(
        names,
        [
            "inner0_dist",
            "outer0_dist",
            "inner1_dist",
            "outer1_dist",
            "inner2_dist",
            "outer2_dist"
        ]
    );
    let missing = (2f64.sqrt() * 5.0) as f32;
    // Cell (2, 1): inner0 (1,0) sqrt(2); outer0 (0,0) sqrt(5); inner1 (0,0) sqrt(5) vs (4,4)
    // sqrt(13) -> sqrt(5); outer1 (1,0) sqrt(2).
    let row = f.row(2 + 5);
    let expect = [2f64.sqrt(), 5f64.sqrt(), 5f64.sqrt(), 2f64.sqrt()].map(|v| v as f32);
    assert_eq!(&row[..4], &expect);
    assert_eq!(&row[4..], &[missing, missing]);
    // On an object's own cell the distance is 0.
    assert_eq!(f.row(24)[2], 0.0);
    assert_eq!(f.row(24)[3], 0.0);
}

#[test]
fn discrete_features_by_hand() {
    let n = 5;
    let f = objectworld_features(n, 2, &small_map(), FeatureKind::Discrete);
    assert_eq!(f.dim(), 2 * 2 * n);
    assert_eq!(
        &f.names()[..4],
        &["inner0_lt1", "outer0_lt1", "inner0_lt2", "outer0_lt2"]
    );
    assert_eq!(f.names()[10], "inner1_lt1");
    assert_eq!(f.names()[19], "outer1_lt5");
    // Cell (2, 1): d_inner0 = 1.41, d_outer0 = 2.24, d_inner1 = 2.24, d_outer1 = 1.41.
    let row = f.row(2 + 5);
    let colour0: Vec<f32> = row[..10].to_vec();
    // d = 1..5: inner0 < d -> [0,1,1,1,1]; outer0 < d -> [0,0,1,1,1]
    assert_eq!(colour0, [0., 0., 1., 0., 1., 1., 1., 1., 1., 1.]);
    let colour1: Vec<f32> = row[10..].to_vec();
    assert_eq!(colour1, [0., 0., 0., 1., 1., 1., 1., 1., 1., 1.]);
    // A colour with no object (distance sqrt(2) * 5 = 7.07) is never below any d <= 5.
    let none = objectworld_features(n, 2, &[], FeatureKind::Discrete);
    assert!(none.data().iter().all(|&v| v == 0.0));
}

#[test]
fn gridworld_features_columns() {
    let f = gridworld_features(3, GridFeatures::OneHot);
    assert_eq!(f.dim(), 8);
    assert_eq!(f.names()[0], "x_0");
    assert_eq!(f.names()[3], "y_0");
    assert_eq!(f.names()[6..], ["x_norm", "y_norm"]);
    // State 5 = (2, 1).
    assert_eq!(f.row(5), &[0., 0., 1., 0., 1., 0., 1.0, 0.5]);
    let c = gridworld_features(3, GridFeatures::Coordinates);
    assert_eq!(c.row(5), &[1.0, 0.5]);
    let one = gridworld_features(1, GridFeatures::Coordinates);
    assert_eq!(one.row(0), &[0.0, 0.0]);
}

#[test]
fn generated_objectworld_matches_config() {
    let cfg = ObjectworldConfig {
        grid: 8,
        objects: 6,
        colours: 3,
        ..Default::default()
    };
    let data = cfg.generate().unwrap();
    let objects = data.objects.as_ref().unwrap();
    assert_eq!(objects.len(), 6);
    let mut cells: Vec<_> = objects.iter().map(|o| (o.x, o.y)).collect();
    cells.sort();
    cells.dedup();
    assert_eq!(cells.len(), 6, "objects on distinct cells");
    assert!(objects
        .iter()
        .all(|o| o.inner < 3 && o.outer < 3 && o.x < 8 && o.y < 8));
    assert_eq!(
        data.reward.as_deref().unwrap(),
        objectworld_reward(8, objects)
    );
    assert_eq!(
        data.features,
        objectworld_features(8, 3, objects, FeatureKind::Continuous)
    );
    assert_eq!(data.mdp.grid, Some([8, 8]));
    assert_eq!(data.mdp.name.as_deref(), Some("objectworld"));
    assert_eq!(data.demos.len(), cfg.trajectories);
    assert!(data
        .demos
        .trajectories
        .iter()
        .all(|t| t.steps.len() == cfg.length));
    let ids: Vec<u64> = data.demos.trajectories.iter().map(|t| t.id).collect();
    assert_eq!(ids, (0..cfg.trajectories as u64).collect::<Vec<_>>());
}

#[test]
fn same_seed_same_data_different_seed_different_data() {
    let cfg = ObjectworldConfig::default();
    assert_eq!(cfg.generate().unwrap(), cfg.generate().unwrap());
    let other = ObjectworldConfig {
        seed: 1,
        ..cfg.clone()
    };
    let (a, b) = (cfg.generate().unwrap(), other.generate().unwrap());
    assert_ne!(a.objects, b.objects);
    assert_ne!(a.demos, b.demos);
    // More trajectories do not change the map (demonstrations use their own stream).
    let more = ObjectworldConfig {
        trajectories: 40,
        ..cfg.clone()
    }
    .generate()
    .unwrap();
    assert_eq!(more.objects, a.objects);

    let g = GridworldConfig {
        random_rewards: Some(5),
        ..Default::default()
    };
    assert_eq!(g.generate().unwrap(), g.generate().unwrap());
    let g2 = GridworldConfig {
        seed: 9,
        ..g.clone()
    };
    assert_ne!(g.generate().unwrap().reward, g2.generate().unwrap().reward);
}

#[test]
fn gridworld_rewards() {
    let data = GridworldConfig::default().generate().unwrap();
    let r = data.reward.unwrap();
    assert_eq!(r[99], 1.0);
    assert_eq!(r.iter().sum::<f64>(), 1.0);
    let g = GridworldConfig {
        goal: Some([2, 3]),
        grid: 5,
        ..Default::default()
    };
    assert_eq!(g.reward()[2 + 3 * 5], 1.0);
    let rr = GridworldConfig {
        random_rewards: Some(7),
        ..Default::default()
    }
    .reward();
    assert_eq!(rr.iter().filter(|&&v| v != 0.0).count(), 7);
    assert!(rr.iter().all(|&v| (0.0..=1.0).contains(&v)));
}

#[test]
fn demonstrator_heads_for_a_far_goal_on_a_large_grid() {
    // Far cells are gamma^240 ~ 1e-11 below the goal's value, under the planning tolerance:
    // the in-place alternating sweeps must still give them the right greedy action.
    let n = 120;
    let cfg = GridworldConfig {
        grid: n,
        features: GridFeatures::Coordinates,
        ..Default::default()
    };
    let data = cfg.generate().unwrap();
    let reward = data.reward.as_deref().unwrap();
    let vi = value_iteration(&data.mdp, reward, Backup::Max, 1e-8, 10_000);
    assert!(vi.converged);
    let policy = greedy_policy_from_values(&data.mdp, reward, &vi.values);
    for (s, &a) in policy.iter().enumerate().take(n * n - 1) {
        assert!(
            a == 0 || a == 1,
            "state {s} ({}, {}) action {a}",
            s % n,
            s / n
        );
    }
    assert!(vi.values[0] > 0.0);
}

#[test]
fn configs_validate_and_parse_from_toml() {
    let cfg: ObjectworldConfig = toml::from_str("grid = 12\nfeatures = \"discrete\"\n").unwrap();
    assert_eq!(cfg.grid, 12);
    assert_eq!(cfg.features, FeatureKind::Discrete);
    assert_eq!(cfg.objects, 15);
    assert!(toml::from_str::<ObjectworldConfig>("gird = 3").is_err());
    let text = toml::to_string(&cfg).unwrap();
    assert_eq!(toml::from_str::<ObjectworldConfig>(&text).unwrap(), cfg);
    assert_eq!(
        "discrete".parse::<FeatureKind>().unwrap(),
        FeatureKind::Discrete
    );
    assert_eq!(FeatureKind::Continuous.to_string(), "continuous");
    assert!("fuzzy".parse::<FeatureKind>().is_err());

    let g: GridworldConfig =
        toml::from_str("grid = 4\ngoal = [1, 2]\nfeatures = \"coordinates\"").unwrap();
    assert_eq!(g.goal, Some([1, 2]));
    let text = toml::to_string(&g).unwrap();
    assert_eq!(toml::from_str::<GridworldConfig>(&text).unwrap(), g);
    assert!(!toml::to_string(&GridworldConfig::default())
        .unwrap()
        .contains("goal"));

    let bad = |c: ObjectworldConfig| c.validate().unwrap_err();
    assert!(bad(ObjectworldConfig {
        grid: 0,
        ..Default::default()
    })
    .contains("grid"));
    assert!(bad(ObjectworldConfig {
        wind: 1.5,
        ..Default::default()
    })
    .contains("wind"));
    assert!(bad(ObjectworldConfig {
        gamma: 1.0,
        ..Default::default()
    })
    .contains("gamma"));
    assert!(bad(ObjectworldConfig {
        objects: 101,
        ..Default::default()
    })
    .contains("objects"));
    assert!(bad(ObjectworldConfig {
        colours: 1,
        ..Default::default()
    })
    .contains("colours"));
    assert!(bad(ObjectworldConfig {
        length: 0,
        ..Default::default()
    })
    .contains("length"));
    assert!(ObjectworldConfig {
        trajectories: 0,
        ..Default::default()
    }
    .generate()
    .is_err());
    let huge = GridworldConfig {
        grid: 1000,
        ..Default::default()
    };
    assert!(huge.validate().unwrap_err().contains("coordinates"));
    let both = GridworldConfig {
        goal: Some([0, 0]),
        random_rewards: Some(2),
        ..Default::default()
    };
    assert!(both.validate().is_err());
    let outside = GridworldConfig {
        goal: Some([10, 0]),
        ..Default::default()
    };
    assert!(outside.validate().unwrap_err().contains("goal"));
}

/// A 24 x 24 terrain world with enough demonstrations to check where they go.
fn small_terrain() -> TerrainConfig {
    TerrainConfig {
        grid: 24,
        trajectories: 40,
        length: 30,
        ..Default::default()
    }
}

#[test]
fn terrain_is_deterministic_per_seed() {
    let cfg = small_terrain();
    let a = cfg.generate().unwrap();
    assert_eq!(a, cfg.generate().unwrap());
    let mut other = cfg.clone();
    other.seed = 1;
    let b = other.generate().unwrap();
    assert_ne!(a.features, b.features);
    assert_ne!(a.demos, b.demos);
    // More trajectories do not change the fields (demonstrations use their own stream).
    let mut more = cfg.clone();
    more.trajectories = 80;
    let more = more.generate().unwrap();
    assert_eq!(more.features, a.features);
    assert_eq!(more.reward, a.reward);
}

#[test]
fn terrain_features_are_smooth_fields_in_the_unit_interval() {
    let cfg = TerrainConfig {
        fields: 7,
        ..small_terrain()
    };
    let data = cfg.generate().unwrap();
    let (n, f) = (cfg.grid, &data.features);
    assert_eq!((f.states(), f.dim()), (n * n, 7));
    let names: Vec<String> = (0..7).map(|j| format!("field{j}")).collect();
    assert_eq!(f.names(), names.as_slice());
    assert_eq!(data.features, terrain_features(n, 7, cfg.length_scale(), 0));
    assert_eq!(cfg.length_scale(), 3.0, "default grid / 8");
    for j in 0..7 {
        let col: Vec<f32> = (0..n * n).map(|s| f.row(s)[j]).collect();
        assert!(col.iter().all(|v| (0.0..=1.0).contains(v)), "field{j}");
        // Min-max scaled: both ends are reached.
        assert_eq!(col.iter().cloned().fold(1.0, f32::min), 0.0, "field{j}");
        assert_eq!(col.iter().cloned().fold(0.0, f32::max), 1.0, "field{j}");
        // Smooth: neighbours differ far less than the field's range.
        let step = (0..n * n)
            .filter(|s| s % n + 1 < n)
            .map(|s| (col[s + 1] - col[s]).abs())
            .sum::<f32>()
            / (n * (n - 1)) as f32;
        assert!(step < 0.15, "field{j}: mean neighbour step {step}");
    }
    assert_eq!(data.mdp.grid, Some([n, n]));
    assert_eq!(data.mdp.name.as_deref(), Some("terrain"));
    assert!(data.objects.is_none());
}

/// Residual sum of squares over total sum of squares of the least-squares fit of `y` by an
/// intercept and the columns of `x` (normal equations, Gaussian elimination with pivoting).
fn linear_fit_unexplained(x: &fairl_mdp::Features, y: &[f64]) -> f64 {
    let d = x.dim() + 1;
    let row = |s: usize| {
        let mut r = vec![1.0];
        r.extend(x.row(s).iter().map(|&v| v as f64));
        r
    };
    let (mut a, mut b) = (vec![vec![0.0; d]; d], vec![0.0; d]);
    for (s, &ys) in y.iter().enumerate() {
        let r = row(s);
        for i in 0..d {
            b[i] += r[i] * ys;
            for j in 0..d {
                a[i][j] += r[i] * r[j];
            }
        }
    }
    for c in 0..d {
        let p = (c..d)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .unwrap();
        a.swap(c, p);
        b.swap(c, p);
        let (upper, lower) = a.split_at_mut(c + 1);
        let (pivot, bc) = (&upper[c], b[c]);
        for (row, bi) in lower.iter_mut().zip(&mut b[c + 1..]) {
            let m = row[c] / pivot[c];
            for (v, p) in row[c..].iter_mut().zip(&pivot[c..]) {
                *v -= m * p;
            }
            *bi -= m * bc;
        }
    }
    let mut w = vec![0.0; d];
    for c in (0..d).rev() {
        w[c] = (b[c] - (c + 1..d).map(|j| a[c][j] * w[j]).sum::<f64>()) / a[c][c];
    }
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let (mut rss, mut tss) = (0.0, 0.0);
    for (s, &ys) in y.iter().enumerate() {
        let fit: f64 = row(s).iter().zip(&w).map(|(r, w)| r * w).sum();
        rss += (ys - fit).powi(2);
        tss += (ys - mean).powi(2);
    }
    rss / tss
}

#[test]
fn terrain_reward_is_bounded_and_not_linear_in_the_features() {
    let data = TerrainConfig {
        grid: 48,
        ..small_terrain()
    }
    .generate()
    .unwrap();
    let r = data.reward.as_deref().unwrap();
    assert_eq!(r, terrain_reward(&data.features));
    assert!(r.iter().all(|v| (-1.0..=1.0).contains(v)));
    // Both signs, and a real spread.
    assert!(r.iter().any(|&v| v > 0.5) && r.iter().any(|&v| v < -0.5));
    // The rule by hand on one state.
    let f: Vec<f64> = data.features.row(77).iter().map(|&v| v as f64).collect();
    let z = f[0] * f[1] - f[2] + 0.25 + 0.5 * (std::f64::consts::TAU * f[3]).sin();
    assert!((r[77] - (3.0 * z).tanh()).abs() < 1e-12);
    let unexplained = linear_fit_unexplained(&data.features, r);
    assert!(
        unexplained > 0.1,
        "a linear fit explains too much: {unexplained}"
    );
}

#[test]
fn terrain_demonstrations_are_valid_and_seek_reward() {
    let cfg = small_terrain();
    let data = cfg.generate().unwrap();
    data.validate().unwrap();
    assert_eq!(data.demos.len(), cfg.trajectories);
    assert!(data
        .demos
        .trajectories
        .iter()
        .all(|t| t.steps.len() == cfg.length));
    let states = cfg.grid * cfg.grid;
    assert!(data
        .demos
        .pairs()
        .all(|p| (p.state as usize) < states && (p.action as usize) < ACTIONS));
    // The optimal demonstrator ends up on better cells than the average one.
    let r = data.reward.as_deref().unwrap();
    let mean = r.iter().sum::<f64>() / states as f64;
    let late: Vec<f64> = data
        .demos
        .trajectories
        .iter()
        .flat_map(|t| {
            t.steps[cfg.length / 2..]
                .iter()
                .map(|p| r[p.state as usize])
        })
        .collect();
    let late_mean = late.iter().sum::<f64>() / late.len() as f64;
    assert!(late_mean > mean + 0.2, "visited {late_mean} vs mean {mean}");
}

#[test]
fn terrain_config_validates_and_parses_from_toml() {
    let cfg: TerrainConfig = toml::from_str("grid = 40\nfields = 5\nsmoothness = 2.5").unwrap();
    assert_eq!((cfg.grid, cfg.fields, cfg.length_scale()), (40, 5, 2.5));
    assert_eq!(TerrainConfig::default().grid, 32);
    assert_eq!(TerrainConfig::default().fields, 6);
    assert_eq!(TerrainConfig::default().length_scale(), 4.0);
    assert!(toml::from_str::<TerrainConfig>("feilds = 3").is_err());
    let text = toml::to_string(&cfg).unwrap();
    assert_eq!(toml::from_str::<TerrainConfig>(&text).unwrap(), cfg);

    type Edit = fn(&mut TerrainConfig);
    let cases: [(Edit, &str); 9] = [
        (|c| c.grid = 0, "grid"),
        (|c| c.wind = -0.1, "wind"),
        (|c| c.gamma = 1.0, "gamma"),
        (|c| c.fields = 3, "fields"),
        (|c| c.smoothness = -1.0, "smoothness"),
        (|c| c.smoothness = f64::NAN, "smoothness"),
        (|c| c.trajectories = 0, "trajectories"),
        (|c| c.length = 0, "length"),
        (|c| (c.grid, c.fields) = (1000, 300), "fields"),
    ];
    for (edit, key) in cases {
        let mut c = TerrainConfig::default();
        edit(&mut c);
        let e = c.validate().unwrap_err();
        assert!(e.contains(key), "{key}: {e}");
    }
    let d = TerrainConfig::default;
    assert!(TerrainConfig { fields: 2, ..d() }.generate().is_err());
    // A 1 x 1 world has constant (zero) fields and still generates.
    let one = TerrainConfig { grid: 1, ..d() }.generate().unwrap();
    assert!(one.features.data().iter().all(|&v| v == 0.0));
}
