//! Running the cells of a sweep: each is an ordinary run directory, trained, resumed from its
//! checkpoints, or skipped when finished.

use std::fs;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::failure;
use super::spec::{absolute, Cell, Shard, Sweep};
use fairl_trainer::checkpoint::TrainState;
use fairl_trainer::config::ExperimentConfig;
use fairl_trainer::error::TrainError;
use fairl_trainer::lock;
use fairl_trainer::metrics::EpochRecord;
use fairl_trainer::output::{write_atomic, Summary};
use fairl_trainer::run::{self, Resumed, CONFIG_FILE, SCALING_FILE, SUMMARY_FILE};
use fairl_trainer::train::Observer;

/// The manifest of an output folder: the expanded [`Sweep`] as JSON.
pub const MANIFEST_FILE: &str = "sweep.json";
/// The folder of the cells' run directories inside an output folder.
pub const CELLS_DIR: &str = "cells";
/// A cell's identity inside its run directory (which cell of which sweep, its overrides).
pub const CELL_FILE: &str = "cell.json";

/// Where a cell stands in an output folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellState {
    /// No run yet (or one that never got past writing its config): train it.
    New,
    /// A run without `summary.json`: resume it from its newest checkpoint.
    Interrupted,
    /// `summary.json` exists: skip it.
    Finished,
}

impl CellState {
    /// The state's name as plans print it: `new`, `interrupted` or `finished`.
    pub fn as_str(&self) -> &'static str {
        match self {
            CellState::New => "new",
            CellState::Interrupted => "interrupted",
            CellState::Finished => "finished",
        }
    }
}

/// The state of the run directory `dir`.
pub fn cell_state(dir: &Path) -> CellState {
    if dir.join(SUMMARY_FILE).is_file() {
        CellState::Finished
    } else if dir.join(CONFIG_FILE).is_file() && dir.join(SCALING_FILE).is_file() {
        CellState::Interrupted
    } else {
        CellState::New
    }
}

/// The run directory of `cell` in the output folder `out`.
pub fn cell_dir(out: &Path, cell: &Cell) -> PathBuf {
    out.join(CELLS_DIR).join(&cell.slug)
}

/// `cell.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellRecord {
    /// [`Sweep::name`] of the sweep the cell belongs to.
    pub sweep: String,
    /// The cell's [`Cell::index`] in that sweep.
    pub index: usize,
    /// The cell's [`Cell::slug`], its folder name.
    pub slug: String,
    /// (field, label) pairs.
    pub labels: Vec<(String, String)>,
    /// The cell's [`Cell::overrides`] of the base config.
    pub overrides: Vec<String>,
}

impl CellRecord {
    /// The record of `cell` of `sweep`, its labels paired with the sweep's fields.
    pub fn new(sweep: &Sweep, cell: &Cell) -> Self {
        let fields = sweep.fields();
        Self {
            sweep: sweep.name.clone(),
            index: cell.index,
            slug: cell.slug.clone(),
            labels: fields
                .iter()
                .map(|(f, _)| f.to_string())
                .zip(cell.labels.iter().cloned())
                .collect(),
            overrides: cell.overrides.clone(),
        }
    }

    /// Reads the `cell.json` at `path`; [`TrainError::Io`] when it cannot be read,
    /// [`TrainError::Invalid`] when it is not a cell record.
    pub fn read(path: &Path) -> Result<Self, TrainError> {
        let text = fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        serde_json::from_str(&text)
            .map_err(|e| TrainError::Invalid(format!("{}: {e}", path.display())))
    }
}

fn write_record(sweep: &Sweep, cell: &Cell, dir: &Path) -> Result<(), TrainError> {
    let json = serde_json::to_string_pretty(&CellRecord::new(sweep, cell)).expect("serialises");
    write_atomic(&dir.join(CELL_FILE), json.as_bytes())
}

/// The config a cell's `config.toml` holds once [`run::prepare`] has resolved it; computed
/// without generating the data. (It mirrors `prepare`: a relative `[data] dir` becomes absolute,
/// from the base config's folder.)
pub fn expected_config(sweep: &Sweep, cell: &Cell) -> Result<ExperimentConfig, TrainError> {
    let mut config = ExperimentConfig::load(&sweep.base, &cell.overrides)?;
    if let Some(dir) = &config.data.dir {
        if dir.is_relative() {
            let folder = sweep.base.parent().unwrap_or(Path::new("."));
            config.data.dir = Some(absolute(&folder.join(dir)));
        }
    }
    Ok(config)
}

/// The first key whose value differs between two configs, for the mismatch error.
fn first_difference(found: &ExperimentConfig, expected: &ExperimentConfig) -> String {
    fn leaves(prefix: &str, v: &toml::Value, out: &mut Vec<(String, String)>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    leaves(&key, v, out);
                }
            }
            other => out.push((prefix.to_string(), other.to_string())),
        }
    }
    let flat = |c: &ExperimentConfig| {
        let mut out = Vec::new();
        leaves("", &toml::Value::try_from(c).expect("serialises"), &mut out);
        out
    };
    let (a, b) = (flat(found), flat(expected));
    for (k, v) in &b {
        match a.iter().find(|(ka, _)| ka == k) {
            Some((_, va)) if va == v => {}
            Some((_, va)) => return format!("{k} is {va} there but {v} in this sweep"),
            None => return format!("{k} is unset there but {v} in this sweep"),
        }
    }
    match a.iter().find(|(k, _)| !b.iter().any(|(kb, _)| kb == k)) {
        Some((k, v)) => format!("{k} is {v} there but unset in this sweep"),
        None => "the configs differ".into(),
    }
}

/// A cell of the shard, with its folder and state.
#[derive(Debug, Clone)]
pub struct Planned<'a> {
    /// The cell of the sweep.
    pub cell: &'a Cell,
    /// Its run directory, `OUT/cells/<slug>`.
    pub dir: PathBuf,
    /// Where its run stood when the folder was checked.
    pub state: CellState,
}

/// Checks the output folder `out` for the cells of `shard`, writing nothing: a manifest of
/// another sweep, or a cell folder whose config is not the one this sweep gives the cell, is an
/// error.
pub fn plan<'a>(
    sweep: &'a Sweep,
    out: &Path,
    shard: Shard,
) -> Result<Vec<Planned<'a>>, TrainError> {
    check_manifest(sweep, out)?;
    sweep
        .shard(shard)
        .map(|cell| plan_folder(sweep, out, cell))
        .collect()
}

/// [`plan`] for one cell (a `--jobs` child's): the manifest and that cell's folder alone.
pub fn plan_cell<'a>(
    sweep: &'a Sweep,
    out: &Path,
    cell: &'a Cell,
) -> Result<Planned<'a>, TrainError> {
    check_manifest(sweep, out)?;
    plan_folder(sweep, out, cell)
}

/// A manifest of another sweep in `out` is an error.
fn check_manifest(sweep: &Sweep, out: &Path) -> Result<(), TrainError> {
    if out.join(MANIFEST_FILE).is_file() {
        let other = read_manifest(out)?;
        if other.name != sweep.name {
            return Err(TrainError::run_dir(
                out,
                format!(
                    "holds the sweep `{}`, not `{}`; choose another --out",
                    other.name, sweep.name
                ),
            ));
        }
    }
    Ok(())
}

/// `cell`'s folder and state; a folder whose config is not the one the sweep gives the cell is
/// an error.
fn plan_folder<'a>(
    sweep: &'a Sweep,
    out: &Path,
    cell: &'a Cell,
) -> Result<Planned<'a>, TrainError> {
    let dir = cell_dir(out, cell);
    let state = cell_state(&dir);
    if state != CellState::New {
        let found = ExperimentConfig::load(&dir.join(CONFIG_FILE), &[])?;
        let expected = expected_config(sweep, cell)?;
        if found != expected {
            return Err(TrainError::run_dir(
                &dir,
                format!(
                    "was run with another config than this sweep gives the cell ({}); \
                     remove the folder to rerun it, or choose another --out",
                    first_difference(&found, &expected)
                ),
            ));
        }
    }
    Ok(Planned { cell, dir, state })
}

/// Creates `out` and writes the manifest (updated when the grid was extended).
pub fn init_out(sweep: &Sweep, out: &Path) -> Result<(), TrainError> {
    fs::create_dir_all(out.join(CELLS_DIR)).map_err(|e| TrainError::io(out, e))?;
    let json = serde_json::to_string_pretty(sweep).expect("a sweep serialises");
    write_atomic(&out.join(MANIFEST_FILE), json.as_bytes())
}

/// The manifest of the output folder `out`.
pub fn read_manifest(out: &Path) -> Result<Sweep, TrainError> {
    let path = out.join(MANIFEST_FILE);
    if !path.is_file() {
        return Err(TrainError::run_dir(
            out,
            format!("is not a sweep output folder (no {MANIFEST_FILE}); sweeps are made by `fairl sweep --config`"),
        ));
    }
    let text = fs::read_to_string(&path).map_err(|e| TrainError::io(&path, e))?;
    serde_json::from_str(&text).map_err(|e| TrainError::Invalid(format!("{}: {e}", path.display())))
}

/// Writes `cell.json` as soon as the run directory exists, so that an interrupted cell is
/// identifiable too.
struct RecordingObserver<'o> {
    inner: &'o mut dyn Observer,
    record: Option<(&'o Sweep, &'o Cell, PathBuf)>,
}

impl Observer for RecordingObserver<'_> {
    fn start(&mut self, total_epochs: usize, completed: usize) {
        if let Some((sweep, cell, dir)) = self.record.take() {
            // Best effort: the record is written again when the cell finishes.
            let _ = write_record(sweep, cell, &dir);
        }
        self.inner.start(total_epochs, completed);
    }
    fn epoch(&mut self, record: &EpochRecord, state: &TrainState) {
        self.inner.epoch(record, state);
    }
    fn note(&mut self, message: &str) {
        self.inner.note(message);
    }
    fn finish(&mut self) {
        self.inner.finish();
    }
}

/// Trains `planned`'s cell when new, resumes it when interrupted, or reads its summary when
/// finished. Returns the state it was found in and its summary. An error (other than another
/// process holding the cell) is kept in the cell's `failure.json` for `fairl sweep --status`,
/// and a finished attempt removes it.
pub fn run_cell(
    sweep: &Sweep,
    planned: &Planned<'_>,
    observer: &mut dyn Observer,
) -> Result<(CellState, Summary), TrainError> {
    match attempt_cell(sweep, planned, observer) {
        Ok(done) => {
            failure::clear_failure(&planned.dir)?;
            Ok(done)
        }
        Err(e @ TrainError::InUse { .. }) => Err(e),
        Err(e) => {
            // Best effort: the error itself is what the caller reports.
            let _ = failure::record_failure(&planned.dir, &e.to_string());
            Err(e)
        }
    }
}

fn attempt_cell(
    sweep: &Sweep,
    planned: &Planned<'_>,
    observer: &mut dyn Observer,
) -> Result<(CellState, Summary), TrainError> {
    let Planned { cell, dir, .. } = planned;
    if cell_state(dir) == CellState::Finished {
        let summary = Summary::read(&dir.join(SUMMARY_FILE))?;
        write_record(sweep, cell, dir)?;
        return Ok((CellState::Finished, summary));
    }
    // Another process (a second sweep on this folder, or a shard sharing it) may hold the cell:
    // then this is `TrainError::InUse`, and the caller skips the cell.
    let lock = lock::lock(dir)?;
    // The state is read again under the lock: the other process may have moved on.
    let state = cell_state(dir);
    let mut recording = RecordingObserver {
        inner: observer,
        record: Some((sweep, cell, dir.clone())),
    };
    let summary = match state {
        CellState::Finished => Summary::read(&dir.join(SUMMARY_FILE))?,
        CellState::Interrupted => match run::resume_with(dir, &mut recording, Some(&lock))? {
            Resumed::AlreadyFinished(s) | Resumed::Finished(s) => s,
        },
        CellState::New => {
            let prepared = run::prepare(&sweep.base, &cell.overrides, None)?;
            // A folder without config and scaling holds nothing of value (at most an earlier
            // cell.json, or a start that was killed before its first file): replace it.
            run::train_with(prepared, dir, true, &mut recording, Some(&lock))?
        }
    };
    write_record(sweep, cell, dir)?;
    Ok((state, summary))
}
