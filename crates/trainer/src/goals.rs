//! FAIRL with destinations (issue #34): the trainer's side of [`fairl_model::goals`].
//!
//! Trips that carry a destination g (demos.csv's `goal` column) are explained by f(s | g) =
//! r(s) + gamma V(s, g): one reward head shared by every trip and a value head that reads the
//! state's feature row beside the goal's. The model is split heads of `2 d` inputs whose reward
//! head reads the first `d` (or fewer). The consistency penalty ties V(s, g) to the backup of
//! Q(s, . | g) at drawn (state, goal) pairs, the goal among the training trips' destinations.
//!
//! Extraction (f, Q and V in q.csv and the other outputs) is toward one destination, the
//! commonest of the training trips ([`reference_goal`]); the reward does not depend on it.

use fairl_mdp::{Features, MotionModel, Step};
use fairl_model::VrFunctionConfig;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::config::{ExperimentConfig, ModelConfig, SelectionObjective, VrHeads};
use crate::error::TrainError;

/// Refuses what FAIRL cannot do with destinations, naming the key to change.
pub fn check_config(config: &ExperimentConfig) -> Result<(), TrainError> {
    let bad = |m: &str| {
        Err(TrainError::Invalid(format!(
            "demos.csv has a `goal` column: {m}"
        )))
    };
    match &config.model {
        ModelConfig::Mlp(mlp) if mlp.heads == VrHeads::Split => {}
        _ => {
            return bad(
                "trips with destinations need model.kind = \"mlp\" with model.heads = \"split\" \
                 (a reward head shared by all trips and a value head that reads the goal)",
            )
        }
    }
    if config.train.early_stopping.objective == SelectionObjective::PlannedLikelihood {
        return bad(
            "train.early_stopping.objective = \"planned-likelihood\" plans without destinations; \
             use \"likelihood\"",
        );
    }
    Ok(())
}

/// The VR function config for goal inputs: split heads on `[state row, goal row]` (`2 d`
/// columns) whose reward head reads the state's columns it read before (at most `d`); with
/// `goal_differences` (`model.goal_differences`) the value head also reads the rectified
/// differences of the value-only columns, those after the reward head's.
pub fn with_goal_inputs(
    config: VrFunctionConfig,
    d: usize,
    goal_differences: bool,
) -> Result<VrFunctionConfig, TrainError> {
    match config {
        VrFunctionConfig::Split(mut split) if split.reward_gp.is_none() => {
            let reward_inputs = split.reward_inputs.unwrap_or(d);
            if goal_differences {
                if reward_inputs == d {
                    return Err(TrainError::Invalid(
                        "model.goal_differences needs value-only columns: name them in \
                         model.value_features (e.g. a road dataset's landmark columns)"
                            .into(),
                    ));
                }
                split.goal_differences = Some(d - reward_inputs);
            }
            split.reward_inputs = Some(reward_inputs);
            split.d_input = 2 * d;
            Ok(VrFunctionConfig::Split(split))
        }
        _ => Err(TrainError::Invalid(
            "trips with destinations need split heads with an MLP reward head".into(),
        )),
    }
}

/// The feature table toward `goal`: row s is the state's row followed by the goal's, `[states,
/// 2 d]`, the inputs [`fairl_model::extract::extract_toward`] reads.
pub fn goal_table(features: &Features, goal: u32) -> Features {
    let goal_row = features.row(goal as usize);
    let mut data = Vec::with_capacity(features.data().len() * 2);
    for s in 0..features.states() {
        data.extend_from_slice(features.row(s));
        data.extend_from_slice(goal_row);
    }
    let names = features
        .names()
        .iter()
        .cloned()
        .chain(features.names().iter().map(|n| format!("goal_{n}")))
        .collect();
    Features::new(names, data).expect("two rows of valid names side by side")
}

/// The destination the outputs are extracted toward: the commonest goal of `pairs` (the lowest
/// index among equals), `None` without goals.
pub fn reference_goal(pairs: &[Step]) -> Option<u32> {
    let mut goals: Vec<u32> = pairs.iter().filter_map(|p| p.goal).collect();
    goals.sort_unstable();
    let mut best: Option<(usize, u32)> = None;
    for run in goals.chunk_by(|a, b| a == b) {
        if best.is_none_or(|(n, _)| run.len() > n) {
            best = Some((run.len(), run[0]));
        }
    }
    best.map(|(_, g)| g)
}

/// `draws` (state, goal) pairs for the consistency penalty, each state uniform over the MDP's
/// `states` and each goal uniform over `goals`, a state never its own goal (its value is 0 there
/// by construction); or every such pair when there are at most `draws`. As pairs of action 0.
pub fn penalty_pairs(
    states: usize,
    goals: &[u32],
    draws: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<Step> {
    let pair = |state: usize, goal: u32| Step {
        state: state as u32,
        action: 0,
        goal: Some(goal),
    };
    if states * goals.len() <= draws {
        return goals
            .iter()
            .flat_map(|&g| {
                (0..states)
                    .filter(move |&s| s != g as usize)
                    .map(move |s| pair(s, g))
            })
            .collect();
    }
    let mut out = Vec::with_capacity(draws);
    while out.len() < draws {
        let (s, g) = (
            rng.random_range(0..states),
            goals[rng.random_range(0..goals.len())],
        );
        if s != g as usize {
            out.push(pair(s, g));
        }
    }
    out
}

/// log pi(a | s) of `motion` from Q `[states * actions]` (`-inf` at unavailable pairs): the same
/// shape, `-inf` where unavailable; `None` for the LMDP, whose policy is not a softmax of Q.
pub fn log_policy(q: &[f32], actions: usize, motion: MotionModel) -> Option<Vec<f64>> {
    let (beta, noise) = match motion {
        MotionModel::BoltzmannQ { confidence } => (confidence, 0.0),
        MotionModel::NoisyBoltzmannQ { confidence, noise } => (confidence, noise),
        MotionModel::MaxEntReward => (1.0, 0.0),
        MotionModel::LmdpValue => return None,
    };
    let mut out = Vec::with_capacity(q.len());
    for row in q.chunks(actions) {
        let logits: Vec<f64> = row.iter().map(|&x| beta * x as f64).collect();
        let max = logits.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let n = logits.iter().filter(|l| l.is_finite()).count().max(1) as f64;
        let lse = max + logits.iter().map(|l| (l - max).exp()).sum::<f64>().ln();
        out.extend(logits.iter().map(|&l| {
            if !l.is_finite() {
                f64::NEG_INFINITY
            } else if noise > 0.0 {
                ((1.0 - noise) * (l - lse).exp() + noise / n).ln()
            } else {
                l - lse
            }
        }));
    }
    Some(out)
}
