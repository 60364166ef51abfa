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

use burn::tensor::{Device, Int, Tensor, TensorData};

/// Host side of a goal batch's rows and successors (beside [`PairBatchData`](crate::batch::PairBatchData)'s).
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
