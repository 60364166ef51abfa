//! Demonstrations: trajectories of (state, action) pairs, and their seeded split.

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// One observed (state, action) pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// The state index, below the MDP's number of states.
    pub state: u32,
    /// The action taken in `state`, below the MDP's number of actions.
    pub action: u32,
    /// The destination of the step's trajectory (the `goal` column of `demos.csv`), a state
    /// index: the trajectory ends when it enters it, and it is absorbing for this trajectory
    /// alone (its value is 0 there), while the reward of every state is shared by all
    /// trajectories. `None` in a dataset without destinations. The same on every step of a
    /// trajectory ([`Trajectory::goal`]); either every trajectory of a dataset has one or none.
    pub goal: Option<u32>,
}

impl Step {
    /// A step without a destination.
    pub fn new(state: u32, action: u32) -> Self {
        Self {
            state,
            action,
            goal: None,
        }
    }
}

/// A trajectory: its id (as in `demos.csv`) and its steps in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Trajectory {
    /// The trajectory's id (the `trajectory` column of `demos.csv`), unique within a dataset.
    pub id: u64,
    /// The (state, action) pairs in the order they were observed (`step` 0, 1, ...), each with
    /// the trajectory's destination ([`Step::goal`]).
    pub steps: Vec<Step>,
}

impl Trajectory {
    /// The trajectory's destination: its first step's [`Step::goal`] (every step has the same).
    pub fn goal(&self) -> Option<u32> {
        self.steps.first().and_then(|s| s.goal)
    }
}

/// A set of trajectories.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Demonstrations {
    /// The trajectories, in the order they are stored (that of `demos.csv`).
    pub trajectories: Vec<Trajectory>,
}

impl Demonstrations {
    /// Wraps `trajectories` as given; [`crate::Dataset`] validates them against an MDP.
    pub fn new(trajectories: Vec<Trajectory>) -> Self {
        Self { trajectories }
    }
    /// Total number of (state, action) pairs.
    pub fn steps(&self) -> usize {
        self.trajectories.iter().map(|t| t.steps.len()).sum()
    }
    /// Number of trajectories (for the number of pairs see [`Demonstrations::steps`]).
    pub fn len(&self) -> usize {
        self.trajectories.len()
    }
    /// Whether there are no trajectories.
    pub fn is_empty(&self) -> bool {
        self.trajectories.is_empty()
    }
    /// Whether the trajectories carry destinations ([`Trajectory::goal`]).
    pub fn has_goals(&self) -> bool {
        self.trajectories.iter().any(|t| t.goal().is_some())
    }
    /// The distinct destinations, ascending (empty without destinations).
    pub fn goals(&self) -> Vec<u32> {
        self.goal_trips().into_iter().map(|(g, _)| g).collect()
    }
    /// The distinct destinations, ascending, each with its number of trajectories (empty
    /// without destinations).
    pub fn goal_trips(&self) -> Vec<(u32, usize)> {
        let mut goals: Vec<u32> = self
            .trajectories
            .iter()
            .filter_map(Trajectory::goal)
            .collect();
        goals.sort_unstable();
        goals
            .chunk_by(|a, b| a == b)
            .map(|run| (run[0], run.len()))
            .collect()
    }
    /// All pairs, trajectory after trajectory.
    pub fn pairs(&self) -> impl Iterator<Item = Step> + '_ {
        self.trajectories
            .iter()
            .flat_map(|t| t.steps.iter().copied())
    }

    /// Splits whole trajectories into (training, validation), deterministically for a seed.
    ///
    /// The validation set gets `round(fraction * trajectories)` trajectories, at least one when
    /// `fraction > 0` and there are two or more trajectories, and never all of them.
    pub fn split(&self, validation_fraction: f64, seed: u64) -> (Demonstrations, Demonstrations) {
        let n = self.trajectories.len();
        let mut n_valid = (validation_fraction.clamp(0.0, 1.0) * n as f64).round() as usize;
        if validation_fraction > 0.0 && n >= 2 {
            n_valid = n_valid.max(1);
        }
        n_valid = n_valid.min(n.saturating_sub(1));
        let mut order: Vec<usize> = (0..n).collect();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        let mut valid_idx = order[..n_valid].to_vec();
        let mut train_idx = order[n_valid..].to_vec();
        // Keep the original trajectory order inside each part.
        valid_idx.sort_unstable();
        train_idx.sort_unstable();
        let pick = |idx: &[usize]| {
            Demonstrations::new(idx.iter().map(|&i| self.trajectories[i].clone()).collect())
        };
        (pick(&train_idx), pick(&valid_idx))
    }

    /// Fold `fold` of `folds` for k-fold cross-validation over whole trajectories:
    /// (training, held out), deterministically for a seed. The trajectories are shuffled once by
    /// `seed` and dealt round-robin into the folds, so across `fold = 0..folds` every trajectory
    /// is held out exactly once and the folds differ in size by at most one. Panics unless
    /// `fold < folds <= self.len()` (callers validate the counts).
    pub fn fold(&self, fold: usize, folds: usize, seed: u64) -> (Demonstrations, Demonstrations) {
        assert!(
            fold < folds && folds <= self.len(),
            "fold {fold} of {folds} over {} trajectories",
            self.len()
        );
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        let mut held_out = vec![false; self.len()];
        for &i in order.iter().skip(fold).step_by(folds) {
            held_out[i] = true;
        }
        // Keep the original trajectory order inside each part.
        let (mut train, mut valid) = (Vec::new(), Vec::new());
        for (t, &out) in self.trajectories.iter().zip(&held_out) {
            if out { &mut valid } else { &mut train }.push(t.clone());
        }
        (Demonstrations::new(train), Demonstrations::new(valid))
    }

    /// Fold `fold` of `folds` for k-fold cross-validation over time blocks: every pair, trajectory
    /// after trajectory, cut into `folds` contiguous blocks that differ in length by at most one;
    /// block `fold` is held out, and the pairs before and after it are the training part (two
    /// trajectories at most, both with the id of the first pair's trajectory). For a dataset of
    /// one trajectory or of loose (state, action) pairs, where whole trajectories cannot be
    /// dealt into folds: contiguous blocks keep neighbouring, correlated pairs on one side.
    /// Panics unless `fold < folds <= self.steps()` (callers validate the counts).
    pub fn fold_time_blocks(&self, fold: usize, folds: usize) -> (Demonstrations, Demonstrations) {
        let n = self.steps();
        assert!(
            fold < folds && folds <= n,
            "time block {fold} of {folds} over {n} pairs"
        );
        let start = |i: usize| i * n / folds;
        let (lo, hi) = (start(fold), start(fold + 1));
        let pairs: Vec<Step> = self.pairs().collect();
        let id = self.trajectories.first().map_or(0, |t| t.id);
        let part = |steps: &[Step]| {
            (!steps.is_empty()).then(|| Trajectory {
                id,
                steps: steps.to_vec(),
            })
        };
        let train = [part(&pairs[..lo]), part(&pairs[hi..])]
            .into_iter()
            .flatten()
            .collect();
        let held_out = part(&pairs[lo..hi]).into_iter().collect();
        (Demonstrations::new(train), Demonstrations::new(held_out))
    }
}
