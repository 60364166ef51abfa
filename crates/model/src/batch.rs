//! Minibatches of observed (state, action) pairs with the distinct successor states they need.
//!
//! The likelihood of a pair needs Q(s, a') for every action a', hence f on every successor of s.
//! Neighbouring states share successors, so f is evaluated once per *distinct* successor of the
//! batch and gathered into a padded `[batch, actions, max_successors]` layout.

use burn::tensor::{Device, Int, Tensor, TensorData};
use fairl_mdp::{Step, Transitions};

/// Log-probability used for padding slots: exp of it is exactly 0 in f32, and it stays finite so
/// no inf - inf can appear in a gradient.
pub const LOG_ZERO: f32 = -1e30;

/// Host-side description of a minibatch; built by [`BatchBuilder`] and turned into tensors by
/// [`PairBatch::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct PairBatchData {
    /// Distinct successor states of the batch, in first-seen order: `[u]`.
    pub successors: Vec<i32>,
    /// Slot in `successors` of each (pair, action, successor): `[batch * actions * k]`, padding 0.
    pub slots: Vec<i32>,
    /// P(s'|s,a) in the same layout; padding slots have probability 0.
    pub probs: Vec<f32>,
    /// Observed action per pair: `[batch]`.
    pub actions: Vec<i32>,
    pub batch: usize,
    pub n_actions: usize,
    /// Padded number of successors per (state, action): the largest in the batch.
    pub k: usize,
}

/// Builds [`PairBatchData`] with a reusable state-to-slot table (O(states) memory, allocated once,
/// reset per batch in O(batch) time).
#[derive(Debug, Clone)]
pub struct BatchBuilder {
    slot_of: Vec<u32>,
}

impl BatchBuilder {
    pub fn new(states: usize) -> Self {
        Self {
            slot_of: vec![u32::MAX; states],
        }
    }

    /// Describes the batch `pairs` under `transitions`.
    pub fn build(&mut self, transitions: &Transitions, pairs: &[Step]) -> PairBatchData {
        let n_actions = transitions.actions();
        let k = pairs
            .iter()
            .flat_map(|p| (0..n_actions).map(move |a| (p.state as usize, a)))
            .map(|(s, a)| transitions.successors(s, a).0.len())
            .max()
            .unwrap_or(1)
            .max(1);
        let len = pairs.len() * n_actions * k;
        let mut slots = vec![0i32; len];
        let mut probs = vec![0f32; len];
        let mut successors = Vec::new();
        let mut at = 0;
        for pair in pairs {
            for a in 0..n_actions {
                let (next, p) = transitions.successors(pair.state as usize, a);
                for (j, (&n, &p)) in next.iter().zip(p).enumerate() {
                    let slot = &mut self.slot_of[n as usize];
                    if *slot == u32::MAX {
                        *slot = successors.len() as u32;
                        successors.push(n as i32);
                    }
                    slots[at + j] = *slot as i32;
                    probs[at + j] = p;
                }
                at += k;
            }
        }
        for &s in &successors {
            self.slot_of[s as usize] = u32::MAX;
        }
        let actions = pairs.iter().map(|p| p.action as i32).collect();
        PairBatchData {
            successors,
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
    /// Slot of each (pair, action, successor) in `successors`: `[batch * actions * k]`.
    pub slots: Tensor<1, Int>,
    /// P(s'|s,a): `[batch, actions, k]`.
    pub probs: Tensor<3>,
    /// Observed actions: `[batch, 1]`.
    pub actions: Tensor<2, Int>,
    pub batch: usize,
    pub n_actions: usize,
    pub k: usize,
}

impl PairBatch {
    pub fn new(data: &PairBatchData, device: &Device) -> Self {
        let (b, a, k) = (data.batch, data.n_actions, data.k);
        let int1 =
            |v: &[i32]| Tensor::<1, Int>::from_data(TensorData::new(v.to_vec(), [v.len()]), device);
        Self {
            successors: int1(&data.successors),
            slots: int1(&data.slots),
            probs: Tensor::from_data(TensorData::new(data.probs.clone(), [b, a, k]), device),
            actions: Tensor::from_data(TensorData::new(data.actions.clone(), [b, 1]), device),
            batch: b,
            n_actions: a,
            k,
        }
    }

    /// log P(s'|s,a) with [`LOG_ZERO`] where P is 0: `[batch, actions, k]`.
    pub fn log_probs(&self) -> Tensor<3> {
        let zero = self.probs.clone().equal_elem(0.0);
        self.probs
            .clone()
            .clamp_min(f32::MIN_POSITIVE)
            .log()
            .mask_fill(zero, LOG_ZERO)
    }
}
