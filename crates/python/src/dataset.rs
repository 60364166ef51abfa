//! `fairl.Dataset` and `fairl.generate`: numpy arrays to and from a [`fairl_mdp::Dataset`].

use std::path::PathBuf;

use fairl_mdp::{
    Dataset as MdpDataset, Demonstrations, Features, Mdp, Step, Trajectory, Transitions,
};
use fairl_trainer::config::GenerateConfig;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use numpy::{PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::errors;

/// A dataset: an MDP with sparse transitions, a feature row per state, demonstrations and an
/// optional true reward; the directory format of the command line (`Dataset.load`, `save`).
#[pyclass(module = "fairl")]
#[derive(Clone)]
pub struct Dataset {
    pub inner: MdpDataset,
}

/// `np.ascontiguousarray(obj, dtype)`: arrays of any numeric dtype (and nested lists) are taken.
fn as_array<'py>(obj: &Bound<'py, PyAny>, dtype: &str) -> PyResult<Bound<'py, PyAny>> {
    let np = obj.py().import("numpy")?;
    np.call_method1("ascontiguousarray", (obj, np.getattr(dtype)?))
}

fn bad(message: impl Into<String>) -> PyErr {
    crate::errors::FairlError::new_err(message.into())
}

/// A `[states, d]` float array as features named `f0`, `f1`, ...
fn feature_table(obj: &Bound<'_, PyAny>) -> PyResult<Features> {
    let x = as_array(obj, "float32")?;
    let x: PyReadonlyArray2<f32> = x
        .extract()
        .map_err(|_| bad("features: expected a float array [states, d]"))?;
    let names = (0..x.shape()[1]).map(|j| format!("f{j}")).collect();
    Features::new(names, x.as_slice()?.to_vec()).map_err(errors::mdp)
}

/// `available`: a `[states, actions]` bool array, as `(actions, row-major flags)`.
fn availability(obj: &Bound<'_, PyAny>, states: usize) -> PyResult<(usize, Vec<bool>)> {
    let flags = as_array(obj, "bool_")?;
    let flags: PyReadonlyArray2<bool> = flags
        .extract()
        .map_err(|_| bad("available: expected a bool array [states, actions]"))?;
    let shape = flags.shape().to_vec();
    if shape[0] != states || shape[1] == 0 {
        return Err(bad(format!(
            "available: shape {shape:?}, expected [{states}, actions] for {states} states"
        )));
    }
    Ok((shape[1], flags.as_slice()?.to_vec()))
}

/// Checks that (state, action) pair `row` (`s * actions + a`) has successors exactly where
/// `available` says it is available (when given: otherwise an empty row is an error, since an
/// all-zero row of a dense array may be a mistake), naming the arguments.
fn check_available(
    row: usize,
    actions: usize,
    has_successors: bool,
    available: Option<&[bool]>,
    form: &str,
) -> PyResult<()> {
    let (s, a) = (row / actions, row % actions);
    match (available.map(|f| f[row]), has_successors) {
        (Some(true), false) => Err(bad(format!(
            "available[{s}, {a}] is True but {form} gives state {s} action {a} no successor"
        ))),
        (Some(false), true) => Err(bad(format!(
            "available[{s}, {a}] is False but {form} gives state {s} action {a} successors: \
             leave them out, or make the action available"
        ))),
        (None, false) => Err(bad(format!(
            "{form} gives state {s} action {a} no successor: if the action is unavailable \
             there, say so with available[{s}, {a}] = False (a bool array [states, actions])"
        ))),
        _ => Ok(()),
    }
}

/// The sparse transitions of a dense `[S, A, S]` array or of four 1-D arrays
/// `(state, action, next_state, prob)`, with the availability of each (state, action) pair:
/// `available` `[S, A]` where given, otherwise every pair of the dense form and the pairs that
/// the four arrays name (the others are unavailable).
fn transitions(
    obj: &Bound<'_, PyAny>,
    states: usize,
    available: Option<&Bound<'_, PyAny>>,
) -> PyResult<Transitions> {
    let available = available.map(|a| availability(a, states)).transpose()?;
    if let Ok(parts) = obj.cast::<PyTuple>() {
        if parts.len() != 4 {
            return Err(bad(format!(
                "transitions: a tuple of four 1-D arrays (state, action, next_state, prob), got {}",
                parts.len()
            )));
        }
        let ints = |i: usize| -> PyResult<Vec<i64>> {
            let a = as_array(&parts.get_item(i)?, "int64")?;
            let a: PyReadonlyArray1<i64> = a.extract().map_err(|_| {
                bad(format!(
                    "transitions[{i}]: expected a 1-D array of integers"
                ))
            })?;
            Ok(a.as_slice()?.to_vec())
        };
        let (s, a, n) = (ints(0)?, ints(1)?, ints(2)?);
        let p = as_array(&parts.get_item(3)?, "float64")?;
        let p: PyReadonlyArray1<f64> = p
            .extract()
            .map_err(|_| bad("transitions[3]: expected a 1-D array of probabilities"))?;
        let p = p.as_slice()?.to_vec();
        if s.len() != a.len() || a.len() != n.len() || n.len() != p.len() {
            return Err(bad(format!(
                "transitions: the four arrays have {}, {}, {} and {} entries",
                s.len(),
                a.len(),
                n.len(),
                p.len()
            )));
        }
        let named = a.iter().copied().max().unwrap_or(-1) + 1;
        let actions = match &available {
            Some((actions, _)) if named > *actions as i64 => {
                return Err(bad(format!(
                    "transitions[1] names action {} but available has {actions} columns",
                    named - 1
                )))
            }
            Some((actions, _)) => *actions as i64,
            None => named,
        };
        let mut rows: Vec<Vec<(u32, f32)>> = vec![Vec::new(); states * actions.max(0) as usize];
        for i in 0..s.len() {
            let in_range = |v: i64, n: usize| v >= 0 && (v as usize) < n;
            if !in_range(s[i], states) || !in_range(n[i], states) || a[i] < 0 {
                return Err(bad(format!(
                    "transitions entry {i}: state {}, action {}, next_state {} out of range \
                     (states 0..{states})",
                    s[i], a[i], n[i]
                )));
            }
            rows[s[i] as usize * actions as usize + a[i] as usize].push((n[i] as u32, p[i] as f32));
        }
        if let Some((_, flags)) = &available {
            for (row, succ) in rows.iter().enumerate() {
                let form = "transitions (state, action, next_state, prob)";
                check_available(row, actions as usize, !succ.is_empty(), Some(flags), form)?;
            }
        }
        return Transitions::from_fn(states, actions as usize, |s, a, out| {
            out.extend_from_slice(&rows[s * actions as usize + a])
        })
        .map_err(errors::mdp);
    }
    let dense = as_array(obj, "float64")?;
    let dense: PyReadonlyArray3<f64> = dense.extract().map_err(|_| {
        bad("transitions: expected a dense [states, actions, states] array or a tuple of four 1-D arrays")
    })?;
    let shape = dense.shape().to_vec();
    if shape[0] != states || shape[2] != states {
        return Err(bad(format!(
            "transitions: shape {shape:?}, expected [{states}, actions, {states}] for {states} states"
        )));
    }
    let view = dense.as_array();
    let actions = shape[1];
    if let Some((columns, _)) = &available {
        if *columns != actions {
            return Err(bad(format!(
                "available: {columns} columns for the {actions} actions of transitions"
            )));
        }
    }
    let flags = available.as_ref().map(|(_, f)| f.as_slice());
    for row in 0..states * actions {
        let (s, a) = (row / actions, row % actions);
        let any = view
            .slice(numpy::ndarray::s![s, a, ..])
            .iter()
            .any(|&p| p != 0.0);
        check_available(
            row,
            actions,
            any,
            flags,
            &format!("transitions[{s}, {a}, :]"),
        )?;
    }
    Transitions::from_fn(states, shape[1], |s, a, out| {
        for (n, &p) in view.slice(numpy::ndarray::s![s, a, ..]).iter().enumerate() {
            if p != 0.0 {
                out.push((n as u32, p as f32));
            }
        }
    })
    .map_err(errors::mdp)
}

/// Demonstrations from `[N, 2]` (state, action) rows, one trajectory, `[N, 4]`
/// (trajectory, step, state, action) rows, or `[N, 5]` rows that add each trip's destination
/// (`goal`, the same on every row of a trajectory).
fn demonstrations(obj: &Bound<'_, PyAny>) -> PyResult<Demonstrations> {
    let rows = as_array(obj, "int64")?;
    let rows: PyReadonlyArray2<i64> = rows
        .extract()
        .map_err(|_| bad("demos: expected an integer array [N, 2], [N, 4] or [N, 5]"))?;
    let view = rows.as_array();
    let cols = view.ncols();
    let index = |v: i64| (0..=u32::MAX as i64).contains(&v).then_some(v as u32);
    let step = |s: i64, a: i64, g: Option<i64>, i: usize| -> PyResult<Step> {
        let goal = match g {
            None => None,
            Some(g) => {
                Some(index(g).ok_or_else(|| bad(format!("demos row {i}: goal {g} out of range")))?)
            }
        };
        match (index(s), index(a)) {
            (Some(state), Some(action)) => Ok(Step {
                state,
                action,
                goal,
            }),
            _ => Err(bad(format!(
                "demos row {i}: state {s}, action {a} out of range"
            ))),
        }
    };
    let mut trajectories: Vec<(i64, Vec<(i64, Step)>)> = Vec::new();
    for (i, row) in view.outer_iter().enumerate() {
        let (id, order, s, a, g) = match cols {
            2 => (0, i as i64, row[0], row[1], None),
            4 => (row[0], row[1], row[2], row[3], None),
            5 => (row[0], row[1], row[2], row[3], Some(row[4])),
            _ => return Err(bad(format!("demos: {cols} columns, expected 2, 4 or 5"))),
        };
        let st = step(s, a, g, i)?;
        match trajectories.iter_mut().find(|(t, _)| *t == id) {
            Some((_, steps)) => steps.push((order, st)),
            None => trajectories.push((id, vec![(order, st)])),
        }
    }
    let mut out = Vec::with_capacity(trajectories.len());
    for (id, mut steps) in trajectories {
        if id < 0 {
            return Err(bad(format!("demos: trajectory id {id} is negative")));
        }
        steps.sort_by_key(|(order, _)| *order);
        out.push(Trajectory {
            id: id as u64,
            steps: steps.into_iter().map(|(_, s)| s).collect(),
        });
    }
    out.sort_by_key(|t| t.id);
    Ok(Demonstrations::new(out))
}

#[pymethods]
impl Dataset {
    /// `Dataset(features, transitions, demos, gamma, reward=None, grid=None, terminal=None,
    /// available=None)`: `terminal` lists the states where an episode ends (their value is 0);
    /// `available` `[states, actions]` marks the actions each state has (variable action sets:
    /// an unavailable pair has no successors, and a state without any must be terminal).
    #[new]
    #[pyo3(signature = (features, transitions, demos, gamma, reward=None, grid=None, terminal=None, available=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        features: &Bound<'_, PyAny>,
        transitions: &Bound<'_, PyAny>,
        demos: &Bound<'_, PyAny>,
        gamma: f64,
        reward: Option<&Bound<'_, PyAny>>,
        grid: Option<(usize, usize)>,
        terminal: Option<Vec<i64>>,
        available: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let features = feature_table(features)?;
        let states = features.states();
        let transitions = self::transitions(transitions, states, available)?;
        let mut mdp = Mdp::new(gamma, transitions).map_err(errors::mdp)?;
        mdp.grid = grid.map(|(w, h)| [w, h]);
        if let Some(terminal) = terminal {
            let states = terminal
                .iter()
                .map(|&s| {
                    u32::try_from(s).map_err(|_| bad(format!("terminal: state {s} is negative")))
                })
                .collect::<PyResult<Vec<u32>>>()?;
            mdp.set_terminal(states)
                .map_err(|e| bad(format!("terminal: {e}")))?;
        }
        let reward = match reward {
            None => None,
            Some(r) => {
                let r = as_array(r, "float64")?;
                let r: PyReadonlyArray1<f64> = r
                    .extract()
                    .map_err(|_| bad("reward: expected a float array [states]"))?;
                Some(r.as_slice()?.to_vec())
            }
        };
        let inner = MdpDataset::new(mdp, features, demonstrations(demos)?, reward, None)
            .map_err(errors::mdp)?;
        Ok(Self { inner })
    }

    /// A Gymnasium toy-text environment (FrozenLake, CliffWalking, Taxi) as a dataset, from its
    /// transition table `env.unwrapped.P[s][a] = [(prob, next_state, reward, terminated), ...]`.
    ///
    /// States reached with `terminated` are terminal: an episode ends there (their value is 0)
    /// and, as the table has no moves out of them, they are absorbing. `features`
    /// defaults to a one-hot of the state. The ground-truth `reward` (fairl's reward of arriving
    /// in a state) is filled when the environment's reward depends on the next state alone
    /// (FrozenLake); otherwise (CliffWalking's cliff, Taxi) it is None. `demos` as in the
    /// constructor: (state, action) pairs, e.g. from rolling out any policy.
    #[staticmethod]
    #[pyo3(signature = (env, demos, features=None, gamma=fairl_mdp::DEFAULT_GAMMA))]
    fn from_gymnasium(
        py: Python<'_>,
        env: &Bound<'_, PyAny>,
        demos: &Bound<'_, PyAny>,
        features: Option<&Bound<'_, PyAny>>,
        gamma: f64,
    ) -> PyResult<Self> {
        let unwrapped = env.getattr("unwrapped")?;
        let table = unwrapped
            .getattr("P")
            .map_err(|_| bad("from_gymnasium: the environment has no transition table `unwrapped.P` (a toy-text environment has one)"))?;
        let count = |space: &str| -> PyResult<usize> {
            env.getattr(space)?.getattr("n")?.extract().map_err(|_| {
                bad(format!(
                    "from_gymnasium: env.{space} is not discrete (no integer `n`)"
                ))
            })
        };
        let (states, actions) = (count("observation_space")?, count("action_space")?);
        // (state, action) -> [(next, prob, reward)], and the states entered with `terminated`.
        let mut rows = vec![Vec::new(); states * actions];
        let mut terminal = vec![false; states];
        for s in 0..states {
            let by_action = table.get_item(s)?;
            for a in 0..actions {
                for entry in by_action.get_item(a)?.try_iter()? {
                    let (p, next, r, done): (f64, usize, f64, bool) = entry?.extract().map_err(|_| {
                        bad(format!("from_gymnasium: P[{s}][{a}] entries are not (prob, next_state, reward, terminated)"))
                    })?;
                    if next >= states {
                        return Err(bad(format!(
                            "from_gymnasium: P[{s}][{a}] leads to state {next} of {states}"
                        )));
                    }
                    terminal[next] |= done;
                    rows[s * actions + a].push((next, p, r));
                }
            }
        }
        // The reward of arriving in a state, when every way in agrees (terminal states' own
        // moves, replaced by absorption, do not count).
        let mut reward: Vec<Option<f64>> = vec![None; states];
        let mut consistent = true;
        for s in (0..states).filter(|&s| !terminal[s]) {
            for &(next, p, r) in rows[s * actions..(s + 1) * actions].iter().flatten() {
                if p > 0.0 {
                    match reward[next] {
                        Some(prev) if prev != r => consistent = false,
                        _ => reward[next] = Some(r),
                    }
                }
            }
        }
        let transitions = Transitions::from_fn(states, actions, |s, a, out| {
            if terminal[s] {
                out.push((s as u32, 1.0));
            } else {
                out.extend(
                    rows[s * actions + a]
                        .iter()
                        .map(|&(n, p, _)| (n as u32, p as f32)),
                );
            }
        })
        .map_err(errors::mdp)?;
        let features = match features {
            Some(f) => f.clone(),
            None => py.import("numpy")?.call_method1("eye", (states,))?,
        };
        let features = feature_table(&features)?;
        if features.states() != states {
            return Err(bad(format!(
                "features: {} rows for the environment's {states} states",
                features.states()
            )));
        }
        let mut mdp = Mdp::new(gamma, transitions).map_err(errors::mdp)?;
        let ends = (0..states).filter(|&s| terminal[s]).map(|s| s as u32);
        mdp.set_terminal(ends.collect()).map_err(errors::mdp)?;
        // FrozenLake (nrow x ncol) and CliffWalking (shape) lie on a grid of row-major states.
        let rows_cols: Option<(usize, usize)> = unwrapped
            .getattr("nrow")
            .and_then(|r| Ok((r.extract()?, unwrapped.getattr("ncol")?.extract()?)))
            .or_else(|_| unwrapped.getattr("shape").and_then(|s| s.extract()))
            .ok();
        mdp.grid = rows_cols
            .filter(|(r, c)| r * c == states)
            .map(|(r, c)| [c, r]);
        let reward = consistent.then(|| reward.iter().map(|r| r.unwrap_or(0.0)).collect());
        let inner = MdpDataset::new(mdp, features, demonstrations(demos)?, reward, None)
            .map_err(errors::mdp)?;
        Ok(Self { inner })
    }

    /// A dataset directory, as `fairl train --data` reads it.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Ok(Self {
            inner: MdpDataset::read(&path).map_err(errors::mdp)?,
        })
    }

    /// Writes the dataset directory (which must not hold a dataset yet).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.write(&path).map_err(errors::mdp)
    }

    #[getter]
    fn states(&self) -> usize {
        self.inner.mdp.states()
    }

    #[getter]
    fn actions(&self) -> usize {
        self.inner.mdp.actions()
    }

    #[getter]
    fn gamma(&self) -> f64 {
        self.inner.mdp.gamma
    }

    /// The feature table `[states, d]`.
    #[getter]
    fn features<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let f = &self.inner.features;
        PyArray1::from_slice(py, f.data()).reshape([f.states(), f.dim()])
    }

    /// The feature names (the header of `features.csv`).
    #[getter]
    fn feature_names(&self) -> Vec<String> {
        self.inner.features.names().to_vec()
    }

    /// Which actions each state has: a bool array `[states, actions]` (all True unless the
    /// dataset has variable action sets).
    #[getter]
    fn available<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let t = &self.inner.mdp.transitions;
        let flags = t
            .availability()
            .unwrap_or_else(|| vec![true; t.states() * t.actions()]);
        PyArray1::from_vec(py, flags).reshape([t.states(), t.actions()])
    }

    /// The terminal states, ascending (empty for a continuing MDP).
    #[getter]
    fn terminal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_slice(py, self.inner.mdp.terminal())
    }

    /// The grid `(width, height)` of the states (index x + y * width), or None.
    #[getter]
    fn grid(&self) -> Option<(usize, usize)> {
        self.inner.mdp.grid.map(|[w, h]| (w, h))
    }

    /// The true reward `[states]`, or None.
    #[getter]
    fn reward<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .reward
            .as_ref()
            .map(|r| PyArray1::from_slice(py, r))
    }

    fn __repr__(&self) -> String {
        format!(
            "Dataset(states={}, actions={}, gamma={}, features={}, trajectories={}, pairs={})",
            self.inner.mdp.states(),
            self.inner.mdp.actions(),
            self.inner.mdp.gamma,
            self.inner.features.dim(),
            self.inner.demos.len(),
            self.inner.demos.steps()
        )
    }
}

/// `fairl.generate(env, **flags)`: a benchmark dataset with the flags of `fairl generate`
/// (`grid`, `wind`, `gamma`, `trajectories`, `length`, `seed` for every grid env; `objects`,
/// `colours`, `features` for objectworld; `goal`, `random_rewards`, `features` for gridworld;
/// `fields`, `smoothness` for terrain; for the road networks `road` (`osm`) and `city` (`blocks`,
/// `block_size`, `jitter`, `arterial_every`, `oneway_fraction`, `removed_fraction`) `gamma`,
/// `trips`, `heldout`, `destinations`, `noise`, `landmarks`, `seed`: the training trips only,
/// `fairl generate road` writes the held-out trips and the geometry too).
#[pyfunction]
#[pyo3(signature = (env, **flags))]
pub fn generate(env: &str, flags: Option<&Bound<'_, PyDict>>) -> PyResult<Dataset> {
    let mut table = toml::Table::new();
    table.insert("env".into(), toml::Value::String(env.into()));
    if let Some(flags) = flags {
        for (key, value) in flags.iter() {
            let key: String = key.extract()?;
            let value = crate::convert::toml_value(&value)
                .map_err(|e| bad(format!("generate({env:?}, {key}=...): {e}")))?;
            table.insert(key, value);
        }
    }
    let config: GenerateConfig = toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| bad(format!("generate: {}", e.message())))?;
    config.validate().map_err(bad)?;
    let inner = config.generate().map_err(errors::mdp)?;
    Ok(Dataset { inner })
}
