//! Seconds per gradient iteration of every method against the number of states (the paper's
//! scalability table): objectworld grids 5 to 95 (25 to 9025 states).
//!
//! ```text
//! cargo run --release -p fairl-trainer --example baseline_bench -- \
//!     [--grids 5,15,25,35,45,55,65,75,85,95] [--iterations 5] [--features discrete|continuous] \
//!     [--methods maxent,deep-maxent,bgi-gsoft,bgi-pnorm,fairl] [--trajectories 20] [--length 8]
//! ```
//!
//! The objectworld has the SPEC's defaults (15 objects, 2 colours, wind 0.3, gamma 0.9) and
//! `--trajectories` demonstrations of `--length` steps (MaxEnt's cost grows with the length).
//!
//! One iteration of a baseline is one full-data gradient step (`train_epoch`): reward on every
//! state, the method's host-side gradient, back-propagation and the Adam step. For `fairl` the
//! epoch over the training pairs (minibatches of 400) is timed. The median of `--iterations`
//! timed epochs after one untimed warm-up epoch is printed, as a Markdown table.

use std::path::Path;
use std::time::Instant;

use fairl_mdp::env::objectworld::{FeatureKind, ObjectworldConfig};
use fairl_mdp::Dataset;
use fairl_trainer::session::{optimizer, Session};
use fairl_trainer::{methods, ExperimentConfig};

/// `[method]`, `[model]` and `[irl]` of each benchmarked method.
fn method_toml(name: &str) -> Option<&'static str> {
    Some(match name {
        "maxent" => {
            "[method]\nname = \"maxent\"\n[model]\nkind = \"linear\"\n\
             [irl]\nbackup = \"logsumexp\"\nmotion = \"maxent-reward\"\n"
        }
        "deep-maxent" => {
            "[method]\nname = \"deep-maxent\"\n[model]\nkind = \"mlp\"\nhidden = [64, 64]\n\
             [irl]\nbackup = \"logsumexp\"\nmotion = \"maxent-reward\"\n"
        }
        "bgi-gsoft" => {
            "[method]\nname = \"bgi\"\n[model]\nkind = \"linear\"\n\
             [irl]\nbackup = \"gsoft\"\nk = 10.0\n"
        }
        "bgi-pnorm" => {
            "[method]\nname = \"bgi\"\n[model]\nkind = \"linear\"\n\
             [irl]\nbackup = \"pnorm\"\nk = 50.0\n"
        }
        "fairl" => "[model]\nkind = \"mlp\"\nhidden = [64, 64]\n",
        _ => return None,
    })
}

struct Args {
    grids: Vec<usize>,
    iterations: usize,
    features: FeatureKind,
    methods: Vec<String>,
    trajectories: usize,
    length: usize,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        grids: vec![5, 15, 25, 35, 45, 55, 65, 75, 85, 95],
        iterations: 5,
        features: FeatureKind::Discrete,
        methods: ["maxent", "deep-maxent", "bgi-gsoft", "bgi-pnorm", "fairl"]
            .map(String::from)
            .to_vec(),
        trajectories: 20,
        length: 8,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let value = it.next().ok_or(format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--grids" => {
                args.grids = value
                    .split(',')
                    .map(|g| g.parse().map_err(|_| format!("bad grid `{g}`")))
                    .collect::<Result<_, _>>()?
            }
            "--iterations" => {
                args.iterations = value.parse().map_err(|_| "bad --iterations".to_string())?
            }
            "--features" => args.features = value.parse()?,
            "--methods" => args.methods = value.split(',').map(String::from).collect(),
            "--trajectories" => {
                args.trajectories = value
                    .parse()
                    .map_err(|_| "bad --trajectories".to_string())?
            }
            "--length" => args.length = value.parse().map_err(|_| "bad --length".to_string())?,
            other => return Err(format!("unknown flag {other}")),
        }
    }
    if let Some(bad) = args.methods.iter().find(|m| method_toml(m).is_none()) {
        return Err(format!("unknown method {bad}"));
    }
    Ok(args)
}

/// Median seconds of one epoch of `name` on `dataset`.
fn time_method(name: &str, dataset: &Dataset, iterations: usize) -> Result<f64, String> {
    let text = format!(
        "[data]\ndir = \"unused\"\n{}\n[train]\nlearning_rate = 0.01\nbatch_size = 400\n",
        method_toml(name).expect("checked")
    );
    let config =
        ExperimentConfig::parse(&text, Path::new("bench"), &[]).map_err(|e| e.to_string())?;
    let session = Session::new(&config, dataset.clone(), None).map_err(|e| e.to_string())?;
    let mut m = methods::build(&session, &config).map_err(|e| e.to_string())?;
    session.ad.seed(0);
    let mut model = session.vr_config.init(&session.ad);
    let mut optim = optimizer(&config.train);
    let mut times = Vec::with_capacity(iterations);
    for epoch in 0..=iterations {
        let start = Instant::now();
        let (next, _) = m
            .train_epoch(model, &mut optim, epoch + 1)
            .map_err(|e| e.to_string())?;
        model = next;
        if epoch > 0 {
            times.push(start.elapsed().as_secs_f64());
        }
    }
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("baseline_bench: {e}");
            std::process::exit(2);
        }
    };
    println!("| states | {} |", args.methods.join(" | "));
    println!("|---:|{}", "---:|".repeat(args.methods.len()));
    for &grid in &args.grids {
        let started = Instant::now();
        let dataset = ObjectworldConfig {
            grid,
            features: args.features,
            trajectories: args.trajectories,
            length: args.length,
            ..Default::default()
        }
        .generate()
        .expect("a valid objectworld");
        eprintln!(
            "grid {grid}: generated in {:.2} s",
            started.elapsed().as_secs_f64()
        );
        let cells: Vec<String> = args
            .methods
            .iter()
            .map(
                |name| match time_method(name, &dataset, args.iterations.max(1)) {
                    Ok(t) => format!("{t:.4}"),
                    Err(e) => {
                        eprintln!("grid {grid}, {name}: {e}");
                        "error".into()
                    }
                },
            )
            .collect();
        println!("| {} | {} |", grid * grid, cells.join(" | "));
    }
}
