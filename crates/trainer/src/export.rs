//! `fairl export`: the VR function of a finished MLP or linear run as safetensors, evaluable
//! without fairl.
//!
//! Tensors (f32, row-major): `layer{i}.weight` `[in, out]` and `layer{i}.bias` `[out]` for
//! i = 0..L, the last layer giving one value, so f(x) = L_L(act(... act(L_0(z)))); split heads
//! store `reward.layer{i}.*` and `value.layer{i}.*` with f = r + gamma V. When the run scales
//! any column (`model.normalize_features`, `model.coordinate_span`), `feature_mean` and
//! `feature_std` `[d]` give z = (x - mean) / std; otherwise z = x. Metadata: `kind` (mlp | linear), `heads` (joint | split), `activation`,
//! `hidden` (a JSON list), `reward_hidden` (split heads whose reward head differs), `gamma` (split heads), `features` (the column names, comma-joined),
//! `reward_inputs` (split heads with `model.value_coordinates`: the reward head reads the first
//! `reward_inputs` columns of z, the value head all of them; the last two are the cell's `grid_x`
//! and `grid_y`).
//!
//! An ensemble (`train.ensemble = n`) stores each member's tensors as above behind `member{i}.`
//! (i = 0..n) and the metadata `ensemble = n`: its f is the members' mean.

use std::collections::HashMap;
use std::path::Path;

use fairl_model::vr::dense::{DenseNet, DenseVr};
use fairl_model::VrFunction;
use safetensors::tensor::{Dtype, TensorView};

use crate::config::ModelKind;
use crate::error::TrainError;
use crate::evaluate::{open_finished, FinishedRun};
use crate::output::write_atomic;

/// Writes the VR function of the finished run `run_dir` to `out` (atomically).
pub fn export_safetensors(run_dir: &Path, out: &Path) -> Result<(), TrainError> {
    let FinishedRun {
        run: opened,
        model,
        session,
    } = open_finished(run_dir, None)?;
    // The session's model config has the run's fallbacks applied (no cell coordinates for the
    // value head of a run on a dataset without a grid).
    let model_config = session.config.model.clone();
    // An ensemble is exported member by member, `member{i}.` before each member's names.
    let members: Vec<&VrFunction> = match &model {
        VrFunction::Ensemble(e) => e.members().iter().collect(),
        single => vec![single],
    };
    let denses = members
        .iter()
        .map(|m| m.dense())
        .collect::<Option<Vec<DenseVr>>>()
        .ok_or_else(|| {
            TrainError::Invalid(format!(
                "{}: a GP run cannot be exported as layers, joint or split (its f, or its \
                 reward head, is a kernel expansion over the inducing states); export an MLP or \
                 linear run",
                run_dir.display()
            ))
        })?;
    // (name, shape, values): serialised below.
    let mut tensors: Vec<(String, Vec<usize>, Vec<f32>)> = Vec::new();
    let mut net = |prefix: &str, net: &DenseNet| {
        for (i, layer) in net.layers.iter().enumerate() {
            tensors.push((
                format!("{prefix}layer{i}.weight"),
                vec![layer.d_in, layer.d_out],
                layer.weight.clone(),
            ));
            tensors.push((
                format!("{prefix}layer{i}.bias"),
                vec![layer.d_out],
                layer.bias.clone(),
            ));
        }
    };
    for (i, dense) in denses.iter().enumerate() {
        let member = if denses.len() > 1 {
            format!("member{i}.")
        } else {
            String::new()
        };
        match dense {
            DenseVr::Single(n) => net(&member, n),
            DenseVr::Split { reward, value, .. } => {
                net(&format!("{member}reward."), reward);
                net(&format!("{member}value."), value);
            }
        }
    }
    // Every member has the first's family, heads, activation and discount.
    let mut metadata = HashMap::new();
    let (heads, activation) = match &denses[0] {
        DenseVr::Single(n) => ("joint", n.activation),
        DenseVr::Split { reward, gamma, .. } => {
            metadata.insert("gamma".to_string(), gamma.to_string());
            ("split", reward.activation)
        }
    };
    if denses.len() > 1 {
        metadata.insert("ensemble".to_string(), denses.len().to_string());
    }
    if !opened.scaling.is_identity() {
        let d = opened.scaling.mean.len();
        tensors.push(("feature_mean".into(), vec![d], opened.scaling.mean.clone()));
        tensors.push(("feature_std".into(), vec![d], opened.scaling.std.clone()));
    }
    let kind = match model_config.kind() {
        ModelKind::Linear => "linear",
        _ => "mlp",
    };
    metadata.insert("kind".into(), kind.into());
    metadata.insert("heads".into(), heads.into());
    metadata.insert(
        "activation".into(),
        activation.map_or("none", |a| a.name()).into(),
    );
    let mlp = model_config.mlp();
    let hidden = mlp.map_or_else(Vec::new, |m| m.hidden.clone());
    metadata.insert(
        "hidden".into(),
        serde_json::to_string(&hidden).expect("a list of sizes serialises"),
    );
    if let Some(reward_hidden) = mlp.and_then(|m| m.reward_hidden.as_ref()) {
        metadata.insert(
            "reward_hidden".into(),
            serde_json::to_string(reward_hidden).expect("a list of sizes serialises"),
        );
    }
    if model_config.value_coordinates() {
        let inputs = opened.scaling.names.len() - crate::data::COORDINATE_COLUMNS.len();
        metadata.insert("reward_inputs".into(), inputs.to_string());
    }
    metadata.insert("features".into(), opened.scaling.names.join(","));
    for (name, shape, values) in &tensors {
        if shape.iter().product::<usize>() != values.len() {
            return Err(TrainError::Invalid(format!(
                "{name}: {} values for shape {shape:?}",
                values.len()
            )));
        }
    }
    let bytes: Vec<Vec<u8>> = tensors
        .iter()
        .map(|(_, _, v)| v.iter().flat_map(|x| x.to_le_bytes()).collect())
        .collect();
    let views = tensors
        .iter()
        .zip(&bytes)
        .map(|((name, shape, _), b)| {
            TensorView::new(Dtype::F32, shape.clone(), b).map(|view| (name.clone(), view))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| TrainError::Invalid(format!("safetensors: {e}")))?;
    let file = safetensors::tensor::serialize(views, Some(metadata))
        .map_err(|e| TrainError::Invalid(format!("safetensors: {e}")))?;
    write_atomic(out, &file)
}
