//! `fairl train`, `fairl resume` and `fairl evaluate`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use fairl_plot::reward::{self as reward_plot, Drawn};
use fairl_trainer::output::Summary;
use fairl_trainer::run::{self, Resumed};

use fairl_trainer::progress::Progress;

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// The experiment config (TOML): [data], [model], [irl], [train], [backend].
    #[arg(long)]
    pub config: PathBuf,
    /// Use this dataset directory instead of the config's [data].
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// The run directory to create (default: runs/<config name>, numbered if it exists).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a config key, e.g. --set train.epochs=50 --set irl.backup=gsoft (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Replace an existing, non-empty run directory.
    #[arg(long)]
    pub force: bool,
    /// No progress output; only the final summary line.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct ResumeArgs {
    /// A run directory made by `fairl train`.
    pub run_dir: PathBuf,
    /// No progress output; only the final summary line.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// A finished run directory.
    pub run_dir: PathBuf,
    /// Evaluate on this dataset instead (same feature columns; another MDP is fine).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Prints the summary line and the run's files; `draw` (a run that has just trained) also draws
/// reward.svg.
fn print_summary(dir: &std::path::Path, s: &Summary, draw: bool) {
    let mut line = match &s.cross_validation {
        // The held-out NLL still fell at the last epoch the folds ran: the count is the cap.
        Some(cv) if cv.epochs == cv.fold_epochs && !cv.stopped_early => format!(
            "{}: {} epochs (train.epochs, the cap: {}-fold cross-validation's held-out NLL was still falling there)",
            dir.display(),
            s.epochs,
            cv.folds
        ),
        Some(cv) => format!(
            "{}: {} epochs (chosen by {}-fold cross-validation)",
            dir.display(),
            s.epochs,
            cv.folds
        ),
        None => format!(
            "{}: {} epochs (best {})",
            dir.display(),
            s.epochs,
            s.best_epoch
        ),
    };
    if let Some(n) = s.ensemble {
        line.push_str(&format!(", mean of {n} models"));
    }
    if let Some(choice) = &s.consistency_choice {
        line.push_str(&format!(
            ", irl.consistency {} chosen of {:?}",
            choice.chosen, choice.candidates
        ));
    }
    if let Some(p) = s.pearson {
        line.push_str(&format!("  pearson {p:.4}"));
    }
    if let Some(e) = s.evd {
        line.push_str(&format!("  evd {e:.4}"));
    }
    line.push_str(&format!("  valid nll {:.4}", s.valid_nll));
    if let Some(r) = &s.routes {
        line.push_str(&format!(
            "  routes of {} held-out trips: jaccard {:.3}, match {:.3}",
            r.trips, r.route_jaccard, r.route_match
        ));
    }
    if let Some(b) = s.bellman_residual {
        line.push_str(&format!(
            "  bellman residual {:.2e} mean, {:.2e} max",
            b.mean, b.max
        ));
    }
    let per_epoch = fairl_experiments::bench::format_seconds(s.seconds_per_epoch);
    match s.wall_seconds {
        Some(wall) => line.push_str(&format!(
            "  {} in all ({per_epoch}/epoch)",
            fairl_experiments::bench::format_seconds(wall)
        )),
        None => line.push_str(&format!("  {per_epoch}/epoch")),
    }
    println!("{line}");
    for fallback in &s.fallbacks {
        println!("  fallback: {fallback}");
    }
    let mut folds = String::new();
    if s.cross_validation.is_some() {
        folds.push_str(", cross-validation.csv (the folds' held-out NLL per epoch)");
    }
    if s.consistency_choice.is_some() {
        folds.push_str(", consistency-choice.csv (each candidate's planned held-out NLL per fold)");
    }
    let members = if s.ensemble.is_some() {
        ", members/ (the ensemble's members after the first)"
    } else {
        ""
    };
    // The picture is a convenience: a run whose picture fails is still a finished run.
    let drawn = if draw {
        reward_plot::write(dir)
    } else if dir.join(reward_plot::FILE).is_file() {
        Ok(Drawn::Written(dir.join(reward_plot::FILE)))
    } else {
        Ok(Drawn::NoGrid)
    };
    let picture = match drawn {
        Ok(Drawn::Written(_)) => ", reward.svg (the learned reward beside the true one)",
        Ok(Drawn::NoGrid | Drawn::TooLarge(_)) => "",
        Err(e) => {
            eprintln!("fairl: warning: reward.svg not drawn: {e}");
            ""
        }
    };
    println!(
        "  {}: reward.csv (the learned reward of every state){picture}, metrics.csv (one row per epoch){folds}{members}, summary.json",
        dir.display()
    );
}

pub fn train(args: TrainArgs) -> anyhow::Result<ExitCode> {
    let prepared = run::prepare(&args.config, &args.overrides, args.data.as_deref())?;
    let out = args
        .out
        .unwrap_or_else(|| run::default_run_dir(&args.config));
    let mut progress = Progress::new(args.quiet);
    let summary = run::train(prepared, &out, args.force, &mut progress)?;
    print_summary(&out, &summary, true);
    Ok(ExitCode::SUCCESS)
}

pub fn resume(args: ResumeArgs) -> anyhow::Result<ExitCode> {
    let mut progress = Progress::new(args.quiet);
    match run::resume(&args.run_dir, &mut progress)? {
        Resumed::AlreadyFinished(s) => {
            println!(
                "{} has already finished; nothing to do",
                args.run_dir.display()
            );
            print_summary(&args.run_dir, &s, false);
        }
        Resumed::Finished(s) => print_summary(&args.run_dir, &s, true),
    }
    Ok(ExitCode::SUCCESS)
}

pub fn evaluate(args: EvaluateArgs) -> anyhow::Result<ExitCode> {
    let e = fairl_trainer::evaluate::evaluate(&args.run_dir, args.data.as_deref())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&e)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("data       {}", e.data);
    println!("states     {}", e.states);
    println!("pairs      {}", e.pairs);
    println!("nll        {:.6}", e.nll);
    if let Some(v) = e.valid_nll {
        println!("valid nll  {v:.6}");
    }
    match (e.pearson, e.evd) {
        (Some(p), Some(d)) => {
            println!("pearson    {p:.6}");
            println!("evd        {d:.6}");
        }
        _ => println!("pearson    - (the dataset has no reward.csv)"),
    }
    if let Some(r) = &e.routes {
        println!("held-out trips {} ({} unreached)", r.trips, r.unreached);
        println!("route jaccard  {:.6}", r.route_jaccard);
        println!("route match    {:.6}", r.route_match);
        println!("held-out nll   {:.6}", r.heldout_nll);
    }
    Ok(ExitCode::SUCCESS)
}
