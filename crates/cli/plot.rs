//! `fairl plot`: redraws a finished run's `reward.svg`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use fairl_plot::reward::{self as reward_plot, Drawn};

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// A finished run directory whose dataset has a grid (mdp.toml `grid`).
    pub run_dir: PathBuf,
}

pub fn run(args: PlotArgs) -> anyhow::Result<ExitCode> {
    match reward_plot::write(&args.run_dir)? {
        Drawn::Written(path) => println!("{}", path.display()),
        Drawn::NoGrid => anyhow::bail!(
            "{}: the run's dataset has no grid (mdp.toml `grid = [width, height]`), so its \
             states cannot be drawn as cells",
            args.run_dir.display()
        ),
    }
    Ok(ExitCode::SUCCESS)
}
