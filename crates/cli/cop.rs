//! `fairl cop analyze` and `fairl cop simulate`: the clinical pipeline.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand};
use fairl_clinical::analyze::{self, AnalyzeLog};
use fairl_clinical::{CopConfig, SimulateConfig};
use fairl_mdp::env::pose::Instruction;
use fairl_trainer::train::Observer;

use fairl_trainer::progress::Progress;

#[derive(Subcommand, Debug)]
pub enum CopCommand {
    /// Learn a reward per (session, instruction) from force-plate COP recordings and score how
    /// well each instruction was followed (the table of the paper's Table I, plus plots).
    Analyze(AnalyzeArgs),
    /// Write synthetic sessions (unstimulated and stimulated) of simulated patients.
    Simulate(SimulateArgs),
}

#[derive(Args, Debug)]
pub struct AnalyzeArgs {
    /// The pipeline config (TOML): [input], [grid], [model], [irl], [train], [backend], [plot].
    #[arg(long, default_value = "configs/cop.toml")]
    pub config: PathBuf,
    /// Output folder (default: runs/<config name>, numbered if it exists).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a config key, e.g. --set grid.size=50 --set train.iterations=2000 (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Replace an existing, non-empty output folder.
    #[arg(long)]
    pub force: bool,
    /// Only warnings and the final table.
    #[arg(long, short)]
    pub quiet: bool,
    /// One CSV per session (or several sessions told apart by a session column).
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
}

#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Folder to write `1u.csv`, `1s.csv`, ... and `impairments.toml` into.
    #[arg(long)]
    pub out: PathBuf,
    /// Number of patients (two sessions each).
    #[arg(long, default_value_t = 1)]
    pub patients: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Instructed directions: 4 (forward, backward, left, right) or 8 (plus diagonals).
    #[arg(long, default_value_t = 8)]
    pub directions: usize,
    /// Samples per second.
    #[arg(long, default_value_t = 100.0)]
    pub sample_rate: f64,
    /// Times the instruction sequence is given per session.
    #[arg(long, default_value_t = 2)]
    pub repeats: usize,
    /// Distance of the targets from the origin (cm).
    #[arg(long, default_value_t = 8.0)]
    pub reach: f64,
    /// Top speed (cm/s).
    #[arg(long, default_value_t = 5.0)]
    pub speed: f64,
    /// Velocity noise as a share of the speed.
    #[arg(long, default_value_t = 0.4)]
    pub noise: f64,
    /// Measurement noise (cm).
    #[arg(long, default_value_t = 0.01)]
    pub jitter: f64,
    /// Impair a direction for every patient, e.g. --impair left=0.8 (repeatable; level in
    /// [0, 1]). Default: one random direction per patient at 0.8.
    #[arg(long, value_name = "DIRECTION=LEVEL", value_parser = parse_impairment)]
    pub impair: Vec<(Instruction, f64)>,
    /// Share of each impairment that stimulation removes in the stimulated session.
    #[arg(long, default_value_t = 0.75)]
    pub stimulation: f64,
    /// Directions stimulation helps (repeatable; default: every impaired one).
    #[arg(long, value_name = "DIRECTION")]
    pub stimulate: Vec<Instruction>,
}

fn parse_impairment(s: &str) -> Result<(Instruction, f64), String> {
    let (dir, level) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: expected DIRECTION=LEVEL, e.g. left=0.8"))?;
    let level: f64 = level
        .trim()
        .parse()
        .map_err(|_| format!("`{level}` is not a number"))?;
    Ok((dir.parse()?, level))
}

/// Prints progress lines (unless quiet) and warnings to stderr.
struct Log {
    quiet: bool,
    progress: Progress,
}

impl AnalyzeLog for Log {
    fn warn(&mut self, message: &str) {
        eprintln!("fairl: warning: {message}");
    }
    fn info(&mut self, message: &str) {
        if !self.quiet {
            println!("{message}");
        }
    }
    fn observer(&mut self) -> Option<&mut dyn Observer> {
        // Per-epoch lines would drown the output: only a terminal gets the progress bar.
        match self.progress {
            Progress::Bar(_) => Some(&mut self.progress),
            _ => None,
        }
    }
}

pub fn run(cmd: CopCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        CopCommand::Analyze(args) => analyze(args),
        CopCommand::Simulate(args) => simulate(args),
    }
}

fn analyze(args: AnalyzeArgs) -> anyhow::Result<ExitCode> {
    let config = CopConfig::load(&args.config, &args.overrides)?;
    let out = args
        .out
        .unwrap_or_else(|| fairl_trainer::run::default_run_dir(&args.config));
    let mut log = Log {
        quiet: args.quiet,
        progress: Progress::new(args.quiet),
    };
    let a = analyze::analyze(&config, &args.files, &out, args.force, &mut log)?;
    let scored = a.segments.iter().filter(|s| s.score.is_some()).count();
    println!(
        "{}: {scored} of {} segments scored on {} states in {:.1} s",
        out.display(),
        a.segments.len(),
        a.states,
        a.seconds
    );
    print!("{}", a.table.to_markdown());
    Ok(ExitCode::SUCCESS)
}

fn simulate(args: SimulateArgs) -> anyhow::Result<ExitCode> {
    let config = SimulateConfig {
        patients: args.patients,
        seed: args.seed,
        directions: args.directions,
        sample_rate: args.sample_rate,
        repeats: args.repeats,
        reach: args.reach,
        speed: args.speed,
        noise: args.noise,
        jitter: args.jitter,
        impairments: args.impair,
        stimulation: args.stimulation,
        stimulated: args.stimulate,
        ..Default::default()
    };
    let sim = config
        .run(&args.out)
        .with_context(|| format!("simulating into {}", args.out.display()))?;
    for f in &sim.files {
        println!("{}", f.display());
    }
    for (session, dir, level) in &sim.impairments {
        println!("  {session}: {dir} impaired at {level:.2}");
    }
    Ok(ExitCode::SUCCESS)
}
