//! The dataset directory (docs/datasets.md), the interchange format of fairl:
//!
//! ```text
//! mdp.toml         states, actions, gamma, optional name, optional grid = [width, height],
//!                  optional terminal = [states where an episode ends (their value is 0)]
//! features.csv     header of feature names; row i is state i (no state column)
//! transitions.csv  state,action,next_state,prob  (each group sums to 1; a missing (s,a) is
//!                  unavailable, a state with none must be terminal)
//! demos.csv        trajectory,step,state,action[,goal]  (goal: the trajectory's destination,
//!                  a state index, the same on every row of a trajectory)
//! reward.csv       state,reward   (optional ground truth)
//! objects.csv      x,y,inner,outer (optional, objectworld only)
//! heldout.csv      as demos.csv: trips kept out of training (optional, Dataset::read_heldout)
//! ```
//!
//! [`Dataset::read`] validates everything and reports each problem as
//! [`MdpError::Dataset`] with the file, the 1-based line (the header is line 1) and the problem.
//! [`Dataset::write`] writes each file under a temporary name and renames it into place, with
//! floats in Rust's shortest round-trip form, so that reading back gives an equal dataset.
//!
//! Variable action sets (issue #34, the docs of [`crate::mdp`]): `actions` in `mdp.toml` is the
//! number of action indices, and `transitions.csv` lists the available pairs only. A state
//! with no pair must be in `terminal`; a terminal state lists every action (the format before
//! variable action sets; planning ignores those rows) or none; a demonstration step must take
//! an available action. A dataset where every pair is listed reads, writes and plans exactly
//! as before. (docs/datasets.md does not describe missing pairs yet: the trainer and the model
//! do not mask unavailable actions so far.)

mod csvio;
mod heldout;
mod read;
mod summary;
mod transitions;
mod write;

use std::collections::HashSet;

use serde::{Deserialize, Serialize};

pub use summary::{DatasetSummary, RewardSummary};

use crate::demos::Demonstrations;
use crate::error::MdpError;
use crate::features::Features;
use crate::mdp::Mdp;
use crate::objects::Object;

/// File names inside a dataset directory.
pub const MDP_FILE: &str = "mdp.toml";
/// See [`MDP_FILE`].
pub const FEATURES_FILE: &str = "features.csv";
/// See [`MDP_FILE`].
pub const TRANSITIONS_FILE: &str = "transitions.csv";
/// See [`MDP_FILE`].
pub const DEMOS_FILE: &str = "demos.csv";
/// See [`MDP_FILE`] (optional file).
pub const REWARD_FILE: &str = "reward.csv";
/// See [`MDP_FILE`] (optional file).
pub const OBJECTS_FILE: &str = "objects.csv";
/// Trips kept out of training ([`Dataset::read_heldout`]; optional file, not part of
/// [`Dataset`]).
pub const HELDOUT_FILE: &str = "heldout.csv";

/// Tolerance on each (state, action) probability sum, computed in f64.
pub const ROW_SUM_TOLERANCE: f64 = 1e-6;

/// Everything an experiment needs: the MDP, state features, demonstrations and, for synthetic
/// data, the ground-truth reward and the objectworld objects.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The MDP (`mdp.toml` and `transitions.csv`).
    pub mdp: Mdp,
    /// One feature row per state (`features.csv`).
    pub features: Features,
    /// The demonstrations (`demos.csv`).
    pub demos: Demonstrations,
    /// Ground-truth reward, one value per state.
    pub reward: Option<Vec<f64>>,
    /// Objectworld objects (needs `mdp.grid`).
    pub objects: Option<Vec<Object>>,
}

/// The contents of `mdp.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct MdpHeader {
    pub states: usize,
    pub actions: usize,
    pub gamma: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid: Option<[usize; 2]>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub terminal: Vec<u32>,
}

impl Dataset {
    /// Assembles a dataset and checks it with [`Dataset::validate`].
    pub fn new(
        mdp: Mdp,
        features: Features,
        demos: Demonstrations,
        reward: Option<Vec<f64>>,
        objects: Option<Vec<Object>>,
    ) -> Result<Self, MdpError> {
        let data = Self {
            mdp,
            features,
            demos,
            reward,
            objects,
        };
        data.validate()?;
        Ok(data)
    }

    /// Checks everything that [`Dataset::read`] checks, so that a valid dataset always reads back
    /// after [`Dataset::write`]: sizes agree, gamma in [0, 1), the grid covers the states, every
    /// available (state, action) has successors summing to 1 (within [`ROW_SUM_TOLERANCE`]),
    /// every state that is not terminal has an available action and every terminal state all
    /// or none (the module docs), feature names
    /// are non-empty, unique and without surrounding whitespace, there is at least one
    /// demonstration step, every trajectory is non-empty with a unique id and in-range states and
    /// available actions, the reward is finite, and objects lie on the grid.
    pub fn validate(&self) -> Result<(), MdpError> {
        let (states, actions) = (self.mdp.states(), self.mdp.actions());
        let bad = |m: String| Err(MdpError::Invalid(m));
        if states == 0 || actions == 0 {
            return bad(format!("the MDP has {states} states and {actions} actions"));
        }
        if !(0.0..1.0).contains(&self.mdp.gamma) {
            return bad(format!("gamma = {} must lie in [0, 1)", self.mdp.gamma));
        }
        if let Some([w, h]) = self.mdp.grid {
            if w.checked_mul(h) != Some(states) {
                return bad(format!("grid [{w}, {h}] does not cover {states} states"));
            }
        }
        let t = &self.mdp.transitions;
        if !t.all_available() {
            let terminal = self
                .mdp
                .terminal_mask()
                .unwrap_or_else(|| vec![false; states]);
            for (s, &end) in terminal.iter().enumerate() {
                let n = t.action_count(s);
                if !end && n == 0 {
                    return bad(format!(
                        "state {s} has no available action and is not terminal: give it a \
                         transition, or mark it terminal (mdp.toml `terminal`, Mdp::set_terminal)"
                    ));
                }
                if end && n > 0 && n < actions {
                    return bad(format!(
                        "terminal state {s} has {n} of the {actions} actions: a terminal state \
                         has every action (as before variable action sets) or none"
                    ));
                }
            }
        }
        if let Err((s, a, sum)) = t.check_rows_sum_to_one(ROW_SUM_TOLERANCE) {
            return bad(format!(
                "state {s} action {a}: probabilities sum to {sum}, expected 1"
            ));
        }
        if self.features.states() != states {
            return bad(format!(
                "{} feature rows for {states} states",
                self.features.states()
            ));
        }
        let mut names = HashSet::new();
        for name in self.features.names() {
            if name.is_empty() || name.trim() != name {
                return bad(format!(
                    "feature name `{name}` is empty or has surrounding whitespace"
                ));
            }
            if !names.insert(name.as_str()) {
                return bad(format!("feature name `{name}` appears twice"));
            }
        }
        if self.demos.steps() == 0 {
            return bad("no demonstration steps".into());
        }
        let mut ids = HashSet::new();
        let goals = self.demos.has_goals();
        for traj in &self.demos.trajectories {
            if traj.steps.is_empty() {
                return bad(format!("trajectory {} has no steps", traj.id));
            }
            if traj.steps.iter().any(|s| s.goal != traj.goal()) {
                return bad(format!(
                    "trajectory {}: its steps have different goals (a trajectory has one \
                     destination)",
                    traj.id
                ));
            }
            match traj.goal() {
                None if goals => {
                    return bad(format!(
                        "trajectory {} has no goal while others have one: either every \
                         trajectory has a destination or none",
                        traj.id
                    ))
                }
                Some(g) if g as usize >= states => {
                    return bad(format!(
                        "trajectory {}: goal {g} out of range ({states} states)",
                        traj.id
                    ))
                }
                Some(g) if traj.steps.iter().any(|s| s.state == g) => {
                    return bad(format!(
                        "trajectory {}: a step is in its goal {g}, where it ends (the \
                         destination is absorbing)",
                        traj.id
                    ))
                }
                _ => {}
            }
            if !ids.insert(traj.id) {
                return bad(format!("trajectory id {} appears twice", traj.id));
            }
            for step in &traj.steps {
                if step.state as usize >= states || step.action as usize >= actions {
                    return bad(format!(
                        "trajectory {}: state {} action {} out of range ({states} states, \
                         {actions} actions)",
                        traj.id, step.state, step.action
                    ));
                }
                if !t.available(step.state as usize, step.action as usize) {
                    return bad(format!(
                        "trajectory {}: action {} is not available in state {}",
                        traj.id, step.action, step.state
                    ));
                }
            }
        }
        if let Some(reward) = &self.reward {
            if reward.len() != states {
                return bad(format!(
                    "{} reward values for {states} states",
                    reward.len()
                ));
            }
            if let Some(s) = reward.iter().position(|r| !r.is_finite()) {
                return bad(format!("reward of state {s} is {}", reward[s]));
            }
        }
        if let Some(objects) = &self.objects {
            let Some([w, h]) = self.mdp.grid else {
                return bad("objects need a grid MDP".into());
            };
            if let Some(o) = objects.iter().find(|o| o.x >= w || o.y >= h) {
                return bad(format!(
                    "object at ({}, {}) is outside the {w} x {h} grid",
                    o.x, o.y
                ));
            }
        }
        Ok(())
    }
}
