//! Every config the project ships (configs/*.toml) reads and validates, so a renamed or removed
//! key cannot leave one broken (configs/cop.toml with the clinical pipeline's reader, the others
//! as experiments); configs/objectworld-gp-split.toml is the pick of tuning rounds 26-27 by held-out NLL, and the sweeps'
//! rows that stand for it (tuning, defaults, second family) train its settings.

use std::path::Path;

use fairl_experiments::sweep::{expected_config, Sweep};
use fairl_trainer::config::{BatchSize, ConsistencyAt, ModelConfig};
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
fn the_gp_split_config_is_held_out_nll_pick() {
    let config = ExperimentConfig::load(&configs().join("objectworld-gp-split.toml"), &[]).unwrap();
    match &config.model {
        ModelConfig::Gp(gp) => {
            assert_eq!(gp.heads, VrHeads::Split);
            assert_eq!(gp.gp_mean, GpMean::Linear);
            assert_eq!(gp.prior_weight, 3.0);
            assert_eq!(gp.inducing, 32);
            assert_eq!(gp.inducing_method, InducingMethod::Random);
            assert_eq!(gp.value_hidden(), vec![64, 64]);
        }
        other => panic!("a GP: {other:?}"),
    }
    assert_eq!(config.irl.consistency, 0.1);
    assert_eq!(config.irl.consistency_at, ConsistencyAt::Batch);
    let t = &config.train;
    assert_eq!(
        (t.learning_rate, t.batch_size),
        (0.02, BatchSize::Pairs(3200))
    );
    assert_eq!((t.weight_decay, t.weight_decay_pairs), (0.01, 1600));
    assert_eq!((t.ensemble, t.early_stopping.folds), (5, 5));
    assert_eq!(t.early_stopping.min_fold_pairs, 20);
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

/// A sweep row's config for one cell: the cell of `method` (and of `world`, when given) with the
/// lowest index, its seed and ground-truth cadence (which a sweep sets per cell) set to
/// `shipped`'s.
fn row(
    sweep: &str,
    method: &str,
    world: Option<&str>,
    shipped: &ExperimentConfig,
) -> ExperimentConfig {
    let path = configs().join("sweeps").join(sweep);
    let sweep = Sweep::load_unchecked(&path, false).unwrap();
    let cell = sweep
        .cells
        .iter()
        .find(|c| {
            c.labels.iter().any(|l| l == method)
                && world.is_none_or(|w| c.labels.iter().any(|l| l == w))
        })
        .unwrap_or_else(|| panic!("{method} in {}", path.display()));
    let mut config = expected_config(&sweep, cell).unwrap();
    config.train.seed = shipped.train.seed;
    config.train.ground_truth_every = shipped.train.ground_truth_every;
    config
}

/// `cell` trains as `shipped` does: the same [model], [irl], [train] and [method].
fn assert_same_training(cell: &ExperimentConfig, shipped: &ExperimentConfig, what: &str) {
    assert_eq!(cell.model, shipped.model, "{what}: [model]");
    assert_eq!(cell.irl, shipped.irl, "{what}: [irl]");
    assert_eq!(cell.train, shipped.train, "{what}: [train]");
    assert_eq!(cell.method, shipped.method, "{what}: [method]");
}

#[test]
fn the_sweeps_gp_split_rows_are_the_shipped_config() {
    let shipped =
        ExperimentConfig::load(&configs().join("objectworld-gp-split.toml"), &[]).unwrap();
    for (sweep, method, world) in [
        (
            "tuning.toml",
            "gp27-lin-c0.1-pw3-v64",
            Some("10-continuous"),
        ),
        ("defaults.toml", "fairl-gp-split", Some("10-continuous")),
        ("second-family.toml", "fairl-gp-split", None),
    ] {
        let mut cell = row(sweep, method, world, &shipped);
        if sweep == "tuning.toml" {
            // tuning.toml pins train.single_model_from_pairs = 0, the shipped config has 5000:
            // the same on every tuning world, none of which has 5,000 pairs (1,536 at most).
            assert_eq!(cell.train.single_model_from_pairs, 0);
            cell.train.single_model_from_pairs = shipped.train.single_model_from_pairs;
        }
        assert_same_training(&cell, &shipped, &format!("{sweep} {method}"));
    }
}

#[test]
fn the_sweeps_few_demonstration_rows_are_the_shipped_config() {
    let shipped = ExperimentConfig::load(&configs().join("objectworld-few.toml"), &[]).unwrap();
    assert_eq!(shipped.irl.consistency_choices, [0.3, 1.0, 3.0, 10.0]);
    assert_eq!(shipped.train.early_stopping.folds, 0);
    for (sweep, method, world) in [
        ("accuracy.toml", "fairl-few-r28", None),
        ("defaults.toml", "fairl-few", Some("10-continuous")),
        ("second-family.toml", "fairl-few", None),
    ] {
        let cell = row(sweep, method, world, &shipped);
        assert_same_training(&cell, &shipped, &format!("{sweep} {method}"));
    }
}

/// Each baseline's pick of tuning rounds 18-23 and 29 (scripts/results/tuning/5x5/round29/choice.md)
/// has a row of accuracy.toml that trains what its tuning row trained.
#[test]
fn the_accuracy_rows_of_round_29_are_its_tuning_picks() {
    for (base, reported, tuned) in [
        (
            "maxent.toml",
            "maxent-few-r29",
            "maxent-wd0.05-prior-p400-cv5-minfold40",
        ),
        (
            "deep-maxent.toml",
            "deep-maxent-few-r29",
            "deep-maxent-4x1-e20",
        ),
    ] {
        let base = ExperimentConfig::load(&configs().join(base), &[]).unwrap();
        let tuning = row("tuning-few-baselines.toml", tuned, None, &base);
        let accuracy = row("accuracy.toml", reported, None, &base);
        assert_same_training(&accuracy, &tuning, &format!("accuracy.toml {reported}"));
    }
}
