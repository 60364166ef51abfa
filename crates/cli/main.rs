//! `fairl`: inverse reinforcement learning in large state spaces (Li & Burdick's FAIRL).
//!
//! ```text
//! fairl generate objectworld --out data/ow     # a benchmark dataset with its true reward
//! fairl inspect data/ow                        # validate a dataset and summarise it
//! fairl train --config configs/objectworld.toml
//! fairl resume runs/objectworld                # continue an interrupted run
//! fairl evaluate runs/objectworld --data data/other
//! fairl plot runs/objectworld                  # redraw reward.svg
//! ```
//!
//! The binary only parses arguments and prints; the work is done by the library crates.

mod bench;
mod cop;
mod export;
mod generate;
mod inspect;
mod plot;
mod sweep;
mod sweep_cluster;
mod train;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// burn's CPU backends allocate fresh buffers for every tensor op; glibc's allocator returns the
/// large ones to the kernel on free and page-faults them back in on the next step. mimalloc
/// keeps them (the measurement: docs/speed.md, "Allocation").
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Inverse reinforcement learning in large state spaces via function approximation (FAIRL).
///
/// A learned VR function f(s) = r(s) + gamma V(s) gives Q, V and R in closed form, so the reward
/// is learned by maximum likelihood on observed (state, action) pairs without solving an RL
/// problem per step.
#[derive(Parser, Debug)]
#[command(name = "fairl", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate a benchmark dataset directory (objectworld, gridworld or terrain) with its true
    /// reward.
    #[command(subcommand)]
    Generate(generate::GenerateCommand),
    /// Validate a dataset directory and print a summary (exit code 0 when valid).
    Inspect(inspect::InspectArgs),
    /// Train a reward from a TOML config into a new run directory.
    Train(train::TrainArgs),
    /// Continue an interrupted run from its newest complete checkpoint.
    Resume(train::ResumeArgs),
    /// Print pearson, evd and NLL of a finished run, on its data or another dataset.
    Evaluate(train::EvaluateArgs),
    /// Write a finished run's VR function as safetensors, to evaluate it without fairl.
    Export(export::ExportArgs),
    /// Redraw a finished run's reward.svg (learned reward beside the true one, on a grid dataset).
    Plot(plot::PlotArgs),
    /// Measure seconds per gradient iteration vs states (every method), per FAIRL step, per extraction.
    Bench(bench::BenchArgs),
    /// Run a grid of experiments from a sweep file: resumable, parallel (--jobs), shardable (--shard, --collect).
    Sweep(sweep::SweepArgs),
    /// The clinical pipeline: centre-of-pressure recordings to per-instruction rewards and scores.
    #[command(subcommand)]
    Cop(cop::CopCommand),
}

fn main() -> ExitCode {
    // `fairl sweep --list | head` closes the pipe early: end quietly, as other command-line tools
    // do, instead of panicking in `println!` on the broken pipe. Rust ignores SIGPIPE by default.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of one signal, before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Generate(cmd) => generate::run(cmd),
        Command::Inspect(args) => inspect::run(args),
        Command::Train(args) => train::train(args),
        Command::Resume(args) => train::resume(args),
        Command::Evaluate(args) => train::evaluate(args),
        Command::Export(args) => export::run(args),
        Command::Plot(args) => plot::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::Cop(cmd) => cop::run(cmd),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("fairl: error: {e:#}");
            ExitCode::from(1)
        }
    }
}
