//! `configs/cop.toml`: how to read the recordings, the grid, and how each segment's reward is
//! learned. Unknown keys are refused; every key has a default.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use fairl_trainer::config::{
    BackendConfig, BatchSize, DataConfig, EarlyStoppingConfig, ExperimentConfig, IrlConfig,
    ModelConfig, ModelKind, OptimizerKind,
};
use fairl_trainer::error::TrainError;
use fairl_trainer::overrides;

/// The whole clinical-pipeline configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CopConfig {
    /// `[input]`: the columns of the recordings.
    #[serde(default)]
    pub input: InputConfig,
    /// `[grid]`: the discretisation into the pose MDP.
    #[serde(default)]
    pub grid: GridConfig,
    /// `[model]`: the VR function of every segment, as in `fairl train` (the same keys and
    /// families), with the clinical defaults [`COP_MODEL_DEFAULTS`] for an MLP.
    #[serde(default = "cop_model")]
    pub model: ModelConfig,
    /// Backup, motion model and discount, as in `fairl train` (`gamma` defaults to 0.9 here).
    #[serde(default)]
    pub irl: IrlConfig,
    /// `[train]`: the optimisation of every segment.
    #[serde(default)]
    pub train: CopTrainConfig,
    /// `[backend]`: device and threads, as in `fairl train`.
    #[serde(default)]
    pub backend: BackendConfig,
    /// `[plot]`: the SVG plots.
    #[serde(default)]
    pub plot: PlotConfig,
}

impl Default for CopConfig {
    fn default() -> Self {
        Self {
            input: InputConfig::default(),
            grid: GridConfig::default(),
            model: cop_model(),
            irl: IrlConfig::default(),
            train: CopTrainConfig::default(),
            backend: BackendConfig::default(),
            plot: PlotConfig::default(),
        }
    }
}

/// `[input]`: the columns of a force-plate export.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputConfig {
    /// Time column (seconds or any unit; it must never decrease within a session).
    pub time: String,
    /// COP columns (ignored when `[input.plate]` is given).
    pub x: String,
    /// The y COP column (ignored, like `x`, when `[input.plate]` is given).
    pub y: String,
    /// Instruction label column; an empty cell means no instruction is in force.
    pub instruction: String,
    /// Session id column; when unset, each file is one session named after the file (`1u.csv`
    /// is session `1u`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub session: Option<String>,
    /// Field delimiter (one ASCII character).
    pub delimiter: String,
    /// Lines before the header to skip (the preamble some plate software writes).
    pub skip_lines: usize,
    /// Which signed COP axis points to the patient's right and which forwards.
    pub right: Axis,
    /// The signed COP axis that points forwards (see `right`).
    pub forward: Axis,
    /// Extra labels: `"links" = "left"`; the value `"none"` ignores a label (no instruction).
    /// Built in: case, `-`/`_`/space, word order of diagonals, front/top/back/bottom,
    /// centre/center/home.
    pub aliases: BTreeMap<String, String>,
    /// Raw plate columns to compute the COP from, instead of `x` and `y`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plate: Option<PlateConfig>,
}

impl Default for InputConfig {
    fn default() -> Self {
        Self {
            time: "time".into(),
            x: "x".into(),
            y: "y".into(),
            instruction: "instruction".into(),
            session: None,
            delimiter: ",".into(),
            skip_lines: 0,
            right: Axis::PlusX,
            forward: Axis::PlusY,
            aliases: BTreeMap::new(),
            plate: None,
        }
    }
}

/// A signed COP axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Axis {
    /// `"+x"`: the export's x axis as it is.
    #[serde(rename = "+x")]
    PlusX,
    /// `"-x"`: the export's x axis reversed.
    #[serde(rename = "-x")]
    MinusX,
    /// `"+y"`: the export's y axis as it is.
    #[serde(rename = "+y")]
    PlusY,
    /// `"-y"`: the export's y axis reversed.
    #[serde(rename = "-y")]
    MinusY,
}

impl Axis {
    /// The component of COP point (x, y) along this axis.
    pub fn pick(&self, x: f64, y: f64) -> f64 {
        match self {
            Axis::PlusX => x,
            Axis::MinusX => -x,
            Axis::PlusY => y,
            Axis::MinusY => -y,
        }
    }
    fn is_x(&self) -> bool {
        matches!(self, Axis::PlusX | Axis::MinusX)
    }
}

/// `[input.plate]`: COP from forces and moments, x = (-h Fx - My) / Fz, y = (h Fy + Mx) / Fz.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlateConfig {
    /// Column of the force Fx.
    pub fx: String,
    /// Column of the force Fy.
    pub fy: String,
    /// Column of the vertical force Fz.
    pub fz: String,
    /// Column of the moment Mx.
    pub mx: String,
    /// Column of the moment My.
    pub my: String,
    /// Height h of the contact surface above the plate's origin, in the moments' length unit.
    pub height: f64,
    /// A row whose |Fz| is at or below this is an error (nobody on the plate: the COP is undefined).
    pub min_fz: f64,
}

impl Default for PlateConfig {
    fn default() -> Self {
        Self {
            fx: "Fx".into(),
            fy: "Fy".into(),
            fz: "Fz".into(),
            mx: "Mx".into(),
            my: "My".into(),
            height: 0.0,
            min_fz: 0.0,
        }
    }
}

/// `[grid]`: the discretisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridConfig {
    /// Cells per side G: G x G x 8 states.
    pub size: usize,
    /// `"all"` (one square box around every file's COP, so sessions are comparable),
    /// `"session"` (a box per session) or `[right_min, right_max, forward_min, forward_max]`
    /// in COP units of the patient frame (points outside are clamped, with a warning).
    pub bounds: Bounds,
    /// Share of the data range added on each side of a box taken from the data.
    pub margin: f64,
    /// Width (in the time column's unit) of the centred moving average applied to the COP
    /// before discretising, so that noise on a cell border makes no moves; 0 = none.
    pub smoothing: f64,
    /// Where `origin` points to: `"start"` (each session's first sample), `"grid"` (the box's
    /// centre), `"zero"` (COP (0, 0)) or `[right, forward]` in COP units.
    pub centre: Centre,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            size: 100,
            bounds: Bounds::Named("all".into()),
            margin: 0.05,
            smoothing: 0.05,
            centre: Centre::Named("start".into()),
        }
    }
}

/// See [`GridConfig::bounds`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Bounds {
    /// `"all"` or `"session"`: a square box taken from the data.
    Named(String),
    /// `[right_min, right_max, forward_min, forward_max]` in COP units.
    Fixed([f64; 4]),
}

/// See [`GridConfig::centre`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Centre {
    /// `"start"`, `"grid"` or `"zero"`.
    Named(String),
    /// `[right, forward]` in COP units.
    Fixed([f64; 2]),
}

/// The clinical defaults of `[model]` (the paper: an MLP [100, 50, 25], with the tanh that is
/// every MLP's default), layered under the user's `[model]` table when its family is `mlp`: every
/// other key and family is `fairl train`'s.
pub const COP_MODEL_DEFAULTS: &str = "hidden = [100, 50, 25]\n";

/// `[model]` when the file has none: [`COP_MODEL_DEFAULTS`] on `fairl train`'s MLP.
pub fn cop_model() -> ModelConfig {
    let mut table = toml::Table::new();
    layer_model_defaults(&mut table);
    table
        .remove("model")
        .expect("layered")
        .try_into()
        .expect("the clinical model defaults parse")
}

/// Fills the keys of [`COP_MODEL_DEFAULTS`] that `config`'s `[model]` lacks, when that model is
/// an MLP (`kind` absent or `"mlp"`).
fn layer_model_defaults(config: &mut toml::Table) {
    let model = config
        .entry("model")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let Some(model) = model.as_table_mut() else {
        return; // not a table: the parse names the key
    };
    if ModelKind::of_table(model) != Some(ModelKind::Mlp) {
        return;
    }
    let defaults: toml::Table = toml::from_str(COP_MODEL_DEFAULTS).expect("valid TOML");
    for (key, value) in defaults {
        model.entry(key).or_insert(value);
    }
}

/// `[train]`: the same for every segment, so that sessions are compared from the same initial
/// parameters (`seed`) and the same number of iterations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CopTrainConfig {
    /// Passes over a segment's pairs; with the default full batch, one pass is one gradient step.
    pub iterations: usize,
    /// Step size of the optimiser.
    pub learning_rate: f64,
    /// The gradient optimiser, `adam` (the default) or `sgd`.
    pub optimizer: OptimizerKind,
    /// Pairs per gradient step: `"all"` (the default: every pair of the segment, full batch) or
    /// a number.
    pub batch_size: BatchSize,
    /// L2 penalty on the parameters.
    pub weight_decay: f64,
    /// Largest gradient norm; no clipping when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grad_clip: Option<f64>,
    /// Seed of the initial parameters, shared by every segment.
    pub seed: u64,
    /// Segments with fewer (state, action) pairs are skipped with a warning.
    pub min_pairs: usize,
}

impl Default for CopTrainConfig {
    fn default() -> Self {
        Self {
            iterations: 10_000,
            learning_rate: 1e-5,
            optimizer: OptimizerKind::Adam,
            batch_size: BatchSize::All,
            weight_decay: 0.0,
            grad_clip: None,
            seed: 0,
            min_pairs: 10,
        }
    }
}

/// `[plot]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlotConfig {
    /// Write the SVG plots.
    pub enabled: bool,
    /// Largest number of heat-map cells per side in the reward plots (blocks are averaged), which
    /// bounds the size of the SVG files.
    pub max_cells: usize,
}

impl Default for PlotConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            max_cells: 40,
        }
    }
}

/// Discount of the pose MDP when `[irl] gamma` is not set: fairl's one default.
pub const DEFAULT_GAMMA: f64 = fairl_mdp::DEFAULT_GAMMA;

impl CopConfig {
    /// Reads `path`, applies `--set` overrides and validates.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, TrainError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        Self::parse(&text, path, overrides)
    }

    /// Parses `text` (from `origin`, named in errors), applies overrides and validates.
    pub fn parse(text: &str, origin: &Path, overrides: &[String]) -> Result<Self, TrainError> {
        let err = |message: String| TrainError::Config {
            file: origin.to_path_buf(),
            message,
        };
        let config: CopConfig = overrides::parse_document(text, overrides, layer_model_defaults)
            .map_err(|e| err(e.0))?;
        config.validate().map_err(|e| err(e.0))?;
        Ok(config)
    }

    /// Range and consistency checks; the message names the key.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let i = &self.input;
        if i.delimiter.len() != 1 || !i.delimiter.is_ascii() {
            return Err(invalid!(
                "input.delimiter = {:?} must be one ASCII character",
                i.delimiter
            ));
        }
        if i.right.is_x() == i.forward.is_x() {
            return Err("input.right and input.forward must use different COP axes".into());
        }
        for (alias, target) in &i.aliases {
            if !is_ignored(target)
                && fairl_mdp::env::pose::Instruction::parse_label(target).is_none()
            {
                return Err(invalid!(
                    "input.aliases.{alias:?} = {target:?} is not an instruction (or \"none\")"
                ));
            }
        }
        if let Some(p) = &i.plate {
            if !(p.height.is_finite() && p.min_fz >= 0.0 && p.min_fz.is_finite()) {
                return Err("input.plate: height must be finite and min_fz >= 0".into());
            }
        }
        let g = &self.grid;
        fairl_mdp::env::pose::PoseMdp::new(g.size).map_err(|e| invalid!("grid.size: {e}"))?;
        match &g.bounds {
            Bounds::Named(n) if n == "all" || n == "session" => {}
            Bounds::Named(n) => {
                return Err(invalid!(
                    "grid.bounds = {n:?}: expected \"all\", \"session\" or [right_min, right_max, forward_min, forward_max]"
                ))
            }
            Bounds::Fixed(b) => {
                if b.iter().any(|v| !v.is_finite()) || b[0] >= b[1] || b[2] >= b[3] {
                    return Err(invalid!(
                        "grid.bounds = {b:?} must be finite with min < max on both axes"
                    ));
                }
            }
        }
        if !(g.smoothing >= 0.0 && g.smoothing.is_finite()) {
            return Err(invalid!("grid.smoothing = {} must be >= 0", g.smoothing));
        }
        if !(0.0..=1.0).contains(&g.margin) {
            return Err(invalid!("grid.margin = {} must lie in [0, 1]", g.margin));
        }
        match &g.centre {
            Centre::Named(n) if ["start", "grid", "zero"].contains(&n.as_str()) => {}
            Centre::Named(n) => {
                return Err(invalid!(
                "grid.centre = {n:?}: expected \"start\", \"grid\", \"zero\" or [right, forward]"
            ))
            }
            Centre::Fixed(c) if c.iter().any(|v| !v.is_finite()) => {
                return Err("grid.centre must be finite".into())
            }
            Centre::Fixed(_) => {}
        }
        if self.train.iterations == 0 {
            return Err("train.iterations must be at least 1".into());
        }
        if self.train.min_pairs == 0 {
            return Err("train.min_pairs must be at least 1".into());
        }
        if self.plot.max_cells < 2 {
            return Err("plot.max_cells must be at least 2".into());
        }
        // The per-segment experiment checks the rest (learning rate, model, operators, device).
        self.experiment(Path::new("data"))
            .map(|_| ())
            .map_err(|e| match e {
                TrainError::Config { message, .. } => InvalidSetting(message),
                other => InvalidSetting(other.to_string()),
            })
    }

    /// The discount of the pose MDP.
    pub fn gamma(&self) -> f64 {
        self.irl.gamma.unwrap_or(DEFAULT_GAMMA)
    }

    /// The `fairl train` experiment of one segment whose dataset is `data_dir`:
    /// no validation split, no early stopping, one checkpoint at the end, the shared seed.
    pub fn experiment(&self, data_dir: &Path) -> Result<ExperimentConfig, TrainError> {
        let t = &self.train;
        // Every section of an experiment has a serde default: starting from an empty document
        // keeps this independent of sections and keys added to `fairl train` later.
        let mut config: ExperimentConfig = toml::from_str("").expect("an empty experiment parses");
        config.data = DataConfig {
            dir: Some(PathBuf::from(data_dir)),
            ..Default::default()
        };
        config.model = self.model.clone();
        config.irl = IrlConfig {
            gamma: Some(self.gamma()),
            ..self.irl.clone()
        };
        // Field by field, so that keys added to `[train]` later keep their defaults.
        let train = &mut config.train;
        train.optimizer = t.optimizer;
        train.learning_rate = t.learning_rate;
        train.batch_size = t.batch_size;
        train.epochs = t.iterations;
        train.validation_fraction = 0.0;
        train.early_stopping = EarlyStoppingConfig {
            patience: 0,
            min_delta: 0.0,
            restore_best: false,
            folds: 0,
            ..EarlyStoppingConfig::default()
        };
        train.weight_decay = t.weight_decay;
        train.grad_clip = t.grad_clip;
        // One checkpoint, at the end: the loop saves on the last epoch anyway.
        train.checkpoint_every = t.iterations.max(1);
        train.checkpoint_seconds = 0.0;
        train.keep_checkpoints = 1;
        // There is no ground truth; the scores are computed afterwards.
        train.ground_truth_every = 0;
        train.evd = false;
        // The scores read reward.csv; Q of 80,000 states x 8 actions would be 13 MB per segment.
        train.write_q = false;
        train.seed = t.seed;
        config.backend = self.backend.clone();
        config.validate().map_err(|e| TrainError::Config {
            file: PathBuf::from("[train]"),
            message: e.0,
        })?;
        Ok(config)
    }

    /// The resolved configuration as TOML (every default written out).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a CopConfig always serialises")
    }
}

/// Whether an alias target means "no instruction".
pub fn is_ignored(target: &str) -> bool {
    matches!(
        target.trim().to_lowercase().as_str(),
        "none" | "ignore" | ""
    )
}
