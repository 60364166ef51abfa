//! Run directories: `fairl train` creates one, `fairl resume` continues it, `fairl evaluate`
//! reads it.
//!
//! ```text
//! RUN/config.toml      the resolved config (enough to rerun it)
//! RUN/scaling.json     the feature scaling the model was trained with
//! RUN/metrics.csv      one row per epoch
//! RUN/checkpoints/     epoch-NNNNNN/{model,optim}.bpk + state.json + checksums.json,
//!                      best-epoch-NNNNNN.bpk
//! RUN/model.bpk        the final model;  reward.csv, value.csv, q.csv
//! RUN/summary.json     written last: its presence means the run is finished
//! RUN/.lock            held by the process writing the run (crate::lock)
//! ```

use std::fs;
use std::path::{Path, PathBuf};

use fairl_mdp::env::road::RoadFiles;
use fairl_mdp::Dataset;

use crate::config::ExperimentConfig;
use crate::data::{self, FeatureScaling};
use crate::error::TrainError;
use crate::lock::{self, RunLock, LOCK_FILE};
use crate::output::{write_atomic, Summary};
use crate::session::Session;
use crate::train::{self, Observer};

/// The run's resolved config, with every default written out: enough to repeat the run.
pub const CONFIG_FILE: &str = "config.toml";
/// The feature scaling the run's model was trained with ([`FeatureScaling`] as JSON).
pub const SCALING_FILE: &str = "scaling.json";
pub use crate::metrics::METRICS_FILE;
pub use crate::output::SUMMARY_FILE;

/// A new run directory: refuses a non-empty existing folder unless `force` (which empties it).
/// The lock file of [`crate::lock`] does not count and stays: the caller holds it.
pub fn create_run_dir(dir: &Path, force: bool) -> Result<(), TrainError> {
    fs::create_dir_all(dir).map_err(|e| TrainError::io(dir, e))?;
    let entries: Vec<_> = fs::read_dir(dir)
        .map_err(|e| TrainError::io(dir, e))?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name() != LOCK_FILE)
        .collect();
    if !entries.is_empty() && !force {
        return Err(TrainError::run_dir(
            dir,
            "already exists and is not empty; choose another --out or pass --force to replace it \
             (Python: another out= or force=True)",
        ));
    }
    for entry in entries {
        let path = entry.path();
        let removed = if entry.file_type().is_ok_and(|t| t.is_dir()) {
            fs::remove_dir_all(&path)
        } else {
            fs::remove_file(&path)
        };
        removed.map_err(|e| TrainError::io(&path, e))?;
    }
    Ok(())
}

/// `runs/NAME`, or `runs/NAME-2`, `-3`, ... : the first that does not exist yet.
pub fn default_run_dir(config_path: &Path) -> PathBuf {
    let stem = config_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    let base = PathBuf::from("runs");
    let mut candidate = base.join(&stem);
    let mut i = 2;
    while candidate.exists() {
        candidate = base.join(format!("{stem}-{i}"));
        i += 1;
    }
    candidate
}

/// Everything `fairl train` needs, validated before anything is written.
pub struct Prepared {
    /// The validated config; [`prepare`] makes its `[data] dir` absolute.
    pub config: ExperimentConfig,
    /// The loaded (or generated) dataset, features not yet scaled.
    pub dataset: Dataset,
    /// Write the dataset into the run directory and name it in the resolved config
    /// ([`train_in_memory`]); `prepare` leaves the data where the config says, except for a
    /// road environment generated inline.
    pub embed_data: bool,
    /// Files to embed beside the dataset: the held-out trips and geometry of a road
    /// environment generated inline (`[data.generate] env = "road"` or `"city"`), so that the
    /// run has route metrics and its map.
    pub road_files: Option<RoadFiles>,
}

/// Loads the config (with overrides) and the dataset; nothing is written.
pub fn prepare(
    config_path: &Path,
    overrides: &[String],
    data_dir: Option<&Path>,
) -> Result<Prepared, TrainError> {
    let config = ExperimentConfig::load(config_path, overrides)?;
    let base = config_path.parent().unwrap_or(Path::new("."));
    prepare_config(config, base, data_dir)
}

/// [`prepare`] for a config already parsed (the Python `train(config=dict)`): a relative
/// `[data] dir` is taken from `base`; `data_dir` (the `--data` flag) replaces `[data]`.
pub fn prepare_config(
    mut config: ExperimentConfig,
    base: &Path,
    data_dir: Option<&Path>,
) -> Result<Prepared, TrainError> {
    // A road environment generated inline also gives its held-out trips and geometry, which
    // the run embeds beside the dataset.
    let (dataset, road_files) = match (data_dir, &config.data.dir, &config.data.generate) {
        (None, None, Some(generate)) => generate.generate_with_files()?,
        _ => (data::load(&config.data, base, data_dir)?, None),
    };
    // The resolved config names the data it used as an absolute path, so the run can be repeated
    // (and resumed) from any working directory.
    if let Some(dir) = data_dir {
        config.data.dir = Some(absolute(dir));
        config.data.generate = None;
    } else if let Some(dir) = &config.data.dir {
        let dir = if dir.is_relative() {
            base.join(dir)
        } else {
            dir.clone()
        };
        config.data.dir = Some(absolute(&dir));
    }
    Ok(Prepared {
        config,
        dataset,
        embed_data: road_files.is_some(),
        road_files,
    })
}

/// The run directory's lock, taken here unless the caller holds it (`held`).
fn unless_held(held: Option<&RunLock>, run_dir: &Path) -> Result<Option<RunLock>, TrainError> {
    match held {
        Some(_) => Ok(None),
        None => lock::lock(run_dir).map(Some),
    }
}

fn absolute(p: &Path) -> PathBuf {
    fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// `fairl train`: a fresh run in `run_dir` (which must be new or empty, or `force`), holding its
/// lock ([`crate::lock`]) until the run ends.
pub fn train(
    prepared: Prepared,
    run_dir: &Path,
    force: bool,
    observer: &mut dyn Observer,
) -> Result<Summary, TrainError> {
    train_with(prepared, run_dir, force, observer, None)
}

/// [`train()`] on a dataset that lives only in memory (the Python `train(data=Dataset)`): it is
/// written into `RUN/data/` and the resolved config names that folder, so that `fairl resume`
/// and `fairl evaluate` find it like any other run's data.
pub fn train_in_memory(
    config: ExperimentConfig,
    dataset: Dataset,
    run_dir: &Path,
    force: bool,
    observer: &mut dyn Observer,
) -> Result<Summary, TrainError> {
    let prepared = Prepared {
        config,
        dataset,
        embed_data: true,
        road_files: None,
    };
    train_with(prepared, run_dir, force, observer, None)
}

/// The folder of a run that holds its in-memory dataset ([`train_in_memory`]).
pub const DATA_DIR: &str = "data";

/// [`train()`], under `lock` when the caller holds the run directory's lock already (a sweep
/// cell, which locks before it reads the cell's state).
pub fn train_with(
    prepared: Prepared,
    run_dir: &Path,
    force: bool,
    observer: &mut dyn Observer,
    lock: Option<&RunLock>,
) -> Result<Summary, TrainError> {
    let Prepared {
        mut config,
        dataset,
        embed_data,
        road_files,
    } = prepared;
    // A config or dataset that cannot train is refused before anything is written.
    let (mut session, to_embed) = if embed_data {
        (Session::new(&config, dataset.clone(), None)?, Some(dataset))
    } else {
        (Session::new(&config, dataset, None)?, None)
    };
    let _own = unless_held(lock, run_dir)?;
    create_run_dir(run_dir, force)?;
    if let Some(dataset) = to_embed {
        let data_dir = run_dir.join(DATA_DIR);
        dataset.write(&data_dir)?;
        if let Some(files) = &road_files {
            files.write(&data_dir)?;
        }
        config.data = crate::config::DataConfig {
            dir: Some(absolute(&data_dir)),
            generate: None,
        };
        // The session reads held-out trips from the data's folder.
        session.config.data = config.data.clone();
    }
    write_atomic(&run_dir.join(CONFIG_FILE), config.to_toml().as_bytes())?;
    let scaling = serde_json::to_string_pretty(&session.scaling).expect("scaling serialises");
    write_atomic(&run_dir.join(SCALING_FILE), scaling.as_bytes())?;
    train::train_session(&session, run_dir, observer)
}

/// What `fairl resume` found.
pub enum Resumed {
    /// The run had finished already; nothing was changed.
    AlreadyFinished(Summary),
    /// The run was continued to its end.
    Finished(Summary),
}

/// An existing run: its config, its scaling, and its dataset (or `data_dir` instead).
pub struct OpenRun {
    /// The run's `config.toml`, loaded and validated.
    pub config: ExperimentConfig,
    /// The run's `scaling.json`: the feature scaling its model was trained with.
    pub scaling: FeatureScaling,
}

/// Reads the config and scaling of a run directory, with a clear error when it is not one.
pub fn open(run_dir: &Path) -> Result<OpenRun, TrainError> {
    let config_path = run_dir.join(CONFIG_FILE);
    if !config_path.is_file() {
        return Err(TrainError::run_dir(
            run_dir,
            format!(
                "is not a fairl run directory (no {CONFIG_FILE}); runs are made by `fairl train`"
            ),
        ));
    }
    let config = ExperimentConfig::load(&config_path, &[])?;
    let scaling_path = run_dir.join(SCALING_FILE);
    let text = fs::read_to_string(&scaling_path).map_err(|e| TrainError::io(&scaling_path, e))?;
    let scaling = serde_json::from_str(&text)
        .map_err(|e| TrainError::Invalid(format!("{}: {e}", scaling_path.display())))?;
    Ok(OpenRun { config, scaling })
}

/// `fairl resume`: continues from the newest complete checkpoint, holding the run's lock.
pub fn resume(run_dir: &Path, observer: &mut dyn Observer) -> Result<Resumed, TrainError> {
    resume_with(run_dir, observer, None)
}

/// [`resume`], under `lock` when the caller holds the run directory's lock already.
pub fn resume_with(
    run_dir: &Path,
    observer: &mut dyn Observer,
    lock: Option<&RunLock>,
) -> Result<Resumed, TrainError> {
    let run = open(run_dir)?;
    let _own = unless_held(lock, run_dir)?;
    let summary_path = run_dir.join(SUMMARY_FILE);
    if summary_path.is_file() {
        return Ok(Resumed::AlreadyFinished(Summary::read(&summary_path)?));
    }
    let dataset = data::load(&run.config.data, run_dir, None)?;
    let session = Session::new(&run.config, dataset, Some(run.scaling))?;
    Ok(Resumed::Finished(train::train_session(
        &session, run_dir, observer,
    )?))
}
