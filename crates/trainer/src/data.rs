//! Loading the experiment's data and preparing what training needs from it.

use std::path::Path;

use burn::tensor::{Device, Tensor, TensorData};
use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use fairl_mdp::{Dataset, Demonstrations, Features, Step};
use serde::{Deserialize, Serialize};

use crate::config::DataConfig;
use crate::error::TrainError;
use crate::normalization::FeatureNormalization;

/// Reads `[data] dir` (relative paths are taken from `base`, the config file's folder) or runs the
/// `[data.generate]` generator. `dir_override` (the `--data` flag) wins over both.
pub fn load(
    config: &DataConfig,
    base: &Path,
    dir_override: Option<&Path>,
) -> Result<Dataset, TrainError> {
    if let Some(dir) = dir_override {
        return Ok(Dataset::read(dir)?);
    }
    match (&config.dir, &config.generate) {
        (Some(dir), _) => {
            let dir = if dir.is_relative() {
                base.join(dir)
            } else {
                dir.clone()
            };
            Ok(Dataset::read(&dir)?)
        }
        (None, Some(generate)) => Ok(generate.generate()?),
        (None, None) => Err(TrainError::Invalid(
            "[data] names neither `dir` nor `[data.generate]`".into(),
        )),
    }
}

/// Per-column feature scaling, saved with a run so that a learned VR function can be applied to
/// another MDP with the same feature space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureScaling {
    /// The feature column names, in order; features to scale must have exactly these.
    pub names: Vec<String>,
    /// Per column, the mean subtracted (0 without normalisation).
    pub mean: Vec<f32>,
    /// Per column, the standard deviation divided by after the mean is subtracted (1 without
    /// normalisation, and for a constant column).
    pub std: Vec<f32>,
}

impl FeatureScaling {
    /// Standardisation statistics of `features` for the columns `normalization` standardises,
    /// the identity (mean 0, std 1) for the others.
    pub fn fit(features: &Features, normalization: FeatureNormalization) -> Self {
        let fitted = normalization
            .standardizes()
            .then(|| features.column_stats());
        let stats: Vec<(f32, f32)> = (0..features.dim())
            .map(|j| match &fitted {
                Some(fitted) if normalization.standardizes_column(features, j) => fitted[j],
                _ => (0.0, 1.0),
            })
            .collect();
        Self {
            names: features.names().to_vec(),
            mean: stats.iter().map(|s| s.0).collect(),
            std: stats.iter().map(|s| s.1).collect(),
        }
    }

    /// The coordinate columns (the last two, [`COORDINATE_COLUMNS`]) read as x / (width - 1) and
    /// y / (height - 1) times `span` (`model.coordinate_span`), in place of their fitted scaling.
    pub fn span_coordinates(&mut self, [width, height]: [usize; 2], span: f64) {
        let d = self.names.len();
        for (j, side) in [(d - 2, width), (d - 1, height)] {
            self.mean[j] = 0.0;
            self.std[j] = (side.max(2) - 1) as f32 / span as f32;
        }
    }

    /// Whether this scaling changes nothing (every mean 0 and every standard deviation 1).
    pub fn is_identity(&self) -> bool {
        self.mean.iter().all(|&m| m == 0.0) && self.std.iter().all(|&s| s == 1.0)
    }

    /// `features` scaled; an error when the columns differ from the ones this was fitted on.
    pub fn apply(&self, features: &Features) -> Result<Features, TrainError> {
        if features.names() != self.names.as_slice() {
            return Err(TrainError::Invalid(feature_mismatch(
                features.names(),
                &self.names,
            )));
        }
        let stats: Vec<(f32, f32)> = self
            .mean
            .iter()
            .copied()
            .zip(self.std.iter().copied())
            .collect();
        Ok(features.standardised(&stats))
    }
}

/// The feature table as a `[states, dim]` tensor on `device`.
pub fn feature_tensor(features: &Features, device: &Device) -> Tensor<2> {
    Tensor::from_data(
        TensorData::new(
            features.data().to_vec(),
            [features.states(), features.dim()],
        ),
        device,
    )
}

/// The names of the columns that `model.value_coordinates` appends to the features.
pub const COORDINATE_COLUMNS: [&str; 2] = ["grid_x", "grid_y"];

/// Whether feature column `names` end with [`COORDINATE_COLUMNS`]: the columns of a run whose
/// value head reads each state's cell (its saved [`FeatureScaling`]'s names).
pub fn ends_with_coordinates(names: &[String]) -> bool {
    let n = COORDINATE_COLUMNS.len();
    names.len() >= n
        && names[names.len() - n..]
            .iter()
            .zip(COORDINATE_COLUMNS)
            .all(|(a, b)| a == b)
}

/// The first `k` columns of `features` (`k` <= its columns): what a reward head that does not
/// read the cell coordinates sees.
pub fn leading_columns(features: &Features, k: usize) -> Result<Features, InvalidSetting> {
    let d = features.dim();
    if k == 0 || k > d {
        return Err(invalid!("{k} leading columns of {d} feature columns"));
    }
    let names = features.names()[..k].to_vec();
    let data = (0..features.states())
        .flat_map(|s| features.row(s)[..k].iter().copied())
        .collect();
    Features::new(names, data).map_err(|e| invalid!("{e}"))
}

/// `features` with the columns `last` (by name, in that order) moved after the others
/// (`model.value_features`); an error naming a column the features lack.
pub fn with_columns_last(features: &Features, last: &[String]) -> Result<Features, TrainError> {
    let names = features.names();
    let mut order: Vec<usize> = (0..names.len())
        .filter(|&i| !last.contains(&names[i]))
        .collect();
    for name in last {
        let i = names.iter().position(|n| n == name).ok_or_else(|| {
            TrainError::Invalid(format!(
                "model.value_features names `{name}`, which is not a feature column (the \
                 columns are {})",
                names.join(", ")
            ))
        })?;
        order.push(i);
    }
    let data = (0..features.states())
        .flat_map(|s| order.iter().map(move |&i| features.row(s)[i]))
        .collect();
    let names = order.iter().map(|&i| names[i].clone()).collect();
    Features::new(names, data).map_err(|e| TrainError::Invalid(e.to_string()))
}

/// `features` with two more columns, [`COORDINATE_COLUMNS`]: each state's cell (x, y) on `grid`
/// (`[width, height]`, state index x + y * width). An error when the dataset has no grid, or
/// already has a column of either name.
pub fn with_grid_coordinates(
    features: &Features,
    grid: Option<[usize; 2]>,
) -> Result<Features, TrainError> {
    let Some([width, _]) = grid else {
        return Err(TrainError::Invalid(
            "model.value_coordinates = true needs a grid dataset (mdp.toml `grid = [width, \
             height]`), and this dataset has none"
                .into(),
        ));
    };
    if let Some(name) = features
        .names()
        .iter()
        .find(|n| COORDINATE_COLUMNS.contains(&n.as_str()))
    {
        return Err(TrainError::Invalid(format!(
            "model.value_coordinates = true appends the feature columns grid_x and grid_y, but \
             features.csv already has a column `{name}`: rename it or set \
             model.value_coordinates = false"
        )));
    }
    let d = features.dim();
    let mut names = features.names().to_vec();
    names.extend(COORDINATE_COLUMNS.iter().map(|n| n.to_string()));
    let mut data = Vec::with_capacity(features.states() * (d + 2));
    for s in 0..features.states() {
        data.extend_from_slice(features.row(s));
        data.extend_from_slice(&cell_coordinates(s, width));
    }
    Ok(Features::new(names, data)?)
}

/// The columns `COORDINATE_COLUMNS` (grid_x, grid_y) of `state` on a grid `width` cells wide, the
/// row-major numbering of every grid environment.
pub fn cell_coordinates(state: usize, width: usize) -> [f32; 2] {
    [(state % width) as f32, (state / width) as f32]
}

/// Every (state, action) pair of `demos`, in order.
pub fn pairs(demos: &Demonstrations) -> Vec<Step> {
    demos.pairs().collect()
}

/// Says how the dataset's feature columns `found` differ from the model's `trained`: the counts and
/// the first few differences, not every name (a discrete objectworld has dozens).
fn feature_mismatch(found: &[String], trained: &[String]) -> String {
    const SHOWN: usize = 3;
    let mut message = format!(
        "the dataset has {} feature columns, the model was trained on {}",
        found.len(),
        trained.len()
    );
    let differences: Vec<String> = (0..found.len().max(trained.len()))
        .filter(|&i| found.get(i) != trained.get(i))
        .map(|i| {
            let name = |v: Option<&String>| v.map_or("(none)".to_string(), |n| format!("`{n}`"));
            format!(
                "column {}: {} instead of {}",
                i + 1,
                name(found.get(i)),
                name(trained.get(i))
            )
        })
        .collect();
    message.push_str(&format!("; {} differ", differences.len()));
    for d in differences.iter().take(SHOWN) {
        message.push_str(&format!("\n  {d}"));
    }
    if differences.len() > SHOWN {
        message.push_str(&format!("\n  ... and {} more", differences.len() - SHOWN));
    }
    message.push_str("\nevaluate on a dataset generated with the same features (e.g. the same env and features flags)");
    message
}
