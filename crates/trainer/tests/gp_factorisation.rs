//! `model.gp_factorisation`: the fused factorisation (`"fused"`) trains the GP to the reward of the
//! op-by-op recurrences (`"ops"`, the default), for split heads and for the paper's joint GP in
//! both coordinates; the resolved config names a non-default choice; bad values name the key.

mod common;

use fairl_model::vr::Factorisation;
use fairl_trainer::config::ModelConfig;
use fairl_trainer::output::read_state_column;
use fairl_trainer::ExperimentConfig;

use common::{config_error, read, train, write_config, GP_SPLIT};

/// The Pearson correlation and the largest absolute difference of two rewards.
fn compare(a: &[f64], b: &[f64]) -> (f64, f64) {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    let max = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    (cov / (va * vb).sqrt(), max)
}

#[test]
fn fused_and_ops_train_the_same_reward() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), GP_SPLIT);
    let joint = [
        "model.heads=joint",
        "model.hidden=",
        "model.value_coordinates=",
        "model.coordinate_span=",
        "irl.consistency=0.0",
    ];
    let raw: Vec<&str> = joint
        .iter()
        .copied()
        .chain(["model.whiten=false"])
        .collect();
    for (name, overrides) in [("split", &[][..]), ("joint", &joint[..]), ("raw", &raw[..])] {
        let run = |how: &str| {
            let dir = tmp.path().join(format!("{name}-{how}"));
            // GP_SPLIT's 6 epochs are its resume tests'; the comparison needs more.
            let mut over = overrides.to_vec();
            over.push("train.epochs=20");
            let set = format!("model.gp_factorisation={how}");
            over.push(&set);
            let summary = train(&config, &dir, &over);
            let reward = read_state_column(&dir.join("reward.csv"), 64).unwrap();
            (summary, reward, read(&dir.join("config.toml")))
        };
        let (ops, ops_reward, ops_config) = run("ops");
        let (fused, fused_reward, fused_config) = run("fused");
        // The default is left out of the resolved config; the fused choice is named.
        assert!(!ops_config.contains("gp_factorisation"), "{ops_config}");
        assert!(
            fused_config.contains("gp_factorisation = \"fused\""),
            "{fused_config}"
        );
        let (corr, max) = compare(&ops_reward, &fused_reward);
        let spread = ops_reward.iter().fold(0.0f64, |s, r| s.max(r.abs()));
        assert!(corr > 0.999, "{name}: correlation {corr}");
        assert!(max < 1e-3 * spread.max(1.0), "{name}: max difference {max}");
        assert!(
            (ops.train_nll - fused.train_nll).abs() < 1e-4,
            "{name}: train nll {} vs {}",
            ops.train_nll,
            fused.train_nll
        );
    }
}

#[test]
fn the_factorisation_parses_and_bad_values_name_the_key() {
    let parse = |over: &[&str]| {
        let over: Vec<String> = over.iter().map(|s| s.to_string()).collect();
        ExperimentConfig::parse(GP_SPLIT, std::path::Path::new("exp.toml"), &over)
    };
    let factorisation = |over: &[&str]| match parse(over).unwrap().model {
        ModelConfig::Gp(gp) => gp.gp_factorisation,
        other => panic!("a GP: {other:?}"),
    };
    assert_eq!(factorisation(&[]), Factorisation::Ops);
    assert_eq!(
        factorisation(&["model.gp_factorisation=fused"]),
        Factorisation::Fused
    );
    let e = config_error(GP_SPLIT, &["model.gp_factorisation=cholesky"]);
    assert!(
        e.contains("model.gp_factorisation: unknown variant `cholesky`") && e.contains("fused"),
        "{e}"
    );
    // In the file too, where the parser points at the table, not the key.
    let e = config_error(
        &GP_SPLIT.replace("inducing = 12", "inducing = 12\ngp_factorisation = \"lu\""),
        &[],
    );
    assert!(
        e.contains("model.gp_factorisation: unknown variant `lu`"),
        "{e}"
    );
    // A key of the GP family alone.
    let mlp = ["model.kind=mlp", "model.gp_factorisation=fused"];
    let e = config_error(GP_SPLIT, &mlp);
    assert!(e.contains("gp_factorisation") && e.contains("gp"), "{e}");
}
