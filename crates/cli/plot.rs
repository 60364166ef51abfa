//! `fairl plot`: redraws a finished run's `reward.svg`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use fairl_plot::reward::{self as reward_plot, Drawn};

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// A finished run directory whose dataset has a grid (mdp.toml `grid`) or a road geometry
    /// (geometry.csv).
    pub run_dir: PathBuf,
}

pub fn run(args: PlotArgs) -> anyhow::Result<ExitCode> {
    match reward_plot::write(&args.run_dir)? {
        Drawn::Written(path) => println!("{}", path.display()),
        Drawn::NoGrid => anyhow::bail!(
            "{}: the run's dataset has no grid (mdp.toml `grid = [width, height]`) and no road \
             geometry (geometry.csv), so its states cannot be drawn",
            args.run_dir.display()
        ),
        Drawn::TooLarge(n) => anyhow::bail!(
            "{}: the run's road network has {n} segments, more than the {} a map is drawn for",
            args.run_dir.display(),
            reward_plot::MAX_MAP_SEGMENTS
        ),
    }
    Ok(ExitCode::SUCCESS)
}
