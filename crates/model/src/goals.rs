//! Destinations (issue #34): minibatch rows that are (state, goal) pairs.
//!
//! A trip's route depends on where it goes, while the reward of a state is everyone's: f(s | g) =
//! r(s) + gamma V(s, g), with the reward head reading the state's features alone and the value
//! head also the goal's. A row of a goal batch is a distinct (state, goal) of its pairs, and a
//! successor slot a distinct (successor, goal): its input is the successor's feature row beside
//! the goal's ([`PairBatch::successor_inputs`](crate::batch::PairBatch::successor_inputs)). The
//! goal is absorbing for the trips toward it, so V(g, g) = 0: f(g | g) = r(g) exactly, through a
//! 0/1 factor on the value head per successor slot ([`GoalRows::continuing`]), not a penalty.
//!
//! A batch whose pairs have no goal has no [`GoalRows`] and runs exactly the ops it ran before.

use std::collections::HashMap;

use burn::tensor::{Device, Int, Tensor, TensorData};
use fairl_mdp::{Step, Transitions};

use crate::batch::PairBatchData;
use crate::mask::unavailable_flags;
use crate::successors::padded_successors;

/// Host side of a goal batch's rows and successors (beside [`PairBatchData`]'s).
#[derive(Debug, Clone, PartialEq)]
pub struct GoalRowsData {
    /// The goal of each row (a distinct (state, goal) of the pairs): `[rows]`.
    pub states: Vec<i32>,
    /// The goal of each distinct (successor, goal) slot: `[u]`.
    pub successors: Vec<i32>,
    /// 0 where a slot's successor is its goal (absorbing: V = 0 there), 1 elsewhere: `[u]`.
    pub continuing: Vec<f32>,
}

/// [`GoalRowsData`] as tensors on one device.
#[derive(Debug, Clone)]
pub struct GoalRows {
    /// The goal of each row: `[rows]`.
    pub states: Tensor<1, Int>,
    /// The goal of each successor slot: `[u]`.
    pub successors: Tensor<1, Int>,
    /// 0 where a slot's successor is its goal, 1 elsewhere: `[u]`.
    pub continuing: Tensor<1>,
}

impl GoalRows {
    /// Copies `data` to `device`.
    pub fn new(data: &GoalRowsData, device: &Device) -> Self {
        let int1 =
            |v: &[i32]| Tensor::<1, Int>::from_data(TensorData::new(v.to_vec(), [v.len()]), device);
        let n = data.continuing.len();
        Self {
            states: int1(&data.states),
            successors: int1(&data.successors),
            continuing: Tensor::from_data(TensorData::new(data.continuing.clone(), [n]), device),
        }
    }
}

/// The batch of `pairs`, every one of which has a goal: rows are the distinct (state, goal) in
/// first-seen order, successor slots the distinct (successor, goal), padded as
/// [`crate::batch::BatchBuilder::build`] pads.
pub(crate) fn build_goal_batch(transitions: &Transitions, pairs: &[Step]) -> PairBatchData {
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
    let k = states
        .iter()
        .flat_map(|&s| (0..n_actions).map(move |a| (s as usize, a)))
        .map(|(s, a)| transitions.successors(s, a).0.len())
        .max()
        .unwrap_or(1)
        .max(1);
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
        goals: Some(GoalRowsData {
            states: row_goals,
            successors: succ_goals,
            continuing,
        }),
    }
}
