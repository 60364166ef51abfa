//! Criterion benchmarks of the issue's performance targets (`fairl bench` measures the same in the
//! binary, with tables and plots):
//!
//! ```text
//! cargo bench --profile release -p fairl-trainer --bench fairl            # everything
//! cargo bench --profile release -p fairl-trainer --bench fairl -- step    # one group
//! ```
//!
//! - `step/GRID/ACT`: one FAIRL minibatch step (forward, backward, Adam) at batch 400 with an MLP
//!   of [64, 64] on a GRID x GRID objectworld (`scripts/speed/pytorch_step.py` times PyTorch on
//!   the same);
//! - `iteration/9025`: one full-data gradient iteration at 9,025 states (default model);
//! - `extract/pose-80000`: f, Q, V and R of every state of the 80,000-state pose MDP with the
//!   clinical network [100, 50, 25].
//!
//! The backend uses every core (the default `backend.threads`), in the session's pool as `fairl`
//! does. `--profile release` reuses the build of `cargo build --release`; the default bench
//! profile compiles burn once more.

use std::time::{Duration, Instant};

use burn::module::Module;
use criterion::{criterion_group, criterion_main, Criterion};
use fairl_experiments::bench::{scaling_world, BUILTIN_CONFIG};
use fairl_mdp::env::pose::PoseMdp;
use fairl_mdp::{Demonstrations, Step, Trajectory};
use fairl_model::vr::Activation;
use fairl_trainer::config::{BackupName, BatchSize, GenerateConfig};
use fairl_trainer::registry;
use fairl_trainer::session::{optimizer, Session};
use fairl_trainer::ExperimentConfig;

// The binary's allocator, so that these figures are the binary's.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The built-in defaults (those of `fairl bench`).
fn base() -> ExperimentConfig {
    let origin = std::path::Path::new("(built-in bench config)");
    ExperimentConfig::parse(BUILTIN_CONFIG, origin, &[]).unwrap()
}

/// Times `iters` epochs of `config` on its objectworld `grid`, divided into per-step time.
fn epochs(config: &ExperimentConfig, grid: usize, c: &mut Criterion, name: &str) {
    let world = scaling_world(grid, config.train.seed);
    let mut config = config.clone();
    config.data.generate = Some(GenerateConfig::Objectworld(world.clone()));
    config.train.validation_fraction = 0.0;
    let session = Session::new(&config, world.generate().unwrap(), None).unwrap();
    let steps = config.train.batch_size.steps(session.train_pairs.len()) as u32;
    let mut method = registry::build(&session).unwrap();
    let mut model = Some(session.init_model(&session.ad, config.train.seed));
    let mut optim = optimizer(&config.train);
    let mut epoch = 0;
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            // In the session's pool, as `fairl train` trains.
            session.in_pool(|| {
                let started = Instant::now();
                for _ in 0..iters {
                    epoch += 1;
                    let (m, _) = method
                        .train_epoch(model.take().unwrap(), &mut optim, epoch)
                        .unwrap();
                    model = Some(m);
                }
                started.elapsed() / steps
            })
        })
    });
}

fn step(c: &mut Criterion) {
    for grid in [32, 80] {
        for activation in [Activation::Relu, Activation::Tanh] {
            let mut config = base();
            let mlp = config.model.mlp_mut().expect("the bench config is an MLP");
            mlp.hidden = vec![64, 64];
            mlp.activation = activation;
            config.train.batch_size = BatchSize::Pairs(400);
            let name = format!("step/{grid}x{grid}/{activation:?}").to_lowercase();
            epochs(&config, grid, c, &name);
        }
    }
}

fn iteration(c: &mut Criterion) {
    let mut config = base();
    config.train.batch_size = BatchSize::All;
    epochs(&config, 95, c, "iteration/9025");
}

fn extract(c: &mut Criterion) {
    let pose = PoseMdp::new(100).unwrap();
    let demos = Demonstrations::new(vec![Trajectory {
        id: 0,
        steps: vec![Step {
            state: 0,
            action: 1,
            goal: None,
        }],
    }]);
    let mut config = base();
    let mlp = config.model.mlp_mut().expect("the bench config is an MLP");
    mlp.hidden = vec![100, 50, 25];
    mlp.activation = Activation::Tanh;
    config.irl.backup = BackupName::Max;
    config.train.validation_fraction = 0.0;
    let session = Session::new(&config, pose.dataset(0.9, demos).unwrap(), None).unwrap();
    let mut method = registry::build(&session).unwrap();
    let model = session.init_model(&session.device, 0).valid();
    c.bench_function("extract/pose-80000", |b| {
        b.iter(|| session.in_pool(|| std::hint::black_box(method.extract(&model))))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(4));
    targets = step, iteration, extract
}
criterion_main!(benches);
