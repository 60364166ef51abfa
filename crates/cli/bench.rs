//! `fairl bench`: the scalability experiment and the FAIRL speed figures.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use fairl_experiments::bench::{self, BenchRow};
use fairl_plot::{line_plot, Scale, Series};
use fairl_trainer::config::GenerateConfig;
use fairl_trainer::method::MethodName;
use fairl_trainer::ExperimentConfig;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BenchKind {
    /// Seconds per full-data gradient iteration vs number of states, for every method.
    Scaling,
    /// Seconds per FAIRL minibatch step (forward, backward, optimiser).
    Step,
    /// Seconds of the full-state pass (f, Q, V, R on every state).
    Extract,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// What to measure.
    #[arg(long, value_enum, default_value = "scaling")]
    pub kind: BenchKind,
    /// Numbers of states: squares of objectworld grid sides.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "25,225,625,1225,2025,3025,4225,5625,7225,9025"
    )]
    pub states: Vec<usize>,
    /// Methods of the scaling benchmark.
    #[arg(long, value_delimiter = ',', default_value = "fairl")]
    pub methods: Vec<String>,
    /// Timed repetitions per figure (the median is reported), after one warm-up.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Base experiment config (default: built-in defaults; its [data] is replaced).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override a config key (repeatable), e.g. --set model.hidden=[64,64] --set backend.device=ndarray.
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Folder for bench.csv, bench.md and bench.svg.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn base_config(args: &BenchArgs) -> anyhow::Result<ExperimentConfig> {
    let text = match &args.config {
        Some(path) => std::fs::read_to_string(path).with_context(|| path.display().to_string())?,
        None => bench::BUILTIN_CONFIG.to_string(),
    };
    let origin = args
        .config
        .clone()
        .unwrap_or_else(|| PathBuf::from("(built-in bench config)"));
    Ok(ExperimentConfig::parse(&text, &origin, &args.overrides)?)
}

fn grid_of(states: usize) -> anyhow::Result<usize> {
    let g = (states as f64).sqrt().round() as usize;
    if g * g != states || g < 2 {
        bail!("--states {states} is not the square of an objectworld grid side (25 = 5 x 5, 9025 = 95 x 95)");
    }
    Ok(g)
}

pub fn run(args: BenchArgs) -> anyhow::Result<ExitCode> {
    let base = base_config(&args)?;
    let grids = args
        .states
        .iter()
        .map(|&s| grid_of(s))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    // What the backend uses: `backend.threads` of the machine's cores (0 = all of them).
    let cores = match base.backend.threads {
        0 => format!("{cores} cores"),
        t => format!("{t} of {cores} cores"),
    };
    println!(
        "fairl bench {:?} on {cores}, device {}",
        args.kind, base.backend.device
    );
    let print = |r: &BenchRow| {
        println!(
            "{:>12} {:>7} states {:>7} pairs  {}",
            r.method,
            r.states,
            r.pairs,
            bench::format_seconds(r.seconds)
        )
    };
    let rows = match args.kind {
        BenchKind::Scaling => {
            let methods = args
                .methods
                .iter()
                .map(|m| m.parse::<MethodName>().map_err(anyhow::Error::msg))
                .collect::<anyhow::Result<Vec<_>>>()?;
            bench::scaling(&base, &grids, &methods, args.repeats, print)?
        }
        BenchKind::Step | BenchKind::Extract => {
            let mut rows = Vec::new();
            for &grid in &grids {
                let world = bench::scaling_world(grid, base.train.seed);
                let mut config = base.clone();
                config.data.generate = Some(GenerateConfig::Objectworld(world.clone()));
                config.train.validation_fraction = 0.0;
                let data = world.generate()?;
                let row = if args.kind == BenchKind::Step {
                    bench::minibatch_step(&config, data, args.repeats)?
                } else {
                    bench::extraction(&config, data, args.repeats)?
                };
                print(&row);
                rows.push(row);
            }
            rows
        }
    };
    println!("\n{}", bench::markdown(&rows));
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| out.display().to_string())?;
        let mut csv = String::from("method,states,pairs,seconds,min_seconds\n");
        for r in &rows {
            csv.push_str(&format!(
                "{},{},{},{},{}\n",
                r.method, r.states, r.pairs, r.seconds, r.min_seconds
            ));
        }
        std::fs::write(out.join("bench.csv"), csv)?;
        let md = format!(
            "Measured on {cores}, device {}.\n\n{}",
            base.backend.device,
            bench::markdown(&rows)
        );
        std::fs::write(out.join("bench.md"), md)?;
        let mut series: Vec<Series> = Vec::new();
        for r in &rows {
            match series.iter_mut().find(|s| s.name == r.method) {
                Some(s) => s.points.push((r.states as f64, r.seconds)),
                None => series.push(Series {
                    name: r.method.clone(),
                    points: vec![(r.states as f64, r.seconds)],
                }),
            }
        }
        let title = format!("seconds per iteration ({cores})");
        line_plot(
            &out.join("bench.svg"),
            &title,
            "states",
            "seconds",
            Scale::Log,
            &series,
        )?;
        println!("wrote {}/bench.{{csv,md,svg}}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}
