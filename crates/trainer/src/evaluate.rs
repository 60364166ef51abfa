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
    /// Route metrics of the dataset's held-out trips (`heldout.csv`, [`crate::routes`]); absent
    /// without them.
    #[serde(default, flatten, skip_serializing_if = "Option::is_none")]
    pub routes: Option<crate::routes::RouteMetrics>,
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
    let model_path = run_dir.join(crate::model_dir::MODEL_FILE);
    let model = session
        .init_reported(&session.device)
        .try_load_file(&model_path)
        .map_err(|e| TrainError::model_mismatch(&model_path, e))?;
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
    let mut method = crate::registry::build(&session)?;
    let all: Vec<_> = session.dataset.demos.pairs().collect();
    let ex = session.in_pool(|| method.extract(&model));
    let gt = session.dataset.reward.as_deref().map(|t| {
        let goals = session.dataset.demos.goal_trips();
        ground_truth(
            &session.dataset.mdp,
            t,
            &ex.r,
            opened.config.train.evd,
            &goals,
        )
    });
    let dir = data_dir.or(opened.config.data.dir.as_deref());
    let routes = crate::routes::heldout_trips(&session.dataset, dir)?
        .and_then(|h| crate::routes::route_metrics(&mut *method, &model, &session.dataset, &h));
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
        routes,
    })
}

/// f of the final model of `run_dir` on feature rows given in the run's own units (row-major,
/// `rows.len() / dim` rows of the run's feature columns): the run's scaling is applied first.
/// For feature rows of any MDP with the same features (the Python `Run.vr`).
///
/// With `model.value_coordinates` the run's columns end with each row's `grid_x` and `grid_y`:
/// either the rows have them, or `states` gives each row's state on the run's own grid and they
/// are appended here (state = x + y * width). `states` is refused for any other run, and rows of
/// the features alone without `states` get an error that says what to pass.
pub fn vr_values(
    run_dir: &Path,
    rows: Vec<f32>,
    dim: usize,
    states: Option<&[usize]>,
) -> Result<Vec<f32>, TrainError> {
    let finished = open_finished(run_dir, None)?;
    let session = &finished.session;
    let names = &finished.run.scaling.names;
    let (rows, dim) = match states {
        None => (rows, dim),
        Some(states) => with_cells(session, rows, dim, states)?,
    };
    let cells = session.config.model.value_coordinates();
    let coordinates = data::COORDINATE_COLUMNS.len();
    if cells && dim + coordinates == names.len() {
        let [width, height] = session.dataset.mdp.grid.unwrap_or_default();
        return Err(TrainError::Invalid(format!(
            "this run's value head also reads each state's cell, so f needs it: pass states (one \
             state index per feature row, on the run's {width} x {height} grid), or append the \
             columns grid_x, grid_y to the {dim} feature columns; the reward head alone reads the \
             features alone (Python: Run.reward_of(features))"
        )));
    }
    on_rows(&finished, rows, dim, |model, scaled, device| {
        fairl_model::extract::vr_values(model, scaled, device, fairl_model::extract::DEFAULT_CHUNK)
    })
}

/// The reward head of the final model of `run_dir` on feature rows in the run's own units
/// (row-major, `dim` columns: the features alone, without the cell coordinates that a value head
/// with `model.value_coordinates` reads): `[n]`. For split heads only, whose reward is a function
/// of the features; the other families learn f alone, and their reward R = f - gamma V needs the
/// MDP's transitions, so the error says to evaluate on a dataset instead (the Python
/// `Run.reward_of`).
pub fn reward_values(run_dir: &Path, rows: Vec<f32>, dim: usize) -> Result<Vec<f32>, TrainError> {
    let finished = open_finished(run_dir, None)?;
    let session = &finished.session;
    let names = &finished.run.scaling.names;
    if session.config.model.heads() != crate::config::VrHeads::Split {
        return Err(TrainError::Invalid(
            "this run learns f alone (no reward head: model.heads is not \"split\"), and its \
             reward R = f - gamma V(next state) needs the MDP's transitions: read the run's \
             reward.csv (Python: Run.reward) or evaluate it on a dataset (Run.evaluate)"
                .into(),
        ));
    }
    // The reward head never reads the cell columns: zeros stand in for them.
    let features = names.len()
        - if session.config.model.value_coordinates() {
            data::COORDINATE_COLUMNS.len()
        } else {
            0
        };
    if dim != features {
        return Err(TrainError::Invalid(format!(
            "the reward head reads the run's {features} feature columns ({}), got {dim}",
            names[..features].join(", ")
        )));
    }
    let n = rows.len().checked_div(dim).unwrap_or(0);
    let mut padded = Vec::with_capacity(n * names.len());
    for row in rows.chunks_exact(dim.max(1)) {
        padded.extend_from_slice(row);
        padded.resize(padded.len() + names.len() - features, 0.0);
    }
    on_rows(&finished, padded, names.len(), |model, scaled, device| {
        fairl_model::extract::reward_head_values(
            model,
            scaled,
            device,
            fairl_model::extract::DEFAULT_CHUNK,
        )
        .expect("split heads have a reward head")
    })
}

/// `head` of the finished run's model on `rows` (`dim` columns, the run's own, unscaled), read
/// back.
fn on_rows(
    finished: &FinishedRun,
    rows: Vec<f32>,
    dim: usize,
    head: impl FnOnce(&VrFunction, &fairl_mdp::Features, &burn::tensor::Device) -> burn::tensor::Tensor<1>
        + Send,
) -> Result<Vec<f32>, TrainError> {
    let names = &finished.run.scaling.names;
    if dim != names.len() {
        return Err(TrainError::Invalid(format!(
            "the run was trained on {} feature columns ({}), got {dim}",
            names.len(),
            names.join(", ")
        )));
    }
    let session = &finished.session;
    let features = fairl_mdp::Features::new(names.clone(), rows).map_err(TrainError::Data)?;
    let scaled = session.scaling.apply(&features)?;
    let values = session.in_pool(|| head(&finished.model, &scaled, &session.device));
    values
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| TrainError::Invalid(format!("reading values back from the device: {e:?}")))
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
