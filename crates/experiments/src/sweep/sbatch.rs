//! Handing a sweep's scripts ([`super::slurm`]) to Slurm: `sbatch` submits them, `squeue` tells
//! whether an earlier submission is still in the queue, and `OUT/slurm/jobs.tsv` records every
//! submission (time, array job, its tasks, collect job) for `--status` and for people.

use std::fs::{self, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use super::slurm::{array_spec, Scripts, ARRAY_SCRIPT, COLLECT_SCRIPT, LOGS_DIR, SLURM_DIR};
use fairl_trainer::error::TrainError;
use fairl_trainer::output::write_atomic;

/// The submission record in [`SLURM_DIR`]: one tab-separated line per submission.
pub const JOBS_FILE: &str = "jobs.tsv";

/// One submission: the array job (none when every shard was finished) and the collect job.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Submission {
    /// The array's job id, when tasks were submitted.
    pub array: Option<String>,
    /// The tasks submitted (shard indices).
    pub tasks: Vec<usize>,
    /// The collect job's id.
    pub collect: String,
}

impl Submission {
    /// The job ids, comma-separated, as `squeue -j` and `sacct -j` take them.
    pub fn job_list(&self) -> String {
        match &self.array {
            Some(a) => format!("{a},{}", self.collect),
            None => self.collect.clone(),
        }
    }
}

/// `OUT/slurm/array.sbatch` and `OUT/slurm/collect.sbatch`.
pub fn script_paths(out: &Path) -> (PathBuf, PathBuf) {
    let dir = out.join(SLURM_DIR);
    (dir.join(ARRAY_SCRIPT), dir.join(COLLECT_SCRIPT))
}

/// Writes the scripts (executable) and creates the logs folder, which Slurm does not create.
pub fn write_scripts(out: &Path, scripts: &Scripts) -> Result<(PathBuf, PathBuf), TrainError> {
    let logs = out.join(SLURM_DIR).join(LOGS_DIR);
    fs::create_dir_all(&logs).map_err(|e| TrainError::io(&logs, e))?;
    let (array, collect) = script_paths(out);
    for (path, text) in [(&array, &scripts.array), (&collect, &scripts.collect)] {
        write_atomic(path, text.as_bytes())?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            fs::set_permissions(path, fs::Permissions::from_mode(0o755))
                .map_err(|e| TrainError::io(path, e))?;
        }
    }
    Ok((array, collect))
}

/// The `sbatch` command lines a submission of `tasks` runs (`COLLECT_ID` stands for the id the
/// first one prints), for `--dry-run` and for the error of a failed submission.
pub fn sbatch_lines(out: &Path, tasks: &[usize]) -> Vec<String> {
    let (array, collect) = script_paths(out);
    let mut lines = Vec::new();
    if !tasks.is_empty() {
        lines.push(format!(
            "sbatch --parsable --array={} {}",
            array_spec(tasks),
            array.display()
        ));
        lines.push(format!(
            "sbatch --parsable --dependency=afterany:ARRAY_ID {}",
            collect.display()
        ));
    } else {
        lines.push(format!("sbatch --parsable {}", collect.display()));
    }
    lines
}

/// Runs `program args`, returning its standard output; [`TrainError::Scheduler`] when it cannot
/// be started or fails.
fn run(program: &str, args: &[String]) -> Result<String, TrainError> {
    let line = std::iter::once(program.to_string())
        .chain(args.iter().cloned())
        .collect::<Vec<_>>()
        .join(" ");
    let output = Command::new(program).args(args).output().map_err(|e| {
        let message = if e.kind() == std::io::ErrorKind::NotFound {
            format!(
                "{program} is not on PATH; --slurm submits through Slurm: run it where Slurm's \
                 commands are (a cluster's login node, or after `scripts/slurm/local-cluster.sh up` \
                 here), or add --dry-run to see the scripts"
            )
        } else {
            e.to_string()
        };
        TrainError::Scheduler {
            command: line.clone(),
            message,
        }
    })?;
    if !output.status.success() {
        let stderr = String::from_utf8_lossy(&output.stderr);
        return Err(TrainError::Scheduler {
            command: line,
            message: format!("failed ({}): {}", output.status, stderr.trim()),
        });
    }
    Ok(String::from_utf8_lossy(&output.stdout).into_owned())
}

/// `sbatch --parsable ARGS`: the job id it prints (`ID` or `ID;CLUSTER`).
fn sbatch(args: Vec<String>) -> Result<String, TrainError> {
    let mut full = vec!["--parsable".to_string()];
    full.extend(args);
    let printed = run("sbatch", &full)?;
    let id = printed.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(TrainError::Scheduler {
            command: format!("sbatch {}", full.join(" ")),
            message: format!("printed `{}`, not a job id", printed.trim()),
        });
    }
    Ok(id)
}

/// Submits the array's `tasks` (none: the collect job alone), then the collect job after them
/// (`afterany`: it runs when every task has ended, however), and records the submission.
pub fn submit(out: &Path, tasks: &[usize]) -> Result<Submission, TrainError> {
    let (array_path, collect_path) = script_paths(out);
    let array = if tasks.is_empty() {
        None
    } else {
        Some(sbatch(vec![
            format!("--array={}", array_spec(tasks)),
            array_path.to_string_lossy().into_owned(),
        ])?)
    };
    let mut collect_args = Vec::new();
    if let Some(id) = &array {
        collect_args.push(format!("--dependency=afterany:{id}"));
    }
    collect_args.push(collect_path.to_string_lossy().into_owned());
    let collect = match sbatch(collect_args) {
        Ok(id) => id,
        Err(e) => {
            if let Some(id) = &array {
                // Without its collect job the array would run unreported: take it back.
                let _ = run("scancel", std::slice::from_ref(id));
            }
            return Err(e);
        }
    };
    let submission = Submission {
        array,
        tasks: tasks.to_vec(),
        collect,
    };
    record(out, &submission)?;
    Ok(submission)
}

fn record(out: &Path, s: &Submission) -> Result<(), TrainError> {
    let path = out.join(SLURM_DIR).join(JOBS_FILE);
    let new = !path.is_file();
    let mut file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .map_err(|e| TrainError::io(&path, e))?;
    let when = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut text = String::new();
    if new {
        text.push_str("unix_time\tarray_job\ttasks\tcollect_job\n");
    }
    text.push_str(&format!(
        "{when}\t{}\t{}\t{}\n",
        s.array.as_deref().unwrap_or("-"),
        if s.tasks.is_empty() {
            "-".to_string()
        } else {
            array_spec(&s.tasks)
        },
        s.collect
    ));
    file.write_all(text.as_bytes())
        .map_err(|e| TrainError::io(&path, e))
}

/// The submissions recorded in `OUT/slurm/jobs.tsv`, oldest first (none without the file).
pub fn submissions(out: &Path) -> Result<Vec<Submission>, TrainError> {
    let path = out.join(SLURM_DIR).join(JOBS_FILE);
    let text = match fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(TrainError::io(&path, e)),
    };
    let mut found = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let fields: Vec<&str> = line.split('\t').collect();
        let [_, array, tasks, collect] = fields[..] else {
            return Err(TrainError::Invalid(format!(
                "{}:{}: not `time, array job, tasks, collect job` separated by tabs; \
                 remove the line (it only records submissions)",
                path.display(),
                i + 1
            )));
        };
        found.push(Submission {
            array: (array != "-").then(|| array.to_string()),
            tasks: parse_spec(tasks),
            collect: collect.to_string(),
        });
    }
    Ok(found)
}

/// The indices of an `--array` value written by [`array_spec`] (`1-4,7`).
fn parse_spec(spec: &str) -> Vec<usize> {
    let mut out = Vec::new();
    for part in spec.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    out.extend(a..=b);
                }
            }
            None => out.extend(part.parse::<usize>().ok()),
        }
    }
    out
}

/// The job ids of earlier submissions into `out` that Slurm still has queued or running
/// (`squeue`); empty when there are none, or when `squeue` is not installed.
pub fn active_jobs(out: &Path) -> Result<Vec<String>, TrainError> {
    let recorded = submissions(out)?;
    if recorded.is_empty() {
        return Ok(Vec::new());
    }
    let args = vec!["-h".to_string(), "-o".to_string(), "%F %A".to_string()];
    let listing = match run("squeue", &args) {
        Ok(l) => l,
        Err(TrainError::Scheduler { message, .. }) if message.contains("not on PATH") => {
            return Ok(Vec::new())
        }
        Err(e) => return Err(e),
    };
    let queued: Vec<&str> = listing.split_whitespace().collect();
    let mut active = Vec::new();
    for s in &recorded {
        for id in s.array.iter().chain(std::iter::once(&s.collect)) {
            if queued.contains(&id.as_str()) && !active.contains(id) {
                active.push(id.clone());
            }
        }
    }
    Ok(active)
}
