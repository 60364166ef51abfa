//! `fairl inspect`: validate a dataset directory and summarise it.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use fairl_mdp::Dataset;

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// The dataset directory (mdp.toml, features.csv, transitions.csv, demos.csv, ...).
    pub dir: PathBuf,
}

pub fn run(args: InspectArgs) -> anyhow::Result<ExitCode> {
    let dataset = Dataset::read(&args.dir)?;
    println!("{}: valid", args.dir.display());
    println!("{}", dataset.summary());
    Ok(ExitCode::SUCCESS)
}
