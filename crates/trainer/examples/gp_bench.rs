//! Seconds per gradient iteration of FAIRL-GP and FAIRL-NN against the number of states, on
//! objectworlds of side 5, 15, ..., 95 (25 to 9025 states), batch 400 (the paper's scalability
//! experiment: FAIRL-GP 12.4 s and FAIRL-NN 3.3 s per iteration at 9025 states).
//!
//! ```text
//! cargo run --release -p fairl-trainer --example gp_bench                     # 20 iterations, continuous features
//! cargo run --release -p fairl-trainer --example gp_bench -- 50 discrete flex # iterations, features, device
//! ```
//!
//! One iteration is what `fairl train` does per minibatch: build the batch (distinct
//! successors), the loss (likelihood + the GP prior), backward, an Adam step. The first 3
//! iterations are warm-up and not timed; the median of the timed ones is printed (robust to other
//! processes on a shared machine), with the mean in brackets.

use std::time::Instant;

use burn::optim::GradientsParams;
use fairl_mdp::env::objectworld::{FeatureKind, ObjectworldConfig};
use fairl_mdp::{MotionModel, Step};
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::graph;
use fairl_trainer::config::{BackendConfig, GpConfig, ModelConfig, TrainConfig};
use fairl_trainer::data::{self, FeatureScaling};
use fairl_trainer::session::{optimizer, vr_config, vr_config_for};

const WARMUP: usize = 3;
const BATCH: usize = 400;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let iterations: usize = args.first().map_or(20, |s| s.parse().expect("iterations"));
    let features = match args.get(1).map_or("continuous", String::as_str) {
        "discrete" => FeatureKind::Discrete,
        _ => FeatureKind::Continuous,
    };
    let backend = BackendConfig {
        device: args.get(2).cloned().unwrap_or_else(|| "flex".into()),
        ..Default::default()
    };
    let device = fairl_trainer::backend::device(&backend).expect("device");
    let ad = device.clone().autodiff();
    println!(
        "device {}, {features:?} features, batch {BATCH}, {iterations} timed iterations",
        backend.device
    );
    println!(
        "{:>6} {:>6} {:>4} {:>20} {:>20} {:>7}",
        "grid", "states", "d", "gp s/it (mean)", "nn s/it (mean)", "gp/nn"
    );
    for grid in (5..=95).step_by(10) {
        let mut ds = ObjectworldConfig {
            grid,
            objects: 15,
            trajectories: 50,
            length: 10,
            features,
            seed: 1,
            ..Default::default()
        }
        .generate()
        .expect("objectworld");
        let scaling = FeatureScaling::fit(&ds.features, true);
        ds.features = scaling.apply(&ds.features).expect("scaling");
        let pairs: Vec<Step> = ds.demos.pairs().collect();
        let table = data::feature_tensor(&ds.features, &ad);
        let gp = ModelConfig::Gp(GpConfig::default());
        let configs = [
            vr_config_for(&gp, &ds, &pairs, 0, ds.mdp.gamma).expect("inducing"),
            vr_config(&ModelConfig::default(), ds.features.dim(), ds.mdp.gamma),
        ];
        let mut seconds = Vec::new();
        for config in configs {
            let mut model = config.init(&ad);
            let mut optim = optimizer(&TrainConfig::default());
            let mut builder = BatchBuilder::new(ds.mdp.states());
            let motion = MotionModel::BoltzmannQ { confidence: 1.0 };
            let mut times = Vec::with_capacity(iterations);
            for it in 0..WARMUP + iterations {
                let started = Instant::now();
                let start = (it * BATCH) % pairs.len();
                let batch_pairs: Vec<Step> = (0..BATCH)
                    .map(|i| pairs[(start + i) % pairs.len()])
                    .collect();
                let batch = PairBatch::new(&builder.build(&ds.mdp.transitions, &batch_pairs), &ad);
                let loss = graph::loss(&model, &table, &batch, motion, 1.0 / pairs.len() as f64);
                assert!(loss.clone().into_scalar::<f64>().is_finite());
                let grads = GradientsParams::from_grads(loss.backward(), &model);
                model = optim.step(0.01, model, grads);
                if it >= WARMUP {
                    times.push(started.elapsed().as_secs_f64());
                }
            }
            let mean = times.iter().sum::<f64>() / times.len() as f64;
            times.sort_by(f64::total_cmp);
            seconds.push((times[times.len() / 2], mean));
        }
        let cell = |(median, mean): (f64, f64)| format!("{median:.5} ({mean:.5})");
        println!(
            "{grid:>6} {:>6} {:>4} {:>20} {:>20} {:>7.1}",
            grid * grid,
            ds.features.dim(),
            cell(seconds[0]),
            cell(seconds[1]),
            seconds[0].0 / seconds[1].0
        );
    }
}
