//! Reading and validating a dataset directory.

use std::collections::HashSet;
use std::path::Path;

use super::csvio::{CsvInput, RESERVE_CAP};
use super::transitions::read_transitions;
use super::{
    Dataset, MdpHeader, DEMOS_FILE, FEATURES_FILE, MDP_FILE, OBJECTS_FILE, REWARD_FILE,
    TRANSITIONS_FILE,
};
use crate::demos::{Demonstrations, Step, Trajectory};
use crate::error::MdpError;
use crate::features::Features;
use crate::mdp::{Mdp, Transitions};
use crate::objects::Object;

impl Dataset {
    /// Reads a dataset directory (docs/datasets.md), validating everything.
    ///
    /// Every problem is an [`MdpError::Dataset`] naming the file, the 1-based line (the header
    /// is line 1; `None` for a problem of the whole file, such as a missing file, a
    /// non-terminal state without transitions, too few feature rows or an empty `demos.csv`) and
    /// the problem. Files are streamed record by record; `transitions.csv` may list its rows in
    /// any order and may leave out (state, action) pairs: those are unavailable (the docs of
    /// [`crate::mdp`]). A demonstration step that takes an unavailable action is refused, with
    /// its line in `demos.csv`.
    pub fn read(dir: &Path) -> Result<Dataset, MdpError> {
        if !dir.is_dir() {
            let why = if dir.exists() {
                "not a directory: a dataset is a directory (see `fairl generate`)"
            } else {
                "no such directory (make one with `fairl generate`)"
            };
            return Err(MdpError::dataset(dir.to_path_buf(), None, why));
        }
        for name in [MDP_FILE, FEATURES_FILE, TRANSITIONS_FILE, DEMOS_FILE] {
            let path = dir.join(name);
            if !path.is_file() {
                return Err(MdpError::dataset(path, None, "required file is missing"));
            }
        }
        let header = read_header(&dir.join(MDP_FILE))?;
        let (states, actions) = (header.states, header.actions);
        let features = read_features(&dir.join(FEATURES_FILE), states)?;
        let transitions = read_transitions(
            &dir.join(TRANSITIONS_FILE),
            states,
            actions,
            &header.terminal,
        )?;
        let demos = read_demos(&dir.join(DEMOS_FILE), &transitions)?;
        let reward = read_reward(&dir.join(REWARD_FILE), states)?;
        let objects = read_objects(&dir.join(OBJECTS_FILE), header.grid)?;
        let mut mdp = Mdp::new(header.gamma, transitions)
            .map_err(|e| MdpError::dataset(dir.join(MDP_FILE), None, e.to_string()))?;
        mdp.grid = header.grid;
        mdp.name = header.name;
        mdp.set_terminal(header.terminal)
            .map_err(|e| MdpError::dataset(dir.join(MDP_FILE), None, e.to_string()))?;
        Ok(Dataset {
            mdp,
            features,
            demos,
            reward,
            objects,
        })
    }
}

/// The 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The line on which `key` is assigned, for errors about a value that parsed fine.
fn key_line(text: &str, key: &str) -> Option<usize> {
    text.lines()
        .position(|l| {
            l.trim_start()
                .strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
        })
        .map(|i| i + 1)
}

fn read_header(path: &Path) -> Result<MdpHeader, MdpError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| MdpError::dataset(path, None, format!("cannot read: {e}")))?;
    let header: MdpHeader = toml::from_str(&text).map_err(|e| {
        // A missing key is reported at the enclosing table, which points at no particular line.
        let line = e
            .span()
            .filter(|_| !e.message().starts_with("missing field"))
            .map(|s| line_of(&text, s.start));
        MdpError::dataset(path, line, e.message().trim().to_string())
    })?;
    let err = |key: &str, message: String| MdpError::dataset(path, key_line(&text, key), message);
    if header.states == 0 {
        return Err(err("states", "states must be at least 1".into()));
    }
    if header.states > u32::MAX as usize {
        return Err(err(
            "states",
            format!("states = {} exceeds 2^32 - 1", header.states),
        ));
    }
    if header.actions == 0 {
        return Err(err("actions", "actions must be at least 1".into()));
    }
    if header
        .states
        .checked_mul(header.actions)
        .and_then(|r| r.checked_add(1))
        .is_none()
    {
        return Err(err("actions", "states x actions overflows".into()));
    }
    if !(0.0..1.0).contains(&header.gamma) {
        return Err(err(
            "gamma",
            format!("gamma = {} must lie in [0, 1)", header.gamma),
        ));
    }
    if let Some(&s) = header
        .terminal
        .iter()
        .find(|&&s| s as usize >= header.states)
    {
        return Err(err(
            "terminal",
            format!(
                "terminal state {s} is out of range (states = {})",
                header.states
            ),
        ));
    }
    if let Some([w, h]) = header.grid {
        if w.checked_mul(h) != Some(header.states) {
            return Err(err(
                "grid",
                format!(
                    "grid = [{w}, {h}] does not match states = {}",
                    header.states
                ),
            ));
        }
    }
    Ok(header)
}

fn read_features(path: &Path, states: usize) -> Result<Features, MdpError> {
    let mut csv = CsvInput::open_required(path)?;
    let names = csv.header("one name per feature column")?;
    let mut seen = HashSet::new();
    for name in &names {
        if name.is_empty() {
            return Err(csv.err("empty feature name in the header"));
        }
        if !seen.insert(name.as_str()) {
            return Err(csv.err(format!("duplicate feature name `{name}`")));
        }
    }
    let dim = names.len();
    let mut data = Vec::with_capacity(states.saturating_mul(dim).min(RESERVE_CAP));
    let mut rows = 0;
    while csv.next()? {
        if rows == states {
            return Err(csv.err(format!("more feature rows than states ({states})")));
        }
        for (col, name) in names.iter().enumerate() {
            data.push(csv.float32(col, name)?);
        }
        rows += 1;
    }
    if rows != states {
        return Err(csv.err_file(format!(
            "{rows} feature rows, expected {states} (one per state)"
        )));
    }
    Features::new(names, data).map_err(|e| csv.err_file(e.to_string()))
}

pub(super) fn read_demos(
    path: &Path,
    transitions: &Transitions,
) -> Result<Demonstrations, MdpError> {
    let (states, actions) = (transitions.states(), transitions.actions());
    let mut csv = CsvInput::open_required(path)?;
    let ([ct, cs, cst, ca], cg) =
        csv.columns_and_optional(["trajectory", "step", "state", "action"], Some("goal"))?;
    let mut trajectories: Vec<Trajectory> = Vec::new();
    let mut ids = HashSet::new();
    while csv.next()? {
        let id = csv.index(ct, "trajectory")?;
        let step = csv.index(cs, "step")?;
        let state = csv.index_below(cst, "state", states, "states")? as u32;
        let action = csv.index_below(ca, "action", actions, "actions")? as u32;
        let goal = match cg {
            Some(c) => Some(csv.index_below(c, "goal", states, "states")? as u32),
            None => None,
        };
        if !transitions.available(state as usize, action as usize) {
            return Err(csv.err(unavailable_step(transitions, id, step, state, action)));
        }
        if goal == Some(state) {
            return Err(csv.err(format!(
                "trajectory {id} step {step}: state {state} is the trajectory's goal, where it \
                 ends (the destination is absorbing: the last step leads into it)"
            )));
        }
        match trajectories.last_mut() {
            Some(t) if t.id == id && t.goal() != goal => {
                return Err(csv.err(format!(
                    "trajectory {id} step {step}: goal {} differs from the goal {} of its \
                     earlier steps (a trajectory has one destination)",
                    goal.unwrap_or_default(),
                    t.goal().unwrap_or_default()
                )));
            }
            Some(t) if t.id == id => {
                let expected = t.steps.len() as u64;
                if step != expected {
                    return Err(csv.err(format!(
                        "trajectory {id}: step {step} follows step {}, expected {expected}",
                        expected - 1
                    )));
                }
                t.steps.push(Step {
                    state,
                    action,
                    goal,
                });
            }
            _ => {
                if !ids.insert(id) {
                    return Err(csv.err(format!(
                        "trajectory {id} appears again: the rows of a trajectory must be contiguous"
                    )));
                }
                if step != 0 {
                    return Err(csv.err(format!(
                        "trajectory {id} starts with step {step}, expected 0"
                    )));
                }
                trajectories.push(Trajectory {
                    id,
                    steps: vec![Step {
                        state,
                        action,
                        goal,
                    }],
                });
            }
        }
    }
    if trajectories.is_empty() {
        return Err(csv.err_file("empty demonstrations: no steps after the header"));
    }
    Ok(Demonstrations::new(trajectories))
}

/// Why a demonstration step's action cannot be taken, with the actions that can.
fn unavailable_step(t: &Transitions, id: u64, step: u64, state: u32, action: u32) -> String {
    let available: Vec<String> = t
        .actions_of(state as usize)
        .map(|a| a.to_string())
        .collect();
    let instead = if available.is_empty() {
        format!("state {state} has no action (an episode ends there), so no step can start in it")
    } else {
        format!("its actions are {}", available.join(", "))
    };
    format!(
        "trajectory {id} step {step}: action {action} is not available in state {state} \
         ({TRANSITIONS_FILE} has no row for that pair; {instead})"
    )
}

fn read_reward(path: &Path, states: usize) -> Result<Option<Vec<f64>>, MdpError> {
    let Some(mut csv) = CsvInput::open(path)? else {
        return Ok(None);
    };
    let [cs, cr] = csv.columns(["state", "reward"])?;
    let mut reward = vec![0.0; states];
    // The line on which each state got its reward (0 = not yet).
    let mut seen = vec![0usize; states];
    while csv.next()? {
        let s = csv.index_below(cs, "state", states, "states")?;
        let r = csv.float64(cr, "reward")?;
        if seen[s] != 0 {
            return Err(csv.err(format!(
                "duplicate reward for state {s} (first on line {})",
                seen[s]
            )));
        }
        seen[s] = csv.line;
        reward[s] = r;
    }
    if let Some(s) = seen.iter().position(|&l| l == 0) {
        return Err(csv.err_file(format!(
            "no reward for state {s} (one row per state is needed)"
        )));
    }
    Ok(Some(reward))
}

fn read_objects(path: &Path, grid: Option<[usize; 2]>) -> Result<Option<Vec<Object>>, MdpError> {
    let Some(mut csv) = CsvInput::open(path)? else {
        return Ok(None);
    };
    let [cx, cy, ci, co] = csv.columns(["x", "y", "inner", "outer"])?;
    let Some([w, h]) = grid else {
        return Err(csv.err_file(format!(
            "objects need `grid = [width, height]` in {MDP_FILE}"
        )));
    };
    let mut objects = Vec::new();
    while csv.next()? {
        let x = csv.index_below(cx, "x", w, "grid width")?;
        let y = csv.index_below(cy, "y", h, "grid height")?;
        let inner = csv.index_below(ci, "inner", usize::MAX, "limit")?;
        let outer = csv.index_below(co, "outer", usize::MAX, "limit")?;
        objects.push(Object { x, y, inner, outer });
    }
    Ok(Some(objects))
}
