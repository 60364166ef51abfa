//! `fairl.train` and `fairl.Run`: the command line's training and run directories from Python.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use fairl_plot::reward as reward_plot;
use fairl_trainer::checkpoint::TrainState;
use fairl_trainer::metrics::EpochRecord;
use fairl_trainer::output::Summary;
use fairl_trainer::progress::Progress;
use fairl_trainer::run::{self, SUMMARY_FILE};
use fairl_trainer::train::Observer;
use fairl_trainer::{evaluate, ExperimentConfig, TrainError};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::toml_value;
use crate::dataset::Dataset;
use crate::errors;

/// The `set` dictionary as the command line's `--set section.key=value` arguments; a value of
/// None removes the key (`--set section.key=`), so that its default applies.
fn overrides(set: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    let mut out = Vec::new();
    if let Some(set) = set {
        for (k, v) in set.iter() {
            let k: String = k.extract().map_err(|_| {
                PyTypeError::new_err("set: keys are strings such as \"train.epochs\"")
            })?;
            if v.is_none() {
                out.push(format!("{k}="));
                continue;
            }
            let v = toml_value(&v)
                .map_err(|e| crate::errors::FairlError::new_err(format!("set[{k:?}]: {e}")))?;
            out.push(format!("{k}={v}"));
        }
    }
    Ok(out)
}

/// The experiment config of `config` (a TOML path, a dict of the TOML's structure, or None for
/// the library defaults), with `set` applied. When the data comes from elsewhere (`data_given`),
/// the config's own `[data]` is replaced by a placeholder that the data then replaces.
fn experiment(
    config: Option<&Bound<'_, PyAny>>,
    set: &[String],
    data_given: bool,
) -> PyResult<(ExperimentConfig, PathBuf)> {
    let (mut table, origin): (toml::Table, PathBuf) = match config {
        None => (toml::Table::new(), PathBuf::from("<library defaults>")),
        Some(c) if c.is_instance_of::<PyDict>() => match toml_value(c) {
            Ok(toml::Value::Table(t)) => (t, PathBuf::from("<config dict>")),
            Ok(_) => return Err(PyTypeError::new_err("config: a dict of TOML sections")),
            Err(e) => return Err(crate::errors::FairlError::new_err(format!("config: {e}"))),
        },
        Some(c) => {
            let path: PathBuf = c
                .extract()
                .map_err(|_| PyTypeError::new_err("config: a TOML path, a dict or None"))?;
            let text = std::fs::read_to_string(&path)
                .map_err(|e| errors::train(TrainError::io(&path, e)))?;
            let table = toml::from_str(&text).map_err(|e: toml::de::Error| {
                crate::errors::FairlError::new_err(format!("{}: {e}", path.display()))
            })?;
            (table, path)
        }
    };
    if data_given {
        let mut placeholder = toml::Table::new();
        placeholder.insert("dir".into(), toml::Value::String(".".into()));
        table.insert("data".into(), toml::Value::Table(placeholder));
    }
    let text =
        toml::to_string(&table).map_err(|e| crate::errors::FairlError::new_err(e.to_string()))?;
    let config = ExperimentConfig::parse(&text, &origin, set).map_err(errors::train)?;
    Ok((config, origin))
}

/// `fairl.train(data=None, config=None, set=None, out=None, progress=False, force=False)`: trains as
/// `fairl train` does and returns the [`Run`]. `data`: a `Dataset`, a dataset directory, or None
/// (the config's `[data]`); `out`: the run directory to create (then `fairl resume` and
/// `evaluate` read it), or None for a temporary one that lives as long as the returned `Run`;
/// `progress`: the command line's progress output; `force`: replace the files of an existing
/// non-empty `out`, as `--force` does. Training runs on its own thread without the
/// GIL; Ctrl-C stops it at the next epoch boundary with a checkpoint, and raises
/// `KeyboardInterrupt` naming the run directory that `fairl resume` continues.
#[pyfunction]
#[pyo3(signature = (data=None, config=None, set=None, out=None, progress=false, force=false))]
pub fn train(
    py: Python<'_>,
    data: Option<&Bound<'_, PyAny>>,
    config: Option<&Bound<'_, PyAny>>,
    set: Option<&Bound<'_, PyDict>>,
    out: Option<PathBuf>,
    progress: bool,
    force: bool,
) -> PyResult<Run> {
    let set = overrides(set)?;
    let (config, origin) = experiment(config, &set, data.is_some())?;
    let (dir, tmp) = match out {
        Some(dir) => (dir, None),
        None => {
            let tmp = tempfile::tempdir()
                .map_err(|e| errors::train(TrainError::io("a temporary folder", e)))?;
            (tmp.path().join("run"), Some(tmp))
        }
    };
    let base = origin.parent().unwrap_or(Path::new(".")).to_path_buf();
    let source = match data {
        None => Source::Files(None),
        Some(d) => match d.extract::<PyRef<'_, Dataset>>() {
            Ok(ds) => Source::Memory(Box::new(ds.inner.clone())),
            Err(_) => Source::Files(Some(d.extract().map_err(|_| {
                PyTypeError::new_err("data: a fairl.Dataset, a dataset directory or None")
            })?)),
        },
    };
    let stop = AtomicBool::new(false);
    let mut observer = Interruptible {
        progress: Progress::new(!progress),
        stop: &stop,
    };
    let mut interrupt: Option<PyErr> = None;
    let outcome = std::thread::scope(|scope| {
        let worker = scope.spawn(|| -> Result<Summary, TrainError> {
            let summary = match source {
                Source::Memory(dataset) => {
                    run::train_in_memory(config, *dataset, &dir, force, &mut observer)?
                }
                Source::Files(data_dir) => {
                    let prepared = run::prepare_config(config, &base, data_dir.as_deref())?;
                    run::train(prepared, &dir, force, &mut observer)?
                }
            };
            reward_plot::write(&dir)?;
            Ok(summary)
        });
        // Python runs signal handlers on its main thread only: this thread waits without the
        // GIL and, between waits, lets a pending Ctrl-C raise; the worker then stops at the
        // next epoch boundary.
        while !worker.is_finished() {
            py.detach(|| std::thread::sleep(Duration::from_millis(20)));
            if interrupt.is_none() {
                if let Err(e) = py.check_signals() {
                    stop.store(true, Ordering::SeqCst);
                    interrupt = Some(e);
                }
            }
        }
        worker.join()
    });
    match outcome {
        Err(panic) => Err(PyRuntimeError::new_err(format!(
            "fairl: training panicked (a bug; please report it): {}",
            panic_message(&panic)
        ))),
        Ok(Err(e)) => Err(errors::train(e)),
        // A Ctrl-C that came as the run finished is not swallowed.
        Ok(Ok(_)) => match interrupt {
            Some(e) => Err(e),
            None => Ok(Run { dir, _tmp: tmp }),
        },
    }
}

/// Where `train` reads its data from.
enum Source {
    Memory(Box<fairl_mdp::Dataset>),
    /// A dataset directory, or None for the config's `[data]`.
    Files(Option<PathBuf>),
}

/// The progress output, and the flag the main thread sets on Ctrl-C.
struct Interruptible<'a> {
    progress: Progress,
    stop: &'a AtomicBool,
}

impl Observer for Interruptible<'_> {
    fn start(&mut self, total_epochs: usize, completed: usize) {
        self.progress.start(total_epochs, completed)
    }
    fn epoch(&mut self, record: &EpochRecord, state: &TrainState) {
        self.progress.epoch(record, state)
    }
    fn note(&mut self, message: &str) {
        self.progress.note(message)
    }
    fn warn(&mut self, message: &str) {
        self.progress.warn(message)
    }
    fn finish(&mut self) {
        self.progress.finish()
    }
    fn interrupted(&mut self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }
}

/// The text of a panic's payload.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "no message".into())
}

/// A finished run directory, read into numpy arrays.
#[pyclass(module = "fairl")]
pub struct Run {
    dir: PathBuf,
    /// The temporary folder of a run trained with `out=None`, removed with the `Run`.
    _tmp: Option<tempfile::TempDir>,
}

/// A float array `[n, d]` as row-major f32 rows and `d`; `what` names the method in the error.
fn feature_rows(
    py: Python<'_>,
    features: &Bound<'_, PyAny>,
    what: &str,
) -> PyResult<(Vec<f32>, usize)> {
    let np = py.import("numpy")?;
    let x = np.call_method1("ascontiguousarray", (features, np.getattr("float32")?))?;
    let x: PyReadonlyArray2<f32> = x.extract().map_err(|_| {
        crate::errors::FairlError::new_err(format!("{what}: expected a float array [n, d]"))
    })?;
    Ok((x.as_slice()?.to_vec(), x.shape()[1]))
}

/// The second column of `state,value` rows: `[states]`.
fn column(path: &Path) -> PyResult<Vec<f64>> {
    let text = std::fs::read_to_string(path).map_err(|e| errors::train(TrainError::io(path, e)))?;
    text.lines()
        .skip(1)
        .enumerate()
        .map(|(i, line)| {
            line.split(',')
                .nth(1)
                .and_then(|v| v.parse::<f64>().ok())
                .ok_or_else(|| {
                    crate::errors::FairlError::new_err(format!(
                        "{}:{}: not `state,value`",
                        path.display(),
                        i + 2
                    ))
                })
        })
        .collect()
}

#[pymethods]
impl Run {
    /// A run directory written by `fairl train` or by `train(out=...)`; it must have finished.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        run::open(&path).map_err(errors::train)?;
        if !path.join(SUMMARY_FILE).is_file() {
            return Err(errors::train(TrainError::run_dir(
                &path,
                "has not finished; run `fairl resume` on it first",
            )));
        }
        Ok(Self {
            dir: path,
            _tmp: None,
        })
    }

    /// The run directory.
    #[getter]
    fn dir(&self) -> PathBuf {
        self.dir.clone()
    }

    /// The learned reward of every state `[S]` (`reward.csv`).
    #[getter]
    fn reward<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_vec(
            py,
            column(&self.dir.join("reward.csv"))?,
        ))
    }

    /// V of every state `[S]` (`value.csv`).
    #[getter]
    fn value<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_vec(py, column(&self.dir.join("value.csv"))?))
    }

    /// Q of every state and action `[S, A]` (`q.csv`; absent with `train.write_q = false`).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let path = self.dir.join("q.csv");
        let text =
            std::fs::read_to_string(&path).map_err(|e| errors::train(TrainError::io(&path, e)))?;
        let mut rows: Vec<(usize, usize, f64)> = Vec::new();
        for (i, line) in text.lines().enumerate().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let parsed = (f.len() == 3)
                .then(|| Some((f[0].parse().ok()?, f[1].parse().ok()?, f[2].parse().ok()?)))
                .flatten();
            rows.push(parsed.ok_or_else(|| {
                crate::errors::FairlError::new_err(format!(
                    "{}:{}: not `state,action,q`",
                    path.display(),
                    i + 1
                ))
            })?);
        }
        let states = rows.iter().map(|r| r.0 + 1).max().unwrap_or(0);
        let actions = rows.iter().map(|r| r.1 + 1).max().unwrap_or(0);
        let mut q = vec![f64::NAN; states * actions];
        for (s, a, v) in rows {
            q[s * actions + a] = v;
        }
        PyArray1::from_vec(py, q).reshape([states, actions])
    }

    /// `summary.json` as a dict.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let path = self.dir.join(SUMMARY_FILE);
        let text =
            std::fs::read_to_string(&path).map_err(|e| errors::train(TrainError::io(&path, e)))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// `metrics.csv` as a dict: column name -> float array (NaN where a row has no value).
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let path = self.dir.join("metrics.csv");
        let text =
            std::fs::read_to_string(&path).map_err(|e| errors::train(TrainError::io(&path, e)))?;
        let mut lines = text.lines();
        let names: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
        let mut columns = vec![Vec::new(); names.len()];
        for line in lines {
            for (j, v) in line.split(',').enumerate().take(names.len()) {
                columns[j].push(v.parse::<f64>().unwrap_or(f64::NAN));
            }
        }
        let out = PyDict::new(py);
        for (name, values) in names.into_iter().zip(columns) {
            out.set_item(name, PyArray1::from_vec(py, values))?;
        }
        Ok(out)
    }

    /// f of the trained VR function on feature rows `[n, d]` (in the dataset's units; the run's
    /// scaling is applied): `[n]`. With terminal states the run's reward, value and q are those
    /// of f + `summary["f_shift"]`. With `model.value_coordinates` the value head also reads
    /// each row's cell: `states` `[n]` (states of the run's grid) appends their grid_x, grid_y,
    /// or the rows end with them.
    #[pyo3(signature = (features, states = None))]
    fn vr<'py>(
        &self,
        py: Python<'py>,
        features: &Bound<'py, PyAny>,
        states: Option<Vec<usize>>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let (rows, dim) = feature_rows(py, features, "vr")?;
        let dir = self.dir.clone();
        let f = py
            .detach(|| evaluate::vr_values(&dir, rows, dim, states.as_deref()))
            .map_err(errors::train)?;
        Ok(PyArray1::from_vec(py, f))
    }

    /// The reward head of a split-heads run (an MLP or a GP reward head) on feature rows `[n, d]`
    /// (in the dataset's units, the features alone: a value head's cell coordinates are not
    /// needed): `[n]`. A run of one function for f (the paper's joint heads, linear, the paper's
    /// GP) has no reward head: its reward needs
    /// the MDP, so this raises FairlError and says to use `reward` or `evaluate`.
    fn reward_of<'py>(
        &self,
        py: Python<'py>,
        features: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let (rows, dim) = feature_rows(py, features, "reward_of")?;
        let dir = self.dir.clone();
        let r = py
            .detach(|| evaluate::reward_values(&dir, rows, dim))
            .map_err(errors::train)?;
        Ok(PyArray1::from_vec(py, r))
    }

    /// pearson, evd and the NLL of every demonstrated pair on another dataset with the same
    /// features, as `fairl evaluate RUN --data DIR`: a dict.
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        data: PyRef<'py, Dataset>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let tmp = tempfile::tempdir()
            .map_err(|e| errors::train(TrainError::io("a temporary folder", e)))?;
        let data_dir = tmp.path().join("data");
        data.inner.write(&data_dir).map_err(errors::mdp)?;
        let dir = self.dir.clone();
        let e = py
            .detach(|| evaluate::evaluate(&dir, Some(&data_dir)))
            .map_err(errors::train)?;
        let out = PyDict::new(py);
        out.set_item("pearson", e.pearson)?;
        out.set_item("evd", e.evd)?;
        out.set_item("nll", e.nll)?;
        out.set_item("states", e.states)?;
        out.set_item("pairs", e.pairs)?;
        Ok(out)
    }

    /// Writes the VR function (MLP or linear) as safetensors, as `fairl export RUN --out PATH`:
    /// `layer{i}.weight` [in, out], `layer{i}.bias` [out] (split heads: `reward.` and `value.`
    /// prefixes, f = r + gamma V), `feature_mean` / `feature_std` [d] when features are
    /// normalised, and metadata `kind`, `heads`, `activation`, `hidden`, `gamma`.
    fn export_safetensors(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let dir = self.dir.clone();
        py.detach(|| fairl_trainer::export::export_safetensors(&dir, &path))
            .map_err(errors::train)
    }

    fn __repr__(&self) -> String {
        format!("Run({:?})", self.dir)
    }
}
