//! Minibatches of observed (state, action) pairs with the distinct successor states they need.
//!
//! The likelihood of a pair needs Q(s, a') for every action a', hence f on every successor of s.
//! Neighbouring states share successors, so f is evaluated once per *distinct* successor of the
//! batch and gathered into a padded `[batch, actions, max_successors]` layout. Beside it, where
//! some of the batch's states lack some actions, a `[rows, actions]` mask of the unavailable ones
//! ([`crate::mask`]).

use std::collections::HashMap;

use burn::tensor::{Device, Int, Tensor, TensorData};
use fairl_mdp::{Step, Transitions};

use crate::chains::{ChainData, ChainRows, SingleExits};
use crate::goals::{GoalRows, GoalRowsData};
use crate::mask::{unavailable_flags, ActionMask};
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
    /// Where an action is unavailable in a row's state (that has some action): `[rows *
    /// actions]`, row-major; `None` when no entry is (see [`crate::mask`]).
    pub unavailable: Option<Vec<bool>>,
    /// The goals of the rows and successors when the pairs have destinations
    /// ([`crate::goals`]); `None` without.
    pub goals: Option<GoalRowsData>,
    /// The chains of the successor slots when the builder has the MDP's single exits
    /// ([`crate::chains`]; goal batches only): each slot's successor is then its chain's end.
    pub chains: Option<ChainData>,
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
    single_exits: Option<SingleExits>,
}

impl BatchBuilder {
    /// A builder for an MDP of `states` states (its tables take two `u32` per state).
    pub fn new(states: usize) -> Self {
        Self {
            successor_slot: vec![u32::MAX; states],
            state_row: vec![u32::MAX; states],
            single_exits: None,
        }
    }

    /// A builder whose goal batches unroll the chains of `exits` ([`crate::chains`]): each
    /// successor slot holds its chain's end and [`PairBatchData::chains`] the chain. Batches of
    /// pairs without destinations are built as before.
    pub fn with_single_exits(mut self, exits: SingleExits) -> Self {
        self.single_exits = Some(exits);
        self
    }

    /// Describes the batch `pairs` under `transitions`. Pairs with destinations ([`Step::goal`],
    /// all or none of them) give rows of distinct (state, goal) ([`crate::goals`]).
    pub fn build(&mut self, transitions: &Transitions, pairs: &[Step]) -> PairBatchData {
        if pairs.first().is_some_and(|p| p.goal.is_some()) {
            return build_goal_batch(transitions, pairs, self.single_exits.as_ref());
        }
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
        let k = padded_k(transitions, &states);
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
        let unavailable = unavailable_flags(transitions, states.iter().map(|&s| s as usize));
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
            unavailable,
            goals: None,
            chains: None,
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
    /// The unavailable actions of the rows ([`crate::mask`]); `None` when every row has every
    /// action (or none).
    pub mask: Option<ActionMask>,
    /// The members' blocks of a batch of stacked members ([`PairBatch::stacked`]); `None` for
    /// one model's batch.
    pub members: Option<MemberBlocks>,
    /// The goals of the rows and successors of a batch of pairs with destinations
    /// ([`crate::goals`]); `None` without.
    pub goals: Option<GoalRows>,
    /// The chains of the successor slots with exact single exits ([`crate::chains`]); `None`
    /// without.
    pub chains: Option<ChainRows>,
}

/// How many successors, states and pairs each member of a stacked batch has, in member order:
/// member m's entries are a contiguous block of each axis.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MemberBlocks {
    /// Distinct successors of each member.
    pub successors: Vec<usize>,
    /// Distinct states (rows) of each member.
    pub states: Vec<usize>,
    /// Pairs of each member.
    pub pairs: Vec<usize>,
    /// Distinct chain states of each member ([`crate::chains`]; empty without chains).
    pub chain_states: Vec<usize>,
}

/// Which axis of a stacked batch a per-member mean runs over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Blocks {
    /// The pairs: `[batch]`.
    Pairs,
    /// The distinct states: `[rows]`.
    States,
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
            mask: data
                .unavailable
                .as_ref()
                .map(|flags| ActionMask::new(flags, a, device)),
            members: None,
            goals: data.goals.as_ref().map(|g| GoalRows::new(g, device)),
            chains: data.chains.as_ref().map(|c| ChainRows::new(c, device)),
        }
    }

    /// The model inputs of the batch's distinct successors: their rows of `table` `[states, d]`
    /// -> `[u, d]`, and with goals each beside its goal's row -> `[u, 2 d]`.
    pub fn successor_inputs(&self, table: &Tensor<2>) -> Tensor<2> {
        let x = table.clone().select(0, self.successors.clone());
        match &self.goals {
            None => x,
            Some(g) => Tensor::cat(vec![x, table.clone().select(0, g.successors.clone())], 1),
        }
    }

    /// The model inputs of the chain states ([`crate::chains`]): their rows of `table`, each
    /// beside itself in place of a goal's (the reward head reads only the state's columns) ->
    /// `[c, 2 d]`; `None` without chains.
    pub fn chain_inputs(&self, table: &Tensor<2>) -> Option<Tensor<2>> {
        let chains = self.chains.as_ref()?;
        let x = table.clone().select(0, chains.states.clone());
        Some(Tensor::cat(vec![x.clone(), x], 1))
    }

    /// The model inputs of the batch's distinct states (rows), as
    /// [`PairBatch::successor_inputs`]: `[rows, d]`, or `[rows, 2 d]` with goals.
    pub fn state_inputs(&self, table: &Tensor<2>) -> Tensor<2> {
        let x = table.clone().select(0, self.states.clone());
        match &self.goals {
            None => x,
            Some(g) => Tensor::cat(vec![x, table.clone().select(0, g.states.clone())], 1),
        }
    }

    /// The batches of M members as one batch, member m's successors, states and pairs the m-th
    /// block of each axis (its indices shifted past the members before it), so that every
    /// row-wise op of the graph serves all members at once and block m of each result is member
    /// m's own. A part with fewer padded successors than the largest `k` is padded further as
    /// [`BatchBuilder::build`] pads (probability 0, the part's first successor), which adds
    /// exact zeros to its sums. When any part has a mask of unavailable actions ([`crate::mask`]),
    /// the stacked batch has one, false throughout the rows of the parts without. `None` when the
    /// parts differ in actions, or there are none.
    pub fn stacked(parts: &[PairBatchData], device: &Device) -> Option<Self> {
        let first = parts.first()?;
        if parts.iter().any(|p| p.n_actions != first.n_actions) {
            return None;
        }
        let k = parts.iter().map(|p| p.k).max().unwrap_or(1);
        let mut data = PairBatchData {
            successors: Vec::new(),
            states: Vec::new(),
            pair_rows: Vec::new(),
            slots: Vec::new(),
            probs: Vec::new(),
            actions: Vec::new(),
            batch: 0,
            n_actions: first.n_actions,
            k,
            unavailable: None,
            goals: first.goals.as_ref().map(|_| GoalRowsData {
                states: Vec::new(),
                successors: Vec::new(),
                continuing: Vec::new(),
            }),
            chains: None,
        };
        if parts.iter().any(|p| {
            p.goals.is_some() != first.goals.is_some()
                || p.chains.is_some() != first.chains.is_some()
        }) {
            return None;
        }
        let chain_parts: Vec<&ChainData> = parts.iter().filter_map(|p| p.chains.as_ref()).collect();
        if !chain_parts.is_empty() {
            data.chains = Some(ChainData::stacked(&chain_parts));
        }
        let masked = parts.iter().any(|p| p.unavailable.is_some());
        let mut blocks = MemberBlocks {
            successors: Vec::new(),
            states: Vec::new(),
            pairs: Vec::new(),
            chain_states: Vec::new(),
        };
        for p in parts {
            let (succ_at, row_at) = (data.successors.len() as i32, data.states.len() as i32);
            data.successors.extend_from_slice(&p.successors);
            data.states.extend_from_slice(&p.states);
            data.pair_rows
                .extend(p.pair_rows.iter().map(|r| r + row_at));
            for (slots, probs) in p.slots.chunks(p.k).zip(p.probs.chunks(p.k)) {
                data.slots.extend(slots.iter().map(|s| s + succ_at));
                data.slots.extend(std::iter::repeat_n(succ_at, k - p.k));
                data.probs.extend_from_slice(probs);
                data.probs.extend(std::iter::repeat_n(0.0, k - p.k));
            }
            data.actions.extend_from_slice(&p.actions);
            if let (Some(all), Some(own)) = (data.goals.as_mut(), p.goals.as_ref()) {
                all.states.extend_from_slice(&own.states);
                all.successors.extend_from_slice(&own.successors);
                all.continuing.extend_from_slice(&own.continuing);
            }
            if masked {
                let flags = data.unavailable.get_or_insert_with(Vec::new);
                match &p.unavailable {
                    Some(own) => flags.extend_from_slice(own),
                    None => flags.extend(std::iter::repeat_n(false, p.rows() * p.n_actions)),
                }
            }
            data.batch += p.batch;
            blocks.successors.push(p.successors.len());
            blocks.states.push(p.rows());
            blocks.pairs.push(p.batch);
            if let Some(chains) = &p.chains {
                blocks.chain_states.push(chains.states.len());
            }
        }
        let mut batch = Self::new(&data, device);
        batch.members = Some(blocks);
        Some(batch)
    }

    /// The members' blocks of distinct successors (`None` for one model's batch).
    pub fn member_successors(&self) -> Option<&[usize]> {
        self.members.as_ref().map(|m| &m.successors[..])
    }

    /// The members' blocks of distinct chain states (`None` for one model's batch).
    pub fn member_chain_states(&self) -> Option<&[usize]> {
        self.members.as_ref().map(|m| &m.chain_states[..])
    }

    /// The members' blocks of distinct states (`None` for one model's batch).
    pub fn member_states(&self) -> Option<&[usize]> {
        self.members.as_ref().map(|m| &m.states[..])
    }

    /// The mean of `x` over `axis`: `[1]` for one model's batch, `[M]` (member m's mean over its
    /// own block, the op it computes alone) for a stacked one.
    pub fn member_means(&self, x: Tensor<1>, axis: Blocks) -> Tensor<1> {
        let Some(members) = &self.members else {
            return x.mean();
        };
        let blocks = match axis {
            Blocks::Pairs => &members.pairs,
            Blocks::States => &members.states,
        };
        let mut at = 0;
        let means = blocks
            .iter()
            .map(|&len| {
                let mean = x.clone().narrow(0, at, len).mean();
                at += len;
                mean
            })
            .collect();
        Tensor::cat(means, 0)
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

/// The batch of `pairs`, every one of which has a goal: rows are the distinct (state, goal) in
/// first-seen order, successor slots the distinct (successor, goal), padded as
/// [`BatchBuilder::build`] pads ([`crate::goals`]). With `exits`, each slot's successor becomes
/// its chain's end ([`crate::chains`]).
fn build_goal_batch(
    transitions: &Transitions,
    pairs: &[Step],
    exits: Option<&SingleExits>,
) -> PairBatchData {
    let n_actions = transitions.actions();
    let mut row_of: HashMap<(u32, u32), i32> = HashMap::with_capacity(pairs.len());
    let (mut states, mut row_goals) = (Vec::new(), Vec::new());
    let pair_rows: Vec<i32> = pairs
        .iter()
        .map(|p| {
            let goal = p.goal.expect("a goal batch's pairs all have goals");
            *row_of.entry((p.state, goal)).or_insert_with(|| {
                states.push(p.state as i32);
                row_goals.push(goal as i32);
                states.len() as i32 - 1
            })
        })
        .collect();
    let k = padded_k(transitions, &states);
    let mut slot_of: HashMap<(u32, u32), i32> = HashMap::new();
    let (mut successors, mut succ_goals, mut continuing) = (Vec::new(), Vec::new(), Vec::new());
    let mut slots = Vec::with_capacity(states.len() * n_actions * k);
    let mut probs = Vec::with_capacity(states.len() * n_actions * k);
    for (&s, &g) in states.iter().zip(&row_goals) {
        let g = g as u32;
        let (row_slots, row_probs) =
            padded_successors(transitions, std::iter::once(s as usize), k, |n| {
                *slot_of.entry((n, g)).or_insert_with(|| {
                    successors.push(n as i32);
                    succ_goals.push(g as i32);
                    continuing.push(if n == g { 0.0 } else { 1.0 });
                    successors.len() as i32 - 1
                })
            });
        slots.extend(row_slots);
        probs.extend(row_probs);
    }
    let chains = exits.map(|exits| {
        let keys: Vec<(u32, u32)> = successors
            .iter()
            .zip(&succ_goals)
            .map(|(&s, &g)| (s as u32, g as u32))
            .collect();
        let (ends, chains) = ChainData::of_slots(exits, &keys);
        for (u, &end) in ends.iter().enumerate() {
            successors[u] = end as i32;
            continuing[u] = if end as i32 == succ_goals[u] {
                0.0
            } else {
                1.0
            };
        }
        chains
    });
    let actions = pairs.iter().map(|p| p.action as i32).collect();
    let unavailable = unavailable_flags(transitions, states.iter().map(|&s| s as usize));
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
        unavailable,
        chains,
        goals: Some(GoalRowsData {
            states: row_goals,
            successors: succ_goals,
            continuing,
        }),
    }
}

/// The padded number of successors of a batch of `states`: the most of any of their (state,
/// action) pairs, at least 1.
fn padded_k(transitions: &Transitions, states: &[i32]) -> usize {
    let n_actions = transitions.actions();
    states
        .iter()
        .flat_map(|&s| (0..n_actions).map(move |a| (s as usize, a)))
        .map(|(s, a)| transitions.successors(s, a).0.len())
        .max()
        .unwrap_or(1)
        .max(1)
}
