//! `fairl export`: a finished run's VR function as safetensors.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// A finished run directory (MLP or linear VR function).
    pub run_dir: PathBuf,
    /// The safetensors file to write: layer{i}.weight [in, out], layer{i}.bias [out],
    /// feature_mean and feature_std, metadata kind, heads, activation, hidden.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: ExportArgs) -> anyhow::Result<ExitCode> {
    fairl_trainer::export::export_safetensors(&args.run_dir, &args.out)?;
    println!(
        "{}: the VR function of {}",
        args.out.display(),
        args.run_dir.display()
    );
    Ok(ExitCode::SUCCESS)
}
