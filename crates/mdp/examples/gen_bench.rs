//! Times dataset generation, writing and reading.
//!
//! ```text
//! cargo run --release -p fairl-mdp --example gen_bench                 # 128 x 128 objectworld, 1000 x 50
//! cargo run --release -p fairl-mdp --example gen_bench -- grid 1000 2000 50 /tmp/gw
//! cargo run --release -p fairl-mdp --example gen_bench -- objectworld 128 1000 50 [dir]
//! cargo run --release -p fairl-mdp --example gen_bench -- terrain 1000 800 60 [dir]
//! cargo run --release -p fairl-mdp --example gen_bench -- read /tmp/gw
//! ```
//! With a directory the dataset is also written there and read back (and compared).

use std::path::PathBuf;
use std::time::Instant;

use fairl_mdp::env::gridworld::{GridFeatures, GridworldConfig};
use fairl_mdp::env::objectworld::ObjectworldConfig;
use fairl_mdp::env::terrain::TerrainConfig;
use fairl_mdp::env::{DEMO_MAX_ITERATIONS, DEMO_TOLERANCE};
use fairl_mdp::planning::value_iteration;
use fairl_mdp::{Backup, Dataset};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let kind = args.first().map_or("objectworld", String::as_str);
    if kind == "read" {
        let dir = PathBuf::from(args.get(1).expect("usage: gen_bench read DIR"));
        let start = Instant::now();
        let data = Dataset::read(&dir).unwrap_or_else(|e| panic!("{e}"));
        println!(
            "read {}: {:.3} s",
            dir.display(),
            start.elapsed().as_secs_f64()
        );
        print!("{}", data.summary());
        return;
    }
    let num = |i: usize, default: usize| {
        args.get(i)
            .map_or(default, |s| s.parse().expect("a number"))
    };
    let (grid, trajectories, length) = (num(1, 128), num(2, 1000), num(3, 50));
    let dir = args.get(4).map(PathBuf::from);

    let start = Instant::now();
    let data = match kind {
        "objectworld" => ObjectworldConfig {
            grid,
            trajectories,
            length,
            ..Default::default()
        }
        .generate(),
        "grid" | "gridworld" => GridworldConfig {
            grid,
            trajectories,
            length,
            features: GridFeatures::Coordinates,
            ..Default::default()
        }
        .generate(),
        "terrain" => TerrainConfig {
            grid,
            trajectories,
            length,
            ..Default::default()
        }
        .generate(),
        other => panic!("unknown kind `{other}` (objectworld, grid or terrain)"),
    }
    .expect("generation failed");
    println!(
        "generate {kind} {grid}x{grid}, {trajectories} x {length}: {:.3} s",
        start.elapsed().as_secs_f64()
    );
    print!("{}", data.summary());

    // The demonstrator's planning alone, which dominates generation on large grids.
    let reward = data
        .reward
        .as_deref()
        .expect("generated datasets have a reward");
    let start = Instant::now();
    let vi = value_iteration(
        &data.mdp,
        reward,
        Backup::Max,
        DEMO_TOLERANCE,
        DEMO_MAX_ITERATIONS,
    );
    println!(
        "value iteration: {} sweeps, residual {:.1e}, {:.3} s",
        vi.iterations,
        vi.residual,
        start.elapsed().as_secs_f64()
    );

    if let Some(dir) = dir {
        let start = Instant::now();
        data.write(&dir).expect("write failed");
        println!("write: {:.3} s", start.elapsed().as_secs_f64());
        let start = Instant::now();
        let back = Dataset::read(&dir).expect("read failed");
        println!("read:  {:.3} s", start.elapsed().as_secs_f64());
        assert!(back == data, "read-back differs");
        println!("read-back equal");
    }
}
