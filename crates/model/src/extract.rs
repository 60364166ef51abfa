//! The full-state pass: f, Q, V and R for every state, on the inference model.

use burn::tensor::{Device, Int, Tensor, TensorData};
use fairl_mdp::{Backup, Features, Transitions};
use rayon::prelude::*;

use crate::backup::backup;
use crate::vr::VrFunction;

/// f, Q, V and R = f - gamma V for every state (SPEC section 1), on the host.
#[derive(Debug, Clone, PartialEq)]
pub struct Extraction {
    /// VR values f(s): `[states]`.
    pub f: Vec<f32>,
    /// Q(s, a) = sum_s' P(s'|s,a) f(s'): `[states * actions]`, row-major.
    pub q: Vec<f32>,
    /// V(s) = backup_a Q(s, a): `[states]`.
    pub v: Vec<f32>,
    /// The reward: R(s) = f(s) - gamma V(s) `[states]`, or, for a split VR function, its reward
    /// head r(s).
    pub r: Vec<f32>,
}

/// Rows per forward pass of the full-state pass. Small enough that a layer's activations stay in
/// cache (8,192 x 100 floats = 3 MB) and that there are chunks for every core: the CPU backends run
/// elementwise ops such as tanh on one thread, so the chunks are evaluated in parallel.
pub const DEFAULT_CHUNK: usize = 8_192;

/// (state, action, successor) entries per chunk of the Q pass: large enough that per-chunk
/// overheads (index upload, read-back) vanish, small enough to bound memory (about 8 MB).
pub const Q_CHUNK_ENTRIES: usize = 1 << 20;

/// Evaluates f on every state, in chunks of `chunk` rows: `features` -> `[states]` on `device`.
///
/// `model` should be the inference copy (`model.valid()`): an autodiff model would keep the graph.
pub fn vr_values(
    model: &VrFunction,
    features: &Features,
    device: &Device,
    chunk: usize,
) -> Tensor<1> {
    per_state(features, device, chunk, |x| model.forward(x))
}

/// The reward head of a split VR function on every state, as [`vr_values`]: `[states]`, or `None`
/// for a family without one.
pub fn reward_head_values(
    model: &VrFunction,
    features: &Features,
    device: &Device,
    chunk: usize,
) -> Option<Tensor<1>> {
    let VrFunction::Split(_) = model else {
        return None;
    };
    Some(per_state(features, device, chunk, |x| {
        model
            .reward_head(x)
            .expect("a split VR function has a reward head")
    }))
}

/// `head` on every state's features, in parallel chunks of `chunk` rows: `[states]`.
fn per_state(
    features: &Features,
    device: &Device,
    chunk: usize,
    head: impl Fn(Tensor<2>) -> Tensor<1> + Sync,
) -> Tensor<1> {
    let (n, d) = (features.states(), features.dim());
    let chunk = chunk.max(1);
    let starts: Vec<usize> = (0..n).step_by(chunk).collect();
    let parts: Vec<Tensor<1>> = starts
        .into_par_iter()
        .map(|start| {
            let end = (start + chunk).min(n);
            let rows = features.data()[start * d..end * d].to_vec();
            head(Tensor::from_data(
                TensorData::new(rows, [end - start, d]),
                device,
            ))
        })
        .collect();
    Tensor::cat(parts, 0)
}

/// The full-state pass: f, Q, V and R for every state, computed as tensors in chunks of `chunk`
/// states on `device` and read back once per chunk. For a split VR function R is its reward head.
pub fn extract(
    model: &VrFunction,
    features: &Features,
    transitions: &Transitions,
    gamma: f64,
    op: Backup,
    device: &Device,
    chunk: usize,
) -> Extraction {
    let (n, n_actions) = (transitions.states(), transitions.actions());
    let f_all = vr_values(model, features, device, chunk);
    let r_head = reward_head_values(model, features, device, chunk);
    let k = transitions.max_successors().max(1);
    let chunk = (Q_CHUNK_ENTRIES / (n_actions * k)).max(1).min(chunk);
    let mut out = Extraction {
        f: Vec::with_capacity(n),
        q: Vec::with_capacity(n * n_actions),
        v: Vec::with_capacity(n),
        r: Vec::with_capacity(n),
    };
    for start in (0..n).step_by(chunk) {
        let end = (start + chunk).min(n);
        let rows = end - start;
        let (idx, probs) = padded_rows(transitions, start..end, k);
        let idx = Tensor::<1, Int>::from_data(TensorData::new(idx, [rows * n_actions * k]), device);
        let probs = Tensor::<3>::from_data(TensorData::new(probs, [rows, n_actions, k]), device);
        let succ = f_all.clone().select(0, idx).reshape([rows, n_actions, k]);
        let q = (succ * probs).sum_dim(2).squeeze_dim::<2>(2);
        let v = backup(q.clone(), op);
        let f = f_all.clone().narrow(0, start, rows);
        let r = match &r_head {
            Some(head) => head.clone().narrow(0, start, rows),
            None => f.clone() - v.clone().mul_scalar(gamma),
        };
        out.f.extend(to_vec(f));
        out.q.extend(
            q.into_data()
                .try_into_vec_as::<f32>()
                .expect("float tensor"),
        );
        out.v.extend(to_vec(v));
        out.r.extend(to_vec(r));
    }
    out
}

fn to_vec(t: Tensor<1>) -> Vec<f32> {
    t.into_data()
        .try_into_vec_as::<f32>()
        .expect("float tensor")
}

/// Successor indices and probabilities of the states in `range`, padded to `k` per (state, action).
fn padded_rows(t: &Transitions, range: std::ops::Range<usize>, k: usize) -> (Vec<i32>, Vec<f32>) {
    let n_actions = t.actions();
    let len = range.len() * n_actions * k;
    let mut idx = vec![0i32; len];
    let mut probs = vec![0f32; len];
    let mut at = 0;
    for s in range {
        for a in 0..n_actions {
            let (next, p) = t.successors(s, a);
            for (j, (&n, &p)) in next.iter().zip(p).enumerate() {
                idx[at + j] = n as i32;
                probs[at + j] = p;
            }
            at += k;
        }
    }
    (idx, probs)
}
