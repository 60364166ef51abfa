//! `fairl generate ENV` with no settings writes the dataset of the environment's library default
//! (what `[data.generate] env = ENV` and `fairl.generate(ENV)` produce): one set of defaults, which
//! the command's flags take rather than repeat.

mod common;

use common::{ok, s};
use fairl_mdp::env::GenerateConfig;
use fairl_mdp::Dataset;

#[test]
fn every_environment_generates_its_library_default() {
    let tmp = tempfile::tempdir().unwrap();
    for env in ["objectworld", "gridworld", "terrain"] {
        let out = tmp.path().join(env);
        ok(&["generate", env, "--out", s(&out)]);
        let written = Dataset::read(&out).unwrap();
        let config: GenerateConfig = toml::from_str(&format!("env = \"{env}\"")).unwrap();
        assert_eq!(written, config.generate().unwrap(), "{env}");
        assert_eq!(written.mdp.gamma, fairl_mdp::DEFAULT_GAMMA, "{env}");
    }
}
