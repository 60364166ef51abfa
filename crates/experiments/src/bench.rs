//! Benchmarks behind `fairl bench`: seconds per gradient iteration against the number of states
//! for every method (the paper's scalability experiment), the FAIRL minibatch step, and the
//! full-state reward extraction.
//!
//! Each figure is the median of `repeats` timed runs after one warm-up run.

use std::time::Instant;

use burn::module::Module;
use fairl_mdp::env::objectworld::ObjectworldConfig;
use fairl_mdp::Dataset;
use serde::Serialize;

use fairl_trainer::config::{
    BackupName, BatchSize, ExperimentConfig, GenerateConfig, LinearConfig, MlpConfig, ModelConfig,
    MotionName, VrHeads,
};
use fairl_trainer::error::TrainError;
use fairl_trainer::method::MethodName;
use fairl_trainer::registry;
use fairl_trainer::session::{optimizer, Session};

/// The config of `fairl bench` without `--config` (and of the criterion benches): the built-in
/// defaults with a relu MLP [64, 64] (docs/speed.md's figures were measured with relu, the
/// library default until it became tanh; `--set model.activation=tanh` for the other); every
/// benchmark replaces its `[data]`.
pub const BUILTIN_CONFIG: &str =
    "[data.generate]\nenv = \"objectworld\"\n\n[model]\nactivation = \"relu\"\n";

/// The objectworld of the scalability experiment at `grid`: demonstrations grow with the grid
/// (one trajectory of 10 steps per 5 states), so a full-data iteration has about 2 pairs per state.
pub fn scaling_world(grid: usize, seed: u64) -> ObjectworldConfig {
    ObjectworldConfig {
        grid,
        objects: (grid * grid / 6).clamp(4, 400),
        trajectories: (grid * grid / 5).max(4),
        length: 10,
        seed,
        ..ObjectworldConfig::default()
    }
}

/// One measured figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchRow {
    /// The method's config spelling (`fairl`, `maxent`, ...), or `extract` for [`extraction`].
    pub method: String,
    /// States of the benchmarked MDP.
    pub states: usize,
    /// (state, action) pairs of one timed iteration: every training pair, a minibatch's for
    /// [`minibatch_step`], 0 for [`extraction`].
    pub pairs: usize,
    /// Median seconds of one iteration.
    pub seconds: f64,
    /// Seconds of the fastest timed run (per step for [`minibatch_step`]).
    pub min_seconds: f64,
}

impl BenchRow {
    /// The row of `times` (seconds of each timed run): their median and minimum.
    fn from_times(method: &str, states: usize, pairs: usize, mut times: Vec<f64>) -> Self {
        times.sort_by(f64::total_cmp);
        Self {
            method: method.into(),
            states,
            pairs,
            min_seconds: times.first().copied().unwrap_or(f64::NAN),
            seconds: times.get(times.len() / 2).copied().unwrap_or(f64::NAN),
        }
    }
}

/// Seconds of each of `repeats` epochs of the session's method, after one warm-up epoch.
fn time_epochs(session: &Session, repeats: usize) -> Result<Vec<f64>, TrainError> {
    let config = &session.config;
    let mut method = registry::build(session)?;
    // In the session's pool, as `train::train_session` trains.
    session.in_pool(|| {
        let mut model = session.init_model(&session.ad, config.train.seed);
        let mut optim = optimizer(&config.train);
        let mut times = Vec::with_capacity(repeats);
        for epoch in 0..=repeats {
            let started = Instant::now();
            let (m, _) = method.train_epoch(model, &mut optim, epoch + 1)?;
            model = m;
            // Make sure queued device work is counted (a no-op on the CPU backends).
            let _ = session.ad.sync();
            if epoch > 0 {
                times.push(started.elapsed().as_secs_f64());
            }
        }
        Ok(times)
    })
}

/// Times `repeats` epochs of `config`'s method on `dataset` (after one warm-up epoch): with the batch
/// size set to all pairs, one epoch is one full-data gradient iteration.
pub fn time_iterations(
    config: &ExperimentConfig,
    dataset: Dataset,
    repeats: usize,
) -> Result<BenchRow, TrainError> {
    let session = Session::new(config, dataset, None)?;
    let times = time_epochs(&session, repeats)?;
    Ok(BenchRow::from_times(
        config.method.name.as_str(),
        session.states(),
        session.train_pairs.len(),
        times,
    ))
}

/// The scalability experiment: for every grid and method, seconds per full-data gradient iteration.
pub fn scaling(
    base: &ExperimentConfig,
    grids: &[usize],
    methods: &[MethodName],
    repeats: usize,
    mut progress: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, TrainError> {
    let mut rows = Vec::new();
    for &grid in grids {
        let world = scaling_world(grid, base.train.seed);
        let dataset = world.generate()?;
        for &name in methods {
            let mut config = method_config(base, name);
            config.data.generate = Some(GenerateConfig::Objectworld(world.clone()));
            config.data.dir = None;
            config.train.batch_size = BatchSize::All;
            config.train.validation_fraction = 0.0;
            config.validate().map_err(TrainError::from)?;
            let row = time_iterations(&config, dataset.clone(), repeats)?;
            progress(&row);
            rows.push(row);
        }
    }
    Ok(rows)
}

/// `base` with the settings `name` requires: MaxEnt plans with logsumexp and scores pairs by its
/// soft policy (linear reward; Deep MaxEnt an MLP), BGI uses gsoft (unless pnorm is set) with the
/// Boltzmann-Q likelihood.
pub fn method_config(base: &ExperimentConfig, name: MethodName) -> ExperimentConfig {
    let mut config = base.clone();
    config.method.name = name;
    match name {
        MethodName::Fairl => {}
        MethodName::Maxent | MethodName::DeepMaxent => {
            // A baseline's reward network has no heads (FAIRL's split heads have a reward head).
            let normalize_features = config.model.normalize_features();
            config.model = if name == MethodName::Maxent {
                ModelConfig::Linear(LinearConfig { normalize_features })
            } else {
                ModelConfig::Mlp(MlpConfig {
                    heads: VrHeads::Joint,
                    reward_hidden: None,
                    ..config.model.mlp().cloned().unwrap_or_default()
                })
            };
            config.irl.backup = BackupName::Logsumexp;
            config.irl.motion = MotionName::MaxentReward;
        }
        MethodName::Bgi => {
            if config.irl.backup != BackupName::Pnorm {
                config.irl.backup = BackupName::Gsoft;
            }
            config.irl.motion = MotionName::BoltzmannQ;
        }
    }
    config
}

/// The FAIRL minibatch step (forward, backward, optimiser) at `config`'s batch size on `dataset`:
/// seconds per step, from the median epoch of `epochs` (after a warm-up epoch).
pub fn minibatch_step(
    config: &ExperimentConfig,
    dataset: Dataset,
    epochs: usize,
) -> Result<BenchRow, TrainError> {
    let session = Session::new(config, dataset, None)?;
    let steps = config.train.batch_size.steps(session.train_pairs.len()) as f64;
    let times = time_epochs(&session, epochs)?
        .into_iter()
        .map(|t| t / steps)
        .collect();
    let pairs = config.train.batch_size.pairs(session.train_pairs.len());
    Ok(BenchRow::from_times(
        config.method.name.as_str(),
        session.states(),
        pairs,
        times,
    ))
}

/// The full-state pass (f, Q, V, R on every state) of `config`'s model on `dataset`.
pub fn extraction(
    config: &ExperimentConfig,
    dataset: Dataset,
    repeats: usize,
) -> Result<BenchRow, TrainError> {
    let session = Session::new(config, dataset, None)?;
    let mut method = registry::build(&session)?;
    let model = session
        .init_model(&session.device, config.train.seed)
        .valid();
    let times = session.in_pool(|| {
        let mut times = Vec::new();
        for i in 0..=repeats {
            let started = Instant::now();
            let ex = method.extract(&model);
            debug_assert_eq!(ex.r.len(), session.states());
            if i > 0 {
                times.push(started.elapsed().as_secs_f64());
            }
        }
        times
    });
    Ok(BenchRow::from_times("extract", session.states(), 0, times))
}

/// Markdown table of rows: one line per state count, one column per method.
pub fn markdown(rows: &[BenchRow]) -> String {
    let mut methods: Vec<&str> = Vec::new();
    let mut states: Vec<usize> = Vec::new();
    for r in rows {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
        if !states.contains(&r.states) {
            states.push(r.states);
        }
    }
    let mut out = format!(
        "| states | {} |\n|---|{}\n",
        methods.join(" | "),
        "---|".repeat(methods.len())
    );
    for s in states {
        out.push_str(&format!("| {s} |"));
        for m in &methods {
            match rows.iter().find(|r| r.states == s && r.method == *m) {
                Some(r) => out.push_str(&format!(" {} |", format_seconds(r.seconds))),
                None => out.push_str(" |"),
            }
        }
        out.push('\n');
    }
    out
}

/// A duration for tables: milliseconds below a second, seconds above.
pub fn format_seconds(s: f64) -> String {
    if s < 1.0 {
        format!("{:.2} ms", s * 1e3)
    } else {
        format!("{s:.3} s")
    }
}
