//! The FAIRL graph: from a VR function to Q and the log-likelihood of a minibatch.
//!
//! Every function takes one VR function and its batch, or M members stacked on a member axis
//! ([`crate::vr::StackedVr`]) and their stacked batch ([`PairBatch::stacked`]): the ops are
//! row-wise, the members' rows are blocks, and each mean is taken per member, so a "scalar `[1]`"
//! below is then `[M]`, member m's value in place m, with the bits it has alone.

use burn::tensor::Tensor;
use fairl_mdp::{Backup, MotionModel};

use crate::backup::masked_backup;
use crate::batch::{Blocks, PairBatch};
use crate::gather::gather;
use crate::motion;
use crate::successors::expected_successor_values;
use crate::vr::Heads;

/// f on the successors of every distinct state of the batch, evaluated once per distinct
/// successor: `features` `[states, d]` (the whole feature table, on the batch's device) ->
/// `[rows, actions, k]`. With destinations ([`crate::goals`]) f(s' | g) = r(s') + gamma
/// V(s', g), 0 in place of V at each row's own goal; the model must have split heads.
pub fn successor_values(
    model: &(impl Heads + ?Sized),
    features: &Tensor<2>,
    batch: &PairBatch,
) -> Tensor<3> {
    let x = batch.successor_inputs(features);
    let blocks = batch.member_successors();
    let f_distinct = match &batch.goals {
        None => model.f_rows(x, blocks),
        Some(goals) => {
            // f(s' | g) = r(s') + gamma V(s', g), with V(g, g) = 0: the goal is absorbing.
            let missing = "destinations need split heads (a reward head and a value head)";
            let gamma = model.value_weight().expect(missing);
            let r = model.reward_rows(x.clone(), blocks).expect(missing);
            let v = model.value_rows(x, blocks).expect(missing);
            let f_end = r + (v * goals.continuing.clone()).mul_scalar(gamma);
            match (&batch.chains, batch.chain_inputs(features)) {
                // Exact single exits (crate::chains): each slot holds its chain's end c_m, and
                // f(s' | g) = sum_k gamma^k r(c_k) + gamma^m f(c_m | g).
                (Some(chains), Some(xc)) => {
                    let rc = model
                        .reward_rows(xc, batch.member_chain_states())
                        .expect(missing);
                    let per_entry =
                        gather(rc, chains.entries.clone()).reshape([chains.slots, chains.width]);
                    let sums = (per_entry * chains.entry_weights(gamma))
                        .sum_dim(1)
                        .reshape([chains.slots]);
                    f_end * chains.end_weights(gamma) + sums
                }
                _ => f_end,
            }
        }
    };
    gather(f_distinct, batch.slots.clone()).reshape([batch.rows, batch.n_actions, batch.k])
}

/// Q(s, a) = sum_s' P(s'|s,a) f(s') for every distinct state of the batch (`batch.states`) and every
/// action: `[rows, actions]`.
pub fn q_values(
    model: &(impl Heads + ?Sized),
    features: &Tensor<2>,
    batch: &PairBatch,
) -> Tensor<2> {
    let f = successor_values(model, features, batch);
    expected_successor_values(f, batch.probs.clone())
}

/// log p(a|s) of every pair of the batch under `motion`: `[batch]`.
pub fn log_likelihood(
    model: &(impl Heads + ?Sized),
    features: &Tensor<2>,
    batch: &PairBatch,
    motion: MotionModel,
) -> Tensor<1> {
    log_likelihood_of(successor_values(model, features, batch), batch, motion)
}

/// [`log_likelihood`] from f on the batch's successors (`f`: [`successor_values`]'s
/// `[rows, actions, k]`), for a caller that needs f there for more than the likelihood:
/// `[batch]`.
pub fn log_likelihood_of(f: Tensor<3>, batch: &PairBatch, motion: MotionModel) -> Tensor<1> {
    motion::log_likelihood(
        motion,
        f,
        batch.probs.clone(),
        || batch.log_probs(),
        batch.pair_rows.clone(),
        batch.actions.clone(),
        batch.mask.as_ref(),
    )
}

/// The training loss of a minibatch: the mean negative log-likelihood of its pairs, minus the
/// family's log-prior times `prior_scale`: a scalar `[1]`.
///
/// The objective is `sum_pairs log p + log prior`; divided by the number N of training pairs it is
/// a per-pair mean, so pass `prior_scale = 1 / N` for every minibatch.
pub fn loss(
    model: &(impl Heads + ?Sized),
    features: &Tensor<2>,
    batch: &PairBatch,
    motion: MotionModel,
    prior_scale: f64,
) -> Tensor<1> {
    loss_and_nll(model, features, batch, motion, prior_scale).0
}

/// [`loss`] and, separately, the mean NLL of the batch's pairs alone (what a user compares across
/// function families; the GP's prior term would otherwise make it negative): two scalars `[1]`.
pub fn loss_and_nll(
    model: &(impl Heads + ?Sized),
    features: &Tensor<2>,
    batch: &PairBatch,
    motion: MotionModel,
    prior_scale: f64,
) -> (Tensor<1>, Tensor<1>) {
    let f = successor_values(model, features, batch);
    loss_and_nll_of(model, f, batch, motion, prior_scale)
}

/// [`loss_and_nll`] from f on the batch's successors (`f`: [`successor_values`]'s
/// `[rows, actions, k]`): two scalars `[1]`.
pub fn loss_and_nll_of(
    model: &(impl Heads + ?Sized),
    f: Tensor<3>,
    batch: &PairBatch,
    motion: MotionModel,
    prior_scale: f64,
) -> (Tensor<1>, Tensor<1>) {
    let nll = batch
        .member_means(log_likelihood_of(f, batch, motion), Blocks::Pairs)
        .neg();
    match model.prior() {
        Some(prior) => (nll.clone() - prior.mul_scalar(prior_scale), nll),
        None => (nll.clone(), nll),
    }
}

/// R(s) = f(s) - gamma V(s) at every distinct state of `batch` (`batch.states`): `[rows]`.
///
/// Differentiable, so a penalty or a test can reach the backup operator through it.
pub fn rewards(
    model: &(impl Heads + ?Sized),
    features: &Tensor<2>,
    batch: &PairBatch,
    op: Backup,
    gamma: f64,
) -> Tensor<1> {
    let x = batch.state_inputs(features);
    let f = model.f_rows(x, batch.member_states());
    let v = masked_backup(q_values(model, features, batch), op, batch.mask.as_ref());
    f - v.mul_scalar(gamma)
}

/// The Bellman-consistency penalty of a split VR function ([`crate::vr::SplitVr`]): the mean over
/// the distinct states of `batch` of `(V_head(s) - backup_a Q(s, a))^2`, with
/// `Q(s, a) = sum_s' P(s'|s,a) f(s')`: a scalar `[1]`, or `None` for a family without a value head.
///
/// At zero penalty the heads satisfy `r(s') = f(s') - gamma V(s')` with `V = backup Q`: the reward
/// head is then exactly the reward whose Bellman equation f solves. Only the states of `batch`
/// matter (its actions do not), so a batch built from one pair per sampled state serves.
///
/// `continuing` `[states]` (1 where an episode goes on, 0 at terminal states) makes the value
/// head's target 0 at terminal states, whose value is 0 whatever their transitions say.
pub fn consistency_penalty(
    model: &(impl Heads + ?Sized),
    features: &Tensor<2>,
    batch: &PairBatch,
    op: Backup,
    continuing: Option<&Tensor<1>>,
) -> Option<Tensor<1>> {
    let x = batch.state_inputs(features);
    let v_head = model.value_rows(x, batch.member_states())?;
    let q = q_values(model, features, batch);
    Some(mean_square_gap(v_head, q, batch, op, continuing))
}

/// [`consistency_penalty`] from f on the batch's successors (`f`: [`successor_values`]'s
/// `[rows, actions, k]`, as the likelihood of the same batch computes it), so that penalising the
/// minibatch's own states costs one value-head pass and no second evaluation of f: a scalar `[1]`,
/// or `None` for a family without a value head.
pub fn consistency_penalty_of(
    model: &(impl Heads + ?Sized),
    features: &Tensor<2>,
    batch: &PairBatch,
    f: Tensor<3>,
    op: Backup,
    continuing: Option<&Tensor<1>>,
) -> Option<Tensor<1>> {
    let x = batch.state_inputs(features);
    let v_head = model.value_rows(x, batch.member_states())?;
    let q = expected_successor_values(f, batch.probs.clone());
    Some(mean_square_gap(v_head, q, batch, op, continuing))
}

/// mean_s (V_head(s) - backup_a Q(s, a))^2 over the batch's distinct states, the backup 0 at
/// terminal states: `v_head` `[rows]`, `q` `[rows, actions]` -> `[1]`.
fn mean_square_gap(
    v_head: Tensor<1>,
    q: Tensor<2>,
    batch: &PairBatch,
    op: Backup,
    continuing: Option<&Tensor<1>>,
) -> Tensor<1> {
    let mut v = masked_backup(q, op, batch.mask.as_ref());
    if let Some(c) = continuing {
        v = v * gather(c.clone(), batch.states.clone());
    }
    let gap = v_head - v;
    batch.member_means(gap.clone() * gap, Blocks::States)
}

/// The mean square of a split VR function's reward head over the distinct states of `batch`: a
/// scalar `[1]`, or `None` for a family without a reward head. Weighted by `irl.reward_l2`, it is a
/// zero-mean Gaussian prior on the reward of every state (Ramachandran & Amir 2007): where no
/// demonstration constrains r, it stays near 0 instead of wherever the network extrapolates.
pub fn reward_square(
    model: &(impl Heads + ?Sized),
    features: &Tensor<2>,
    batch: &PairBatch,
) -> Option<Tensor<1>> {
    let x = batch.state_inputs(features);
    let r = model.reward_rows(x, batch.member_states())?;
    Some(batch.member_means(r.clone() * r, Blocks::States))
}
