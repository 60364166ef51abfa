//! The experiment configuration: one TOML file (plus `--set` overrides) is a complete,
//! reproducible experiment. Unknown keys are refused.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use std::path::PathBuf;

pub use fairl_mdp::env::GenerateConfig;
use fairl_mdp::{Backup, MotionModel};
use serde::{Deserialize, Serialize};

pub use crate::batch_size::BatchSize;
pub use crate::early_stopping::{
    EarlyStoppingConfig, FoldBy, PlannedTemperature, SelectionObjective,
};
pub use crate::model_config::{GpConfig, LinearConfig, MlpConfig, ModelConfig, ModelKind, VrHeads};

/// The whole experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Required in practice; defaulted so that a missing `[data]` gets the error of `validate`.
    #[serde(default)]
    pub data: DataConfig,
    /// `[model]`: the VR function family (for the baselines, the reward's) and its settings.
    #[serde(default)]
    pub model: ModelConfig,
    /// `[irl]`: the backup operator, the motion model, the discount and the split-head penalties.
    #[serde(default)]
    pub irl: IrlConfig,
    /// `[train]`: the optimiser, the epochs, the validation split, early stopping, checkpoints and
    /// the seed.
    #[serde(default)]
    pub train: TrainConfig,
    /// `[backend]`: the burn device and the CPU thread count.
    #[serde(default)]
    pub backend: BackendConfig,
    /// `[method]`: the IRL method; FAIRL when absent.
    #[serde(default)]
    pub method: MethodConfig,
}

/// `[method]`: which IRL method learns the reward.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MethodConfig {
    /// The method: `fairl` (default), `maxent`, `deep-maxent` or `bgi`.
    pub name: MethodName,
}

/// Where the demonstrations come from: a dataset directory or an inline generator.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataConfig {
    /// A dataset directory to read; a relative path is taken from the config file's folder. Give
    /// either this or `generate`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dir: Option<PathBuf>,
    /// `[data.generate]`: generate the dataset in memory instead of reading one. Give either this
    /// or `dir`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generate: Option<GenerateConfig>,
}

/// `[method] name`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MethodName {
    /// Li & Burdick's function-approximation IRL (this project's method).
    #[default]
    Fairl,
    /// MaxEnt IRL (Ziebart et al. 2008): a linear reward, visitation-frequency gradient.
    Maxent,
    /// Deep MaxEnt IRL (Wulfmeier et al. 2015): the MaxEnt gradient through an MLP reward.
    DeepMaxent,
    /// Bellman Gradient Iteration (Li & Burdick 2017): Boltzmann-Q likelihood, pnorm or gsoft.
    Bgi,
}

impl MethodName {
    /// The config spelling of `[method] name`: `fairl`, `maxent`, `deep-maxent` or `bgi`.
    pub fn as_str(&self) -> &'static str {
        match self {
            MethodName::Fairl => "fairl",
            MethodName::Maxent => "maxent",
            MethodName::DeepMaxent => "deep-maxent",
            MethodName::Bgi => "bgi",
        }
    }
}

impl std::str::FromStr for MethodName {
    type Err = InvalidSetting;
    /// Parses the config spelling (`fairl`, `maxent`, ...).
    fn from_str(s: &str) -> Result<Self, InvalidSetting> {
        use serde::de::value::{Error, StrDeserializer};
        MethodName::deserialize(StrDeserializer::<Error>::new(s))
            .map_err(|e| invalid!("method: {e}"))
    }
}

/// `irl.backup`: the backup operator's name (its parameter is `irl.k`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackupName {
    /// The hard max (the paper's default).
    Max,
    /// log-sum-exp, the soft backup of MaxEnt.
    Logsumexp,
    /// Generalised softmax with parameter k.
    Gsoft,
    /// The p-norm with p = k.
    Pnorm,
}

impl BackupName {
    /// The config spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            BackupName::Max => "max",
            BackupName::Logsumexp => "logsumexp",
            BackupName::Gsoft => "gsoft",
            BackupName::Pnorm => "pnorm",
        }
    }
}

/// `irl.motion`: the motion model's name (the confidence of Boltzmann-Q is `irl.confidence`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionName {
    /// Boltzmann on Q with confidence b (the paper's).
    BoltzmannQ,
    /// Boltzmann on Q mixed with uniformly random actions of share `irl.noise` (a departure).
    NoisyBoltzmannQ,
    /// MaxEnt's soft policy of the reward.
    MaxentReward,
    /// The linearly solvable MDP's policy of the value.
    LmdpValue,
}

impl MotionName {
    /// The config spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            MotionName::BoltzmannQ => "boltzmann-q",
            MotionName::NoisyBoltzmannQ => "noisy-boltzmann-q",
            MotionName::MaxentReward => "maxent-reward",
            MotionName::LmdpValue => "lmdp-value",
        }
    }
}

/// `[irl]`: the backup operator and the motion model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IrlConfig {
    /// max, logsumexp, gsoft or pnorm.
    pub backup: BackupName,
    /// Parameter of gsoft and pnorm.
    pub k: f64,
    /// boltzmann-q, noisy-boltzmann-q, maxent-reward or lmdp-value.
    pub motion: MotionName,
    /// Confidence b of boltzmann-q and noisy-boltzmann-q.
    pub confidence: f64,
    /// noisy-boltzmann-q: the demonstrator's share of uniformly random actions, in [0, 1);
    /// p(a|s) = (1 - noise) softmax_a(b Q)(a) + noise / A. Must stay 0 for the other motions.
    #[serde(skip_serializing_if = "is_zero")]
    pub noise: f64,
    /// The discount of the reward, the dataset's (`mdp.toml` `gamma`, the paper's R) when absent.
    /// For FAIRL with one network (`model.heads = "joint"`) it does not change training at all:
    /// the likelihood depends on f alone and the discount enters only R = f - gamma V. It is not
    /// identifiable from behaviour (every discount gives a reward that explains the same Q), so
    /// another value is a choice of which reward to report, not a fit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    /// Weight of the Bellman-consistency penalty of split heads (`model.heads = "split"`):
    /// `consistency * mean_s (V_head(s) - backup_a Q(s, a))^2` is added to the per-pair NLL.
    pub consistency: f64,
    /// The consistency penalty as a prior over this many pairs on smaller training sets (0, the
    /// default when absent: `consistency` at every size). On N < `consistency_pairs` training
    /// pairs the weight is `consistency * consistency_pairs / N`: against the summed NLL the
    /// penalty weighs what it weighs at `consistency_pairs` pairs, so with a few demonstrations
    /// V follows the backup of the reward more closely ([`crate::weight_decay::below`]);
    /// `summary.json` states the weight applied (`consistency`).
    #[serde(default)]
    pub consistency_pairs: usize,
    /// Candidates for `consistency`, chosen per dataset by the held-out NLL of the policy
    /// planned from each candidate's reward over k folds ([`crate::consistency_choice`]); empty
    /// (the default): `consistency` as given. Where the choice cannot run (an MDP of more than
    /// `train.early_stopping.planned_max_states` states, trips with destinations) the run keeps
    /// `consistency`, a fallback named in `summary.json`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub consistency_choices: Vec<f64>,
    /// Weight of a zero-mean Gaussian prior on the reward head of split heads:
    /// `reward_l2 * mean_s r(s)^2` over the same states as the consistency penalty.
    pub reward_l2: f64,
    /// States the penalty averages over at each gradient step: every state when the MDP has at
    /// most this many, otherwise this many drawn uniformly (seeded by train.seed and the step)
    /// with `consistency_at = "drawn"`.
    pub consistency_states: usize,
    /// Where the penalties run in an MDP of more than `consistency_states` states.
    pub consistency_at: ConsistencyAt,
    /// Split heads with destinations: a state with one available action and one certain
    /// successor (a road segment without a junction) takes its value from that successor
    /// exactly, V(s) = f(s'), instead of from the value head, so f on a successor unrolls the
    /// chain after it ([`fairl_model::chains`]). A departure from the paper, off by default.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub exact_single_exits: bool,
}

/// `irl.consistency_at`: the states of the split heads' penalties in an MDP of more than
/// `irl.consistency_states` states (a smaller one takes every state at every step either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ConsistencyAt {
    /// `irl.consistency_states` states drawn uniformly per step: the penalty reaches every state
    /// over the run, at the price of f on the drawn states' successors every step.
    #[default]
    Drawn,
    /// The minibatch's own distinct states, whose Q the likelihood has just computed: the
    /// penalty adds one value-head pass over them and nothing else, and it binds V where the
    /// demonstrations are.
    Batch,
    /// Both: the minibatch's states and `irl.consistency_states` drawn ones, one mean over all.
    BatchAndDrawn,
}

impl Default for IrlConfig {
    fn default() -> Self {
        Self {
            backup: BackupName::Max,
            k: fairl_mdp::operators::DEFAULT_K,
            motion: MotionName::BoltzmannQ,
            confidence: 1.0,
            noise: 0.0,
            gamma: None,
            consistency: 0.0,
            consistency_pairs: 0,
            consistency_choices: Vec::new(),
            reward_l2: 0.0,
            consistency_states: 1024,
            consistency_at: ConsistencyAt::Drawn,
            exact_single_exits: false,
        }
    }
}

impl IrlConfig {
    /// `irl.backup` with its parameter `irl.k`, parsed; an error when either is not accepted.
    pub fn backup(&self) -> Result<Backup, InvalidSetting> {
        Backup::from_name(self.backup.as_str(), self.k)
    }
    /// `irl.motion` with its confidence `irl.confidence` and noise `irl.noise`, parsed; an error
    /// when one is not accepted (a noise for a motion without one included).
    pub fn motion(&self) -> Result<MotionModel, InvalidSetting> {
        if self.noise != 0.0 && self.motion != MotionName::NoisyBoltzmannQ {
            return Err(invalid!(
                "irl.noise = {} applies to irl.motion = \"noisy-boltzmann-q\" only (got \"{}\"); \
                 remove it or change the motion",
                self.noise,
                self.motion.as_str()
            ));
        }
        MotionModel::from_name(self.motion.as_str(), self.confidence, self.noise)
    }
}

/// serde's skip test for a key whose default is 0 (older resolved configs lack it).
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// `train.optimizer`: the gradient optimiser.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OptimizerKind {
    /// Adam (the default).
    Adam,
    /// Stochastic gradient descent.
    Sgd,
}

/// `[train]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// The optimiser, `adam` (default) or `sgd`; either applies `weight_decay` and `grad_clip`.
    pub optimizer: OptimizerKind,
    /// Step size of the optimiser; must be positive.
    pub learning_rate: f64,
    /// Observed (state, action) pairs per gradient step: a number or `"all"`.
    pub batch_size: BatchSize,
    /// Most epochs to train (for FAIRL one pass over the training pairs in minibatches, for the
    /// baselines one full-batch gradient step); early stopping may end the run sooner.
    pub epochs: usize,
    /// Share of the trajectories held out for the validation NLL.
    pub validation_fraction: f64,
    /// `[train.early_stopping]`: patience, restoring the best epoch, cross-validated epoch count.
    pub early_stopping: EarlyStoppingConfig,
    /// L2 penalty on the parameters: the weight of a Gaussian prior against the mean NLL per
    /// pair, on a training set of at most `weight_decay_pairs` pairs.
    pub weight_decay: f64,
    /// Weight decay as a prior over this many pairs (0, the default: `weight_decay` at every
    /// size). The loss is a mean over the training pairs, so a fixed `weight_decay` is a prior
    /// whose weight grows with the data, N times `weight_decay` against the summed NLL; on a
    /// training set of N > `weight_decay_pairs` pairs the penalty is
    /// `weight_decay * weight_decay_pairs / N` instead, the same prior against the sum of N pairs
    /// as at `weight_decay_pairs`. A rule by the dataset's size (a fold model's or held-out
    /// split's N is its own training pairs); `summary.json` states the penalty applied
    /// ([`crate::weight_decay`]).
    #[serde(default)]
    pub weight_decay_pairs: usize,
    /// Where `weight_decay_pairs` scales the penalty: past it only (`"past-pairs"`, the
    /// default), or at every size (`"every-size"`: `weight_decay * weight_decay_pairs / N`
    /// below it too, a prior of fixed weight however few the pairs).
    #[serde(default)]
    pub weight_decay_rule: WeightDecayRule,
    /// Largest gradient norm; no clipping when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grad_clip: Option<f64>,
    /// Write a checkpoint every this many epochs (0: by time alone, `checkpoint_seconds`).
    pub checkpoint_every: usize,
    /// Also write a checkpoint when this many seconds have passed since the last one (0: by epoch
    /// count alone). The default (10 s, with `checkpoint_every = 0`) bounds both what a crash
    /// loses and what checkpoints cost: a small run spends most of its time writing them when
    /// they come every epoch. Either way a run also checkpoints at its last epoch and when
    /// interrupted, and a resumed run continues bit for bit from whichever checkpoint it finds.
    #[serde(default)]
    pub checkpoint_seconds: f64,
    /// Checkpoints kept besides the best one.
    pub keep_checkpoints: usize,
    /// Compute pearson every this many epochs when the dataset has a ground truth (0: only at
    /// the end), for `metrics.csv`. Reported, never used for stopping.
    pub ground_truth_every: usize,
    /// Also compute the expected value difference every this many epochs (0, the default: only
    /// at the end, in `summary.json`). Each one solves two MDPs: at 4,096 states one per epoch
    /// took 35 of a 116-second default run, against 64 s without any per-epoch metric.
    #[serde(default)]
    pub evd_every: usize,
    /// Also compute the expected value difference with the ground truth (it solves two MDPs,
    /// which dominates the cost on a million states); pearson is always computed.
    pub evd: bool,
    /// Write `q.csv` (one row per state and action) besides `reward.csv` and `value.csv`; a
    /// pose MDP's is 640,000 rows.
    pub write_q: bool,
    /// Seeds every random choice of the run: the validation split and cross-validation folds, the
    /// initial parameters, the minibatch order, the GP's supporting states and the consistency
    /// penalty's states.
    pub seed: u64,
    /// Models trained on the same data and averaged (a departure from the paper; 1: one model,
    /// the paper's). Member i starts from seed `train.seed + i` (its initial parameters,
    /// minibatch order and penalty states; the validation split and the folds are the run's),
    /// trains like a run of one model, with the cross-validated epoch count when there is one, and
    /// the reported VR function is the members' mean ([`fairl_model::vr::EnsembleVr`]). Costs
    /// `ensemble` trainings (besides the fold phase, which runs once); member 0 is the run of one
    /// model, members 1.. live in `RUN/members/<i>/`.
    pub ensemble: usize,
    /// From this many demonstrated (state, action) pairs on (0, the default: never), one model
    /// trains, its epoch count chosen on 20 % of the trajectories held out (restoring the best
    /// epoch), instead of `early_stopping.folds` and `ensemble`; named in `summary.json`
    /// ([`crate::fallback`]). Needs at least 10 trajectories. A rule by the dataset's size: the
    /// folds and members cost about ten trainings, which pays on small datasets and not on
    /// large ones.
    #[serde(default)]
    pub single_model_from_pairs: usize,
    /// Train the fold models of `early_stopping.folds`, and the members after the first of
    /// `ensemble`, as batched computations (true, the default): their parameters stacked on a
    /// member axis, one product per layer and one optimiser step for all of a stack
    /// ([`crate::stacked`], [`crate::member_stack`]). Every fold's and member's bits are those
    /// of its own training, so the outcome is the same either way (tested); false trains them
    /// side by side as separate trainings. Applies to FAIRL with MLP heads (joint or split)
    /// without `grad_clip`, without `irl.consistency_at = "batch-and-drawn"` and where the L2
    /// penalties and consistency weights agree (`weight_decay_pairs` and `irl.consistency_pairs`
    /// scale each fold's by its training pairs); the
    /// members also need no validation split (each member's early stopping would be its own)
    /// and at least two of them after the first. Otherwise they train apart. Stacked members
    /// checkpoint as their stack, in `RUN/members/stack-a-b/checkpoints/`.
    pub member_axis: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            optimizer: OptimizerKind::Adam,
            learning_rate: 0.01,
            batch_size: BatchSize::Pairs(400),
            epochs: 100,
            validation_fraction: 0.2,
            early_stopping: EarlyStoppingConfig::default(),
            weight_decay: 0.0,
            weight_decay_pairs: 0,
            weight_decay_rule: WeightDecayRule::PastPairs,
            grad_clip: None,
            checkpoint_every: 0,
            checkpoint_seconds: 10.0,
            keep_checkpoints: 2,
            ground_truth_every: 1,
            evd_every: 0,
            evd: true,
            write_q: true,
            seed: 0,
            ensemble: 1,
            single_model_from_pairs: 0,
            member_axis: true,
        }
    }
}

/// `train.weight_decay_rule`: the sizes at which `train.weight_decay_pairs` scales the L2 penalty
/// ([`crate::weight_decay`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WeightDecayRule {
    /// `weight_decay * weight_decay_pairs / N` on N > `weight_decay_pairs` pairs, `weight_decay`
    /// below (tuning round 17: the datasets the default was tuned on keep their penalty).
    #[default]
    PastPairs,
    /// `weight_decay * weight_decay_pairs / N` at every N: the same prior against the summed NLL
    /// at every dataset size, stronger than `weight_decay` on fewer pairs.
    EverySize,
}

/// `backend.device`: the burn device a run computes on. Every name parses in every build;
/// [`DeviceName::check_built`] refuses the ones this build lacks, naming the cargo feature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeviceName {
    /// burn's CPU backend (the default).
    Flex,
    /// burn's older CPU backend, kept for comparison.
    Ndarray,
    /// A GPU through wgpu (Vulkan, Metal, DX12); needs `--features wgpu`.
    Wgpu,
    /// An NVIDIA GPU through CUDA; needs `--features cuda`.
    Cuda,
}

/// `[backend]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BackendConfig {
    /// flex (default), ndarray; wgpu and cuda when built with those cargo features.
    pub device: DeviceName,
    /// Worker threads of the CPU backends; 0 = one per core.
    pub threads: usize,
}

impl Default for BackendConfig {
    fn default() -> Self {
        Self {
            device: DeviceName::Flex,
            threads: 0,
        }
    }
}

impl ExperimentConfig {
    /// The range and consistency checks of the sections themselves; the message names the key.
    /// [`ExperimentConfig::validate`] adds the method's and the backend's.
    pub fn validate_sections(&self) -> Result<(), InvalidSetting> {
        match (&self.data.dir, &self.data.generate) {
            (Some(_), Some(_)) => {
                return Err("[data]: give either `dir` or `[data.generate]`, not both".into())
            }
            (None, None) => {
                return Err("[data]: give `dir = \"DATASET\"` or a `[data.generate]` table".into())
            }
            _ => {}
        }
        if let Some(g) = &self.data.generate {
            g.validate().map_err(|e| invalid!("[data.generate]: {e}"))?;
        }
        self.model.validate()?;
        self.irl.backup().map_err(|e| invalid!("irl.backup: {e}"))?;
        self.irl.motion().map_err(|e| invalid!("irl.motion: {e}"))?;
        if let Some(g) = self.irl.gamma {
            if !(0.0..1.0).contains(&g) {
                return Err(invalid!("irl.gamma = {g} must lie in [0, 1)"));
            }
        }
        let t = &self.train;
        positive("train.learning_rate", t.learning_rate)?;
        if t.epochs == 0 {
            return Err("train.epochs must be at least 1".into());
        }
        if !(0.0..1.0).contains(&t.validation_fraction) {
            return Err(invalid!(
                "train.validation_fraction = {} must lie in [0, 1)",
                t.validation_fraction
            ));
        }
        if !(t.weight_decay >= 0.0 && t.weight_decay.is_finite()) {
            return Err(invalid!(
                "train.weight_decay = {} must be >= 0",
                t.weight_decay
            ));
        }
        if let Some(c) = t.grad_clip {
            positive("train.grad_clip", c)?;
        }
        if !(t.checkpoint_seconds >= 0.0 && t.checkpoint_seconds.is_finite()) {
            return Err(invalid!(
                "train.checkpoint_seconds = {} must be >= 0 (0: by train.checkpoint_every alone)",
                t.checkpoint_seconds
            ));
        }
        if t.ensemble == 0 {
            return Err("train.ensemble = 0 has no model; use 1 (one model) or more".into());
        }
        if t.early_stopping.objective == SelectionObjective::PlannedLikelihood {
            let boltzmann = matches!(
                self.irl.motion,
                MotionName::BoltzmannQ | MotionName::NoisyBoltzmannQ
            );
            if self.method.name != MethodName::Fairl || !boltzmann {
                return Err(invalid!(
                    "train.early_stopping.objective = \"planned-likelihood\" needs method.name = \
                     \"fairl\" and irl.motion = \"boltzmann-q\" or \"noisy-boltzmann-q\" (got \
                     \"{}\" and \"{}\"); use objective = \"likelihood\"",
                    self.method.name.as_str(),
                    self.irl.motion.as_str()
                ));
            }
        } else if t.early_stopping.planned_temperature != PlannedTemperature::Fixed
            && self.irl.consistency_choices.is_empty()
        {
            // irl.consistency_choices scores its candidates by the planned policy too.
            return Err(invalid!(
                "train.early_stopping.planned_temperature = \"fitted\" applies to objective = \
                 \"planned-likelihood\" or irl.consistency_choices only; set one of them or \
                 leave the temperature out"
            ));
        }
        if !(t.early_stopping.min_delta >= 0.0 && t.early_stopping.min_delta.is_finite()) {
            return Err("train.early_stopping.min_delta must be >= 0".into());
        }
        match t.early_stopping.folds {
            1 => {
                return Err(
                    "train.early_stopping.folds = 1 holds out every trajectory; use 0 \
                            (one validation split) or at least 2 folds"
                        .into(),
                )
            }
            k if k >= 2 && t.validation_fraction > 0.0 => {
                return Err(invalid!(
                    "train.early_stopping.folds = {k} trains the reported model on every \
                     trajectory; set train.validation_fraction = 0 (it is {})",
                    t.validation_fraction
                ))
            }
            _ => {}
        }
        Ok(())
    }

    /// The resolved configuration as TOML (every default written out).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("an ExperimentConfig always serialises")
    }
}

fn positive(key: &str, v: f64) -> Result<(), InvalidSetting> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(invalid!("{key} = {v} must be a positive number"))
    }
}
