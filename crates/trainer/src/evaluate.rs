//! `fairl evaluate`: the metrics of a finished run, on its own data or on another dataset with the
//! same feature space (the VR function transfers to a new MDP).

use std::path::Path;

use burn::module::Module;
use fairl_model::VrFunction;
use serde::{Deserialize, Serialize};

use crate::data;
use crate::error::TrainError;
use crate::metrics::ground_truth;
use crate::run::{self, SUMMARY_FILE};
use crate::session::Session;

/// What `fairl evaluate` prints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Where the data came from: the run's own data or the `--data` folder.
    pub data: String,
    /// States of the MDP evaluated on.
    pub states: usize,
    /// Demonstrated (state, action) pairs of the dataset, over every trajectory.
    pub pairs: usize,
    /// Mean NLL over every demonstrated pair of the dataset.
    pub nll: f64,
    /// Mean NLL of the held-out split (the run's own data only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub valid_nll: Option<f64>,
    /// Pearson correlation of the extracted reward with the dataset's ground-truth reward; absent
    /// when the dataset has none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pearson: Option<f64>,
    /// Expected value difference from the ground-truth reward; absent without one or with
    /// `train.evd = false`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub evd: Option<f64>,
}

/// A finished run opened for inference: its config and scaling, a session on its data (or on
/// `data_dir`), and its final model.
pub struct FinishedRun {
    /// The run's config and feature scaling.
    pub run: run::OpenRun,
    /// A session on the run's data (or on `data_dir`), scaled with the run's scaling.
    pub session: Session,
    /// The final model (`model.bpk`) on the session's inference device.
    pub model: VrFunction,
}

/// Opens the finished run `run_dir` (evaluate, export, `Run.vr`), with an error that says what
/// to do when it has not finished.
pub fn open_finished(run_dir: &Path, data_dir: Option<&Path>) -> Result<FinishedRun, TrainError> {
    let opened = run::open(run_dir)?;
    if !run_dir.join(SUMMARY_FILE).is_file() {
        return Err(TrainError::run_dir(
            run_dir,
            "has not finished; run `fairl resume` on it first",
        ));
    }
    let dataset = data::load(&opened.config.data, run_dir, data_dir)?;
    let session = Session::new(&opened.config, dataset, Some(opened.scaling.clone()))?;
    let model_path = run_dir.join("model.bpk");
    let model = session
        .init_reported(&session.device)
        .try_load_file(&model_path)
        .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", model_path.display())))?;
    Ok(FinishedRun {
        run: opened,
        session,
        model,
    })
}

/// Evaluates the final model of `run_dir` on its data, or on `data_dir`.
pub fn evaluate(run_dir: &Path, data_dir: Option<&Path>) -> Result<Evaluation, TrainError> {
    let FinishedRun {
        run: opened,
        session,
        model,
    } = open_finished(run_dir, data_dir)?;
    let mut method = crate::methods::build(&session)?;
    let all: Vec<_> = session.dataset.demos.pairs().collect();
    let ex = session.in_pool(|| method.extract(&model));
    let gt = session
        .dataset
        .reward
        .as_deref()
        .map(|t| ground_truth(&session.dataset.mdp, t, &ex.r, opened.config.train.evd));
    Ok(Evaluation {
        data: data_dir
            .map(|d| d.display().to_string())
            .unwrap_or_else(|| "the run's own data".into()),
        states: session.states(),
        pairs: all.len(),
        nll: method.nll(&model, &all),
        valid_nll: (data_dir.is_none() && !session.valid_pairs.is_empty())
            .then(|| method.nll(&model, &session.valid_pairs)),
        pearson: gt.map(|g| g.pearson),
        evd: gt.and_then(|g| g.evd),
    })
}

/// f of the final model of `run_dir` on feature rows given in the run's own units (row-major,
/// `rows.len() / dim` rows of the run's feature columns): the run's scaling is applied first.
/// For feature rows of any MDP with the same features (the Python `Run.vr`).
///
/// With `model.value_coordinates` the run's columns end with each row's `grid_x` and `grid_y`:
/// either the rows have them, or `states` gives each row's state on the run's own grid and they
/// are appended here (state = x + y * width). `states` is refused for any other run.
pub fn vr_values(
    run_dir: &Path,
    rows: Vec<f32>,
    dim: usize,
    states: Option<&[usize]>,
) -> Result<Vec<f32>, TrainError> {
    let FinishedRun {
        run: opened,
        session,
        model,
    } = open_finished(run_dir, None)?;
    let names = opened.scaling.names;
    let (rows, dim) = match states {
        None => (rows, dim),
        Some(states) => with_cells(&session, rows, dim, states)?,
    };
    if dim != names.len() {
        return Err(TrainError::Invalid(format!(
            "the run was trained on {} feature columns ({}), got {dim}",
            names.len(),
            names.join(", ")
        )));
    }
    let features = fairl_mdp::Features::new(names, rows).map_err(TrainError::Data)?;
    let scaled = session.scaling.apply(&features)?;
    let f = session.in_pool(|| {
        fairl_model::extract::vr_values(
            &model,
            &scaled,
            &session.device,
            fairl_model::extract::DEFAULT_CHUNK,
        )
    });
    f.into_data()
        .try_to_vec::<f32>()
        .map_err(|e| TrainError::Invalid(format!("reading f back from the device: {e:?}")))
}

/// `rows` (`dim` columns each) with each row's cell of `states` on the run's grid appended, as
/// [`crate::data::with_grid_coordinates`] appends them to the run's own features.
fn with_cells(
    session: &Session,
    rows: Vec<f32>,
    dim: usize,
    states: &[usize],
) -> Result<(Vec<f32>, usize), TrainError> {
    if !session.config.model.value_coordinates() {
        return Err(TrainError::Invalid(
            "states: only a run with model.value_coordinates = true reads the cell of a row; \
             pass the feature rows alone"
                .into(),
        ));
    }
    let n = rows.len().checked_div(dim).unwrap_or(0);
    if states.len() != n {
        return Err(TrainError::Invalid(format!(
            "states: one state per feature row is needed ({n} rows), got {}",
            states.len()
        )));
    }
    let [width, height] = session
        .dataset
        .mdp
        .grid
        .ok_or_else(|| TrainError::Invalid("states: the run's dataset has no grid".into()))?;
    if let Some(s) = states.iter().find(|&&s| s >= width * height) {
        return Err(TrainError::Invalid(format!(
            "states: state {s} is not on the run's {width} x {height} grid"
        )));
    }
    let mut out = Vec::with_capacity(n * (dim + 2));
    for (row, &s) in rows.chunks_exact(dim.max(1)).zip(states) {
        out.extend_from_slice(row);
        out.extend_from_slice(&data::cell_coordinates(s, width));
    }
    Ok((out, dim + 2))
}
