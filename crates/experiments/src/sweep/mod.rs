//! Sweeps: grids of experiments over any config keys, each cell an ordinary run directory.
//!
//! A sweep file names a base config and a `[grid]` of overrides; [`Sweep::load`] expands the
//! cartesian product (in the order the keys are written, first key outermost) and validates every
//! cell's config before anything runs. [`plan`] finds each cell's state in an output folder,
//! [`run_cell`] trains, resumes or skips one, and [`write_reports`] writes `results.csv`,
//! `results.md` and the SVG plots of the finished ones.
//!
//! ```text
//! OUT/sweep.json             the expanded sweep (the manifest `--collect` reads)
//! OUT/cells/<slug>/          one run directory per cell, plus cell.json (its overrides)
//! OUT/results.csv            one row per finished cell
//! OUT/results.md             mean ± sd over the seed axes, and one table per plot
//! OUT/<y>-vs-<x>.svg         the plots (x = "seconds": a metric of every epoch against time)
//! OUT/slurm/                 with --slurm: the job scripts, their logs, jobs.tsv (see slurm)
//! ```
//!
//! A cell that failed keeps its error in `failure.json` ([`failure`]); [`status`] tells every
//! cell's state for `fairl sweep --status`, and [`slurm`] and [`sbatch`] submit a sweep to Slurm.
//!
//! Cell folder names (slugs) depend only on the cell's own values, e.g.
//! `method=maxent,trajectories=16,seed=2`, so extending a grid keeps the finished cells.
//!
//! ```no_run
//! use std::path::Path;
//! use fairl_experiments::sweep::{self, Shard, Sweep};
//! let sweep = Sweep::load(Path::new("configs/sweeps/accuracy.toml"), true)?;
//! let out = Path::new("runs/sweeps/accuracy-quick");
//! let planned = sweep::plan(&sweep, out, Shard::ALL)?;
//! sweep::init_out(&sweep, out)?;
//! for p in &planned {
//!     sweep::run_cell(&sweep, p, &mut fairl_trainer::train::Silent)?;
//! }
//! let found = sweep::gather(&sweep, &[out.to_path_buf()])?;
//! sweep::write_reports(&sweep, &found.results, out)?;
//! # Ok::<(), fairl_trainer::TrainError>(())
//! ```

pub mod cells;
pub mod curves;
pub mod failure;
mod keys;
mod load;
pub mod only;
pub mod plot_spec;
pub mod plots;
pub mod report;
pub mod sbatch;
pub mod shard;
pub mod slurm;
pub mod spec;
pub mod status;

pub use cells::{
    cell_dir, cell_state, expected_config, init_out, plan, plan_cell, read_manifest, run_cell,
    CellRecord, CellState, Planned, CELLS_DIR, CELL_FILE, MANIFEST_FILE,
};
pub use only::Only;
pub use plots::{PlotScale, PlotSpec, METRICS};
pub use report::{
    collect, gather, mean_sd, results_csv, results_markdown, write_reports, CellResult, Gathered,
};
pub use shard::Shard;
pub use spec::{Axis, AxisKind, AxisValue, Cell, Sweep};
pub use status::{sweep_status, CellStatus, SweepStatus};
