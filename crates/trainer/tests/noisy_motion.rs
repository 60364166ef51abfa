//! `irl.motion = "noisy-boltzmann-q"` with `irl.noise`: accepted by FAIRL, written to the resolved
//! config, refused where it does not apply with a message naming the keys.

mod common;

use common::{config_error, read, train, write_config};

/// The shared small MLP config (36 states, 3 epochs).
const BASE: &str = common::SMALL_MLP;

#[test]
fn fairl_trains_with_the_noisy_motion_and_records_its_noise() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), BASE);
    let noisy = train(
        &config,
        &tmp.path().join("noisy"),
        &["irl.motion=noisy-boltzmann-q", "irl.noise=0.3"],
    );
    assert_eq!(noisy.motion, "noisy-boltzmann-q(b=1, noise=0.3)");
    assert!(noisy.valid_nll.is_finite() && noisy.train_nll.is_finite());
    let resolved = read(&tmp.path().join("noisy/config.toml"));
    assert!(
        resolved.contains("motion = \"noisy-boltzmann-q\""),
        "{resolved}"
    );
    assert!(resolved.contains("noise = 0.3"), "{resolved}");

    // Without noise the key stays out of the resolved config (older run directories have none),
    // and the training NLL differs from the noisy run's: the likelihood is not the same.
    let plain = train(&config, &tmp.path().join("plain"), &[]);
    let resolved = read(&tmp.path().join("plain/config.toml"));
    assert!(!resolved.contains("noise"), "{resolved}");
    assert!((plain.train_nll - noisy.train_nll).abs() > 1e-4);

    // noise = 0 is plain Boltzmann: the same NLL to rounding.
    let zero = train(
        &config,
        &tmp.path().join("zero"),
        &["irl.motion=noisy-boltzmann-q", "irl.noise=0"],
    );
    assert!((plain.train_nll - zero.train_nll).abs() < 1e-5);
    assert!((plain.pearson.unwrap() - zero.pearson.unwrap()).abs() < 1e-4);
}

#[test]
fn a_noise_is_refused_where_it_does_not_apply() {
    let e = config_error(BASE, &["irl.noise=0.3"]);
    assert!(e.contains("irl.noise = 0.3"), "{e}");
    assert!(e.contains("noisy-boltzmann-q"), "{e}");
    assert!(e.contains("\"boltzmann-q\""), "{e}");

    let e = config_error(BASE, &["irl.motion=noisy-boltzmann-q", "irl.noise=1"]);
    assert!(e.contains("irl.motion"), "{e}");
    assert!(e.contains("noise in [0, 1), got 1"), "{e}");

    let bgi = "[method]\nname = \"bgi\"\n[irl]\nbackup = \"gsoft\"\nmotion = \"noisy-boltzmann-q\"\nnoise = 0.2\n";
    let linear = BASE.replace("kind = \"mlp\"\nhidden = [8]", "kind = \"linear\"");
    let e = config_error(&format!("{bgi}{linear}"), &[]);
    assert!(e.contains("irl.motion"), "{e}");
    assert!(e.contains("boltzmann-q"), "{e}");
}
