//! `train.early_stopping.objective = "planned-likelihood"`: held-out pairs judged under the
//! policy planned from the reward, not under f's own.
//!
//! FAIRL's likelihood is that of f = r + gamma V; its held-out NLL measures f. With a handful of
//! demonstrations the value part of f fits the training states' behaviour (the value head reads
//! the cell, and nothing ties it to unvisited states but the consistency penalty), so the
//! held-out NLL of f is lowest after a few epochs, while the reward head keeps improving for
//! many more: on 5 x 5 worlds with two trajectories the cross-validation then stops at about 20
//! epochs, with the reward nearly at its random start (tuning round 19). Here the reward the run
//! reports is planned on the MDP (value iteration with the run's backup and discount), and the
//! held-out pairs are scored under the run's motion model on that Q: the reward is judged by the
//! behaviour it explains on demonstrations it never saw, as MaxEnt's held-out NLL judges its own.
//!
//! Each evaluation solves the MDP, O(S x A x successors) per sweep. In the folds of the
//! cross-validation the solve starts from the previous epoch's values (a few sweeps: the reward
//! moves little per epoch); the fold phase writes no checkpoints and a resumed run repeats it
//! whole, so the sequence of starts, and every score, is the same. Elsewhere (a validation split
//! inside the checkpointed loop) it starts from V = 0, a pure function of the reward, so that a
//! resumed run scores what an uninterrupted one did: about `log(tolerance) / log(gamma)` sweeps
//! per evaluation, which is why `train.early_stopping.planned_max_states` bounds the MDPs that
//! plan at all.

use std::borrow::Cow;

use fairl_mdp::operators::log_sum_exp;
use fairl_mdp::planning::{q_values, value_iteration, value_iteration_from};
use fairl_mdp::{Backup, Mdp, MotionModel, Step};

use crate::early_stopping::PlannedTemperature;

/// Convergence of the solve: the sup-norm change of a sweep.
const TOLERANCE: f64 = 1e-9;
/// At most this many sweeps (gamma = 0.99 needs about 2,000 to reach the tolerance).
const MAX_SWEEPS: usize = 100_000;
/// The fitted temperature's search range, as ln t: a confidence scaled by 1e-4 to 1e4.
const LN_T_RANGE: (f64, f64) = (-9.2, 9.2);
/// Golden-section steps over that range: it shrinks by 0.618 a step, to below 1e-6 in ln t.
const GOLDEN_STEPS: usize = 50;

/// The planned policy's NLL of held-out pairs.
pub(crate) struct PlannedLikelihood<'a> {
    /// The dataset's MDP, with the run's discount (`irl.gamma`) where it differs.
    mdp: Cow<'a, Mdp>,
    backup: Backup,
    motion: MotionModel,
    temperature: PlannedTemperature,
    /// The values of the last solve, the next one's start, when solves may warm-start.
    warm: Option<Vec<f64>>,
}

impl<'a> PlannedLikelihood<'a> {
    /// Planning on `mdp` with discount `gamma`, the `backup` and the (Boltzmann) `motion` of the
    /// run, its confidence fixed or fitted (`temperature`); each solve starting from the last
    /// one's values with `warm_start`.
    pub fn new(
        mdp: &'a Mdp,
        gamma: f64,
        backup: Backup,
        motion: MotionModel,
        temperature: PlannedTemperature,
        warm_start: bool,
    ) -> Self {
        let mdp = if mdp.gamma == gamma {
            Cow::Borrowed(mdp)
        } else {
            let mut own = mdp.clone();
            own.gamma = gamma;
            Cow::Owned(own)
        };
        Self {
            warm: warm_start.then(|| vec![0.0; mdp.states()]),
            mdp,
            backup,
            motion,
            temperature,
        }
    }

    /// The mean NLL of `pairs` under the policy of `reward` (one value per state), its
    /// temperature fitted on `fit` (the training pairs) when it is fitted; NaN without pairs,
    /// infinite when the solve diverges.
    pub fn nll(&mut self, reward: &[f32], pairs: &[Step], fit: &[Step]) -> f64 {
        if pairs.is_empty() {
            return f64::NAN;
        }
        let reward: Vec<f64> = reward.iter().map(|&r| r as f64).collect();
        let solved = match &self.warm {
            Some(start) => value_iteration_from(
                &self.mdp,
                &reward,
                start,
                self.backup,
                TOLERANCE,
                MAX_SWEEPS,
            ),
            None => value_iteration(&self.mdp, &reward, self.backup, TOLERANCE, MAX_SWEEPS),
        };
        if !solved.values.iter().all(|v| v.is_finite()) {
            if let Some(start) = self.warm.as_mut() {
                start.fill(0.0);
            }
            return f64::INFINITY;
        }
        if let Some(start) = self.warm.as_mut() {
            start.copy_from_slice(&solved.values);
        }
        let q = q_values(&self.mdp, &reward, &solved.values);
        let actions = self.mdp.actions();
        let log_likelihood = |pairs: &[Step], scale: f64| -> f64 {
            pairs
                .iter()
                .map(|step| {
                    let s = step.state as usize;
                    let row = &q[s * actions..(s + 1) * actions];
                    log_probability(self.motion, row, step.action, scale)
                })
                .sum()
        };
        let scale = match self.temperature {
            PlannedTemperature::Fixed => 1.0,
            PlannedTemperature::Fitted if fit.is_empty() => 1.0,
            PlannedTemperature::Fitted => fitted_scale(|t| log_likelihood(fit, t)),
        };

        -log_likelihood(pairs, scale) / pairs.len() as f64
    }
}

/// The scale t in [e^-9.2, e^9.2] that maximises `log_likelihood(t)`, by golden-section search
/// over ln t. A Boltzmann policy's log-likelihood is concave in t (a log-softmax of t Q), so the
/// search finds its maximum; a flat Q (every t alike) gives the range's midpoint, t = 1.
fn fitted_scale(log_likelihood: impl Fn(f64) -> f64) -> f64 {
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let (mut lo, mut hi) = LN_T_RANGE;
    let mut a = hi - ratio * (hi - lo);
    let mut b = lo + ratio * (hi - lo);
    let (mut fa, mut fb) = (log_likelihood(a.exp()), log_likelihood(b.exp()));
    for _ in 0..GOLDEN_STEPS {
        // Ties (a flat likelihood) keep the middle, so that the search ends where it started.
        if fa >= fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - ratio * (hi - lo);
            fa = log_likelihood(a.exp());
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + ratio * (hi - lo);
            fb = log_likelihood(b.exp());
        }
    }
    ((lo + hi) / 2.0).exp()
}

/// log p(action | s) of a Boltzmann motion model on the state's Q row, its confidence times
/// `scale` (-inf entries are unavailable actions: no probability, and no share of the noisy
/// model's uniform term).
fn log_probability(motion: MotionModel, q: &[f64], action: u32, scale: f64) -> f64 {
    // b Q(s, a) - log sum exp(b Q(s, .)), with log_sum_exp(q, b) = (1/b) log sum exp(b q).
    let boltzmann =
        |confidence: f64| confidence * (q[action as usize] - log_sum_exp(q, confidence));
    match motion {
        MotionModel::BoltzmannQ { confidence } => boltzmann(confidence * scale),
        MotionModel::NoisyBoltzmannQ { confidence, noise } => {
            let available = q.iter().filter(|&&v| v != f64::NEG_INFINITY).count();
            let p = (1.0 - noise) * boltzmann(confidence * scale).exp() + noise / available as f64;
            p.ln()
        }
        // Refused by the config's check (crate::config).
        MotionModel::MaxEntReward | MotionModel::LmdpValue => {
            unreachable!("planned-likelihood takes a Boltzmann motion")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fairl_mdp::Transitions;

    /// Two states, two actions: action 0 stays, action 1 moves to the other state.
    fn flip() -> Mdp {
        let t = Transitions::from_fn(2, 2, |s, a, row| {
            let next = if a == 0 { s } else { 1 - s };
            row.push((next as u32, 1.0));
        })
        .unwrap();
        Mdp::new(0.9, t).unwrap()
    }

    #[test]
    fn a_reward_that_explains_the_pairs_scores_better_than_its_opposite() {
        let mdp = flip();
        let mut planned = PlannedLikelihood::new(
            &mdp,
            0.9,
            Backup::LogSumExp,
            MotionModel::BoltzmannQ { confidence: 1.0 },
            PlannedTemperature::Fixed,
            false,
        );
        // Staying in state 1 and moving from 0 to 1: the behaviour of a reward on state 1.
        let pairs = [
            Step {
                state: 1,
                action: 0,
                goal: None,
            },
            Step {
                state: 0,
                action: 1,
                goal: None,
            },
        ];
        let good = planned.nll(&[0.0, 1.0], &pairs, &[]);
        let bad = planned.nll(&[1.0, 0.0], &pairs, &[]);
        let flat = planned.nll(&[0.0, 0.0], &pairs, &[]);
        // The uniform policy, up to the solve's tolerance (Gauss-Seidel leaves the two states'
        // values a little apart).
        assert!((flat - 2f64.ln()).abs() < 1e-6, "{flat}");
        assert!(good < flat && flat < bad, "{good} {flat} {bad}");
        // A warm start reaches the same scores, to the solve's tolerance.
        let mut warm = PlannedLikelihood::new(
            &mdp,
            0.9,
            Backup::LogSumExp,
            MotionModel::BoltzmannQ { confidence: 1.0 },
            PlannedTemperature::Fixed,
            true,
        );
        for (reward, cold) in [([0.0, 1.0], good), ([1.0, 0.0], bad), ([0.0, 0.0], flat)] {
            let score = warm.nll(&reward, &pairs, &[]);
            assert!((score - cold).abs() < 1e-6, "{score} against {cold}");
        }
    }

    #[test]
    fn a_fitted_temperature_judges_the_shape_of_the_reward_not_its_scale() {
        let mdp = flip();
        // Under the max backup the planned Q of c r is c times that of r, so a fitted temperature
        // scores r and 10 r alike, where a fixed one prefers the sharper policy of 10 r.
        let planned = |temperature| {
            PlannedLikelihood::new(
                &mdp,
                0.9,
                Backup::Max,
                MotionModel::BoltzmannQ { confidence: 1.0 },
                temperature,
                false,
            )
        };
        let step = |state, action| Step {
            state,
            action,
            goal: None,
        };
        // Mostly the behaviour of a reward on state 1, with one contrary pair to fit.
        let fit = [step(1, 0), step(0, 1), step(1, 0), step(0, 1), step(1, 1)];
        let held_out = [step(1, 0), step(0, 1)];
        let (small, large) = ([0.0, 0.1], [0.0, 1.0]);
        let mut fixed = planned(PlannedTemperature::Fixed);
        let (fixed_small, fixed_large) = (
            fixed.nll(&small, &held_out, &fit),
            fixed.nll(&large, &held_out, &fit),
        );
        assert!(
            fixed_large < fixed_small - 0.1,
            "{fixed_small} {fixed_large}"
        );
        let mut fitted = planned(PlannedTemperature::Fitted);
        let (fitted_small, fitted_large) = (
            fitted.nll(&small, &held_out, &fit),
            fitted.nll(&large, &held_out, &fit),
        );
        assert!(
            (fitted_small - fitted_large).abs() < 1e-6,
            "{fitted_small} {fitted_large}"
        );
        // The fitted scale maximises the training pairs' likelihood: no fixed scale does better
        // on them.
        let train_nll = |p: &mut PlannedLikelihood, r: &[f32]| p.nll(r, &fit, &fit);
        let best = train_nll(&mut fitted, &large);
        for reward in [[0.0, 0.3], [0.0, 1.0], [0.0, 3.0], [0.0, 10.0]] {
            assert!(best <= train_nll(&mut fixed, &reward) + 1e-9);
        }
    }
}
