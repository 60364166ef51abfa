//! Every config the project ships (configs/*.toml) reads and validates, so a renamed or removed
//! key cannot leave one broken (configs/cop.toml with the clinical pipeline's reader, the others
//! as experiments); and configs/objectworld-gp-split.toml is tuning round 27's pick.

use std::path::Path;

use fairl_trainer::config::ModelConfig;
use fairl_trainer::gp_config::GpMean;
use fairl_trainer::inducing::InducingMethod;
use fairl_trainer::model_keys::VrHeads;
use fairl_trainer::ExperimentConfig;

fn configs() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs")
}

#[test]
fn every_shipped_config_loads() {
    let mut names: Vec<_> = std::fs::read_dir(configs())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 10, "{names:?}");
    for path in names {
        let read = if path.file_name().is_some_and(|n| n == "cop.toml") {
            fairl_clinical::config::CopConfig::load(&path, &[]).map(|_| ())
        } else {
            ExperimentConfig::load(&path, &[]).map(|_| ())
        };
        if let Err(e) = read {
            panic!("{}: {e}", path.display());
        }
    }
}

#[test]
fn the_gp_split_config_is_round_27s_pick() {
    let config = ExperimentConfig::load(&configs().join("objectworld-gp-split.toml"), &[]).unwrap();
    match &config.model {
        ModelConfig::Gp(gp) => {
            assert_eq!(gp.heads, VrHeads::Split);
            assert_eq!(gp.gp_mean, GpMean::Linear);
            assert_eq!(gp.prior_weight, 3.0);
            assert_eq!(gp.inducing, 32);
            assert_eq!(gp.inducing_method, InducingMethod::Demonstrated);
        }
        other => panic!("a GP: {other:?}"),
    }
    assert_eq!(config.irl.consistency, 0.1);
    // The paper's GP keeps the paper's objective.
    let paper = ExperimentConfig::load(&configs().join("objectworld-gp.toml"), &[]).unwrap();
    match &paper.model {
        ModelConfig::Gp(gp) => {
            assert_eq!(gp.heads, VrHeads::Joint);
            assert_eq!((gp.gp_mean, gp.prior_weight), (GpMean::Zero, 1.0));
        }
        other => panic!("a GP: {other:?}"),
    }
}
