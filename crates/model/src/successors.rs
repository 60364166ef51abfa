//! The padded successor layout and the contraction Q = sum_s' P(s'|s,a) f(s'), written once for
//! the minibatches ([`crate::batch`]), the likelihoods ([`crate::motion`], [`crate::graph`]) and
//! the full-state pass ([`crate::extract`](mod@crate::extract)).
//!
//! States have different numbers of successors per action; tensors need a rectangle. Each
//! (state, action) gets `k` slots (the largest number of successors among the rows), and the
//! slots past a row's own successors point at slot 0 with probability 0, so they add nothing.

use burn::tensor::Tensor;
use fairl_mdp::Transitions;

/// The padded `[rows, actions, k]` layout of the successors of `states` (one row each, in order):
/// `(slots, probs)`, each `rows * actions * k` long, row-major. A successor s' is stored as
/// `slot_of(s')` (its row in whatever table f is gathered from: the state itself for a table of
/// every state, its place among a batch's distinct successors otherwise) beside P(s'|s,a);
/// padding holds slot 0 and probability 0.
pub fn padded_successors(
    transitions: &Transitions,
    states: impl ExactSizeIterator<Item = usize>,
    k: usize,
    mut slot_of: impl FnMut(u32) -> i32,
) -> (Vec<i32>, Vec<f32>) {
    let n_actions = transitions.actions();
    let len = states.len() * n_actions * k;
    let mut slots = vec![0i32; len];
    let mut probs = vec![0f32; len];
    let mut at = 0;
    for s in states {
        for a in 0..n_actions {
            let (next, p) = transitions.successors(s, a);
            for (j, (&n, &p)) in next.iter().zip(p).enumerate() {
                slots[at + j] = slot_of(n);
                probs[at + j] = p;
            }
            at += k;
        }
    }
    (slots, probs)
}

/// Q(s, a) = sum_s' P(s'|s,a) f(s') from the padded layout: `succ_values` f on the successors and
/// `probs` P(s'|s,a), both `[rows, actions, k]`; returns `[rows, actions]`.
pub fn expected_successor_values(succ_values: Tensor<3>, probs: Tensor<3>) -> Tensor<2> {
    (succ_values * probs).sum_dim(2).squeeze_dim::<2>(2)
}
