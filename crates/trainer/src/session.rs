//! Everything a training or evaluation pass needs, prepared once from a config and a dataset.

use burn::module::Module;
use burn::optim::decay::WeightDecayConfig;
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, ModuleOptimizer, SgdConfig};
use burn::tensor::{Device, Tensor};
use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use std::sync::Arc;

use fairl_mdp::{Backup, Dataset, Demonstrations, MotionModel, Step};
use fairl_model::batch::BatchBuilder;
use fairl_model::chains::SingleExits;
use fairl_model::vr::{GpVrConfig, LinearVrConfig, MlpVrConfig, SplitVrConfig};
use fairl_model::VrFunctionConfig;

use crate::config::{
    ExperimentConfig, GpConfig, MethodName, ModelConfig, OptimizerKind, TrainConfig, VrHeads,
};
use crate::consistency_plan::ConsistencyChoice;
use crate::data::{self, FeatureScaling};
use crate::error::TrainError;
use crate::fallback::Fallback;
use crate::folds::{self, Folds};
use crate::gp_config::GpMean;

/// A run's config and its dataset made ready for training: scaled features, the train/validation
/// split, operators, devices. Every layer below the run (the methods, the training loop, the
/// cross-validation, the benchmarks) reads the config from here.
pub struct Session {
    /// The validated config the session was made for, with the fallbacks of `fallbacks` applied
    /// (a value head without cell coordinates on a dataset without a grid).
    pub config: ExperimentConfig,
    /// The settings of the config that could not apply to the dataset, and what the session does
    /// instead ([`crate::fallback`]): reported in `summary.json`.
    pub fallbacks: Vec<Fallback>,
    /// The cross-validation's folds (`train.early_stopping.folds`) as they apply to the dataset;
    /// `None` without cross-validation.
    pub folds: Option<Folds>,
    /// The dataset, its features scaled with `scaling`.
    /// Shared by the sessions of one run's folds and members ([`Session::with_split`]): a
    /// million-state MDP is held once.
    pub dataset: Arc<Dataset>,
    /// The feature scaling applied: an existing run's, or one fitted on this dataset.
    pub scaling: FeatureScaling,
    /// The training trajectories (MaxEnt's objective needs whole trajectories) and their pairs.
    pub train_demos: Demonstrations,
    /// Every (state, action) pair of `train_demos`, in order.
    pub train_pairs: Vec<Step>,
    /// The held-out trajectories of early stopping (empty without validation) and their pairs.
    pub valid_demos: Demonstrations,
    /// Every (state, action) pair of `valid_demos`, in order.
    pub valid_pairs: Vec<Step>,
    /// The backup operator of `irl.backup` and `irl.k`.
    pub backup: Backup,
    /// The motion model of `irl.motion` and `irl.confidence`.
    pub motion: MotionModel,
    /// The discount of the reward: `irl.gamma`, or the dataset's.
    pub gamma: f64,
    /// The VR function of `[model]` for the dataset's features (for the GP, with supporting inputs
    /// chosen from the data where that succeeds; a checkpoint restores its own).
    pub vr_config: VrFunctionConfig,
    /// Inference device.
    pub device: Device,
    /// Training (autodiff) device.
    pub ad: Device,
    /// The `[backend] threads` that the session's work runs on ([`Session::in_pool`]).
    /// Shared by the sessions of one run's cross-validation folds ([`Session::with_split`]).
    pool: Arc<rayon::ThreadPool>,
    /// A fold of the cross-validation ([`crate::cross_validation`]): a phase without checkpoints
    /// that a resumed run repeats whole, so its held-out scores may carry state from epoch to
    /// epoch (the planned objective's warm-started solve, [`crate::planned`]).
    pub fold_phase: bool,
    /// The choice of `irl.consistency_choices` that set this session's `irl.consistency`
    /// ([`Session::with_consistency`]); `None` without one.
    pub consistency_choice: Option<ConsistencyChoice>,
    /// The MDP's single exits with `irl.exact_single_exits` ([`fairl_model::chains`]); `None`
    /// without.
    pub single_exits: Option<SingleExits>,
}

impl Session {
    /// Prepares `dataset` for `config`. `scaling` is the saved scaling of an existing run (resume,
    /// evaluate); a new run fits it on `dataset`.
    pub fn new(
        config: &ExperimentConfig,
        mut dataset: Dataset,
        scaling: Option<FeatureScaling>,
    ) -> Result<Self, TrainError> {
        if dataset.demos.has_goals() && !goals_supported(config.method.name) {
            return Err(TrainError::Invalid(format!(
                "demos.csv has a `goal` column (trips with destinations), which method.name = \
                 \"{}\" does not support: remove the column to learn from the pairs alone",
                config.method.name.as_str()
            )));
        }
        let goals = dataset.demos.has_goals();
        if goals && config.method.name == MethodName::Fairl {
            crate::goals::check_config(config)?;
        }
        if config.irl.exact_single_exits && !goals {
            return Err(TrainError::Invalid(
                "irl.exact_single_exits unrolls chains toward each trip's destination: it needs \
                 trips with destinations (demos.csv's goal column); remove it"
                    .into(),
            ));
        }
        let single_exits = config.irl.exact_single_exits.then(|| {
            let terminal = dataset.mdp.terminal_mask();
            SingleExits::new(&dataset.mdp.transitions, terminal.as_deref())
        });
        let scaling_given = scaling.is_some();
        let mut config = config.clone();
        let mut fallbacks = Vec::new();
        if config.model.value_coordinates() {
            // An existing run repeats its own choice, which its saved scaling records.
            let trained_on_cells = scaling
                .as_ref()
                .map(|s| data::ends_with_coordinates(&s.names));
            match (trained_on_cells, dataset.mdp.grid) {
                (Some(false), _) | (None, None) => {
                    config.model.disable_value_coordinates();
                    fallbacks.push(Fallback::value_head_on_features(scaling_given));
                }
                (Some(true), None) => {
                    return Err(TrainError::Invalid(
                        "this run's value head reads each state's cell (grid_x, grid_y), and \
                         this dataset has no grid (mdp.toml `grid = [width, height]`): use a \
                         grid dataset with the same features, or the reward head alone \
                         (Python: Run.reward_of(features))"
                            .into(),
                    ))
                }
                _ => {
                    dataset.features =
                        data::with_grid_coordinates(&dataset.features, dataset.mdp.grid)?;
                }
            }
        }
        if !config.model.value_features().is_empty() {
            let last = config.model.value_features().to_vec();
            if last.len() >= dataset.features.dim() {
                return Err(TrainError::Invalid(format!(
                    "model.value_features names {} of the {} feature columns: the reward head \
                     needs at least one",
                    last.len(),
                    dataset.features.dim()
                )));
            }
            dataset.features = data::with_columns_last(&dataset.features, &last)?;
        }
        fallbacks.extend(folds::single_model_rule(&mut config.train, &dataset.demos));
        let (folds, folds_fallback) = folds::plan(&config.train, &dataset.demos)?;
        fallbacks.extend(folds_fallback);
        let config = &config;
        let scaling = scaling.unwrap_or_else(|| {
            let mut scaling =
                FeatureScaling::fit(&dataset.features, config.model.normalize_features());
            let span = Some(config.model.coordinate_span()).filter(|&s| s > 0.0);
            if let (Some(span), Some(grid)) = (span, dataset.mdp.grid) {
                scaling.span_coordinates(grid, span);
            }
            scaling
        });
        dataset.features = scaling.apply(&dataset.features)?;
        let (train, valid) = dataset
            .demos
            .split(config.train.validation_fraction, config.train.seed);
        let train_pairs = data::pairs(&train);
        if train_pairs.is_empty() {
            return Err(TrainError::Invalid(
                "the training split has no (state, action) pairs".into(),
            ));
        }
        // The discount of the reward: irl.gamma, or the dataset's.
        let gamma = config.irl.gamma.unwrap_or(dataset.mdp.gamma);
        let backup = config.irl.backup().map_err(TrainError::from)?;
        check_backup_contracts(backup, gamma, dataset.mdp.actions())?;
        let device = crate::backend::device(&config.backend)?;
        let pool = Arc::new(crate::backend::pool(&config.backend)?);
        let seed = config.train.seed;
        let vr_config = match vr_config_for(&config.model, &dataset, &train_pairs, seed, gamma) {
            Ok(c) => c,
            // An existing run (resume, evaluate) loads its supporting inputs from the checkpoint,
            // so a choice that fails on other data (an explicit state out of range) only needs the
            // shapes; on the run's own data the choice succeeded when the run was created.
            Err(_) if scaling_given => vr_config(&config.model, dataset.features.dim(), gamma),
            Err(e) => return Err(e.into()),
        };
        let vr_config = if goals && config.method.name == MethodName::Fairl {
            let differences = config.model.goal_differences();
            crate::goals::with_goal_inputs(vr_config, dataset.features.dim(), differences)?
        } else if config.model.goal_differences() {
            return Err(TrainError::Invalid(
                "model.goal_differences reads a goal's row beside the state's: it needs FAIRL on \
                 trips with destinations (demos.csv's goal column)"
                    .into(),
            ));
        } else {
            vr_config
        };
        let mut session = Self {
            config: config.clone(),
            fallbacks,
            folds,
            scaling,
            train_pairs,
            valid_pairs: data::pairs(&valid),
            train_demos: train,
            valid_demos: valid,
            backup,
            motion: config.irl.motion().map_err(TrainError::from)?,
            gamma,
            vr_config,
            ad: device.clone().autodiff(),
            device,
            dataset: Arc::new(dataset),
            pool,
            fold_phase: false,
            consistency_choice: None,
            single_exits,
        };
        let choice = crate::consistency_plan::plan(
            &session.config,
            session.states(),
            &session.dataset.demos,
        );
        session.fallbacks.extend(choice.err());
        Ok(session)
    }

    /// The same session over another split of its dataset's trajectories (a cross-validation
    /// fold): the scaling, operators, devices, thread pool and VR function configuration (the
    /// GP's inducing states among them) stay those of `self`.
    pub fn with_split(
        &self,
        train: Demonstrations,
        valid: Demonstrations,
    ) -> Result<Session, TrainError> {
        let train_pairs = data::pairs(&train);
        if train_pairs.is_empty() {
            return Err(TrainError::Invalid(
                "a cross-validation fold has no training (state, action) pairs".into(),
            ));
        }
        Ok(Session {
            config: self.config.clone(),
            fallbacks: self.fallbacks.clone(),
            folds: self.folds,
            dataset: Arc::clone(&self.dataset),
            scaling: self.scaling.clone(),
            train_pairs,
            valid_pairs: data::pairs(&valid),
            train_demos: train,
            valid_demos: valid,
            backup: self.backup,
            motion: self.motion,
            gamma: self.gamma,
            vr_config: self.vr_config.clone(),
            device: self.device.clone(),
            ad: self.ad.clone(),
            pool: Arc::clone(&self.pool),
            fold_phase: self.fold_phase,
            consistency_choice: self.consistency_choice.clone(),
            single_exits: self.single_exits.clone(),
        })
    }

    /// The same session training with the consistency weight that `choice` chose (and naming
    /// the choice in its outputs).
    pub fn with_consistency(&self, choice: ConsistencyChoice) -> Result<Session, TrainError> {
        let mut session = self.with_split(self.train_demos.clone(), self.valid_demos.clone())?;
        session.config.irl.consistency = choice.chosen;
        session.consistency_choice = Some(choice);
        Ok(session)
    }

    /// The session of ensemble member `i` (`train.ensemble`): the same data, split and VR
    /// function configuration, seeded with `train.seed + i`.
    pub fn member(&self, i: u64) -> Result<Session, TrainError> {
        let mut member = self.with_split(self.train_demos.clone(), self.valid_demos.clone())?;
        member.config.train.seed = self.config.train.seed.wrapping_add(i);
        member.config.train.ensemble = 1;
        Ok(member)
    }

    /// The shape of the run's reported model, for loading its `model.bpk` on `device`: the VR
    /// function, or the ensemble of `train.ensemble` of them.
    pub fn init_reported(&self, device: &Device) -> fairl_model::VrFunction {
        self.vr_config
            .init_ensemble(device, self.config.train.ensemble)
    }

    /// The L2 penalty this session's model trains with: `train.weight_decay`, scaled by its
    /// training pairs past `train.weight_decay_pairs` ([`crate::weight_decay`]).
    pub fn weight_decay(&self) -> f64 {
        let t = &self.config.train;
        crate::weight_decay::scaled(
            t.weight_decay,
            t.weight_decay_pairs,
            t.weight_decay_rule,
            self.train_pairs.len(),
        )
    }

    /// The per-pair share of the VR family's log prior in the mean loss: `model.prior_weight`
    /// over the training pairs (the prior counted once against their summed NLL at weight 1).
    pub fn prior_scale(&self) -> f64 {
        self.config.model.prior_weight() / self.train_pairs.len() as f64
    }

    /// The weight of the split heads' consistency penalty for this session's training set:
    /// `irl.consistency`, scaled below `irl.consistency_pairs` pairs
    /// ([`crate::weight_decay::below`]).
    pub fn consistency(&self) -> f64 {
        let irl = &self.config.irl;
        crate::weight_decay::below(
            irl.consistency,
            irl.consistency_pairs,
            self.train_pairs.len(),
        )
    }

    /// Whether held-out pairs are scored under the policy planned from the reward
    /// (`train.early_stopping.objective = "planned-likelihood"` in an MDP of at most
    /// `planned_max_states` states; [`crate::planned`]).
    pub fn plans_selection(&self) -> bool {
        let e = &self.config.train.early_stopping;
        e.objective == crate::config::SelectionObjective::PlannedLikelihood
            && (e.planned_max_states == 0 || self.states() <= e.planned_max_states)
    }

    /// A fresh optimiser of `[train]` for this session's model, with [`Session::weight_decay`].
    pub fn optimizer(&self) -> ModuleOptimizer {
        optimizer_with_decay(&self.config.train, self.weight_decay())
    }

    /// States of the dataset's MDP.
    pub fn states(&self) -> usize {
        self.dataset.mdp.states()
    }

    /// A minibatch builder for the dataset's MDP, with its single exits under
    /// `irl.exact_single_exits`.
    pub fn batch_builder(&self) -> BatchBuilder {
        let builder = BatchBuilder::new(self.states());
        match &self.single_exits {
            Some(exits) => builder.with_single_exits(exits.clone()),
            None => builder,
        }
    }

    /// Runs `op` as a task of the session's thread pool; training, evaluation and benchmarks run
    /// their whole loop through here.
    ///
    /// burn's CPU kernels split large ops with rayon. Called from a thread of the pool, the halves
    /// are shared by work stealing; called from any other thread, every such op is handed to the
    /// pool and waited for (a futex wake-up each), which costs measurably on few cores
    /// (docs/speed.md has the measurement).
    pub fn in_pool<R: Send>(&self, op: impl FnOnce() -> R + Send) -> R {
        self.pool.install(op)
    }

    /// Fresh parameters on `device`, a function of `seed` alone.
    ///
    /// burn draws initial parameters from a device RNG that `Device::seed` sets for the whole
    /// process, so two trainings starting at once in one process (tests, a library user's
    /// threads) could interleave their draws; seeding and drawing under one lock keeps every run
    /// reproducible.
    pub fn init_model(&self, device: &Device, seed: u64) -> fairl_model::VrFunction {
        static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _guard = INIT.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        // The initial parameters are drawn on the CPU (flex) and moved, so that every device
        // starts from the same ones: each backend has its own random generator, and a seed gives
        // other numbers on wgpu than on flex.
        let cpu = if device.is_autodiff() {
            Device::flex().autodiff()
        } else {
            Device::flex()
        };
        cpu.seed(seed);
        let model = self.vr_config.init(&cpu);
        // Parameters initialise lazily: materialise them while the lock is held.
        let _ = fairl_model::params::flatten(&model);
        if *device == cpu {
            model
        } else {
            // `fork` detaches: the copy is a leaf of the device's graph, not a node after a transfer.
            model.fork(device)
        }
    }

    /// The feature table on `device`.
    pub fn table(&self, device: &Device) -> Tensor<2> {
        data::feature_tensor(&self.dataset.features, device)
    }
}

/// Refuses a p-norm backup whose Bellman equation does not contract: the p-norm exceeds the max by
/// up to `actions^(1/k)`, so value iteration on the extracted reward (and BGI's) converges only
/// when `gamma actions^(1/k) < 1`.
pub fn check_backup_contracts(
    backup: Backup,
    gamma: f64,
    actions: usize,
) -> Result<(), TrainError> {
    let Backup::PNorm { k } = backup else {
        return Ok(());
    };
    let growth = gamma * (actions as f64).powf(1.0 / k);
    if growth < 1.0 {
        return Ok(());
    }
    let k_min = (actions as f64).ln() / -gamma.ln();
    Err(TrainError::Invalid(format!(
        "irl.backup = \"pnorm\" with irl.k = {k} on {actions} actions and irl.gamma = {gamma} has \
         no contracting Bellman equation (gamma * actions^(1/k) = {growth:.4} >= 1), so the \
         extracted reward has no value function: set irl.k above {k_min:.1} or lower irl.gamma"
    )))
}

/// The VR function config of `[model]` for `d_input` features; `gamma` joins the heads of a
/// split VR function (`model.heads = "split"`).
///
/// For the GP this has the right shapes for loading a checkpoint (which restores the supporting
/// inputs) but no supporting inputs: a fresh model needs [`vr_config_for`].
pub fn vr_config(model: &ModelConfig, d_input: usize, gamma: f64) -> VrFunctionConfig {
    match model {
        ModelConfig::Mlp(mlp) if mlp.heads == VrHeads::Split => VrFunctionConfig::Split(
            SplitVrConfig::new(d_input)
                .with_hidden(mlp.hidden.clone())
                .with_reward_hidden(mlp.reward_hidden.clone())
                .with_reward_inputs(mlp_reward_inputs(mlp, d_input))
                .with_activation(mlp.activation)
                .with_gamma(gamma)
                .with_zero_output(mlp.output_init.zeros()),
        ),
        ModelConfig::Mlp(mlp) => VrFunctionConfig::Mlp(
            MlpVrConfig::new(d_input)
                .with_hidden(mlp.hidden.clone())
                .with_activation(mlp.activation)
                .with_zero_output(mlp.output_init.zeros()),
        ),
        ModelConfig::Linear(_) => VrFunctionConfig::Linear(LinearVrConfig::new(d_input)),
        ModelConfig::Gp(gp) if gp.heads == VrHeads::Split => {
            VrFunctionConfig::Split(gp_split_config(gp, d_input, gamma, None))
        }
        ModelConfig::Gp(gp) => VrFunctionConfig::Gp(gp_config(gp, d_input)),
    }
}

/// The columns a split MLP's reward head reads out of `d_input`: all but the cell coordinates
/// and `model.value_features`, which come last.
fn mlp_reward_inputs(mlp: &crate::config::MlpConfig, d_input: usize) -> Option<usize> {
    let coordinates = if mlp.value_coordinates {
        data::COORDINATE_COLUMNS.len()
    } else {
        0
    };
    let value_only = coordinates + mlp.value_features.len();
    (value_only > 0).then(|| d_input - value_only)
}

/// The columns the reward head of split heads reads out of `d_input`: all but the cell
/// coordinates that `value_coordinates` appends (they are the last columns,
/// `data::with_grid_coordinates`).
fn reward_inputs(value_coordinates: bool, d_input: usize) -> Option<usize> {
    value_coordinates.then(|| d_input - data::COORDINATE_COLUMNS.len())
}

/// Split heads with a GP reward head on the reward head's columns, with the supporting inputs
/// `inducing` (rows of those columns) when given, and an MLP value head on all `d_input`.
fn gp_split_config(
    gp: &GpConfig,
    d_input: usize,
    gamma: f64,
    inducing: Option<Vec<f32>>,
) -> SplitVrConfig {
    let reward_inputs = reward_inputs(gp.value_coordinates, d_input);
    let mut head = gp_config(gp, reward_inputs.unwrap_or(d_input));
    if let Some(features) = inducing {
        head = head.with_inducing_features(features);
    }
    SplitVrConfig::new(d_input)
        .with_hidden(gp.value_hidden())
        .with_activation(gp.activation.unwrap_or_default())
        .with_reward_inputs(reward_inputs)
        .with_reward_gp(Some(head))
        .with_gamma(gamma)
}

/// The VR function config of `[model]` for `dataset` (features already scaled): for the GP, with
/// the supporting inputs chosen by `model.inducing_method` from the features, the training pairs
/// `train_pairs` (for `demonstrated`) and `seed`; otherwise [`vr_config`].
pub fn vr_config_for(
    model: &ModelConfig,
    dataset: &Dataset,
    train_pairs: &[Step],
    seed: u64,
    gamma: f64,
) -> Result<VrFunctionConfig, InvalidSetting> {
    let d_input = dataset.features.dim();
    let ModelConfig::Gp(gp) = model else {
        return Ok(vr_config(model, d_input, gamma));
    };
    let split = gp.heads == VrHeads::Split;
    // A GP reward head's supporting inputs are rows of the columns it reads: the features
    // without the value head's cell coordinates, so that two cells with one feature row give one
    // supporting input, not two nearly equal ones.
    let reward_columns = reward_inputs(split && gp.value_coordinates, d_input);
    let leading;
    let features = match reward_columns {
        Some(k) => {
            leading = data::leading_columns(&dataset.features, k)?;
            &leading
        }
        None => &dataset.features,
    };
    let chosen = crate::inducing::select(
        gp.inducing_method,
        gp.inducing,
        &gp.inducing_states,
        features,
        train_pairs,
        seed,
    )
    .map_err(|e| invalid!("model: {e}"))?;
    Ok(if split {
        VrFunctionConfig::Split(gp_split_config(gp, d_input, gamma, Some(chosen.features)))
    } else {
        VrFunctionConfig::Gp(gp_config(gp, d_input).with_inducing_features(chosen.features))
    })
}

/// The GP config of `[model]` without supporting inputs. An explicit list fixes the number of
/// rows; otherwise `inducing` does (whatever the data offer, so that checkpoints load anywhere).
fn gp_config(gp: &GpConfig, d_input: usize) -> GpVrConfig {
    let rows = match gp.inducing_method {
        crate::inducing::InducingMethod::Explicit => gp.inducing_states.len(),
        _ => gp.inducing,
    };
    GpVrConfig::new(d_input)
        .with_inducing(rows)
        .with_jitter(gp.jitter)
        .with_beta_prior(gp.beta_prior)
        .with_lambda_prior(gp.lambda_prior)
        .with_whiten(gp.whiten)
        .with_factorisation(gp.gp_factorisation)
        .with_linear_mean(gp.gp_mean == GpMean::Linear)
}

/// A fresh optimiser of `[train]`, with `train.weight_decay` as it stands (a session's
/// [`Session::optimizer`] scales it by its training pairs, `train.weight_decay_pairs`).
pub fn optimizer(t: &TrainConfig) -> ModuleOptimizer {
    optimizer_with_decay(t, t.weight_decay)
}

/// A fresh optimiser of `[train]` with the L2 penalty `weight_decay`.
fn optimizer_with_decay(t: &TrainConfig, weight_decay: f64) -> ModuleOptimizer {
    let decay = (weight_decay > 0.0).then(|| WeightDecayConfig::new(weight_decay as f32));
    let clip = t.grad_clip.map(|c| GradientClippingConfig::Norm(c as f32));
    match t.optimizer {
        OptimizerKind::Adam => AdamConfig::new()
            .with_weight_decay(decay)
            .with_grad_clipping(clip)
            .init(),
        OptimizerKind::Sgd => SgdConfig::new()
            .with_weight_decay(decay)
            .with_gradient_clipping(clip)
            .init(),
    }
}

/// Whether `method` learns from trips with destinations (a `goal` column, issue #34): it must
/// make each trip's goal absorbing for that trip alone, or it would learn from them wrongly.
fn goals_supported(method: MethodName) -> bool {
    match method {
        // f(s | g) = r(s) + gamma V(s, g) (crate::goals).
        MethodName::Fairl => true,
        // Ziebart's per-destination model (baselines::destinations).
        MethodName::Maxent | MethodName::DeepMaxent => true,
        // BGI's likelihood of loose pairs has no trip to end at a goal.
        MethodName::Bgi => false,
    }
}
