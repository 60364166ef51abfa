//! `fairl sweep`: grids of experiments, resumable, in parallel (`--jobs`) or split across
//! machines (`--shard`, then `--collect`).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::sync::Mutex;
use std::time::Instant;

use crate::sweep_cluster::{self, describe, SlurmRequest};
use anyhow::{bail, Context};
use clap::Args;
use fairl_experiments::sweep::{self, CellState, Only, Planned, Shard, Sweep};
use fairl_trainer::error::TrainError;
use fairl_trainer::output::Summary;
use fairl_trainer::train::Silent;
use indicatif::ProgressBar;

use fairl_trainer::progress::Progress;

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// The sweep file (TOML): `base` (a config), a [grid] of overrides, optional [variants],
    /// [quick] and [[plot]] tables (see docs/sweeps-and-clusters.md).
    #[arg(long, required_unless_present_any = ["collect", "status"])]
    pub config: Option<PathBuf>,
    /// Output folder: a run directory per cell under DIR/cells, results.csv, results.md and the
    /// plots (default: runs/sweeps/<sweep name>). Rerunning into it skips finished cells and
    /// resumes interrupted ones.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Cells run at once, each in a child process with cores / N CPU threads.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub jobs: u32,
    /// Run only part I of N (cells whose index is I-1 modulo N), e.g. `--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT` in a job array `--array=1-N`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// The sweep's small variant (its [quick] table), for smoke tests.
    #[arg(long)]
    pub quick: bool,
    /// Print the cells and their state; run nothing.
    #[arg(long)]
    pub list: bool,
    /// Run and report only the cells whose results column FIELD (an axis field, e.g. `method` or
    /// `data.generate.trajectories`) has VALUE; repeat it for more values (any of them) or more
    /// fields (all of them), e.g. to rerun one row of a table. results.md names the restriction.
    #[arg(long, value_name = "FIELD=VALUE")]
    pub only: Vec<Only>,
    /// Merge the finished cells of these output folders (the shards of one sweep) into
    /// results.csv, results.md and plots, written to --out (default: the first folder).
    #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with_all = ["config", "shard", "list", "quick"])]
    pub collect: Vec<PathBuf>,
    /// Print every cell of the sweep in DIR as done (with its result), running, failed (with its
    /// error) or missing, then `complete` when every cell is done; exits with 1 while one is not
    /// (with --only: of those cells). Reads the folder alone; no scheduler is asked.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "collect", "shard", "list", "quick", "slurm"])]
    pub status: Option<PathBuf>,
    /// Submit the sweep to Slurm instead of running it: a job array whose task I runs --shard I/N
    /// into --out, and a collect job after it that writes the reports and fails while cells are
    /// missing. The scripts are kept in DIR/slurm/. Submitting again runs only the unfinished
    /// cells (see docs/sweeps-and-clusters.md).
    #[arg(long, requires = "config", conflicts_with_all = ["shard", "list", "collect", "cell", "jobs"])]
    pub slurm: bool,
    /// With --slurm: the partition both jobs run in (default: the cluster's default).
    #[arg(long, value_name = "P", requires = "slurm")]
    pub partition: Option<String>,
    /// With --slurm: the number of array tasks N (default: one per cell, at most 1000).
    #[arg(long, value_name = "N", requires = "slurm", value_parser = clap::value_parser!(u32).range(1..))]
    pub array_size: Option<u32>,
    /// With --slurm: one more #SBATCH option for both jobs, e.g. --sbatch-arg=--time=2:00:00 or
    /// --sbatch-arg=--cpus-per-task=4; repeat it for more.
    #[arg(
        long,
        value_name = "ARG",
        requires = "slurm",
        allow_hyphen_values = true
    )]
    pub sbatch_arg: Vec<String>,
    /// With --slurm: print the scripts and the sbatch commands; write and submit nothing.
    #[arg(long, requires = "slurm")]
    pub dry_run: bool,
    /// Write no reports after the cells (how --slurm's array tasks run: its collect job writes
    /// them once).
    #[arg(long, hide = true)]
    pub skip_reports: bool,
    /// Run only the cell with this folder name (how --jobs starts its child processes).
    #[arg(long, hide = true, requires = "config")]
    pub cell: Option<String>,
    /// The digest of the sweep file and base config that a parent (--jobs) or a submission
    /// (--slurm) read; this process refuses to run when its own reading differs.
    #[arg(long, hide = true, requires = "config")]
    pub source_digest: Option<String>,
}

fn default_out(sweep: &Sweep) -> PathBuf {
    let safe: String = sweep
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    PathBuf::from("runs").join("sweeps").join(safe)
}

pub fn run(args: SweepArgs) -> anyhow::Result<ExitCode> {
    if !args.collect.is_empty() {
        return collect(&args.collect, args.out.as_deref(), &args.only);
    }
    if let Some(dir) = &args.status {
        return sweep_cluster::status(dir, &args.only);
    }
    let file = args.config.as_deref().expect("clap requires --config");
    // A child of --jobs checks its own cell alone (its parent checked them all).
    let whole = match args.cell {
        Some(_) => Sweep::load_unchecked(file, args.quick)?,
        None => Sweep::load(file, args.quick)?,
    };
    // What this process read (children check that they read the same).
    let digest = digest_arg(&whole)?;
    let out = args.out.clone().unwrap_or_else(|| default_out(&whole));
    if let Some(expected) = &args.source_digest {
        if *expected != digest {
            bail!(
                "{} or its base config {} changed since this sweep started (or was submitted), \
                 so this would run another config than the one planned; restore them, or let the \
                 sweep finish and rerun it",
                file.display(),
                whole.base.display()
            );
        }
    }
    if let Some(slug) = &args.cell {
        return run_one(&whole, &out, slug);
    }
    // The manifest keeps the whole grid (other runs may share the folder); planning, running and
    // the reports see the cells of --only.
    let sweep = whole
        .restricted(&args.only)
        .map_err(|m| anyhow::anyhow!("{}: {m}", file.display()))?;
    let shard = args.shard.unwrap_or(Shard::ALL);
    let planned = sweep::plan(&sweep, &out, shard)?;
    if args.slurm {
        let request = SlurmRequest {
            config: file,
            quick: args.quick,
            partition: args.partition.clone(),
            array_size: args.array_size.map(|n| n as usize),
            sbatch_args: args.sbatch_arg.clone(),
            dry_run: args.dry_run,
        };
        return sweep_cluster::slurm(&request, &whole, &sweep, &planned, &out, &digest);
    }
    let count = |s: CellState| planned.iter().filter(|p| p.state == s).count();
    let (finished, interrupted, new) = (
        count(CellState::Finished),
        count(CellState::Interrupted),
        count(CellState::New),
    );
    let part = if shard == Shard::ALL {
        String::new()
    } else {
        format!(", shard {shard}: {}", planned.len())
    };
    let cells = if args.only.is_empty() {
        format!("{} cells", sweep.cells.len())
    } else {
        format!(
            "{} of {} cells (--only {})",
            sweep.cells.len(),
            whole.cells.len(),
            sweep.only.join(" --only ")
        )
    };
    println!(
        "sweep {}: {cells}{part}; {finished} finished, {interrupted} interrupted, {new} new; out {}",
        sweep.name,
        out.display()
    );
    if args.list {
        for p in &planned {
            println!(
                "{:>5}  {:<11}  {}",
                p.cell.index,
                p.state.as_str(),
                p.cell.slug
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    sweep::init_out(&whole, &out)?;
    let todo: Vec<&Planned> = planned
        .iter()
        .filter(|p| p.state != CellState::Finished)
        .collect();
    let failed = if args.jobs <= 1 {
        run_here(&sweep, &todo)
    } else {
        run_children(file, args.quick, &digest, &out, args.jobs as usize, &todo)?
    };
    if !args.skip_reports {
        // Another sweep may share the folder: whoever writes the reports last has read last.
        let reports = fairl_trainer::lock::wait_for(&out)?;
        let found = sweep::gather(&sweep, std::slice::from_ref(&out))?;
        report(&sweep, &found, &out)?;
        drop(reports);
    }
    if failed.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        let n = failed.len();
        let cells = if n == 1 { "cell" } else { "cells" };
        eprintln!("fairl: {n} {cells} failed (rerun the sweep to retry):");
        for (slug, e) in &failed {
            eprintln!("  {slug}: {e}");
        }
        Ok(ExitCode::from(1))
    }
}

/// Runs the cells one after another in this process.
fn run_here(sweep: &Sweep, todo: &[&Planned]) -> Vec<(String, String)> {
    let mut failed = Vec::new();
    for (i, p) in todo.iter().enumerate() {
        let started = Instant::now();
        // A progress bar per cell on a terminal; nothing per epoch in logs.
        let mut observer = if std::io::stdout().is_terminal() {
            Progress::Bar(ProgressBar::hidden())
        } else {
            Progress::Quiet
        };
        match sweep::run_cell(sweep, p, &mut observer) {
            Ok((state, s)) => println!(
                "[{:>3}/{}] {} {}  {}  ({:.1} s)",
                i + 1,
                todo.len(),
                verb(state),
                p.cell.slug,
                describe(&s),
                started.elapsed().as_secs_f64()
            ),
            Err(e @ TrainError::InUse { .. }) => {
                println!("[{:>3}/{}] skipped {}: {e}", i + 1, todo.len(), p.cell.slug)
            }
            Err(e) => {
                println!("[{:>3}/{}] FAILED {}: {e}", i + 1, todo.len(), p.cell.slug);
                failed.push((p.cell.slug.clone(), e.to_string()));
            }
        }
    }
    failed
}

/// [`Sweep::source_digest`] as the `--source-digest` argument of a child.
fn digest_arg(sweep: &Sweep) -> anyhow::Result<String> {
    Ok(format!("{:016x}", sweep.source_digest()?))
}

/// What happened to a cell found in `state`.
fn verb(state: CellState) -> &'static str {
    match state {
        CellState::New => "trained",
        CellState::Interrupted => "resumed",
        CellState::Finished => "found finished",
    }
}

/// The exit status of a `--cell` child whose cell another process holds (EX_TEMPFAIL).
const CELL_IN_USE: u8 = 75;

/// Runs the cells in up to `jobs` child processes of this binary at once. Child processes, not
/// threads: burn's seeding is process-global and `[backend] threads` applies once per process,
/// so only separate processes keep every cell's result independent of the others.
fn run_children(
    file: &Path,
    quick: bool,
    digest: &str,
    out: &Path,
    jobs: usize,
    todo: &[&Planned],
) -> anyhow::Result<Vec<(String, String)>> {
    let exe = std::env::current_exe().context("finding the fairl binary for --jobs")?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    // Rayon reads this when a process builds its pool (unless the config sets [backend] threads).
    // A cell's numbers did not depend on it in our checks (1 and 2 threads gave bit-identical
    // rewards); its timing does.
    let threads = (cores / jobs).max(1).to_string();
    let queue = Mutex::new(todo.iter().enumerate());
    let failed = Mutex::new(Vec::new());
    let total = todo.len();
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(total) {
            scope.spawn(|| loop {
                let Some((i, p)) = queue.lock().expect("queue").next() else {
                    break;
                };
                let started = Instant::now();
                let mut cmd = Command::new(&exe);
                cmd.arg("sweep")
                    .arg("--config")
                    .arg(file)
                    .arg("--out")
                    .arg(out)
                    .arg("--cell")
                    .arg(&p.cell.slug)
                    .arg("--source-digest")
                    .arg(digest)
                    .env("RAYON_NUM_THREADS", &threads)
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped());
                if quick {
                    cmd.arg("--quick");
                }
                let result = cmd.output();
                let summary = Summary::read(&p.dir.join(fairl_trainer::run::SUMMARY_FILE));
                match (result, summary) {
                    (Ok(o), _) if o.status.code() == Some(CELL_IN_USE.into()) => println!(
                        "[{:>3}/{total}] skipped {}: another process runs it",
                        i + 1,
                        p.cell.slug
                    ),
                    (Ok(o), Ok(s)) if o.status.success() => println!(
                        "[{:>3}/{total}] done {}  {}  ({:.1} s)",
                        i + 1,
                        p.cell.slug,
                        describe(&s),
                        started.elapsed().as_secs_f64()
                    ),
                    (result, _) => {
                        let why = match result {
                            Ok(o) => {
                                let e = String::from_utf8_lossy(&o.stderr);
                                let e = e.trim();
                                e.strip_prefix("fairl: error: ").unwrap_or(e).to_string()
                            }
                            Err(e) => e.to_string(),
                        };
                        println!("[{:>3}/{total}] FAILED {}: {why}", i + 1, p.cell.slug);
                        // The child records its errors; this covers one that died without.
                        let _ = sweep::failure::record_failure(&p.dir, &why);
                        failed
                            .lock()
                            .expect("failed")
                            .push((p.cell.slug.clone(), why));
                    }
                }
            });
        }
    });
    Ok(failed.into_inner().expect("failed"))
}

/// `--cell SLUG`: one cell in this process (a child of `--jobs`).
fn run_one(sweep: &Sweep, out: &Path, slug: &str) -> anyhow::Result<ExitCode> {
    let Some(cell) = sweep.cell(slug) else {
        bail!("the sweep {} has no cell {slug}", sweep.name);
    };
    sweep.check_cell(cell)?;
    let planned = sweep::plan_cell(sweep, out, cell)?;
    match sweep::run_cell(sweep, &planned, &mut Silent) {
        Ok((_, s)) => {
            println!("{slug}  {}", describe(&s));
            Ok(ExitCode::SUCCESS)
        }
        Err(e @ TrainError::InUse { .. }) => {
            eprintln!("fairl: {e}");
            Ok(ExitCode::from(CELL_IN_USE))
        }
        Err(e) => Err(e.into()),
    }
}

/// Writes the results of the finished cells to `out` and prints the summary table.
pub(crate) fn report(sweep: &Sweep, found: &sweep::Gathered, out: &Path) -> anyhow::Result<()> {
    let written = sweep::write_reports(sweep, &found.results, out)?;
    let md = sweep::results_markdown(sweep, &found.results);
    // The first table (one row per combination); the per-plot tables are in results.md.
    let first: String = md.split("\n## ").next().unwrap_or_default().to_string();
    println!("\n{}", first.trim_end());
    if !found.missing.is_empty() {
        println!(
            "\n{} of {} cells not finished yet.",
            found.missing.len(),
            sweep.cells.len()
        );
    }
    if !found.foreign.is_empty() {
        println!(
            "{} folders under {} are not cells of this sweep (ignored).",
            found.foreign.len(),
            out.join(sweep::CELLS_DIR).display()
        );
    }
    for (dir, e) in &found.unreadable {
        eprintln!("fairl: warning: {} is left out: {e}", dir.display());
    }
    let names: Vec<String> = written
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    println!("\nwrote {}: {}", out.display(), names.join(", "));
    Ok(())
}

/// `--collect DIR... [--only F=V]`.
fn collect(dirs: &[PathBuf], out: Option<&Path>, only: &[Only]) -> anyhow::Result<ExitCode> {
    let (mut sweep, mut found) = sweep::collect(dirs)?;
    if !only.is_empty() {
        sweep = sweep
            .restricted(only)
            .map_err(|m| anyhow::anyhow!("{}: {m}", dirs[0].display()))?;
        found = sweep::gather(&sweep, dirs)?;
    }
    let out = out.unwrap_or(&dirs[0]);
    println!(
        "sweep {}: {} of {} cells finished in {} folders",
        sweep.name,
        found.results.len(),
        sweep.cells.len(),
        dirs.len()
    );
    report(&sweep, &found, out)?;
    Ok(ExitCode::SUCCESS)
}
