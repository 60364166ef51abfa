//! The results of a sweep: `results.csv` (one row per finished cell), `results.md` (mean and
//! standard deviation over the seed axes) and the SVG plots.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use super::cells::{
    cell_dir, cell_state, expected_config, read_manifest, CellRecord, CellState, CELLS_DIR,
    CELL_FILE,
};
use super::curves::CurveLines;
use super::plots::{metric, PlotSpec};
use super::spec::{Cell, Sweep};
use crate::bench::format_seconds;
use fairl_plot::{line_plot, Series};
use fairl_trainer::config::ExperimentConfig;
use fairl_trainer::error::TrainError;
use fairl_trainer::output::{write_atomic, Summary};
use fairl_trainer::run::{CONFIG_FILE, SUMMARY_FILE};

/// A finished cell and its summary.
#[derive(Debug, Clone)]
pub struct CellResult {
    /// The finished cell.
    pub cell: Cell,
    /// Its run's `summary.json`.
    pub summary: Summary,
    /// Its run directory (where curve plots read `metrics.csv`).
    pub dir: PathBuf,
}

/// What [`gather`] found.
#[derive(Debug, Default)]
pub struct Gathered {
    /// Finished cells, in the sweep's order.
    pub results: Vec<CellResult>,
    /// Cells of the sweep with no finished run in any folder.
    pub missing: Vec<String>,
    /// Folders under `cells/` that are not cells of this sweep (an earlier grid, say).
    pub foreign: Vec<PathBuf>,
    /// Finished cells whose `summary.json` could not be read, with the reason; one bad file
    /// does not hide the others' results.
    pub unreadable: Vec<(PathBuf, String)>,
}

/// The finished cells of `sweep` in the output folders `dirs` (the first finished copy wins).
pub fn gather(sweep: &Sweep, dirs: &[PathBuf]) -> Result<Gathered, TrainError> {
    let mut out = Gathered::default();
    'cells: for cell in &sweep.cells {
        for d in dirs {
            let dir = cell_dir(d, cell);
            if cell_state(&dir) != CellState::Finished {
                continue;
            }
            if !same_experiment(sweep, cell, &dir)? {
                // Same folder name, another experiment: the sweep's `set` changed since.
                out.foreign.push(dir);
                continue;
            }
            match Summary::read(&dir.join(SUMMARY_FILE)) {
                Ok(summary) => {
                    out.results.push(CellResult {
                        cell: cell.clone(),
                        summary,
                        dir,
                    });
                    continue 'cells;
                }
                Err(e) => out.unreadable.push((dir, e.to_string())),
            }
        }
        out.missing.push(cell.slug.clone());
    }
    for d in dirs {
        let cells = d.join(CELLS_DIR);
        let Ok(entries) = fs::read_dir(&cells) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.path().is_dir() && sweep.cell(&name).is_none() {
                out.foreign.push(e.path());
            }
        }
    }
    out.foreign.sort();
    Ok(out)
}

/// Whether the finished cell folder `dir` ran the experiment `sweep` gives `cell`: the same
/// resolved config, as `fairl sweep` itself checks before it reuses a folder, so a `set` entry
/// that spells out a default, or a key added with its default, still matches. Where the
/// sweep's base config cannot be read (`--collect` on another machine), the recorded overrides
/// decide.
fn same_experiment(sweep: &Sweep, cell: &Cell, dir: &Path) -> Result<bool, TrainError> {
    let found = dir.join(CONFIG_FILE);
    if let (Ok(expected), true) = (expected_config(sweep, cell), found.is_file()) {
        return Ok(ExperimentConfig::load(&found, &[]).is_ok_and(|c| c == expected));
    }
    let record = dir.join(CELL_FILE);
    Ok(!record.is_file() || CellRecord::read(&record)?.overrides == cell.overrides)
}

/// `fairl sweep --collect`: the sweep of the output folders `dirs` (which must all hold the same
/// one, e.g. the shards of a job array) and its finished cells.
pub fn collect(dirs: &[PathBuf]) -> Result<(Sweep, Gathered), TrainError> {
    let first = dirs
        .first()
        .ok_or_else(|| TrainError::Invalid("--collect needs at least one folder".into()))?;
    let sweep = read_manifest(first)?;
    for d in &dirs[1..] {
        let other = read_manifest(d)?;
        if other.name != sweep.name || other.cells != sweep.cells {
            return Err(TrainError::run_dir(
                d,
                format!(
                    "holds another sweep (or another grid) than {}: `{}` with {} cells, not `{}` with {}",
                    first.display(),
                    other.name,
                    other.cells.len(),
                    sweep.name,
                    sweep.cells.len()
                ),
            ));
        }
    }
    let gathered = gather(&sweep, dirs)?;
    Ok((sweep, gathered))
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// The route metrics' columns, in results.csv and results.md only when some cell has them
/// (held-out trips with destinations), so that the tables of every other sweep stay as they were.
const ROUTE_COLUMNS: [(&str, &str); 3] = [
    ("route_jaccard", "route jaccard"),
    ("route_match", "route match"),
    ("heldout_nll", "held-out nll"),
];

fn with_routes(results: &[CellResult]) -> bool {
    results.iter().any(|r| r.summary.routes.is_some())
}

/// `results.csv`: one row per finished cell: its folder, one column per grid field, the metrics.
pub fn results_csv(sweep: &Sweep, results: &[CellResult]) -> String {
    let routes = with_routes(results);
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["cell".to_string()];
    header.extend(sweep.fields().iter().map(|(f, _)| f.to_string()));
    header.extend(
        [
            "pearson",
            "evd",
            "valid_nll",
            "train_nll",
            "best_epoch",
            "epochs",
            "stopped_early",
            "seconds_per_epoch",
            "train_seconds",
            "states",
            "train_pairs",
            "valid_pairs",
            "wall_seconds",
        ]
        .map(String::from),
    );
    if routes {
        header.extend(ROUTE_COLUMNS.iter().map(|c| c.0.to_string()));
    }
    w.write_record(&header).expect("writes to memory");
    for r in results {
        let s = &r.summary;
        let mut row = vec![r.cell.slug.clone()];
        row.extend(r.cell.labels.iter().cloned());
        row.extend([
            opt(s.pearson),
            opt(s.evd),
            s.valid_nll.to_string(),
            s.train_nll.to_string(),
            s.best_epoch.to_string(),
            s.epochs.to_string(),
            s.stopped_early.to_string(),
            s.seconds_per_epoch.to_string(),
            s.train_seconds.to_string(),
            s.states.to_string(),
            s.train_pairs.to_string(),
            s.valid_pairs.to_string(),
            opt(s.wall_seconds),
        ]);
        if routes {
            row.extend(ROUTE_COLUMNS.iter().map(|c| opt(metric(s, c.0))));
        }
        w.write_record(&row).expect("writes to memory");
    }
    String::from_utf8(w.into_inner().expect("flushes")).expect("utf-8")
}

/// Mean and sample standard deviation of the finite values (None when there are none; the
/// deviation is None for a single value).
pub fn mean_sd(values: &[f64]) -> Option<(f64, Option<f64>)> {
    let xs: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if xs.is_empty() {
        return None;
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let sd = (xs.len() > 1)
        .then(|| (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    Some((mean, sd))
}

fn stat(values: &[f64], format: impl Fn(f64) -> String) -> String {
    match mean_sd(values) {
        None => "-".into(),
        Some((m, None)) => format(m),
        Some((m, Some(sd))) => format!("{} ± {}", format(m), format(sd)),
    }
}

fn values(group: &[&CellResult], name: &str) -> Vec<f64> {
    group
        .iter()
        .map(|r| metric(&r.summary, name).unwrap_or(f64::NAN))
        .collect()
}

fn format_metric(name: &str) -> fn(f64) -> String {
    match name {
        "seconds_per_epoch" | "train_seconds" | "wall_seconds" => format_seconds,
        "epochs" | "best_epoch" => |x| format!("{x:.1}"),
        "valid_nll" | "train_nll" => |x| format!("{x:.4}"),
        _ => |x| format!("{x:.3}"),
    }
}

/// Groups `results` by the labels at `positions` (first appearance order).
fn group_by<'r>(
    results: &'r [CellResult],
    positions: &[usize],
) -> Vec<(Vec<String>, Vec<&'r CellResult>)> {
    let mut groups: Vec<(Vec<String>, Vec<&CellResult>)> = Vec::new();
    for r in results {
        let key: Vec<String> = positions
            .iter()
            .map(|&i| r.cell.labels[i].clone())
            .collect();
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, g)) => g.push(r),
            None => groups.push((key, vec![r])),
        }
    }
    groups
}

fn table_row(cells: impl IntoIterator<Item = String>) -> String {
    let cells: Vec<String> = cells.into_iter().collect();
    format!("| {} |\n", cells.join(" | "))
}

/// `results.md`: one row per combination of the non-seed fields with the mean ± standard
/// deviation over its cells, then one table per plot (x down, series across).
pub fn results_markdown(sweep: &Sweep, results: &[CellResult]) -> String {
    let fields = sweep.fields();
    let seeds: Vec<&str> = fields.iter().filter(|f| f.1).map(|f| f.0).collect();
    let keep: Vec<usize> = (0..fields.len()).filter(|&i| !fields[i].1).collect();
    let mut md = format!("# Sweep `{}`\n\n{}\n\n", sweep.name, provenance(sweep));
    md.push_str(&format!(
        "{} of {} cells finished.",
        results.len(),
        sweep.cells.len()
    ));
    if seeds.is_empty() {
        md.push_str(" One cell per row (no seed axis).\n\n");
    } else {
        md.push_str(&format!(
            " Mean ± sample standard deviation over {}; n = finished cells per row.\n\n",
            seeds
                .iter()
                .map(|s| format!("`{s}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let mut columns = vec![
        ("pearson", "pearson"),
        ("evd", "evd"),
        ("valid_nll", "valid nll"),
        ("epochs", "epochs"),
        ("seconds_per_epoch", "s/epoch"),
        ("wall_seconds", "wall"),
    ];
    if with_routes(results) {
        columns.extend(ROUTE_COLUMNS);
    }
    let mut header: Vec<String> = keep.iter().map(|&i| fields[i].0.to_string()).collect();
    header.push("n".into());
    header.extend(columns.iter().map(|c| c.1.to_string()));
    md.push_str(&table_row(header.iter().cloned()));
    md.push_str(&table_row(header.iter().map(|_| "---".to_string())));
    for (key, group) in group_by(results, &keep) {
        let mut row = key;
        row.push(group.len().to_string());
        for &(name, _) in &columns {
            row.push(stat(&values(&group, name), format_metric(name)));
        }
        md.push_str(&table_row(row));
    }
    for plot in &sweep.plots {
        for (part, cells) in split(sweep, plot, results) {
            md.push('\n');
            md.push_str(&pivot(sweep, &part, &cells));
        }
    }
    md
}

/// The command that reproduces the sweep and the commit of the sweep file's checkout, e.g.
/// ``Command: `fairl sweep --config configs/sweeps/defaults.toml` at commit 1a2b3c4d5e6f.``
/// (with `+ uncommitted changes` when the checkout differs from its commit), so that every table
/// names what produced it.
fn provenance(sweep: &Sweep) -> String {
    let dir = sweep.file.parent().unwrap_or(Path::new("."));
    let git = |args: &[&str]| -> Option<String> {
        let out = std::process::Command::new("git")
            .arg("-C")
            .arg(dir)
            .args(args)
            .output()
            .ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
    };
    let file = git(&["rev-parse", "--show-toplevel"])
        .and_then(|top| sweep.file.strip_prefix(top).ok().map(Path::to_path_buf))
        .unwrap_or_else(|| sweep.file.clone());
    let quick = if sweep.quick { " --quick" } else { "" };
    let only: String = sweep.only.iter().map(|o| format!(" --only {o}")).collect();
    let commit = match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(hash) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|changes| !changes.is_empty());
            format!(
                "at commit {hash}{}",
                if dirty { " + uncommitted changes" } else { "" }
            )
        }
        None => "outside a git checkout".to_string(),
    };
    format!(
        "Command: `fairl sweep --config {}{quick}{only}` {commit} (fairl {}).",
        file.display(),
        env!("CARGO_PKG_VERSION")
    )
}

/// The plots `plot` stands for: itself with every result, or one per value of its `split` key
/// (title and file name naming the value) with that value's results.
fn split(
    sweep: &Sweep,
    plot: &PlotSpec,
    results: &[CellResult],
) -> Vec<(PlotSpec, Vec<CellResult>)> {
    let Some(key) = &plot.split else {
        return vec![(plot.clone(), results.to_vec())];
    };
    let at = positions(sweep, std::slice::from_ref(key));
    group_by(results, &at)
        .into_iter()
        .map(|(label, cells)| {
            let label = label.join("");
            let mut part = plot.clone();
            part.title = Some(format!(
                "{} ({key} = {label})",
                plot.title.as_deref().unwrap_or_default()
            ));
            let file = plot.file.as_deref().unwrap_or("plot.svg");
            let safe: String = label
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || matches!(c, '.' | '-') {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            part.file = Some(format!("{}-{safe}.svg", file.trim_end_matches(".svg")));
            (part, cells.into_iter().cloned().collect())
        })
        .collect()
}

/// Positions of `names` among the sweep's fields.
fn positions(sweep: &Sweep, names: &[String]) -> Vec<usize> {
    let fields = sweep.fields();
    names
        .iter()
        .filter_map(|n| fields.iter().position(|(f, _)| f == n))
        .collect()
}

/// The x value of a cell in `plot`.
fn x_of(sweep: &Sweep, plot: &PlotSpec, r: &CellResult) -> Option<f64> {
    match positions(sweep, std::slice::from_ref(&plot.x)).first() {
        Some(&i) => r.cell.labels[i].parse().ok(),
        None => metric(&r.summary, &plot.x),
    }
}

/// The cells of each series (combination of the series fields), named by their labels.
fn series_groups<'r>(
    sweep: &Sweep,
    plot: &PlotSpec,
    results: &'r [CellResult],
) -> Vec<(String, Vec<&'r CellResult>)> {
    let series = positions(sweep, plot.series_fields());
    group_by(results, &series)
        .into_iter()
        .map(|(key, group)| {
            let name = if key.is_empty() {
                plot.y.clone()
            } else {
                key.join(" / ")
            };
            (name, group)
        })
        .collect()
}

/// [`series_groups`] as a curve plot reads them: each cell's summary and run directory.
fn curve_groups<'r>(
    sweep: &Sweep,
    plot: &PlotSpec,
    results: &'r [CellResult],
) -> Vec<(String, Vec<(&'r Summary, &'r Path)>)> {
    series_groups(sweep, plot, results)
        .into_iter()
        .map(|(name, cells)| {
            let cells = cells.into_iter().map(|r| (&r.summary, r.dir.as_path()));
            (name, cells.collect())
        })
        .collect()
}

/// For each series (combination of the series fields): x -> the cells at that x.
fn plot_groups<'r>(
    sweep: &Sweep,
    plot: &PlotSpec,
    results: &'r [CellResult],
) -> Vec<(String, BTreeMap<OrdF64, Vec<&'r CellResult>>)> {
    series_groups(sweep, plot, results)
        .into_iter()
        .map(|(name, group)| {
            let mut by_x: BTreeMap<OrdF64, Vec<&CellResult>> = BTreeMap::new();
            for r in group {
                if let Some(x) = x_of(sweep, plot, r) {
                    by_x.entry(OrdF64(x)).or_default().push(r);
                }
            }
            (name, by_x)
        })
        .collect()
}

/// An f64 key for sorted maps.
#[derive(Debug, Clone, Copy, PartialEq)]
struct OrdF64(f64);
impl Eq for OrdF64 {}
impl PartialOrd for OrdF64 {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for OrdF64 {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// The markdown table of one plot: x down, one column per series, mean ± sd of y.
fn pivot(sweep: &Sweep, plot: &PlotSpec, results: &[CellResult]) -> String {
    if plot.is_curve() {
        let title = plot.title.as_deref().unwrap_or_default();
        let file = plot.file.as_deref().unwrap_or_default();
        let table = CurveLines::read(&plot.y, curve_groups(sweep, plot, results))
            .map_or_else(|e| format!("Not drawn: {e}\n"), |c| c.table());
        return format!(
            "## {title}\n\n{} after t seconds of each run (wall clock), mean over the cells ({file})\n\n{table}",
            plot.y
        );
    }
    let groups = plot_groups(sweep, plot, results);
    let xs: Vec<OrdF64> = {
        let mut xs: Vec<OrdF64> = groups.iter().flat_map(|g| g.1.keys().copied()).collect();
        xs.sort();
        xs.dedup();
        xs
    };
    let title = plot.title.as_deref().unwrap_or_default();
    let file = plot.file.as_deref().unwrap_or_default();
    let mut md = format!("## {title}\n\n{} ({file})\n\n", plot.y);
    let mut header = vec![plot.x_label.clone().unwrap_or_else(|| plot.x.clone())];
    header.extend(groups.iter().map(|g| g.0.clone()));
    md.push_str(&table_row(header.iter().cloned()));
    md.push_str(&table_row(header.iter().map(|_| "---".to_string())));
    let fmt = format_metric(&plot.y);
    for x in xs {
        let mut row = vec![x.0.to_string()];
        for (_, by_x) in &groups {
            row.push(match by_x.get(&x) {
                Some(cells) => stat(&values(cells, &plot.y), fmt),
                None => String::new(),
            });
        }
        md.push_str(&table_row(row));
    }
    md
}

/// Writes `plot` as an SVG in `out`: each point the mean of y over the cells at that x.
pub fn write_plot(
    sweep: &Sweep,
    plot: &PlotSpec,
    results: &[CellResult],
    out: &Path,
) -> Result<PathBuf, TrainError> {
    let series: Vec<Series> = if plot.is_curve() {
        CurveLines::read(&plot.y, curve_groups(sweep, plot, results))?.series()
    } else {
        plot_groups(sweep, plot, results)
            .into_iter()
            .map(|(name, by_x)| Series {
                name,
                points: by_x
                    .into_iter()
                    .filter_map(|(x, cells)| {
                        mean_sd(&values(&cells, &plot.y)).map(|(m, _)| (x.0, m))
                    })
                    .collect(),
            })
            .collect()
    };
    let file = plot.file.as_deref().unwrap_or("plot.svg");
    let path = out.join(file);
    // Drawn to a temporary file and renamed, so that shards finishing together never leave a
    // half-written plot.
    let tmp = out.join(format!(".{file}.tmp"));
    line_plot(
        &tmp,
        plot.title.as_deref().unwrap_or_default(),
        plot.x_label.as_deref().unwrap_or(&plot.x),
        plot.y_label.as_deref().unwrap_or(&plot.y),
        plot.scale.into(),
        &series,
    )?;
    fairl_mdp::io::rename_synced(&tmp, &path).map_err(|e| TrainError::io(&path, e))?;
    Ok(path)
}

/// Writes `results.csv`, `results.md` and the plots of `sweep` to `out`; returns their paths.
pub fn write_reports(
    sweep: &Sweep,
    results: &[CellResult],
    out: &Path,
) -> Result<Vec<PathBuf>, TrainError> {
    fs::create_dir_all(out).map_err(|e| TrainError::io(out, e))?;
    let csv = out.join("results.csv");
    write_atomic(&csv, results_csv(sweep, results).as_bytes())?;
    let md = out.join("results.md");
    write_atomic(&md, results_markdown(sweep, results).as_bytes())?;
    let mut written = vec![csv, md];
    for plot in &sweep.plots {
        for (part, cells) in split(sweep, plot, results) {
            written.push(write_plot(sweep, &part, &cells, out)?);
        }
    }
    Ok(written)
}
