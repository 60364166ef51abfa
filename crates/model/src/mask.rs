//! Variable action sets (issue #34): the availability mask of a padded action axis.
//!
//! Every tensor of Q keeps the MDP's `actions` columns; an action that is not available in a
//! state (a (state, action) pair without successors, [`fairl_mdp::Transitions::available`]) is
//! a column of that state's row that every backup and motion model must ignore. An
//! [`ActionMask`] marks those entries, and before a max, a logsumexp, a gsoft backup or a motion
//! model's softmax they are filled with [`MASKED`], a large finite negative number: its
//! exponential is exactly 0 in f32 and f64, forward and backward (a masked fill passes no
//! gradient), whereas -inf would risk 0 x inf = NaN. The p-norm's shift and sum run over the
//! available entries only, and the noisy Boltzmann's uniform share of a state is `noise / n` for
//! its `n` available actions.
//!
//! A row without any available action (a dead end, which ends the episode: V = 0 through the
//! terminal mask) is not masked: its Q is 0 in every column (an empty sum), so nothing in it is
//! NaN or infinite.
//!
//! A batch of a fully-available MDP, or one whose rows all have every action, has no mask
//! (`None`), and the graphs then run exactly the ops, and give exactly the bits, they did before
//! variable action sets existed.

use burn::tensor::{Bool, Device, Tensor, TensorData};
use fairl_mdp::Transitions;

/// The value a masked (unavailable) entry of Q, or of a motion model's logits, is filled with:
/// finite, and so far below any value that exp of it minus the row's maximum is exactly 0.
pub const MASKED: f32 = -1e30;

/// The mask of `states` (one row each, in order) under `transitions`: `[rows * actions]`
/// row-major flags, `true` where the action is unavailable in a state that has some available
/// action; `None` when no entry is masked (every pair of these states available, or the MDP
/// fully available, which costs nothing to find out).
pub fn unavailable_flags(
    transitions: &Transitions,
    states: impl ExactSizeIterator<Item = usize>,
) -> Option<Vec<bool>> {
    if transitions.all_available() {
        return None;
    }
    let actions = transitions.actions();
    let mut flags = Vec::with_capacity(states.len() * actions);
    let mut any = false;
    for s in states {
        let dead_end = transitions.action_count(s) == 0;
        for a in 0..actions {
            let masked = !dead_end && !transitions.available(s, a);
            any |= masked;
            flags.push(masked);
        }
    }
    any.then_some(flags)
}

/// Which entries of a `[rows, actions]` table of Q are unavailable actions, on a device.
#[derive(Debug, Clone)]
pub struct ActionMask {
    /// `true` where the action is unavailable: `[rows, actions]`.
    pub unavailable: Tensor<2, Bool>,
    /// The available actions of each row: `[rows]` (every action for a row without any).
    pub counts: Vec<usize>,
}

impl ActionMask {
    /// The mask of `flags` (`[rows * actions]`, row-major, `true` where unavailable; see
    /// [`unavailable_flags`]) on `device`.
    pub fn new(flags: &[bool], actions: usize, device: &Device) -> Self {
        let rows = flags.len() / actions.max(1);
        let counts = flags
            .chunks(actions.max(1))
            .map(|row| actions - row.iter().filter(|&&u| u).count())
            .collect();
        Self {
            unavailable: Tensor::from_data(
                TensorData::new(flags.to_vec(), [rows, actions]),
                device,
            ),
            counts,
        }
    }

    /// `x` `[rows, actions]` with its unavailable entries set to [`MASKED`] (no gradient reaches
    /// them).
    pub fn fill(&self, x: Tensor<2>) -> Tensor<2> {
        x.mask_fill(self.unavailable.clone(), MASKED)
    }

    /// `log(noise / n)` for the `n` available actions of each row, [`MASKED`] at the unavailable
    /// ones: the uniform share of the noisy Boltzmann motion model, `[rows, actions]`.
    pub fn log_uniform(&self, noise: f64, device: &Device) -> Tensor<2> {
        let actions = self.unavailable.dims()[1];
        let per_row: Vec<f32> = self
            .counts
            .iter()
            .flat_map(|&n| std::iter::repeat_n((noise / n as f64).ln() as f32, actions))
            .collect();
        let rows = self.counts.len();
        self.fill(Tensor::from_data(
            TensorData::new(per_row, [rows, actions]),
            device,
        ))
    }
}

/// [`ActionMask::fill`] when there is a mask, `x` itself otherwise.
pub fn fill(x: Tensor<2>, mask: Option<&ActionMask>) -> Tensor<2> {
    match mask {
        Some(mask) => mask.fill(x),
        None => x,
    }
}
