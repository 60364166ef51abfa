//! `model.gp_mean` and `model.prior_weight`: the GP's linear mean and the weight of its log prior.
//! The defaults are the paper's GP (an explicit `prior_weight = 1` trains the same bits as
//! leaving it out), other values are named in the resolved config and change the run, a linear-
//! mean run reopens for evaluation, and bad values name the key.

mod common;

use fairl_trainer::config::ModelConfig;
use fairl_trainer::gp_config::GpMean;
use fairl_trainer::ExperimentConfig;

use common::{config_error, read, train, write_config, GP_SPLIT};

#[test]
fn the_prior_weight_scales_the_log_prior_and_the_linear_mean_changes_the_fit() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), GP_SPLIT);
    let run = |name: &str, over: &[&str]| {
        let dir = tmp.path().join(name);
        let over: Vec<&str> = ["model.gp_factorisation=fused", "train.epochs=15"]
            .into_iter()
            .chain(over.iter().copied())
            .collect();
        let summary = train(&config, &dir, &over);
        (
            summary,
            read(&dir.join("reward.csv")),
            read(&dir.join("config.toml")),
            dir,
        )
    };
    let (paper, paper_reward, paper_config, _) = run("paper", &[]);
    let (explicit, explicit_reward, _, _) = run("explicit", &["model.prior_weight=1"]);
    // 1 is the paper's objective: the same bits as leaving the key out, and left out of the
    // resolved config like the zero mean.
    assert_eq!(paper_reward, explicit_reward);
    assert_eq!(paper.train_nll, explicit.train_nll);
    assert!(!paper_config.contains("prior_weight"), "{paper_config}");
    assert!(!paper_config.contains("gp_mean"), "{paper_config}");
    // Without the log prior the run trains another objective, and so does a weight of 3 (so the
    // weight scales the prior rather than switching it on or off).
    let (_, no_prior_reward, no_prior_config, _) = run("no-prior", &["model.prior_weight=0"]);
    assert_ne!(no_prior_reward, paper_reward);
    let (_, triple_reward, _, _) = run("triple", &["model.prior_weight=3"]);
    assert_ne!(triple_reward, paper_reward);
    assert_ne!(triple_reward, no_prior_reward);
    assert!(
        no_prior_config.contains("prior_weight = 0"),
        "{no_prior_config}"
    );
    // The linear mean is named, changes the fit and reopens for evaluation with the same figures.
    let (linear, linear_reward, linear_config, dir) = run("linear", &["model.gp_mean=linear"]);
    assert_ne!(linear_reward, paper_reward);
    assert!(
        linear_config.contains("gp_mean = \"linear\""),
        "{linear_config}"
    );
    let evaluation = fairl_trainer::evaluate::evaluate(&dir, None).unwrap();
    let pearson = evaluation.pearson.expect("the world has a reward");
    assert!(
        (pearson - linear.pearson.unwrap()).abs() < 1e-9,
        "{pearson} against {:?}",
        linear.pearson
    );
    // A config.toml edited after training (the mean removed) no longer describes model.bpk: the
    // error says so instead of loading another model.
    let edited = linear_config.replace("gp_mean = \"linear\"\n", "");
    assert_ne!(edited, linear_config);
    std::fs::write(dir.join("config.toml"), edited).unwrap();
    let e = match fairl_trainer::evaluate::evaluate(&dir, None) {
        Ok(_) => panic!("a model file that does not fit the config was loaded"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("model.bpk") && e.contains("config.toml") && e.contains("model.gp_mean"),
        "{e}"
    );
}

#[test]
fn the_keys_parse_and_bad_values_name_the_key() {
    let parse = |over: &[&str]| {
        let over: Vec<String> = over.iter().map(|s| s.to_string()).collect();
        match ExperimentConfig::parse(GP_SPLIT, std::path::Path::new("exp.toml"), &over)
            .unwrap()
            .model
        {
            ModelConfig::Gp(gp) => (gp.gp_mean, gp.prior_weight),
            other => panic!("a GP: {other:?}"),
        }
    };
    assert_eq!(parse(&[]), (GpMean::Zero, 1.0));
    assert_eq!(
        parse(&["model.gp_mean=linear", "model.prior_weight=0.25"]),
        (GpMean::Linear, 0.25)
    );
    let e = config_error(GP_SPLIT, &["model.gp_mean=quadratic"]);
    assert!(
        e.contains("model.gp_mean: unknown variant `quadratic`") && e.contains("linear"),
        "{e}"
    );
    for bad in ["-1", "inf", "nan"] {
        let e = config_error(GP_SPLIT, &[&format!("model.prior_weight={bad}")]);
        assert!(e.contains("model.prior_weight"), "{bad}: {e}");
    }
    // Keys of the GP family alone.
    for key in ["model.gp_mean=linear", "model.prior_weight=0.5"] {
        let e = config_error(GP_SPLIT, &["model.kind=mlp", key]);
        let name = key.split('=').next().unwrap().trim_start_matches("model.");
        assert!(e.contains(name) && e.contains("gp"), "{key}: {e}");
    }
}
