//! `train.weight_decay_pairs`: past that many training pairs the L2 penalty falls as one over
//! the pairs (below them too with `weight_decay_rule = "every-size"`), and the summary states the
//! penalty the reported model trained with; `irl.consistency_pairs`: below that many pairs the
//! consistency weight grows as one over the pairs, also stated.

mod common;

use common::{train, write_config};

/// One model on 12 trajectories of 10 steps, 20 % of them held out (96 training pairs).
const ONE_MODEL: &str = r#"
[data.generate]
env = "objectworld"
grid = 6
objects = 6
trajectories = 12
length = 10
seed = 1

[model]
kind = "mlp"
heads = "split"
hidden = [8]

[train]
epochs = 4
seed = 2
weight_decay = 0.01
validation_fraction = 0.2
"#;

fn reward(run: &std::path::Path) -> String {
    std::fs::read_to_string(run.join("reward.csv")).unwrap()
}

#[test]
fn past_the_reference_the_penalty_is_scaled_by_reference_over_pairs_and_stated() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), ONE_MODEL);
    let constant = train(&config, &tmp.path().join("constant"), &[]);
    assert_eq!(constant.weight_decay, None, "no rule, nothing stated");
    let pairs = constant.train_pairs;
    assert!(pairs > 24, "{pairs} training pairs");

    let scaled = train(
        &config,
        &tmp.path().join("scaled"),
        &["train.weight_decay_pairs=24"],
    );
    let expected = 0.01 * 24.0 / pairs as f64;
    let stated = scaled.weight_decay.expect("the rule's penalty is stated");
    assert!(
        (stated - expected).abs() < 1e-12,
        "{stated} against {expected}"
    );
    assert_ne!(
        reward(&tmp.path().join("scaled")),
        reward(&tmp.path().join("constant")),
        "a weaker penalty trains another model"
    );

    // Up to the reference the penalty is `weight_decay`: the same bits as without the rule.
    let unchanged = train(
        &config,
        &tmp.path().join("unchanged"),
        &[&format!("train.weight_decay_pairs={pairs}")],
    );
    assert_eq!(unchanged.weight_decay, Some(0.01));
    assert_eq!(
        reward(&tmp.path().join("unchanged")),
        reward(&tmp.path().join("constant"))
    );
}

#[test]
fn every_size_scales_the_penalty_below_the_reference_too() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), ONE_MODEL);
    let constant = train(&config, &tmp.path().join("constant"), &[]);
    let pairs = constant.train_pairs;
    let reference = 4 * pairs;
    let every = train(
        &config,
        &tmp.path().join("every"),
        &[
            &format!("train.weight_decay_pairs={reference}"),
            "train.weight_decay_rule=every-size",
        ],
    );
    let stated = every.weight_decay.expect("the rule's penalty is stated");
    assert!((stated - 0.04).abs() < 1e-12, "{stated}: 0.01 * 4N / N");
    assert_ne!(
        reward(&tmp.path().join("every")),
        reward(&tmp.path().join("constant")),
        "a stronger penalty trains another model"
    );
    // The shipped rule leaves a set below the reference as it was.
    let past = train(
        &config,
        &tmp.path().join("past"),
        &[
            &format!("train.weight_decay_pairs={reference}"),
            "train.weight_decay_rule=past-pairs",
        ],
    );
    assert_eq!(past.weight_decay, Some(0.01));
}

#[test]
fn consistency_pairs_scales_the_consistency_weight_below_the_reference_and_states_it() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), ONE_MODEL);
    let constant = train(
        &config,
        &tmp.path().join("constant"),
        &["irl.consistency=0.3"],
    );
    assert_eq!(constant.consistency, None, "no rule, nothing stated");
    let pairs = constant.train_pairs;
    let scaled = train(
        &config,
        &tmp.path().join("scaled"),
        &[
            "irl.consistency=0.3",
            &format!("irl.consistency_pairs={}", 4 * pairs),
        ],
    );
    let stated = scaled.consistency.expect("the rule's weight is stated");
    assert!((stated - 1.2).abs() < 1e-12, "{stated}: 0.3 * 4N / N");
    assert_ne!(
        reward(&tmp.path().join("scaled")),
        reward(&tmp.path().join("constant")),
        "a stronger penalty trains another model"
    );
    // From the reference on the weight is `irl.consistency`: the same bits as without the rule.
    let unchanged = train(
        &config,
        &tmp.path().join("unchanged"),
        &[
            "irl.consistency=0.3",
            &format!("irl.consistency_pairs={pairs}"),
        ],
    );
    assert_eq!(unchanged.consistency, Some(0.3));
    assert_eq!(
        reward(&tmp.path().join("unchanged")),
        reward(&tmp.path().join("constant"))
    );
}
