//! The full-state pass: f, Q, V and R for every state, on the inference model.

use burn::tensor::{Device, Int, Tensor, TensorData};
use fairl_mdp::{Backup, Features, Transitions};
use rayon::prelude::*;

use crate::backup::masked_backup;
use crate::chains::{exact_chain_values, SingleExits};
use crate::gather::gather;
use crate::mask::{unavailable_flags, ActionMask};
use crate::successors::{expected_successor_values, padded_successors};
use crate::vr::VrFunction;

/// f, Q, V and R = f - gamma V for every state (docs/method.md, "The method"), on the host.
#[derive(Debug, Clone, PartialEq)]
pub struct Extraction {
    /// VR values f(s): `[states]`.
    pub f: Vec<f32>,
    /// Q(s, a) = sum_s' P(s'|s,a) f(s'): `[states * actions]`, row-major; `f32::NEG_INFINITY`
    /// where `a` is not available in `s`, as in [`fairl_mdp::planning::q_values`].
    pub q: Vec<f32>,
    /// V(s) = backup_a Q(s, a) over the available actions of s: `[states]`.
    pub v: Vec<f32>,
    /// The reward: R(s) = f(s) - gamma V(s) `[states]`, or, for a split VR function, its reward
    /// head r(s).
    pub r: Vec<f32>,
    /// The constant added to the model's f by [`end_episodes`] (0 without terminal states):
    /// `f` here is the model's f plus this.
    pub f_shift: f32,
}

impl Extraction {
    /// The Bellman residual |r(s) - (f(s) - gamma V(s))| of every state: 0 up to rounding for a
    /// joint VR function, whose reward is defined so; for split heads, how far the reported reward
    /// head is from the reward whose Bellman equation f solves (the consistency penalty pulls it
    /// to 0 but does not hold it there): `[states]`.
    pub fn bellman_residuals(&self, gamma: f64) -> Vec<f64> {
        self.r
            .iter()
            .zip(&self.f)
            .zip(&self.v)
            .map(|((&r, &f), &v)| (r as f64 - (f as f64 - gamma * v as f64)).abs())
            .collect()
    }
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
    if !model.has_reward_head() {
        return None;
    }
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
/// V backs up the available actions of each state ([`crate::mask`]); a state without any (a dead
/// end, which the caller ends with [`end_episodes`]) backs up a row of zeros.
pub fn extract(
    model: &VrFunction,
    features: &Features,
    transitions: &Transitions,
    gamma: f64,
    op: Backup,
    device: &Device,
    chunk: usize,
) -> Extraction {
    let f_all = vr_values(model, features, device, chunk);
    let r_head = reward_head_values(model, features, device, chunk);
    extract_from(f_all, r_head, transitions, gamma, op, device, chunk)
}

#[allow(clippy::too_many_arguments)] // extract's seven, the goal and the single exits.
/// [`extract`] toward destination `goal` ([`crate::goals`]): `features` `[states, 2 d]` holds
/// each state's row beside the goal's, and the goal is absorbing, so f(goal | goal) is the reward
/// head's r(goal) (V = 0 there). With `exits`, f at each single exit unrolls its chain
/// ([`crate::chains::exact_chain_values`]), as the training batches of the same exits do. The
/// model must have split heads (`None` otherwise).
pub fn extract_toward(
    model: &VrFunction,
    features: &Features,
    transitions: &Transitions,
    goal: u32,
    exits: Option<&SingleExits>,
    gamma: f64,
    op: Backup,
    device: &Device,
    chunk: usize,
) -> Option<Extraction> {
    let r_head = reward_head_values(model, features, device, chunk)?;
    let mut f: Vec<f32> = to_vec(vr_values(model, features, device, chunk));
    let r_goal: Vec<f32> = to_vec(r_head.clone().narrow(0, goal as usize, 1));
    f[goal as usize] = r_goal[0];
    if let Some(exits) = exits {
        f = exact_chain_values(exits, &f, &to_vec(r_head.clone()), goal, gamma);
    }
    let n = f.len();
    let f_all = Tensor::<1>::from_data(TensorData::new(f, [n]), device);
    Some(extract_from(
        f_all,
        Some(r_head),
        transitions,
        gamma,
        op,
        device,
        chunk,
    ))
}

/// Q, V and R from f on every state (and the reward head's r, for split heads).
fn extract_from(
    f_all: Tensor<1>,
    r_head: Option<Tensor<1>>,
    transitions: &Transitions,
    gamma: f64,
    op: Backup,
    device: &Device,
    chunk: usize,
) -> Extraction {
    let (n, n_actions) = (transitions.states(), transitions.actions());
    let k = transitions.max_successors().max(1);
    let chunk = (Q_CHUNK_ENTRIES / (n_actions * k)).max(1).min(chunk);
    let mut out = Extraction {
        f: Vec::with_capacity(n),
        q: Vec::with_capacity(n * n_actions),
        v: Vec::with_capacity(n),
        r: Vec::with_capacity(n),
        f_shift: 0.0,
    };
    for start in (0..n).step_by(chunk) {
        let end = (start + chunk).min(n);
        let rows = end - start;
        let (idx, probs) = padded_successors(transitions, start..end, k, |n| n as i32);
        let idx = Tensor::<1, Int>::from_data(TensorData::new(idx, [rows * n_actions * k]), device);
        let probs = Tensor::<3>::from_data(TensorData::new(probs, [rows, n_actions, k]), device);
        let succ = gather(f_all.clone(), idx).reshape([rows, n_actions, k]);
        let q = expected_successor_values(succ, probs);
        let mask = unavailable_flags(transitions, start..end)
            .map(|flags| ActionMask::new(&flags, n_actions, device));
        let v = masked_backup(q.clone(), op, mask.as_ref());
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
    if !transitions.all_available() {
        for (i, q) in out.q.iter_mut().enumerate() {
            if !transitions.available(i / n_actions, i % n_actions) {
                *q = f32::NEG_INFINITY;
            }
        }
    }
    out
}

/// Ends episodes at `terminal` states (a no-op without any): their value is 0, so their reward
/// is f itself (f = r + gamma V with V = 0), for every VR family.
///
/// The likelihood sees f only up to a constant c (Q + c gives the same policy). Without
/// terminal states c moves every reward by (1 - gamma) c and changes nothing that matters; with
/// them it moves terminal rewards by c and the others by (1 - gamma) c, so the level of the
/// terminal rewards against the others is not identified by the data. Of that family of
/// equally likely answers this reports the least-norm reward (the c minimising the sum of
/// squared rewards, in closed form), and shifts f, Q and the non-terminal V with it, so that
/// the outputs stay one consistent solution. For a backup that does not commute with shifts
/// (pnorm) V(f + c) is not V(f) + c: there only the terminal values are set.
pub fn end_episodes(ex: &mut Extraction, terminal: &[u32], gamma: f64, op: Backup) {
    if terminal.is_empty() {
        return;
    }
    let mut is_terminal = vec![false; ex.f.len()];
    for &s in terminal {
        let s = s as usize;
        is_terminal[s] = true;
        ex.v[s] = 0.0;
        ex.r[s] = ex.f[s];
    }
    if !op.commutes_with_shifts() {
        return;
    }
    // minimise sum_t (r_t + c)^2 + sum_n (r_n + (1 - gamma) c)^2 over c.
    let keep = 1.0 - gamma;
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for (&r, &t) in ex.r.iter().zip(&is_terminal) {
        let w = if t { 1.0 } else { keep };
        num += w * r as f64;
        den += w * w;
    }
    let c = -num / den;
    for (s, &t) in is_terminal.iter().enumerate() {
        ex.f[s] += c as f32;
        ex.r[s] += (if t { c } else { keep * c }) as f32;
        if !t {
            ex.v[s] += c as f32;
        }
    }
    for q in &mut ex.q {
        *q += c as f32;
    }
    ex.f_shift += c as f32;
}

fn to_vec(t: Tensor<1>) -> Vec<f32> {
    t.into_data()
        .try_into_vec_as::<f32>()
        .expect("float tensor")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three states, one action: 0 -> 1 -> 2, state 2 terminal; V = Q (one action).
    fn chain(f: [f32; 3], gamma: f32) -> Extraction {
        let q = vec![f[1], f[2], f[2]];
        let v = q.clone();
        let r = (0..3).map(|s| f[s] - gamma * v[s]).collect();
        Extraction {
            f: f.to_vec(),
            q,
            v,
            r,
            f_shift: 0.0,
        }
    }

    #[test]
    fn terminal_states_get_value_zero_and_the_least_norm_reward() {
        let gamma = 0.9;
        let mut ex = chain([1.0, 2.0, 5.0], gamma as f32);
        end_episodes(&mut ex, &[2], gamma, Backup::LogSumExp);
        assert_eq!(ex.v[2], 0.0);
        // Still one consistent solution: R = f - gamma V everywhere (V = 0 at the terminal).
        for s in 0..3 {
            let r = ex.f[s] - gamma as f32 * ex.v[s];
            assert!((ex.r[s] - r).abs() < 1e-5, "state {s}: {ex:?}");
        }
        assert_eq!(ex.q[1], ex.f[2]);
        assert!((ex.f[2] - 5.0 - ex.f_shift).abs() < 1e-6);
        // Least norm: the derivative of the squared rewards along the constant is 0.
        let keep = (1.0 - gamma) as f32;
        let slope = ex.r[0] * keep + ex.r[1] * keep + ex.r[2];
        assert!(slope.abs() < 1e-5, "{ex:?}");
        // Without terminal states nothing changes.
        let mut same = chain([1.0, 2.0, 5.0], gamma as f32);
        let before = same.clone();
        end_episodes(&mut same, &[], gamma, Backup::Max);
        assert_eq!(same, before);
        // pnorm does not commute with shifts: only the terminal values are set.
        let mut p = chain([1.0, 2.0, 5.0], gamma as f32);
        end_episodes(&mut p, &[2], gamma, Backup::PNorm { k: 2.0 });
        assert_eq!((p.v[2], p.r[2], p.f[0]), (0.0, 5.0, 1.0));
    }
}
