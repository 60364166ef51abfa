//! Exact values along single-exit chains (`irl.exact_single_exits`, issue #34).
//!
//! A state with one available action whose one successor it reaches with certainty (a road
//! segment without a junction at its end) has, under every backup operator, V(s) = Q(s, a) =
//! f(s'): a backup over one action is that action's value. Split heads ([`crate::vr::SplitVr`])
//! otherwise take V(s) from the value head and tie it to f(s') only through the consistency
//! penalty. With exact single exits the value head is read only where a choice is made (or a
//! chain is cut), and f on a successor s' unrolls the chain s' = c_0, c_1, ... that follows it:
//!
//! ```text
//! f(s' | g) = sum_{k < m} gamma^k r(c_k) + gamma^m f(c_m | g)
//! ```
//!
//! with c_m the first state of the chain that is not a single exit, or the trip's goal g
//! (absorbing: f(g | g) = r(g)), whichever comes first. Every reward of a chain then reaches the
//! likelihood of the choice before it, rather than only the penalty: on a road network most
//! segments are single exits, and their rewards were pinned by the penalty alone.
//!
//! [`SingleExits`] is the table of the MDP's single exits, built once. A batch of pairs with
//! destinations ([`crate::batch::BatchBuilder::with_single_exits`]) stores at each successor slot
//! the chain's end c_m (in place of s') and its depth m, beside the chain's states
//! ([`ChainData`]); [`crate::graph::successor_values`] adds the rewards. The full-state pass
//! toward a goal does the same on the host ([`exact_chain_values`]), so that training, the
//! held-out NLL, q.csv and the route metrics read one f.

use std::collections::HashMap;

use burn::tensor::{Device, Int, Tensor, TensorData};
use fairl_mdp::Transitions;

/// `next` of a state that is not a single exit.
const NONE: u32 = u32::MAX;

/// The single exits of an MDP: for each state, its one successor when it has exactly one
/// available action, that action has exactly one successor, with probability 1, and the state is
/// not terminal. On a cycle made of single exits alone the lowest-indexed state of the cycle
/// counts as a choice (its value head is read), so that every chain ends.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SingleExits {
    next: Vec<u32>,
}

impl SingleExits {
    /// The single exits of `transitions`; `terminal` (`[states]`, true at terminal states), when
    /// given, excludes terminal states, whose value is 0 whatever their transitions say.
    pub fn new(transitions: &Transitions, terminal: Option<&[bool]>) -> Self {
        let n = transitions.states();
        let mut next: Vec<u32> = (0..n)
            .map(|s| {
                if terminal.is_some_and(|t| t[s]) {
                    return NONE;
                }
                let mut actions = transitions.actions_of(s);
                let (Some(a), None) = (actions.next(), actions.next()) else {
                    return NONE;
                };
                match transitions.successors(s, a) {
                    (&[t], &[p]) if p == 1.0 && t as usize != s => t,
                    _ => NONE,
                }
            })
            .collect();
        break_cycles(&mut next);
        Self { next }
    }

    /// The number of states.
    pub fn states(&self) -> usize {
        self.next.len()
    }

    /// The number of single exits.
    pub fn count(&self) -> usize {
        self.next.iter().filter(|&&t| t != NONE).count()
    }

    /// The one successor of `s` when it is a single exit.
    pub fn next(&self, s: u32) -> Option<u32> {
        let t = self.next[s as usize];
        (t != NONE).then_some(t)
    }

    /// Follows the chain from `start`: calls `visit(c_k, k)` for each single exit before the end
    /// and returns the end and its depth `(c_m, m)`, the end being the first state that is not a
    /// single exit or `goal`, whichever comes first (`start` itself when it is either).
    pub fn walk(
        &self,
        start: u32,
        goal: Option<u32>,
        mut visit: impl FnMut(u32, usize),
    ) -> (u32, usize) {
        let (mut s, mut depth) = (start, 0);
        loop {
            if goal == Some(s) {
                return (s, depth);
            }
            match self.next(s) {
                Some(t) => {
                    visit(s, depth);
                    s = t;
                    depth += 1;
                }
                None => return (s, depth),
            }
        }
    }
}

/// Cuts every cycle of single exits at its lowest-indexed state (`next` becomes [`NONE`] there).
fn break_cycles(next: &mut [u32]) {
    // 0: not seen, 1: on the current walk, 2: done.
    let mut mark = vec![0u8; next.len()];
    let mut path = Vec::new();
    for start in 0..next.len() {
        let mut s = start;
        while mark[s] == 0 {
            mark[s] = 1;
            path.push(s);
            if next[s] == NONE {
                break;
            }
            s = next[s] as usize;
        }
        if mark[s] == 1 && next[s] != NONE {
            // The walk came back to s: the path from s on is a cycle.
            let at = path.iter().position(|&p| p == s).expect("s is on the path");
            let lowest = *path[at..].iter().min().expect("a cycle has states");
            next[lowest] = NONE;
        }
        for &p in &path {
            mark[p] = 2;
        }
        path.clear();
    }
}

/// Host side of a goal batch's chains (beside [`PairBatchData`](crate::batch::PairBatchData)'s
/// successor slots, which hold the chains' ends).
#[derive(Debug, Clone, PartialEq)]
pub struct ChainData {
    /// The depth m of each successor slot's end: `[u]` (0 where the successor is itself the end).
    pub end_depths: Vec<f32>,
    /// The distinct single exits whose rewards the batch's chains add, in first-seen order: `[c]`
    /// (state 0 alone, read with weight 0, when no slot has a chain).
    pub states: Vec<i32>,
    /// Per successor slot, the place in `states` of each state of its chain, padded with 0:
    /// `[u * width]`, row-major.
    pub entries: Vec<i32>,
    /// The depth k of each entry, and 0 in padding: `[u * width]`.
    pub depths: Vec<f32>,
    /// 1 at an entry of a chain, 0 in padding: `[u * width]`.
    pub present: Vec<f32>,
    /// The longest chain of the batch (at least 1).
    pub width: usize,
}

impl ChainData {
    /// The chains of successor slots `(successor, goal)`, in order: rewrites each successor to
    /// its chain's end (returned beside the data) and records the chain.
    pub fn of_slots(exits: &SingleExits, slots: &[(u32, u32)]) -> (Vec<u32>, Self) {
        // A map rather than a table of every state: a batch's chains touch few states, and a
        // table would cost O(states) per batch on a million-segment network.
        let mut place: HashMap<u32, u32> = HashMap::new();
        let mut states = Vec::new();
        let mut chains: Vec<Vec<(i32, f32)>> = Vec::with_capacity(slots.len());
        let mut ends = Vec::with_capacity(slots.len());
        let mut end_depths = Vec::with_capacity(slots.len());
        for &(successor, goal) in slots {
            let mut chain = Vec::new();
            let (end, depth) = exits.walk(successor, Some(goal), |c, k| {
                let at = *place.entry(c).or_insert_with(|| {
                    states.push(c as i32);
                    states.len() as u32 - 1
                });
                chain.push((at as i32, k as f32));
            });
            ends.push(end);
            end_depths.push(depth as f32);
            chains.push(chain);
        }
        if states.is_empty() {
            // A batch without chains still reads one reward (with weight 0 everywhere), so that
            // no op of the graph, nor a stacked member's block, is empty.
            states.push(0);
        }
        let width = chains.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let mut data = Self {
            end_depths,
            states,
            entries: Vec::with_capacity(slots.len() * width),
            depths: Vec::with_capacity(slots.len() * width),
            present: Vec::with_capacity(slots.len() * width),
            width,
        };
        for chain in &chains {
            for j in 0..width {
                let (entry, depth, present) =
                    chain.get(j).map_or((0, 0.0, 0.0), |&(e, k)| (e, k, 1.0));
                data.entries.push(entry);
                data.depths.push(depth);
                data.present.push(present);
            }
        }
        (ends, data)
    }

    /// The data of several batches' chains as one, each part's slots and chain states a block
    /// after the parts before it, padded to the widest part: the layout of
    /// [`PairBatch::stacked`](crate::batch::PairBatch::stacked).
    pub fn stacked(parts: &[&ChainData]) -> Self {
        let width = parts.iter().map(|p| p.width).max().unwrap_or(1);
        let mut out = Self {
            end_depths: Vec::new(),
            states: Vec::new(),
            entries: Vec::new(),
            depths: Vec::new(),
            present: Vec::new(),
            width,
        };
        for p in parts {
            let at = out.states.len() as i32;
            out.end_depths.extend_from_slice(&p.end_depths);
            out.states.extend_from_slice(&p.states);
            for u in 0..p.end_depths.len() {
                let row = u * p.width..(u + 1) * p.width;
                let present = &p.present[row.clone()];
                out.entries
                    .extend(p.entries[row.clone()].iter().zip(present).map(|(e, &on)| {
                        if on > 0.0 {
                            e + at
                        } else {
                            0
                        }
                    }));
                out.depths.extend_from_slice(&p.depths[row.clone()]);
                out.present.extend_from_slice(&p.present[row]);
                let pad = width - p.width;
                out.entries.extend(std::iter::repeat_n(0, pad));
                out.depths.extend(std::iter::repeat_n(0.0, pad));
                out.present.extend(std::iter::repeat_n(0.0, pad));
            }
        }
        out
    }
}

/// [`ChainData`] as tensors on one device.
#[derive(Debug, Clone)]
pub struct ChainRows {
    /// The depth of each successor slot's end: `[u]`.
    pub end_depths: Tensor<1>,
    /// The distinct single exits of the chains: `[c]`.
    pub states: Tensor<1, Int>,
    /// The place in `states` of each chain entry: `[u * width]`.
    pub entries: Tensor<1, Int>,
    /// The depth of each entry: `[u, width]`.
    pub depths: Tensor<2>,
    /// 1 at an entry, 0 in padding: `[u, width]`.
    pub present: Tensor<2>,
    /// The successor slots: the first axis of `depths`.
    pub slots: usize,
    /// The longest chain: the second axis of `depths`.
    pub width: usize,
}

impl ChainRows {
    /// Copies `data` to `device`.
    pub fn new(data: &ChainData, device: &Device) -> Self {
        let (u, w) = (data.end_depths.len(), data.width);
        let int1 =
            |v: &[i32]| Tensor::<1, Int>::from_data(TensorData::new(v.to_vec(), [v.len()]), device);
        let float2 =
            |v: &[f32]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [u, w]), device);
        Self {
            end_depths: Tensor::from_data(TensorData::new(data.end_depths.clone(), [u]), device),
            states: int1(&data.states),
            entries: int1(&data.entries),
            depths: float2(&data.depths),
            present: float2(&data.present),
            slots: u,
            width: w,
        }
    }

    /// gamma^m of each slot's end: `[u]`.
    pub fn end_weights(&self, gamma: f64) -> Tensor<1> {
        powers(self.end_depths.clone(), gamma)
    }

    /// gamma^k at each chain entry, 0 in padding: `[u, width]`.
    pub fn entry_weights(&self, gamma: f64) -> Tensor<2> {
        powers(self.depths.clone(), gamma) * self.present.clone()
    }
}

/// gamma^k of each (whole-number) k: exp(k ln gamma), and at gamma = 0 (whose logarithm would
/// make 0 x -inf = NaN at k = 0) 1 at k = 0 and 0 elsewhere.
fn powers<const D: usize>(depths: Tensor<D>, gamma: f64) -> Tensor<D> {
    if gamma > 0.0 {
        depths.mul_scalar(gamma.ln()).exp()
    } else {
        depths.equal_elem(0.0).float()
    }
}

/// f toward `goal` on every state with exact single exits, on the host: `f` `[states]` is the
/// model's f(s | goal) (with f(goal | goal) = r(goal)) and `r` the reward head's r(s); returns
/// f(s) = r(s) + gamma f(next(s)) at each single exit other than the goal, f elsewhere.
pub fn exact_chain_values(
    exits: &SingleExits,
    f: &[f32],
    r: &[f32],
    goal: u32,
    gamma: f64,
) -> Vec<f32> {
    let n = f.len();
    let mut out: Vec<Option<f32>> = vec![None; n];
    let mut path = Vec::new();
    for start in 0..n as u32 {
        if out[start as usize].is_some() {
            continue;
        }
        // Follow the chain until a known value or its end, then fill it in backwards.
        let mut s = start;
        let mut value = loop {
            if let Some(v) = out[s as usize] {
                break v;
            }
            match exits.next(s).filter(|_| s != goal) {
                Some(t) => {
                    path.push(s);
                    s = t;
                }
                None => {
                    out[s as usize] = Some(f[s as usize]);
                    break f[s as usize];
                }
            }
        };
        while let Some(p) = path.pop() {
            value = (r[p as usize] as f64 + gamma * value as f64) as f32;
            out[p as usize] = Some(value);
        }
    }
    out.into_iter()
        .map(|v| v.expect("every state is filled in"))
        .collect()
}
