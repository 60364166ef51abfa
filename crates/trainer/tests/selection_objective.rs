//! `train.early_stopping.objective = "planned-likelihood"`: the folds score held-out pairs under
//! the policy planned from the reward; the summary names it; `planned_max_states` below the
//! MDP's size leaves f's likelihood, bit for bit; a method or motion it cannot serve is refused.

mod common;

use std::path::Path;

use common::{train, write_config};
use fairl_trainer::config::{ExperimentConfig, SelectionObjective};

/// A 5 x 5 objectworld with 4 trajectories, 3-fold cross-validation of the epoch count.
const FOLDS: &str = r#"
[data.generate]
env = "objectworld"
grid = 5
objects = 2
features = "discrete"
trajectories = 4
length = 8
seed = 3

[model]
kind = "mlp"
heads = "split"
hidden = [8]
reward_hidden = [4]

[irl]
backup = "logsumexp"
consistency = 0.3

[train]
epochs = 30
seed = 1
validation_fraction = 0.0

[train.early_stopping]
patience = 5
folds = 3
"#;

fn read(run: &Path, file: &str) -> String {
    std::fs::read_to_string(run.join(file)).unwrap()
}

#[test]
fn the_planned_objective_chooses_from_its_own_curves_and_is_stated() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), FOLDS);
    let f = train(&config, &tmp.path().join("f"), &[]);
    assert_eq!(f.selection_objective, None);
    let planned = train(
        &config,
        &tmp.path().join("planned"),
        &["train.early_stopping.objective=planned-likelihood"],
    );
    assert_eq!(
        planned.selection_objective,
        Some(SelectionObjective::PlannedLikelihood)
    );
    assert_ne!(
        read(&tmp.path().join("planned"), "cross-validation.csv"),
        read(&tmp.path().join("f"), "cross-validation.csv"),
        "the folds' curves are the planned policy's NLL"
    );
    // The uniform policy's NLL is ln 5 on five actions: the planned curves start near it.
    let curves = read(&tmp.path().join("planned"), "cross-validation.csv");
    let first: f64 = curves
        .lines()
        .nth(1)
        .unwrap()
        .rsplit(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((first - 5f64.ln()).abs() < 0.5, "{first}");

    // An MDP larger than planned_max_states keeps f's likelihood: the same bits as without.
    let large = train(
        &config,
        &tmp.path().join("large"),
        &[
            "train.early_stopping.objective=planned-likelihood",
            "train.early_stopping.planned_max_states=24",
        ],
    );
    assert_eq!(large.selection_objective, None);
    for file in ["cross-validation.csv", "reward.csv"] {
        assert_eq!(
            read(&tmp.path().join("large"), file),
            read(&tmp.path().join("f"), file),
            "{file}"
        );
    }
}

#[test]
fn a_method_or_motion_without_a_planned_policy_is_refused() {
    for (extra, named) in [
        ("[method]\nname = \"maxent\"\n", "maxent"),
        ("[irl]\nmotion = \"lmdp-value\"\n", "lmdp-value"),
    ] {
        let text = format!(
            "{extra}[train.early_stopping]\nobjective = \"planned-likelihood\"\n\
             [data.generate]\nenv = \"objectworld\"\n"
        );
        let err = ExperimentConfig::parse(&text, Path::new("x.toml"), &[])
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("planned-likelihood") && err.contains(named),
            "{err}"
        );
    }
}

#[test]
fn a_fitted_temperature_scores_other_curves_and_needs_the_planned_objective() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), FOLDS);
    let planned = "train.early_stopping.objective=planned-likelihood";
    let fixed = train(&config, &tmp.path().join("fixed"), &[planned]);
    let fitted = train(
        &config,
        &tmp.path().join("fitted"),
        &[planned, "train.early_stopping.planned_temperature=fitted"],
    );
    assert_eq!(
        fitted.selection_objective,
        Some(SelectionObjective::PlannedLikelihood)
    );
    assert_eq!(fixed.selection_objective, fitted.selection_objective);
    assert_ne!(
        read(&tmp.path().join("fitted"), "cross-validation.csv"),
        read(&tmp.path().join("fixed"), "cross-validation.csv"),
        "the fitted temperature scores the held-out pairs at another confidence"
    );

    let text = "[train.early_stopping]\nplanned_temperature = \"fitted\"\n\
                [data.generate]\nenv = \"objectworld\"\n";
    let err = ExperimentConfig::parse(text, Path::new("x.toml"), &[])
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("planned_temperature") && err.contains("planned-likelihood"),
        "{err}"
    );
}
