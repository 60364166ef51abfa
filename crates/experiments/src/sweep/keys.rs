//! The type and key checks a sweep's overrides get before any cell is built.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use fairl_trainer::config::ExperimentConfig;
use fairl_trainer::config::ModelKind;
use fairl_trainer::overrides;

/// Type and key checks of `overrides` on the base config: unknown keys and values of the wrong
/// type fail; the range and consistency checks need a whole cell and come later. So does the
/// check that every `[model]` key belongs to the cell's family: an axis of layer sizes is valid
/// beside a variant that makes the model an MLP, whatever the base's family.
pub(crate) fn check_keys(base: &toml::Table, overrides: &[String]) -> Result<(), InvalidSetting> {
    let mut table = base.clone();
    for o in overrides {
        overrides::apply(&mut table, o).map_err(|m| invalid!("{o}: {m}"))?;
    }
    if let Some(model) = table.get_mut("model").and_then(toml::Value::as_table_mut) {
        if let Some(kind) = ModelKind::of_table(model) {
            kind.drop_other_families_keys(model);
        }
    }
    toml::Value::Table(table)
        .try_into::<ExperimentConfig>()
        .map(|_| ())
        .map_err(|e| {
            let message = overrides::in_words(e.message().trim());
            invalid!("not a valid config key or value: {message}")
        })
}
