//! `sweep::slurm` through the library: how many tasks, which tasks a (re)submission runs, the
//! `--array` value, the options refused, and what the scripts hold. (tests/sweep_status.rs runs
//! the scripts; tests/slurm.rs submits them to a real Slurm.)

use std::fs;
use std::path::PathBuf;

use fairl_experiments::sweep::slurm::{
    array_spec, check_options, pending_tasks, scripts, shell_word, task_count, JobCommand,
    SlurmOptions,
};
use fairl_experiments::sweep::{self, CellState, Shard, Sweep};

const BASE: &str = r#"
[data.generate]
env = "objectworld"
grid = 5
objects = 4
trajectories = 6
length = 5
seed = 1

[model]
kind = "linear"

[train]
epochs = 3
seed = 0
"#;

const SWEEP: &str = r#"
base = "base.toml"
name = "seven seeds"

[grid]
"train.seed" = [0, 1, 2, 3, 4, 5, 6]
"#;

fn sweep() -> (tempfile::TempDir, Sweep) {
    let tmp = tempfile::tempdir().unwrap();
    fs::write(tmp.path().join("base.toml"), BASE).unwrap();
    let file = tmp.path().join("sweep.toml");
    fs::write(&file, SWEEP).unwrap();
    let sweep = Sweep::load(&file, false).unwrap();
    (tmp, sweep)
}

#[test]
fn tasks_default_to_one_per_cell_and_never_exceed_the_cells() {
    assert_eq!(task_count(7, None), 7);
    assert_eq!(task_count(9600, None), 1000);
    assert_eq!(task_count(7, Some(3)), 3);
    assert_eq!(task_count(7, Some(50)), 7);
    assert_eq!(task_count(0, None), 1);
}

#[test]
fn array_spec_joins_runs_into_ranges() {
    assert_eq!(array_spec(&[1, 2, 3, 4]), "1-4");
    assert_eq!(array_spec(&[1, 2, 3, 4, 7, 9, 10]), "1-4,7,9-10");
    assert_eq!(array_spec(&[5]), "5");
    assert_eq!(array_spec(&[]), "");
}

#[test]
fn a_resubmission_runs_the_tasks_whose_shards_have_unfinished_cells() {
    let (tmp, sweep) = sweep();
    let out = tmp.path().join("out");
    let all = sweep::plan(&sweep, &out, Shard::ALL).unwrap();
    assert_eq!(pending_tasks(&all, 3), [1, 2, 3]);
    // Mark the cells of shard 2 of 3 (indices 1 and 4) finished, as their summaries would.
    let mut planned = all.clone();
    for p in &mut planned {
        if p.cell.index % 3 == 1 {
            p.state = CellState::Finished;
        }
    }
    assert_eq!(pending_tasks(&planned, 3), [1, 3]);
    for p in &mut planned {
        p.state = CellState::Finished;
    }
    assert!(pending_tasks(&planned, 3).is_empty());
    // An interrupted cell counts as unfinished.
    planned[6].state = CellState::Interrupted;
    assert_eq!(pending_tasks(&planned, 3), [1]);
}

#[test]
fn options_that_fairl_sets_itself_are_refused() {
    let with = |arg: &str| SlurmOptions {
        sbatch_args: vec![arg.to_string()],
        ..SlurmOptions::default()
    };
    for (arg, says) in [
        ("--array=1-3", "fairl sets --array itself"),
        ("-a 1-3", "fairl sets --array itself"),
        ("--dependency=afterok:1", "fairl sets --dependency itself"),
        ("-pdebug", "fairl sets --partition itself"),
        ("--output=x.out", "fairl sets --output itself"),
        ("time=1:00:00", "is not an sbatch option"),
        ("--time=1\n#SBATCH --mem=1G", "spans lines"),
    ] {
        let e = check_options(&with(arg)).unwrap_err().to_string();
        assert!(e.contains(says), "{arg}: {e}");
    }
    for ok in [
        "--time=1:00:00",
        "--mem=4G",
        "-A project",
        "--cpus-per-task=2",
        "--export=ALL",
    ] {
        check_options(&with(ok)).unwrap_or_else(|e| panic!("{ok}: {e}"));
    }
    let spaced = SlurmOptions {
        partition: Some("two words".into()),
        ..SlurmOptions::default()
    };
    assert!(check_options(&spaced).is_err());
}

#[test]
fn shell_words_are_quoted_where_needed() {
    assert_eq!(shell_word("/shared/out-1"), "/shared/out-1");
    assert_eq!(shell_word("a b"), "'a b'");
    assert_eq!(shell_word("it's"), r"'it'\''s'");
    assert_eq!(shell_word("method=maxent"), "method=maxent");
    assert_eq!(shell_word(""), "''");
}

#[test]
fn the_scripts_run_shard_i_of_n_and_collect_then_check_the_status() {
    let (tmp, sweep) = sweep();
    let out = tmp.path().join("out dir");
    let cmd = JobCommand {
        fairl: PathBuf::from("/opt/fairl/bin/fairl"),
        config: tmp.path().join("sweep.toml"),
        out: out.clone(),
        workdir: tmp.path().to_path_buf(),
        quick: true,
        only: vec!["train.seed=3".into()],
        digest: "00ff".into(),
    };
    let options = SlurmOptions {
        partition: Some("short".into()),
        array_size: Some(3),
        sbatch_args: vec!["--time=0:10:00".into()],
    };
    let s = scripts(&sweep, &cmd, &options, 3);
    assert_eq!(s.tasks, 3);
    let quoted_out = format!("'{}'", out.display());
    for expected in [
        "#!/bin/bash\n",
        "#SBATCH --job-name=fairl-seven_seeds\n",
        "#SBATCH --array=1-3\n",
        "#SBATCH --partition=short\n",
        "#SBATCH --time=0:10:00\n",
        "fairl=/opt/fairl/bin/fairl\n",
        "--shard \"$SLURM_ARRAY_TASK_ID/3\" --source-digest 00ff --skip-reports",
        " --quick --only train.seed=3",
        "FAIRL_NICE",
    ] {
        assert!(
            s.array.contains(expected),
            "no `{expected}` in:\n{}",
            s.array
        );
    }
    assert!(
        s.array.contains(&format!("--out {quoted_out}")),
        "{}",
        s.array
    );
    assert!(
        s.array.contains(&format!(
            "#SBATCH --output='{}/slurm/logs'/%A_%a.out",
            out.display()
        )),
        "{}",
        s.array
    );
    for expected in [
        format!("sweep --collect {quoted_out} --out {quoted_out} --only train.seed=3\n"),
        format!(
            "exec \"${{run[@]}}\" \"$fairl\" sweep --status {quoted_out} --only train.seed=3\n"
        ),
        "#SBATCH --partition=short\n".to_string(),
    ] {
        assert!(
            s.collect.contains(&expected),
            "no `{expected}` in:\n{}",
            s.collect
        );
    }
    assert!(!s.collect.contains("--array"), "{}", s.collect);
}
