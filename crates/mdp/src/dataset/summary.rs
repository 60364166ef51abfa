//! A human-readable overview of a dataset (sizes, sparsity, demonstrations, reward).

use std::fmt;

use super::Dataset;

/// Statistics of a ground-truth reward.
#[derive(Debug, Clone, PartialEq)]
pub struct RewardSummary {
    /// Smallest reward.
    pub min: f64,
    /// Mean reward over states.
    pub mean: f64,
    /// Largest reward.
    pub max: f64,
    /// Number of distinct values (bitwise, with -0 counted as 0).
    pub distinct: usize,
    /// Number of states with a nonzero reward.
    pub nonzero: usize,
}

/// What [`Dataset::summary`] reports.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetSummary {
    /// The MDP's name, if any.
    pub name: Option<String>,
    /// `[width, height]` of a grid MDP.
    pub grid: Option<[usize; 2]>,
    /// Discount factor.
    pub gamma: f64,
    /// Number of states.
    pub states: usize,
    /// Number of actions.
    pub actions: usize,
    /// Stored (state, action, next_state) entries.
    pub nnz: usize,
    /// Fewest successors of a (state, action) pair.
    pub min_successors: usize,
    /// Mean successors per (state, action) pair.
    pub mean_successors: f64,
    /// Most successors of a (state, action) pair.
    pub max_successors: usize,
    /// Number of feature columns.
    pub feature_dim: usize,
    /// Feature column names.
    pub feature_names: Vec<String>,
    /// Number of trajectories.
    pub trajectories: usize,
    /// Total (state, action) pairs.
    pub steps: usize,
    /// Shortest trajectory (steps).
    pub min_length: usize,
    /// Longest trajectory (steps).
    pub max_length: usize,
    /// Ground-truth reward statistics, when the dataset has a reward.
    pub reward: Option<RewardSummary>,
    /// Number of objectworld objects, when present.
    pub objects: Option<usize>,
}

impl Dataset {
    /// Sizes, sparsity, demonstration and reward statistics.
    pub fn summary(&self) -> DatasetSummary {
        let t = &self.mdp.transitions;
        let rows = t
            .offsets()
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|&n| n > 0);
        let lengths = self.demos.trajectories.iter().map(|t| t.steps.len());
        // Over the available pairs: an unavailable one has no successors to average.
        let pairs = (self.mdp.states() * self.mdp.actions() - t.unavailable_pairs()).max(1);
        DatasetSummary {
            name: self.mdp.name.clone(),
            grid: self.mdp.grid,
            gamma: self.mdp.gamma,
            states: self.mdp.states(),
            actions: self.mdp.actions(),
            nnz: t.nnz(),
            min_successors: rows.clone().min().unwrap_or(0),
            mean_successors: t.nnz() as f64 / pairs as f64,
            max_successors: rows.max().unwrap_or(0),
            feature_dim: self.features.dim(),
            feature_names: self.features.names().to_vec(),
            trajectories: self.demos.len(),
            steps: self.demos.steps(),
            min_length: lengths.clone().min().unwrap_or(0),
            max_length: lengths.max().unwrap_or(0),
            reward: self.reward.as_deref().map(reward_summary),
            objects: self.objects.as_ref().map(Vec::len),
        }
    }
}

fn reward_summary(reward: &[f64]) -> RewardSummary {
    let n = reward.len().max(1) as f64;
    // Adding 0.0 turns -0 into +0 so both count as one value.
    let mut bits: Vec<u64> = reward.iter().map(|&r| (r + 0.0).to_bits()).collect();
    bits.sort_unstable();
    bits.dedup();
    RewardSummary {
        min: reward.iter().copied().fold(f64::INFINITY, f64::min),
        mean: reward.iter().sum::<f64>() / n,
        max: reward.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        distinct: bits.len(),
        nonzero: reward.iter().filter(|&&r| r != 0.0).count(),
    }
}

impl fmt::Display for DatasetSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "name:         {}",
            self.name.as_deref().unwrap_or("(unnamed)")
        )?;
        let grid = self
            .grid
            .map(|[w, h]| format!(" ({w} x {h} grid)"))
            .unwrap_or_default();
        writeln!(f, "states:       {}{grid}", self.states)?;
        writeln!(f, "actions:      {}", self.actions)?;
        writeln!(f, "gamma:        {}", self.gamma)?;
        writeln!(
            f,
            "transitions:  {} entries, successors per (state, action) min {} / mean {:.2} / max {}",
            self.nnz, self.min_successors, self.mean_successors, self.max_successors
        )?;
        const SHOWN: usize = 8;
        let mut names = self
            .feature_names
            .iter()
            .take(SHOWN)
            .cloned()
            .collect::<Vec<_>>()
            .join(", ");
        if self.feature_names.len() > SHOWN {
            names.push_str(&format!(
                ", ... ({} more)",
                self.feature_names.len() - SHOWN
            ));
        }
        writeln!(f, "features:     {} ({names})", self.feature_dim)?;
        writeln!(
            f,
            "demos:        {} trajectories, {} steps, length min {} / max {}",
            self.trajectories, self.steps, self.min_length, self.max_length
        )?;
        match &self.reward {
            Some(r) => writeln!(
                f,
                "reward:       min {} / mean {:.4} / max {}, {} distinct values, {} nonzero",
                r.min, r.mean, r.max, r.distinct, r.nonzero
            )?,
            None => writeln!(f, "reward:       (none)")?,
        }
        if let Some(n) = self.objects {
            writeln!(f, "objects:      {n}")?;
        }
        Ok(())
    }
}
