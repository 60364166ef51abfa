//! `fairl sweep --slurm` (submit a sweep to Slurm) and `fairl sweep --status DIR` (where its
//! cells stand); the scripts and the states are fairl-experiments' `sweep::slurm`,
//! `sweep::sbatch` and `sweep::status`.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{bail, Context};
use fairl_experiments::sweep::sbatch::{self, Submission};
use fairl_experiments::sweep::slurm::{self, JobCommand, SlurmOptions};
use fairl_experiments::sweep::{self, CellStatus, Only, Planned, Sweep};

use fairl_trainer::output::Summary;

/// The one-line result of a cell.
pub fn describe(s: &Summary) -> String {
    let mut line = String::new();
    if let Some(p) = s.pearson {
        line.push_str(&format!("pearson {p:.3}  "));
    }
    if let Some(e) = s.evd {
        line.push_str(&format!("evd {e:.3}  "));
    }
    line.push_str(&format!(
        "{} epochs  {}/epoch",
        s.epochs,
        fairl_experiments::bench::format_seconds(s.seconds_per_epoch)
    ));
    line
}

/// What `--slurm` was given besides the sweep.
pub struct SlurmRequest<'a> {
    /// `--config`.
    pub config: &'a Path,
    /// `--quick`.
    pub quick: bool,
    /// `--partition`.
    pub partition: Option<String>,
    /// `--array-size`.
    pub array_size: Option<usize>,
    /// `--sbatch-arg`s.
    pub sbatch_args: Vec<String>,
    /// `--dry-run`.
    pub dry_run: bool,
}

/// The first cells named in messages about unfinished cells; `--status` lists them all.
const NAMED: usize = 20;

/// `--slurm`: writes `OUT/slurm/{array,collect}.sbatch` and submits the tasks whose shards have
/// unfinished cells, then the collect job after them (`--dry-run`: prints them instead).
pub fn slurm(
    args: &SlurmRequest,
    whole: &Sweep,
    sweep: &Sweep,
    planned: &[Planned],
    out: &Path,
    digest: &str,
) -> anyhow::Result<ExitCode> {
    let options = SlurmOptions {
        partition: args.partition.clone(),
        array_size: args.array_size,
        sbatch_args: args.sbatch_args.clone(),
    };
    slurm::check_options(&options)?;
    let file = args.config;
    let absolute = |p: &Path| {
        std::path::absolute(p).with_context(|| format!("making {} absolute", p.display()))
    };
    let out = absolute(out)?;
    let command = JobCommand {
        fairl: std::env::current_exe().context("finding the fairl binary for the job scripts")?,
        config: absolute(file)?,
        out: out.clone(),
        workdir: std::env::current_dir().context("reading the current folder")?,
        quick: args.quick,
        only: sweep.only.clone(),
        digest: digest.to_string(),
    };
    let tasks = slurm::task_count(sweep.cells.len(), options.array_size);
    if let Some(n) = options.array_size {
        if n > tasks {
            println!(
                "--array-size {n}: the sweep has {} cells, so {tasks} tasks",
                sweep.cells.len()
            );
        }
    }
    let scripts = slurm::scripts(sweep, &command, &options, tasks);
    let pending = slurm::pending_tasks(planned, tasks);
    let unfinished = planned
        .iter()
        .filter(|p| p.state != sweep::CellState::Finished)
        .count();
    if args.dry_run {
        let (array, collect) = sbatch::script_paths(&out);
        println!(
            "# {} (not written: --dry-run)\n{}",
            array.display(),
            scripts.array
        );
        println!(
            "# {} (not written: --dry-run)\n{}",
            collect.display(),
            scripts.collect
        );
        println!(
            "# {unfinished} unfinished cells in {} of {tasks} tasks; the commands:",
            pending.len()
        );
        for line in sbatch::sbatch_lines(&out, &pending) {
            println!("{line}");
        }
        return Ok(ExitCode::SUCCESS);
    }
    let active = sbatch::active_jobs(&out)?;
    if !active.is_empty() {
        let ids = active.join(",");
        bail!(
            "jobs {ids} of an earlier submission into {} are still queued or running; wait for \
             them (squeue -j {ids}) or cancel them (scancel {ids}), then submit again: it runs \
             only the cells they did not finish",
            out.display()
        );
    }
    sweep::init_out(whole, &out)?;
    sbatch::write_scripts(&out, &scripts)?;
    let submission = sbatch::submit(&out, &pending)?;
    print_submission(sweep, &out, tasks, unfinished, &submission);
    Ok(ExitCode::SUCCESS)
}

fn print_submission(sweep: &Sweep, out: &Path, tasks: usize, unfinished: usize, s: &Submission) {
    let slurm_dir = out.join(slurm::SLURM_DIR);
    match &s.array {
        Some(id) => println!(
            "submitted job array {id}: tasks {} of {tasks} (task I runs shard I/{tasks}), for \
             {unfinished} of {} cells",
            slurm::array_spec(&s.tasks),
            sweep.cells.len()
        ),
        None => println!(
            "every cell of {} is finished: no tasks submitted",
            sweep.name
        ),
    }
    let after = if s.array.is_some() {
        " once every task has ended"
    } else {
        ""
    };
    println!(
        "submitted collect job {}: writes results.csv, results.md and the plots{after}, and fails while a cell is missing",
        s.collect
    );
    let jobs = s.job_list();
    println!("follow:  squeue -j {jobs}");
    println!("after:   sacct -j {jobs} --format=JobID,JobName,State,ExitCode,Elapsed");
    println!("cells:   fairl sweep --status {}", out.display());
    println!(
        "scripts: {} (logs in {})",
        slurm_dir.display(),
        slurm_dir.join(slurm::LOGS_DIR).display()
    );
}

/// `--status DIR`: every cell's state, a summary line, and `complete` (exit 0) or the
/// unfinished cells (exit 1).
pub fn status(dir: &Path, only: &[Only]) -> anyhow::Result<ExitCode> {
    let found = sweep::sweep_status(dir, only)?;
    let cells = &found.cells;
    println!(
        "sweep {}: {} cells in {}: {} done, {} running, {} failed, {} missing",
        found.sweep.name,
        cells.len(),
        dir.display(),
        found.count("done"),
        found.count("running"),
        found.count("failed"),
        found.count("missing")
    );
    for c in cells {
        let detail = match &c.status {
            CellStatus::Done(s) => describe(s),
            CellStatus::Running { pid } if pid.is_empty() => "by another fairl process".into(),
            CellStatus::Running { pid } => format!("by fairl process {pid}"),
            CellStatus::Failed { error, host } => match host {
                Some(h) => format!("{error} (on {h})"),
                None => error.clone(),
            },
            CellStatus::Missing { interrupted: true } => {
                "interrupted; resumes from its newest checkpoint".into()
            }
            CellStatus::Missing { interrupted: false } => "not started".into(),
        };
        println!("{:<8} {}  {detail}", c.status.as_str(), c.slug);
    }
    if found.complete() {
        println!("complete");
        return Ok(ExitCode::SUCCESS);
    }
    let unfinished = found.unfinished();
    let mut named = unfinished[..unfinished.len().min(NAMED)].join(", ");
    if unfinished.len() > NAMED {
        named.push_str(&format!(", and {} more", unfinished.len() - NAMED));
    }
    println!(
        "not complete: {} of {} cells not done: {named}",
        unfinished.len(),
        cells.len()
    );
    let submissions = sbatch::submissions(dir).unwrap_or_default();
    if let Some(last) = submissions.last() {
        println!(
            "the last Slurm submission: jobs {} (sacct -j {} for how its tasks ended; logs in {}); \
             submitting the same `fairl sweep --slurm` again runs the unfinished cells",
            last.job_list(),
            last.job_list(),
            dir.join(slurm::SLURM_DIR).join(slurm::LOGS_DIR).display()
        );
    } else {
        println!("running the sweep again into this folder runs the unfinished cells");
    }
    Ok(ExitCode::from(1))
}
