//! Minibatches of observed (state, action) pairs with the distinct successor states they need.
//!
//! The likelihood of a pair needs Q(s, a') for every action a', hence f on every successor of s.
//! Neighbouring states share successors, so f is evaluated once per *distinct* successor of the
//! batch and gathered into a padded `[batch, actions, max_successors]` layout.

use burn::tensor::{Device, Int, Tensor, TensorData};
use fairl_mdp::{Step, Transitions};

use crate::successors::padded_successors;

/// Log-probability used for padding slots: exp of it is exactly 0 in f32, and it stays finite so
/// no inf - inf can appear in a gradient.
pub const LOG_ZERO: f32 = -1e30;

/// Host-side description of a minibatch; built by [`BatchBuilder`] and turned into tensors by
/// [`PairBatch::new`].
///
/// Pairs that share a state share a row: Q is computed once per distinct state of the batch
/// (`rows` of them) and each pair picks its row.
#[derive(Debug, Clone, PartialEq)]
pub struct PairBatchData {
    /// Distinct successor states of the batch, in first-seen order: `[u]`.
    pub successors: Vec<i32>,
    /// Distinct states of the pairs, in first-seen order: `[rows]`.
    pub states: Vec<i32>,
    /// Row (index into `states`) of each pair: `[batch]`.
    pub pair_rows: Vec<i32>,
    /// Slot in `successors` of each (row, action, successor): `[rows * actions * k]`, padding 0.
    pub slots: Vec<i32>,
    /// P(s'|s,a) in the same layout; padding slots have probability 0.
    pub probs: Vec<f32>,
    /// Observed action per pair: `[batch]`.
    pub actions: Vec<i32>,
    /// Number of pairs: the length of `pair_rows` and `actions`.
    pub batch: usize,
    /// Number of actions of the MDP: the middle axis of the `[rows, actions, k]` layout.
    pub n_actions: usize,
    /// Padded number of successors per (state, action): the largest in the batch.
    pub k: usize,
}

impl PairBatchData {
    /// Number of distinct states of the pairs (rows of Q).
    pub fn rows(&self) -> usize {
        self.states.len()
    }
}

/// Builds [`PairBatchData`] with a reusable state-to-slot table (O(states) memory, allocated once,
/// reset per batch in O(batch) time).
#[derive(Debug, Clone)]
pub struct BatchBuilder {
    successor_slot: Vec<u32>,
    state_row: Vec<u32>,
}

impl BatchBuilder {
    /// A builder for an MDP of `states` states (its tables take two `u32` per state).
    pub fn new(states: usize) -> Self {
        Self {
            successor_slot: vec![u32::MAX; states],
            state_row: vec![u32::MAX; states],
        }
    }

    /// Describes the batch `pairs` under `transitions`.
    pub fn build(&mut self, transitions: &Transitions, pairs: &[Step]) -> PairBatchData {
        let n_actions = transitions.actions();
        let mut states = Vec::new();
        let pair_rows: Vec<i32> = pairs
            .iter()
            .map(|p| {
                let row = &mut self.state_row[p.state as usize];
                if *row == u32::MAX {
                    *row = states.len() as u32;
                    states.push(p.state as i32);
                }
                *row as i32
            })
            .collect();
        let k = states
            .iter()
            .flat_map(|&s| (0..n_actions).map(move |a| (s as usize, a)))
            .map(|(s, a)| transitions.successors(s, a).0.len())
            .max()
            .unwrap_or(1)
            .max(1);
        let mut successors = Vec::new();
        let successor_slot = &mut self.successor_slot;
        let (slots, probs) =
            padded_successors(transitions, states.iter().map(|&s| s as usize), k, |n| {
                let slot = &mut successor_slot[n as usize];
                if *slot == u32::MAX {
                    *slot = successors.len() as u32;
                    successors.push(n as i32);
                }
                *slot as i32
            });
        // Reset only what this batch touched: O(batch) rather than O(states).
        for &s in &successors {
            self.successor_slot[s as usize] = u32::MAX;
        }
        for &s in &states {
            self.state_row[s as usize] = u32::MAX;
        }
        let actions = pairs.iter().map(|p| p.action as i32).collect();
        PairBatchData {
            successors,
            states,
            pair_rows,
            slots,
            probs,
            actions,
            batch: pairs.len(),
            n_actions,
            k,
        }
    }
}

/// A minibatch as tensors on one device.
#[derive(Debug, Clone)]
pub struct PairBatch {
    /// Distinct successor states: `[u]`.
    pub successors: Tensor<1, Int>,
    /// Distinct states of the pairs: `[rows]`.
    pub states: Tensor<1, Int>,
    /// Row of each pair in `states`: `[batch]`.
    pub pair_rows: Tensor<1, Int>,
    /// Slot of each (row, action, successor) in `successors`: `[rows * actions * k]`.
    pub slots: Tensor<1, Int>,
    /// P(s'|s,a): `[rows, actions, k]`.
    pub probs: Tensor<3>,
    /// Observed actions: `[batch, 1]`.
    pub actions: Tensor<2, Int>,
    /// Number of pairs: the length of `pair_rows` and the first axis of `actions`.
    pub batch: usize,
    /// Number of distinct states of the pairs: the length of `states`, the first axis of `probs`.
    pub rows: usize,
    /// Number of actions of the MDP: the second axis of `probs`.
    pub n_actions: usize,
    /// Padded number of successors per (state, action): the last axis of `probs`.
    pub k: usize,
}

impl PairBatch {
    /// Copies `data` to `device`, shaping `probs` as `[rows, actions, k]` and `actions` as
    /// `[batch, 1]`.
    pub fn new(data: &PairBatchData, device: &Device) -> Self {
        let (b, r, a, k) = (data.batch, data.rows(), data.n_actions, data.k);
        let int1 =
            |v: &[i32]| Tensor::<1, Int>::from_data(TensorData::new(v.to_vec(), [v.len()]), device);
        Self {
            successors: int1(&data.successors),
            states: int1(&data.states),
            pair_rows: int1(&data.pair_rows),
            slots: int1(&data.slots),
            probs: Tensor::from_data(TensorData::new(data.probs.clone(), [r, a, k]), device),
            actions: Tensor::from_data(TensorData::new(data.actions.clone(), [b, 1]), device),
            batch: b,
            rows: r,
            n_actions: a,
            k,
        }
    }

    /// log P(s'|s,a) with [`LOG_ZERO`] where P is 0: `[rows, actions, k]`.
    pub fn log_probs(&self) -> Tensor<3> {
        let zero = self.probs.clone().equal_elem(0.0);
        self.probs
            .clone()
            .clamp_min(f32::MIN_POSITIVE)
            .log()
            .mask_fill(zero, LOG_ZERO)
    }
}
