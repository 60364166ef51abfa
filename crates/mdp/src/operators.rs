//! Bellman backup operators and motion models (docs/method.md, "Backups and motion models"), as plain values shared by the
//! planner here and the tensor graphs of the model crate.
//!
//! An entry of `f64::NEG_INFINITY` in a row of Q marks an unavailable action (the docs of
//! [`crate::mdp`]): every backup then works over the other entries, so that a padded row gives
//! the backup of its available actions. max and the softmax-based backups do so by themselves
//! (exp(-inf) = 0); `pnorm` skips such entries in its shift, its sum and its weights. Finite
//! rows give the same bits as before.

use crate::error::InvalidSetting;
use crate::invalid;
use std::fmt;
use std::str::FromStr;

/// Default temperature-like parameter of `gsoft` and `pnorm`.
pub const DEFAULT_K: f64 = 10.0;

/// How V(s) is obtained from Q(s, .).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Backup {
    /// max_a Q (the paper's default).
    Max,
    /// log sum_a exp Q (maximum-entropy methods).
    LogSumExp,
    /// (1/k) log sum_a exp(k Q) (Bellman Gradient Iteration).
    GSoft {
        /// Sharpness, k > 0: the larger k, the closer gsoft comes to max.
        k: f64,
    },
    /// (sum_a Q^k)^(1/k) (Bellman Gradient Iteration), with the guard of [`pnorm`].
    PNorm {
        /// Exponent, k >= 1: the larger k, the closer pnorm comes to max (for values >= 1).
        k: f64,
    },
}

impl Backup {
    /// Whether `backup(Q + c) = backup(Q) + c` for every constant c (max, logsumexp, gsoft; not
    /// pnorm).
    pub fn commutes_with_shifts(self) -> bool {
        !matches!(self, Backup::PNorm { .. })
    }

    /// Parses a name (`max`, `logsumexp`, `gsoft`, `pnorm`) with the `k` of the parametric ones.
    pub fn from_name(name: &str, k: f64) -> Result<Self, InvalidSetting> {
        let backup = match name {
            "max" => Backup::Max,
            "logsumexp" => Backup::LogSumExp,
            "gsoft" => Backup::GSoft { k },
            "pnorm" => Backup::PNorm { k },
            other => {
                return Err(invalid!(
                    "unknown backup `{other}`: expected one of max, logsumexp, gsoft, pnorm"
                ))
            }
        };
        if matches!(backup, Backup::GSoft { .. } | Backup::PNorm { .. })
            && !(k.is_finite() && k > 0.0)
        {
            return Err(invalid!("backup `{name}` needs k > 0, got {k}"));
        }
        if matches!(backup, Backup::PNorm { .. }) && k < 1.0 {
            return Err(invalid!("backup `pnorm` needs k >= 1 (a norm), got {k}"));
        }
        Ok(backup)
    }

    /// The name [`Backup::from_name`] parses (`max`, `logsumexp`, `gsoft`, `pnorm`), without k.
    pub fn name(&self) -> &'static str {
        match self {
            Backup::Max => "max",
            Backup::LogSumExp => "logsumexp",
            Backup::GSoft { .. } => "gsoft",
            Backup::PNorm { .. } => "pnorm",
        }
    }

    /// V = backup(q) for one state's action values; -inf entries are unavailable actions (the
    /// module docs), and a row of them only gives -inf.
    pub fn apply(&self, q: &[f64]) -> f64 {
        match *self {
            Backup::Max => q.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Backup::LogSumExp => log_sum_exp(q, 1.0),
            Backup::GSoft { k } => log_sum_exp(q, k),
            Backup::PNorm { k } => pnorm(q, k),
        }
    }

    /// V = backup(q) and its gradient dV/dq written into `weights` (same length as `q`).
    /// For `max` the gradient goes to the first maximiser. An unavailable (-inf) entry gets
    /// weight 0 while any entry is available.
    pub fn apply_with_weights(&self, q: &[f64], weights: &mut [f64]) -> f64 {
        debug_assert_eq!(q.len(), weights.len());
        match *self {
            Backup::Max => {
                let (mut best, mut arg) = (f64::NEG_INFINITY, 0);
                for (i, &v) in q.iter().enumerate() {
                    if v > best {
                        best = v;
                        arg = i;
                    }
                }
                weights.iter_mut().for_each(|w| *w = 0.0);
                weights[arg] = 1.0;
                best
            }
            Backup::LogSumExp => softmax_weights(q, 1.0, weights),
            Backup::GSoft { k } => softmax_weights(q, k, weights),
            Backup::PNorm { k } => {
                let shift = pnorm_shift(q);
                let m = available(q).map(|v| v - shift).fold(0.0, f64::max);
                let norm = m * available(q)
                    .map(|v| ((v - shift) / m).powf(k))
                    .sum::<f64>()
                    .powf(1.0 / k);
                // d/dx_i ||x||_k = (x_i / ||x||)^(k-1); the shift's own gradient (through the row
                // minimum) is 1 - sum_i w_i, given to the minimiser when the shift is active.
                for (w, &v) in weights.iter_mut().zip(q) {
                    *w = if v == f64::NEG_INFINITY {
                        0.0
                    } else {
                        ((v - shift) / norm).powf(k - 1.0)
                    };
                }
                if shift != 0.0 {
                    let total: f64 = weights.iter().sum();
                    let argmin = argmin(q);
                    weights[argmin] += 1.0 - total;
                }
                norm + shift
            }
        }
    }
}

impl fmt::Display for Backup {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Backup::GSoft { k } | Backup::PNorm { k } => write!(f, "{}(k={k})", self.name()),
            _ => f.write_str(self.name()),
        }
    }
}

/// (1/k) log sum exp(k q), stabilised by subtracting the maximum.
pub fn log_sum_exp(q: &[f64], k: f64) -> f64 {
    let m = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + q.iter().map(|&v| (k * (v - m)).exp()).sum::<f64>().ln() / k
}

fn softmax_weights(q: &[f64], k: f64, weights: &mut [f64]) -> f64 {
    let v = log_sum_exp(q, k);
    for (w, &x) in weights.iter_mut().zip(q) {
        *w = (k * (x - v)).exp();
    }
    v
}

/// The entries of an available action (all but -inf), in order.
fn available(q: &[f64]) -> impl Iterator<Item = f64> + '_ {
    q.iter().copied().filter(|&v| v != f64::NEG_INFINITY)
}

/// The first minimiser among the available entries (0 when none is).
fn argmin(q: &[f64]) -> usize {
    let mut arg = q.iter().position(|&v| v != f64::NEG_INFINITY).unwrap_or(0);
    for (i, &v) in q.iter().enumerate() {
        if v < q[arg] && v != f64::NEG_INFINITY {
            arg = i;
        }
    }
    arg
}

/// The guard of `pnorm`: 0 when every available q >= 1 (the paper's formula holds unchanged),
/// otherwise `min q - 1` over them, so that the shifted values are all >= 1.
pub fn pnorm_shift(q: &[f64]) -> f64 {
    let min = available(q).fold(f64::INFINITY, f64::min);
    (min - 1.0).min(0.0)
}

/// Guarded p-norm backup: `c + (sum_a (q_a - c)^k)^(1/k)` with `c = min(0, min_a q_a - 1)`.
///
/// The paper's `(sum_a q^k)^(1/k)` is undefined for q <= 0. We shift a row whose smallest entry is
/// below 1 so that it becomes 1, apply the norm and add the shift back. Rows with all q >= 1 get
/// the plain p-norm; the operator is continuous, defined everywhere and translation-equivariant
/// below 1. The norm is computed as `m * (sum (x/m)^k)^(1/k)` with `m = max x` so that large k
/// never overflows. Note that the p-norm exceeds the max by up to a factor A^(1/k), so value
/// iteration with it contracts only when gamma * A^(1/k) < 1. Entries of -inf (unavailable
/// actions) are left out; a row of them only gives -inf. Over one available action q the
/// result is `(q - c) + c`, which is q exactly when q >= 1 (c = 0) and within one rounding of
/// q otherwise.
pub fn pnorm(q: &[f64], k: f64) -> f64 {
    if available(q).next().is_none() {
        return f64::NEG_INFINITY;
    }
    let shift = pnorm_shift(q);
    let m = available(q).map(|v| v - shift).fold(0.0, f64::max);
    if m == 0.0 || !m.is_finite() {
        return m + shift;
    }
    m * available(q)
        .map(|v| ((v - shift) / m).powf(k))
        .sum::<f64>()
        .powf(1.0 / k)
        + shift
}

impl FromStr for Backup {
    type Err = InvalidSetting;
    /// Parses `max`, `logsumexp`, `gsoft`, `pnorm` (with the default k) or `gsoft:20`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.split_once(':') {
            Some((name, k)) => {
                let k: f64 = k
                    .parse()
                    .map_err(|_| invalid!("bad k `{k}` in backup `{s}`"))?;
                Backup::from_name(name, k)
            }
            None => Backup::from_name(s, DEFAULT_K),
        }
    }
}

/// How an observed action depends on the values (the likelihood of an observed pair).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionModel {
    /// log p(a|s) = b Q(s,a) - log sum_a' exp(b Q(s,a')) (the paper's choice).
    BoltzmannQ {
        /// Rationality b > 0: how sharply the demonstrator prefers actions of high Q.
        confidence: f64,
    },
    /// Boltzmann on Q mixed with a uniform choice: p(a|s) = (1 - noise) softmax_a(b Q)(a) +
    /// noise / A, a demonstrator who acts at random with probability `noise` (a departure from
    /// the paper; `noise = 0` is [`MotionModel::BoltzmannQ`]). Under plain Boltzmann every observed
    /// random action must be explained by a Q gap; here the gap of the preferred action is free.
    NoisyBoltzmannQ {
        /// Rationality b > 0 of the Boltzmann part.
        confidence: f64,
        /// The share of uniformly random actions, in [0, 1).
        noise: f64,
    },
    /// log p(a|s) = Q(s,a) - V(s) with V = logsumexp Q (Ziebart).
    MaxEntReward,
    /// Todorov's linearly solvable MDP with desirability z = exp(f) and uniform passive dynamics.
    LmdpValue,
}

impl MotionModel {
    /// Parses a name (`boltzmann-q`, `noisy-boltzmann-q`, `maxent-reward`, `lmdp-value`).
    /// `confidence` is used by the two Boltzmann models, which need it finite and positive;
    /// `noise` by `noisy-boltzmann-q` only, which needs it in [0, 1).
    pub fn from_name(name: &str, confidence: f64, noise: f64) -> Result<Self, InvalidSetting> {
        let check_confidence = || {
            if confidence.is_finite() && confidence > 0.0 {
                Ok(())
            } else {
                Err(invalid!(
                    "motion `{name}` needs confidence > 0, got {confidence}"
                ))
            }
        };
        match name {
            "boltzmann-q" => {
                check_confidence()?;
                Ok(MotionModel::BoltzmannQ { confidence })
            }
            "noisy-boltzmann-q" => {
                check_confidence()?;
                if !(0.0..1.0).contains(&noise) {
                    return Err(invalid!(
                        "motion `noisy-boltzmann-q` needs noise in [0, 1), got {noise}"
                    ));
                }
                Ok(MotionModel::NoisyBoltzmannQ { confidence, noise })
            }
            "maxent-reward" => Ok(MotionModel::MaxEntReward),
            "lmdp-value" => Ok(MotionModel::LmdpValue),
            other => Err(invalid!(
                "unknown motion model `{other}`: expected one of boltzmann-q, noisy-boltzmann-q, \
                 maxent-reward, lmdp-value"
            )),
        }
    }
    /// The name [`MotionModel::from_name`] parses (`boltzmann-q`, `noisy-boltzmann-q`,
    /// `maxent-reward`, `lmdp-value`).
    pub fn name(&self) -> &'static str {
        match self {
            MotionModel::BoltzmannQ { .. } => "boltzmann-q",
            MotionModel::NoisyBoltzmannQ { .. } => "noisy-boltzmann-q",
            MotionModel::MaxEntReward => "maxent-reward",
            MotionModel::LmdpValue => "lmdp-value",
        }
    }
}

impl fmt::Display for MotionModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MotionModel::BoltzmannQ { confidence } => write!(f, "boltzmann-q(b={confidence})"),
            MotionModel::NoisyBoltzmannQ { confidence, noise } => {
                write!(f, "noisy-boltzmann-q(b={confidence}, noise={noise})")
            }
            _ => f.write_str(self.name()),
        }
    }
}
