//! `[model]` is one family of keys per `kind`: foreign keys are refused, the resolved config of a
//! run lists only its family's keys, and an override that switches the family drops the old keys.

mod common;

use std::path::Path;

use fairl_trainer::config::{ModelConfig, ModelKind, VrHeads};
use fairl_trainer::ExperimentConfig;

use common::{config_error, read, train, write_config};

/// The shared small MLP config (36 states, 3 epochs).
const BASE: &str = common::SMALL_MLP;

fn parse(text: &str, overrides: &[&str]) -> Result<ExperimentConfig, String> {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    ExperimentConfig::parse(text, Path::new("exp.toml"), &overrides).map_err(|e| e.to_string())
}

#[test]
fn a_key_of_another_family_is_refused_naming_the_key_and_its_family() {
    let e = config_error(
        &BASE.replace("hidden = [8]", "hidden = [8]\ninducing = 10"),
        &[],
    );
    assert!(e.contains("exp.toml"), "{e}");
    assert!(e.contains("unknown field `inducing`"), "{e}");
    assert!(
        e.contains("model.inducing is a key of model.kind = \"gp\"; this model is \"mlp\""),
        "{e}"
    );
    // The same key given on the command line is named as written.
    let e = config_error(BASE, &["model.inducing=10"]);
    assert!(
        e.contains("--set model.inducing=10: unknown key model.inducing"),
        "{e}"
    );
    assert!(e.contains("model.kind = \"gp\""), "{e}");
    // A linear model has no hidden layers.
    let e = config_error(&BASE.replace("kind = \"mlp\"", "kind = \"linear\""), &[]);
    assert!(e.contains("unknown field `hidden`"), "{e}");
    assert!(e.contains("model.kind = \"mlp\""), "{e}");
    // A family that does not exist is named.
    let e = config_error(&BASE.replace("kind = \"mlp\"", "kind = \"forest\""), &[]);
    assert!(e.contains("model.kind") && e.contains("forest"), "{e}");
}

#[test]
fn kind_defaults_to_mlp_and_every_family_parses() {
    let c = parse(&BASE.replace("kind = \"mlp\"\n", ""), &[]).unwrap();
    assert_eq!(c.model.kind(), ModelKind::Mlp);
    assert_eq!(c.model.mlp().unwrap().hidden, [8]);
    let gp = BASE.replace(
        "kind = \"mlp\"\nhidden = [8]",
        "kind = \"gp\"\ninducing = 5",
    );
    let ModelConfig::Gp(g) = parse(&gp, &[]).unwrap().model else {
        panic!("a GP");
    };
    assert_eq!(g.inducing, 5);
    let linear = BASE.replace("kind = \"mlp\"\nhidden = [8]", "kind = \"linear\"");
    assert_eq!(parse(&linear, &[]).unwrap().model.kind(), ModelKind::Linear);
}

#[test]
fn switching_the_family_by_an_override_drops_the_old_keys() {
    let c = parse(BASE, &["model.kind=gp", "model.inducing=4"]).unwrap();
    let ModelConfig::Gp(g) = &c.model else {
        panic!("a GP: {:?}", c.model);
    };
    assert_eq!(g.inducing, 4);
    // Setting the same family keeps its keys; a key set after the switch must be the new family's.
    let same = parse(BASE, &["model.kind=mlp"]).unwrap();
    assert_eq!(same.model.mlp().unwrap().hidden, [8]);
    let e = parse(BASE, &["model.kind=linear", "model.hidden=[4]"]).unwrap_err();
    assert!(
        e.contains("--set model.hidden=[4]") && e.contains("hidden"),
        "{e}"
    );
    // Heads belong to the MLP and GP families; a joint MLP's layers are no GP's value head, so
    // the switch drops them.
    let e = parse(BASE, &["model.kind=linear", "model.heads=split"]).unwrap_err();
    assert!(e.contains("heads"), "{e}");
    let ModelConfig::Gp(g) = parse(BASE, &["model.kind=gp"]).unwrap().model else {
        panic!("a GP");
    };
    assert_eq!((g.heads, g.hidden), (VrHeads::Joint, None));
    assert_eq!(
        parse(BASE, &["model.heads=split"]).unwrap().model.heads(),
        VrHeads::Split
    );
}

#[test]
fn the_resolved_config_of_a_run_lists_only_its_family() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let out = tmp.path().join("run");
    train(&config, &out, &[]);
    let resolved = read(&out.join("config.toml"));
    let model = resolved
        .split("[model]")
        .nth(1)
        .and_then(|rest| rest.split("\n[").next())
        .expect("a [model] section");
    for key in [
        "kind",
        "heads",
        "hidden",
        "activation",
        "normalize_features",
    ] {
        assert!(model.contains(&format!("{key} = ")), "{key} in {model}");
    }
    for foreign in ModelKind::Gp.keys() {
        if !ModelKind::Mlp.keys().contains(foreign) {
            assert!(
                !model.contains(&format!("{foreign} = ")),
                "{foreign} in {model}"
            );
        }
    }
    // And it reads back as the same config.
    let again = ExperimentConfig::load(&out.join("config.toml"), &[]).unwrap();
    assert_eq!(again.model, parse(BASE, &[]).unwrap().model);
}

#[test]
fn every_mlp_default_is_the_librarys() {
    // One default per key: `fairl train`'s [model] without hidden or activation takes the VR
    // function library's (tanh, the paper's activation, and two layers of 64).
    let bare = BASE.replace("hidden = [8]\n", "");
    let c = parse(&bare, &[]).unwrap();
    let mlp = c.model.mlp().unwrap();
    let library = fairl_trainer::fairl_model::vr::MlpVrConfig::new(3);
    assert_eq!(mlp.activation, library.activation);
    assert_eq!(mlp.activation.name(), "tanh");
    assert_eq!(mlp.hidden, library.hidden);
}

#[test]
fn the_device_is_a_name_of_the_known_devices() {
    let e = parse(BASE, &["backend.device=gpu"]).unwrap_err();
    assert!(
        e.contains("backend.device=gpu") && e.contains("flex") && e.contains("wgpu"),
        "{e}"
    );
    let flex = parse(BASE, &["backend.device=ndarray"]).unwrap();
    assert_eq!(flex.backend.device.name(), "ndarray");
    // A device this build lacks parses, and is refused naming the feature to build with.
    if !cfg!(feature = "wgpu") {
        let e = parse(BASE, &["backend.device=wgpu"]).unwrap_err();
        assert!(
            e.contains("backend.device") && e.contains("--features wgpu"),
            "{e}"
        );
    }
}
