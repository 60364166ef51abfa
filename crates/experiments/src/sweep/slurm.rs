//! `fairl sweep --slurm`: the batch scripts of a sweep on a Slurm cluster.
//!
//! fairl schedules nothing itself: it writes two scripts into `OUT/slurm/` and hands them to
//! `sbatch` ([`super::sbatch`]). Task I of the job array (`array.sbatch`) runs
//! `fairl sweep --shard I/N` into the shared output folder; the collect job (`collect.sbatch`),
//! which starts once every task has ended (`--dependency=afterany`), writes `results.csv`,
//! `results.md` and the plots, then runs `fairl sweep --status`, which fails the job, naming the
//! cells, while any cell is not done. Resubmitting submits only the tasks whose shards still
//! have unfinished cells; inside a task, finished cells are skipped and interrupted ones resume
//! from their checkpoints, as in any rerun of a sweep.
//!
//! The scripts name the `fairl` binary, the sweep file and the output folder by absolute path,
//! so every node must see them at the same paths (a shared file system), as it must for any
//! job array.

use std::path::{Path, PathBuf};

use super::cells::{CellState, Planned};
use super::shard::Shard;
use super::spec::Sweep;
use fairl_trainer::error::TrainError;

/// The folder of the scripts, the logs and the submission record inside an output folder.
pub const SLURM_DIR: &str = "slurm";
/// The job array's script in [`SLURM_DIR`].
pub const ARRAY_SCRIPT: &str = "array.sbatch";
/// The collect job's script in [`SLURM_DIR`].
pub const COLLECT_SCRIPT: &str = "collect.sbatch";
/// The tasks' and the collect job's output, `OUT/slurm/logs/`.
pub const LOGS_DIR: &str = "logs";
/// The most tasks one array gets by default: Slurm's default `MaxArraySize` is 1001, which
/// allows the indices 1 to 1000. `--array-size` asks for more (or fewer).
pub const DEFAULT_MAX_TASKS: usize = 1000;

/// What `--slurm` takes besides the sweep: `--partition`, `--array-size`, `--sbatch-arg`.
#[derive(Debug, Clone, Default)]
pub struct SlurmOptions {
    /// `#SBATCH --partition=P`; Slurm's default partition when `None`.
    pub partition: Option<String>,
    /// The number of array tasks N (each runs shard I/N); at most the number of cells.
    pub array_size: Option<usize>,
    /// More `#SBATCH` lines, e.g. `--time=2:00:00`, `--mem=4G`, `--cpus-per-task=2`, for both
    /// jobs.
    pub sbatch_args: Vec<String>,
}

/// The `fairl sweep` command line the jobs run, all paths absolute.
#[derive(Debug, Clone)]
pub struct JobCommand {
    /// The `fairl` binary.
    pub fairl: PathBuf,
    /// The sweep file.
    pub config: PathBuf,
    /// The output folder, shared by every task.
    pub out: PathBuf,
    /// The folder the jobs start in (where `fairl sweep --slurm` ran).
    pub workdir: PathBuf,
    /// `--quick`.
    pub quick: bool,
    /// The `--only FIELD=VALUE` arguments.
    pub only: Vec<String>,
    /// The digest of the sweep file and its base config at submission
    /// ([`Sweep::source_digest`], in hex): a task refuses to run when they have changed since.
    pub digest: String,
}

/// The two scripts of a submission.
#[derive(Debug, Clone)]
pub struct Scripts {
    /// The number of array tasks N.
    pub tasks: usize,
    /// `array.sbatch`.
    pub array: String,
    /// `collect.sbatch`.
    pub collect: String,
}

/// The number of array tasks for `cells` cells: `requested`, or one cell per task up to
/// [`DEFAULT_MAX_TASKS`], never more than the cells (a task without cells is wasted) and at
/// least one.
pub fn task_count(cells: usize, requested: Option<usize>) -> usize {
    requested.unwrap_or(DEFAULT_MAX_TASKS).min(cells).max(1)
}

/// The tasks (1-based shard indices of `tasks` parts) whose shard has a cell of `planned` that
/// is not finished: what a (re)submission runs.
pub fn pending_tasks(planned: &[Planned<'_>], tasks: usize) -> Vec<usize> {
    (1..=tasks)
        .filter(|&index| {
            let shard = Shard {
                index,
                count: tasks,
            };
            planned
                .iter()
                .any(|p| shard.contains(p.cell.index) && p.state != CellState::Finished)
        })
        .collect()
}

/// `--array`'s value for the task indices `tasks` (ascending): runs become ranges, `1-4,7,9-10`.
pub fn array_spec(tasks: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < tasks.len() {
        let start = tasks[i];
        let mut end = start;
        while i + 1 < tasks.len() && tasks[i + 1] == end + 1 {
            i += 1;
            end = tasks[i];
        }
        parts.push(if start == end {
            start.to_string()
        } else {
            format!("{start}-{end}")
        });
        i += 1;
    }
    parts.join(",")
}

/// Checks `--sbatch-arg` values and `--partition`: each becomes one `#SBATCH` line, so it must
/// be one option (starting with `-`) on one line; the options fairl sets itself are refused.
pub fn check_options(options: &SlurmOptions) -> Result<(), TrainError> {
    let bad =
        |arg: &str, why: &str| Err(TrainError::Invalid(format!("--sbatch-arg `{arg}`: {why}")));
    for arg in &options.sbatch_args {
        if !arg.starts_with('-') {
            return bad(
                arg,
                "is not an sbatch option (write it as --sbatch-arg=--time=1:00:00)",
            );
        }
        if arg.contains('\n') || arg.contains('\r') {
            return bad(arg, "spans lines; give one option per --sbatch-arg");
        }
        let name = arg.split(['=', ' ']).next().unwrap_or(arg);
        let own = [
            ("--array", "-a", "--array-size"),
            ("--dependency", "-d", "resubmission"),
            ("--output", "-o", "OUT/slurm/logs"),
            ("--error", "-e", "OUT/slurm/logs"),
            ("--partition", "-p", "--partition"),
            ("--job-name", "-J", "the sweep's name"),
        ];
        for (long, short, instead) in own {
            // `-p debug` and `-pdebug` alike.
            if name == long || (!name.starts_with("--") && name.starts_with(short)) {
                return bad(
                    arg,
                    &format!("fairl sets {long} itself (through {instead})"),
                );
            }
        }
    }
    if let Some(p) = &options.partition {
        if p.is_empty() || p.chars().any(char::is_whitespace) {
            return Err(TrainError::Invalid(format!(
                "--partition `{p}`: a partition name has no spaces (sinfo lists them)"
            )));
        }
    }
    Ok(())
}

/// `s` as one word of a POSIX shell command line (single-quoted where needed).
pub fn shell_word(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=+,:@%".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

fn path_word(p: &Path) -> String {
    shell_word(&p.to_string_lossy())
}

/// A job name Slurm shows in `squeue`: `fairl-<sweep name>`, letters, digits, `-`, `_`, `.`.
fn job_name(sweep: &Sweep) -> String {
    let name: String = sweep
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("fairl-{name}")
}

/// The `#SBATCH` lines both jobs share, after the job's own.
fn common_directives(options: &SlurmOptions) -> String {
    let mut lines = String::new();
    if let Some(p) = &options.partition {
        lines.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    for arg in &options.sbatch_args {
        lines.push_str(&format!("#SBATCH {arg}\n"));
    }
    lines
}

/// The lines that start both scripts' commands: strict mode, the start folder, the binary and
/// `FAIRL_NICE` (when set, the commands run under `nice -n $FAIRL_NICE`, e.g. so that a CI
/// machine's other work keeps its priority).
fn prologue(cmd: &JobCommand) -> String {
    format!(
        "set -euo pipefail\n\
         cd {workdir}\n\
         fairl={fairl}\n\
         run=()\n\
         if [ -n \"${{FAIRL_NICE:-}}\" ]; then run=(nice -n \"$FAIRL_NICE\"); fi\n",
        workdir = path_word(&cmd.workdir),
        fairl = path_word(&cmd.fairl),
    )
}

/// `--quick` and the `--only` arguments, as they follow the command.
fn selection(cmd: &JobCommand) -> String {
    let mut words = String::new();
    if cmd.quick {
        words.push_str(" --quick");
    }
    for o in &cmd.only {
        words.push_str(&format!(" --only {}", shell_word(o)));
    }
    words
}

/// The job array's and the collect job's scripts for `sweep`, split into `tasks` shards.
pub fn scripts(sweep: &Sweep, cmd: &JobCommand, options: &SlurmOptions, tasks: usize) -> Scripts {
    let logs = cmd.out.join(SLURM_DIR).join(LOGS_DIR);
    let out = path_word(&cmd.out);
    let config = path_word(&cmd.config);
    let name = job_name(sweep);
    let cells = sweep.cells.len();
    let array = format!(
        "#!/bin/bash\n\
         # Written by `fairl sweep --slurm` for the sweep {sweep_name} ({cells} cells): task I of\n\
         # this array runs shard I/{tasks} of the cells into {out_text}. `fairl sweep --slurm`\n\
         # again submits only the tasks whose shards have unfinished cells; by hand,\n\
         # `sbatch {script}` runs every task (finished cells are skipped).\n\
         #SBATCH --job-name={name}\n\
         #SBATCH --array=1-{tasks}\n\
         #SBATCH --output={logs_word}/%A_%a.out\n\
         {common}\
         {prologue}\
         # One CPU thread per CPU Slurm gave the task (a cell's result does not depend on it).\n\
         export RAYON_NUM_THREADS=\"${{RAYON_NUM_THREADS:-${{SLURM_CPUS_PER_TASK:-1}}}}\"\n\
         exec \"${{run[@]}}\" \"$fairl\" sweep --config {config} --out {out}{selection} \\\n  \
         --shard \"$SLURM_ARRAY_TASK_ID/{tasks}\" --source-digest {digest} --skip-reports\n",
        sweep_name = sweep.name,
        out_text = cmd.out.display(),
        script = cmd.out.join(SLURM_DIR).join(ARRAY_SCRIPT).display(),
        logs_word = path_word(&logs),
        common = common_directives(options),
        prologue = prologue(cmd),
        selection = selection(cmd),
        digest = cmd.digest,
    );
    let only: String = cmd
        .only
        .iter()
        .map(|o| format!(" --only {}", shell_word(o)))
        .collect();
    let collect = format!(
        "#!/bin/bash\n\
         # Written by `fairl sweep --slurm` for the sweep {sweep_name}: once every task of the\n\
         # array has ended, writes results.csv, results.md and the plots of the finished cells\n\
         # into {out_text}, then fails (naming them) while any cell is not done.\n\
         #SBATCH --job-name={name}-collect\n\
         #SBATCH --output={logs_word}/%j-collect.out\n\
         #SBATCH --ntasks=1\n\
         {common}\
         {prologue}\
         \"${{run[@]}}\" \"$fairl\" sweep --collect {out} --out {out}{only}\n\
         exec \"${{run[@]}}\" \"$fairl\" sweep --status {out}{only}\n",
        sweep_name = sweep.name,
        out_text = cmd.out.display(),
        logs_word = path_word(&logs),
        common = common_directives(options),
        prologue = prologue(cmd),
    );
    Scripts {
        tasks,
        array,
        collect,
    }
}
