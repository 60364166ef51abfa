//! The FAIRL step of M ensemble members (the default's split heads, Adam) as M separate steps
//! against one step of the members stacked on a member axis ([`StackedVr`]), on an objectworld
//! of the quick start's shape or a larger one:
//!
//! ```text
//! cargo run --release -p fairl-model --example member_axis -- GRID TRAJECTORIES LENGTH [MEMBERS]
//! ```
//!
//! Each member draws its own minibatch of up to 1,600 pairs (the default batch), and the
//! consistency penalty runs over every state (up to 256 states) or over the batch's states, as
//! the default's does. Batches are built before the clock starts, for both paths alike. Prints
//! the median milliseconds per step of all members, on one thread and on two: separate steps
//! side by side (as `train.ensemble` trains them) and the stacked step.
use std::time::Instant;

use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData};
use fairl_mdp::env::objectworld::ObjectworldConfig;
use fairl_mdp::{Backup, MotionModel, Step};
use fairl_model::batch::{BatchBuilder, PairBatch, PairBatchData};
use fairl_model::graph;
use fairl_model::vr::{Heads, SplitVrConfig, StackedVr, VrFunction, VrFunctionConfig};
use rayon::prelude::*;

const MOTION: MotionModel = MotionModel::BoltzmannQ { confidence: 1.0 };

/// The default step's loss: the likelihood and 0.3 times the consistency penalty, over the
/// batch's states (`all` = `None`) or over the batch `all` of every state.
fn loss(
    model: &(impl Heads + ?Sized),
    table: &Tensor<2>,
    batch: &PairBatch,
    all: Option<&PairBatch>,
) -> Tensor<1> {
    let f = graph::successor_values(model, table, batch);
    let (nll, _) = graph::loss_and_nll_of(model, f.clone(), batch, MOTION, 0.0);
    let penalty = match all {
        Some(all) => graph::consistency_penalty(model, table, all, Backup::LogSumExp, None),
        None => graph::consistency_penalty_of(model, table, batch, f, Backup::LogSumExp, None),
    };
    nll + penalty.expect("split heads").mul_scalar(0.3)
}

fn adam() -> ModuleOptimizer {
    AdamConfig::new()
        .with_weight_decay(Some(WeightDecayConfig::new(0.01)))
        .init()
}

/// The median of `f`'s seconds over `repeats` runs after two warm-up runs, in milliseconds.
fn median(repeats: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..repeats + 2)
        .map(|_| {
            let started = Instant::now();
            f();
            started.elapsed().as_secs_f64()
        })
        .skip(2)
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2] * 1e3
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let (grid, trajectories, length) = (args[0], args[1], args[2]);
    let members = args.get(3).copied().unwrap_or(5);
    let objects = (grid * grid * 15).div_ceil(100);
    let dataset = ObjectworldConfig {
        grid,
        objects,
        trajectories,
        length,
        ..Default::default()
    }
    .generate()
    .unwrap();
    let (states, d) = (dataset.features.states(), dataset.features.dim());
    // The features and the two coordinates that the value head reads.
    let mut table = Vec::with_capacity(states * (d + 2));
    for s in 0..states {
        table.extend_from_slice(&dataset.features.data()[s * d..(s + 1) * d]);
        table.extend([(s % grid) as f32, (s / grid) as f32]);
    }
    let ad = Device::flex().autodiff();
    let table = Tensor::<2>::from_data(TensorData::new(table, [states, d + 2]), &ad);
    let pairs: Vec<Step> = dataset.demos.pairs().collect();
    let transitions = &dataset.mdp.transitions;
    let batch_pairs = pairs.len().min(1600);
    let datas: Vec<PairBatchData> = (0..members)
        .map(|m| {
            // Member m's minibatch: a rotation of the pairs stands in for its own shuffle.
            let at = m * pairs.len() / members;
            let chosen: Vec<Step> = (0..batch_pairs)
                .map(|i| pairs[(at + i) % pairs.len()])
                .collect();
            BatchBuilder::new(states).build(transitions, &chosen)
        })
        .collect();
    let every: Vec<Step> = (0..states as u32)
        .map(|state| Step {
            state,
            action: 0,
            goal: None,
        })
        .collect();
    let all_data = (states <= 256).then(|| BatchBuilder::new(states).build(transitions, &every));
    let config = VrFunctionConfig::Split(
        SplitVrConfig::new(d + 2)
            .with_hidden(vec![32, 32])
            .with_reward_hidden(Some(vec![8]))
            .with_reward_inputs(Some(d)),
    );
    let models: Vec<VrFunction> = (0..members)
        .map(|m| {
            ad.seed(m as u64);
            config.init(&ad)
        })
        .collect();
    let batches: Vec<PairBatch> = datas.iter().map(|b| PairBatch::new(b, &ad)).collect();
    let all = all_data.as_ref().map(|a| PairBatch::new(a, &ad));
    let stacked_batch = PairBatch::stacked(&datas, &ad).expect("one k");
    let stacked_all = all_data.as_ref().map(|a| {
        let copies = vec![a.clone(); members];
        PairBatch::stacked(&copies, &ad).unwrap()
    });
    println!(
        "{grid} x {grid}, {} pairs, batch {batch_pairs}, {members} members, penalty on {}",
        pairs.len(),
        if all.is_some() {
            "every state"
        } else {
            "the batch's states"
        }
    );
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut separate: Vec<(VrFunction, ModuleOptimizer)> =
                models.iter().map(|m| (m.clone(), adam())).collect();
            let apart = median(200, || {
                separate
                    .par_iter_mut()
                    .zip(&batches)
                    .for_each(|((model, optim), batch)| {
                        let l = loss(model, &table, batch, all.as_ref());
                        let grads = GradientsParams::from_grads(l.backward(), model);
                        *model = optim.step(0.02, model.clone(), grads);
                    });
            });
            let mut stacked = StackedVr::stack(&models).unwrap();
            let mut optim = adam();
            let together = median(200, || {
                let l = loss(&stacked, &table, &stacked_batch, stacked_all.as_ref()).sum();
                let grads = GradientsParams::from_grads(l.backward(), &stacked);
                stacked = optim.step(0.02, stacked.clone(), grads);
            });
            println!(
                "{threads} thread(s): separate {apart:.3} ms, stacked {together:.3} ms per step \
                 of all members ({:.2}x)",
                apart / together
            );
        });
    }
}
