//! The MDP itself: sizes, discount and sparse transitions in a CSR layout.
//!
//! # Variable action sets (issue #34)
//!
//! Each state may have its own set of available actions, a subset of `0..actions`: `actions`
//! is the number of action indices (the largest set), and an unavailable (state, action) pair
//! is a CSR row with no successors. The layout stays S x A, so a fully-available MDP is stored,
//! planned and hashed exactly as before, and the only cost of availability is one count kept
//! by [`Transitions::new`]. A state with no available action ends the episode like a terminal
//! state; a dataset must declare it in `mdp.toml`'s `terminal` (see [`crate::dataset`]).
//!
//! Q tables (row-major S x A, [`crate::planning::q_values`]) hold `f64::NEG_INFINITY` for an
//! unavailable pair: it is the identity of max and logsumexp (exp(-inf) = 0), never wins an
//! argmax and gets probability 0 from a softmax, and [`crate::Backup`] skips it in `pnorm`.
//!
//! The layers above this crate work over the available actions too (issue #34 part 1):
//!
//! - `crates/model` (FAIRL's graphs): a `[rows, actions]` mask of the unavailable pairs, built
//!   from the empty rows beside the padded successors of every minibatch, of the full-state
//!   pass and of the consistency penalty (stacked members' batches included), and only where
//!   some row lacks some action, so that a fully-available MDP runs today's ops. Masked Q is
//!   filled with a large finite negative number (-1e30, not -inf: exp underflows to exactly 0
//!   forward and backward, where -inf risks 0 x inf = NaN) before max, logsumexp and gsoft
//!   (after its scaling) and every motion model's softmax; pnorm's shift and sum skip the mask;
//!   the noisy Boltzmann's uniform share is `noise / available count`; LmdpValue masks log z;
//!   a dead end's row is not masked (Q = 0, V = 0 by the terminal mask). The extraction's Q
//!   holds -inf for an unavailable pair, as [`crate::planning::q_values`] does.
//! - `crates/trainer`: trains such datasets; MaxEnt and Deep MaxEnt use -inf Q rows (a dead end
//!   has U = 0 and passes its mass nowhere), BGI's likelihood skips unavailable actions and its
//!   weights come from [`crate::Backup::apply_with_weights`] (a dead end, like every terminal
//!   state, has an empty row of the backup Jacobian), and planning, EVD and the planned likelihood come from this crate.
//! - `crates/python`: the four-array form of `Dataset` may leave pairs out; the dense
//!   `[S, A, S]` form takes an optional `available` `[S, A]` bool array (an all-zero row is
//!   refused without it). `docs/datasets.md` documents missing pairs and dead ends,
//!   `docs/method.md` ("Variable action sets") the masks.

use crate::error::MdpError;

/// Sparse transition model P(s'|s,a), stored contiguously per (state, action) pair.
///
/// Row `s * actions + a` holds the successors of (s, a) in
/// `next_states[offsets[row]..offsets[row + 1]]` with their probabilities in the same range of
/// `probs`. Memory is O(S x A x successors); there is never a dense S x A x S array.
#[derive(Debug, Clone, PartialEq)]
pub struct Transitions {
    states: usize,
    actions: usize,
    offsets: Vec<usize>,
    next_states: Vec<u32>,
    probs: Vec<f32>,
    /// How many (state, action) rows are empty (unavailable pairs), counted once in `new` so
    /// that a fully-available MDP takes today's code paths at no cost. Derived from `offsets`,
    /// so the derived `PartialEq` compares the same thing as before.
    unavailable: usize,
}

impl Transitions {
    /// Builds the CSR arrays, checking the layout: `offsets` has `states * actions + 1`
    /// non-decreasing entries starting at 0 and ending at `next_states.len()`, every successor is a
    /// valid state and every probability is finite and non-negative.
    /// Row sums are not checked here (see [`Transitions::check_rows_sum_to_one`]). An empty row
    /// marks its (state, action) pair as unavailable (the module docs).
    pub fn new(
        states: usize,
        actions: usize,
        offsets: Vec<usize>,
        next_states: Vec<u32>,
        probs: Vec<f32>,
    ) -> Result<Self, MdpError> {
        let rows = states
            .checked_mul(actions)
            .ok_or_else(|| MdpError::invalid("states x actions overflows"))?;
        if offsets.len() != rows + 1 {
            return Err(MdpError::invalid(format!(
                "transition offsets have {} entries, expected states x actions + 1 = {}",
                offsets.len(),
                rows + 1
            )));
        }
        if next_states.len() != probs.len() {
            return Err(MdpError::invalid(format!(
                "{} successor states but {} probabilities",
                next_states.len(),
                probs.len()
            )));
        }
        if offsets[0] != 0 || offsets[rows] != next_states.len() {
            return Err(MdpError::invalid(
                "transition offsets must start at 0 and end at the number of entries",
            ));
        }
        if offsets.windows(2).any(|w| w[0] > w[1]) {
            return Err(MdpError::invalid(
                "transition offsets must be non-decreasing",
            ));
        }
        if states > u32::MAX as usize {
            return Err(MdpError::invalid("more than 2^32 states are not supported"));
        }
        if let Some(&bad) = next_states.iter().find(|&&n| n as usize >= states) {
            return Err(MdpError::invalid(format!(
                "successor state {bad} is out of range (states = {states})"
            )));
        }
        if let Some(&bad) = probs.iter().find(|p| !p.is_finite() || **p < 0.0) {
            return Err(MdpError::invalid(format!(
                "transition probability {bad} is not a finite non-negative number"
            )));
        }
        let unavailable = offsets.windows(2).filter(|w| w[0] == w[1]).count();
        Ok(Self {
            states,
            actions,
            offsets,
            next_states,
            probs,
            unavailable,
        })
    }

    /// Builds transitions from a per-row closure returning `(next_state, prob)` pairs, in state-major
    /// then action order. Duplicate successors within a row are merged; a row left empty makes
    /// its pair unavailable.
    pub fn from_fn(
        states: usize,
        actions: usize,
        mut row: impl FnMut(usize, usize, &mut Vec<(u32, f32)>),
    ) -> Result<Self, MdpError> {
        let mut offsets = Vec::with_capacity(states * actions + 1);
        let mut next_states = Vec::new();
        let mut probs = Vec::new();
        let mut buf = Vec::new();
        offsets.push(0);
        for s in 0..states {
            for a in 0..actions {
                buf.clear();
                row(s, a, &mut buf);
                buf.sort_by_key(|&(n, _)| n);
                let start = next_states.len();
                for &(n, p) in &buf {
                    if next_states.len() > start && *next_states.last().unwrap() == n {
                        *probs.last_mut().unwrap() += p;
                    } else {
                        next_states.push(n);
                        probs.push(p);
                    }
                }
                offsets.push(next_states.len());
            }
        }
        Self::new(states, actions, offsets, next_states, probs)
    }

    /// Number of states.
    pub fn states(&self) -> usize {
        self.states
    }
    /// Number of action indices: the size of the largest action set, and the width of every
    /// S x A table (see [`Transitions::available`] for which pairs exist).
    pub fn actions(&self) -> usize {
        self.actions
    }

    /// Whether action `a` is available in state `s`: its row has at least one successor.
    #[inline]
    pub fn available(&self, s: usize, a: usize) -> bool {
        let row = s * self.actions + a;
        self.offsets[row] < self.offsets[row + 1]
    }

    /// Whether every (state, action) pair is available, as in every MDP before issue #34.
    #[inline]
    pub fn all_available(&self) -> bool {
        self.unavailable == 0
    }

    /// The number of unavailable (state, action) pairs.
    pub fn unavailable_pairs(&self) -> usize {
        self.unavailable
    }

    /// The available actions of `s`, ascending.
    pub fn actions_of(&self, s: usize) -> impl Iterator<Item = usize> + '_ {
        (0..self.actions).filter(move |&a| self.available(s, a))
    }

    /// The number of available actions of `s` (0 for a dead end).
    pub fn action_count(&self, s: usize) -> usize {
        if self.all_available() {
            return self.actions;
        }
        self.actions_of(s).count()
    }

    /// Row-major S x A flags, `true` where the pair is available: the mask of a padded action
    /// axis. `None` when every pair is available, so that callers keep today's unmasked path.
    pub fn availability(&self) -> Option<Vec<bool>> {
        if self.all_available() {
            return None;
        }
        Some(self.offsets.windows(2).map(|w| w[0] < w[1]).collect())
    }

    /// Row offsets, `states * actions + 1` entries.
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }
    /// All successor states, row after row.
    pub fn next_states(&self) -> &[u32] {
        &self.next_states
    }
    /// All probabilities, aligned with [`Transitions::next_states`].
    pub fn probs(&self) -> &[f32] {
        &self.probs
    }
    /// Number of stored (state, action, successor) entries.
    pub fn nnz(&self) -> usize {
        self.next_states.len()
    }

    /// The successors of (s, a) and their probabilities; both empty for an unavailable pair.
    #[inline]
    pub fn successors(&self, s: usize, a: usize) -> (&[u32], &[f32]) {
        let row = s * self.actions + a;
        let r = self.offsets[row]..self.offsets[row + 1];
        (&self.next_states[r.clone()], &self.probs[r])
    }

    /// The largest number of successors of any (state, action) pair.
    pub fn max_successors(&self) -> usize {
        self.offsets
            .windows(2)
            .map(|w| w[1] - w[0])
            .max()
            .unwrap_or(0)
    }

    /// Expected value of `values` after taking `a` in `s`: sum_s' P(s'|s,a) values[s'].
    /// An unavailable pair gives 0 (an empty sum): callers that mix available and unavailable
    /// pairs ask [`Transitions::available`] first.
    #[inline]
    pub fn expect(&self, s: usize, a: usize, values: &[f64]) -> f64 {
        let (next, p) = self.successors(s, a);
        next.iter()
            .zip(p)
            .map(|(&n, &p)| p as f64 * values[n as usize])
            .sum()
    }

    /// Checks that each available pair's row sums to 1 within `tolerance` (an unavailable pair
    /// has no row to sum); the error names the state and action.
    pub fn check_rows_sum_to_one(&self, tolerance: f64) -> Result<(), (usize, usize, f64)> {
        for s in 0..self.states {
            for a in 0..self.actions {
                let (_, p) = self.successors(s, a);
                if p.is_empty() {
                    continue;
                }
                let sum: f64 = p.iter().map(|&p| p as f64).sum();
                if (sum - 1.0).abs() > tolerance {
                    return Err((s, a, sum));
                }
            }
        }
        Ok(())
    }
}

/// A finite MDP with rewards on states (collected on arrival) and sparse transitions.
#[derive(Debug, Clone, PartialEq)]
pub struct Mdp {
    /// Discount factor in [0, 1).
    pub gamma: f64,
    /// Sparse transition model.
    pub transitions: Transitions,
    /// `[width, height]` when the states form a grid (index x + y * width).
    pub grid: Option<[usize; 2]>,
    /// Optional human-readable name (e.g. "objectworld").
    pub name: Option<String>,
    /// Terminal states, ascending: an episode ends on arrival, so their value is 0 whatever
    /// their transitions say (planning, and FAIRL's R = f - gamma V, treat them so). Empty for
    /// a continuing MDP. See [`Mdp::set_terminal`].
    terminal: Vec<u32>,
}

impl Mdp {
    /// A continuing MDP (no grid, name or terminal states); an error unless `gamma` lies in [0, 1).
    pub fn new(gamma: f64, transitions: Transitions) -> Result<Self, MdpError> {
        if !(0.0..1.0).contains(&gamma) {
            return Err(MdpError::invalid(format!(
                "gamma = {gamma} must lie in [0, 1)"
            )));
        }
        Ok(Self {
            gamma,
            transitions,
            grid: None,
            name: None,
            terminal: Vec::new(),
        })
    }

    /// Marks `states` as terminal (sorted and deduplicated here); an error names a state out of
    /// range.
    pub fn set_terminal(&mut self, mut states: Vec<u32>) -> Result<(), MdpError> {
        states.sort_unstable();
        states.dedup();
        if let Some(&s) = states.iter().find(|&&s| s as usize >= self.states()) {
            return Err(MdpError::invalid(format!(
                "terminal state {s} is out of range (states = {})",
                self.states()
            )));
        }
        self.terminal = states;
        Ok(())
    }

    /// The terminal states, ascending (empty for a continuing MDP).
    pub fn terminal(&self) -> &[u32] {
        &self.terminal
    }

    /// One flag per state: is it terminal? `None` for a continuing MDP.
    pub fn terminal_mask(&self) -> Option<Vec<bool>> {
        if self.terminal.is_empty() {
            return None;
        }
        let mut mask = vec![false; self.states()];
        for &s in &self.terminal {
            mask[s as usize] = true;
        }
        Some(mask)
    }
    /// Number of states.
    pub fn states(&self) -> usize {
        self.transitions.states()
    }
    /// Number of action indices (the largest action set; see [`Transitions::available`]).
    pub fn actions(&self) -> usize {
        self.transitions.actions()
    }

    /// One flag per state: does an episode end there? A terminal state, or a state with no
    /// available action (a dead end, which a dataset must also mark terminal). `None` when no
    /// state ends, so that a continuing, fully-available MDP keeps its unmasked path.
    pub fn episode_ends(&self) -> Option<Vec<bool>> {
        let t = &self.transitions;
        if t.all_available() {
            return self.terminal_mask();
        }
        let mut mask = self
            .terminal_mask()
            .unwrap_or_else(|| vec![false; self.states()]);
        for (s, m) in mask.iter_mut().enumerate() {
            *m = *m || t.action_count(s) == 0;
        }
        mask.iter().any(|&m| m).then_some(mask)
    }
}
