//! Curve plots: a metric of every epoch (a column of each cell's `metrics.csv`) against the
//! seconds spent so far, one line per series, each point the mean over the series' cells.
//!
//! This is the picture of accuracy against time: where a method stands after t seconds. A cell
//! contributes at time t the value of its latest recorded epoch whose cumulative seconds are at
//! most t; once it has finished, the value it reported (its `summary.json`, e.g. the
//! restored best epoch's pearson). A cell that has recorded nothing by t stays out of that point's
//! mean. Every line runs to the right end of the plot, so a method that finishes early is a flat
//! line at its result.
//!
//! Time is wall-clock time: the sum of `metrics.csv`'s `seconds` column (the optimisation of
//! each epoch of the reported model) plus, counted before the first epoch, whatever else the run
//! spent up to its `summary.json`'s `wall_seconds`: generating the data, the cross-validation
//! folds and the other ensemble members (whose epochs `metrics.csv` does not hold), the validation
//! passes, the ground-truth evaluation and the final one. A curve thus ends at the run's wall time
//! and never shows a method earlier than it was.

use std::path::Path;

use super::plots::metric;
use crate::bench::format_seconds;
use fairl_plot::Series;
use fairl_trainer::error::TrainError;
use fairl_trainer::output::Summary;
use fairl_trainer::run::METRICS_FILE;

/// The number of time points of a curve.
const POINTS: usize = 60;

/// One cell's recorded (cumulative seconds, y) points in epoch order, and its reported y.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// (seconds so far, y) at every epoch that recorded y: the epochs' seconds, after the run's
    /// other time when [`read_curve`] was given its wall seconds.
    pub points: Vec<(f64, f64)>,
    /// The seconds of the whole run: the last epoch's cumulative seconds, or its wall seconds.
    pub end: f64,
    /// The value the run reported (summary.json), held after `end`.
    pub reported: Option<f64>,
}

impl Curve {
    /// The cell's value at `t` seconds (None before its first recorded point).
    pub fn at(&self, t: f64) -> Option<f64> {
        if t >= self.end {
            if let Some(r) = self.reported.filter(|r| r.is_finite()) {
                return Some(r);
            }
        }
        let n = self.points.partition_point(|p| p.0 <= t);
        (n > 0).then(|| self.points[n - 1].1)
    }
}

/// Reads column `y` of the `metrics.csv` at `path` against its cumulative `seconds`; `reported`
/// is held after the last epoch. Rows without a value of `y` (epochs that `train.ground_truth_every`
/// skipped) still add their seconds. With the run's `wall_seconds`, the time the epochs do not
/// account for comes first: every point moves later by it and the curve ends at `wall_seconds`.
pub fn read_curve(
    path: &Path,
    y: &str,
    reported: Option<f64>,
    wall_seconds: Option<f64>,
) -> Result<Curve, TrainError> {
    let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let column = |name: &str| {
        header.iter().position(|h| *h == name).ok_or_else(|| {
            TrainError::Invalid(format!(
                "{}: no column `{name}` (the header is `{}`){}",
                path.display(),
                header.join(","),
                if matches!(name, "pearson" | "evd") {
                    "; the cell ran without a ground truth or with train.ground_truth_every = 0"
                } else {
                    ""
                }
            ))
        })
    };
    let (seconds_at, y_at) = (column("seconds")?, column(y)?);
    let mut curve = Curve {
        points: Vec::new(),
        end: 0.0,
        reported,
    };
    for (i, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        let seconds: f64 = fields
            .get(seconds_at)
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| {
                TrainError::Invalid(format!(
                    "{} line {}: no seconds in `{line}`",
                    path.display(),
                    i + 2
                ))
            })?;
        curve.end += seconds;
        if let Some(v) = fields.get(y_at).and_then(|s| s.parse::<f64>().ok()) {
            curve.points.push((curve.end, v));
        }
    }
    if let Some(wall) = wall_seconds.filter(|w| *w > curve.end) {
        let before = wall - curve.end;
        curve.points.iter_mut().for_each(|p| p.0 += before);
        curve.end = wall;
    }
    Ok(curve)
}

/// The mean of each series' curves on one grid of times from 0 to the slowest cell's end.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveLines {
    /// The time points, in seconds.
    pub times: Vec<f64>,
    /// Per series: its name and its mean at each time (None where none of its cells had a value).
    pub lines: Vec<(String, Vec<Option<f64>>)>,
}

impl CurveLines {
    /// The mean curves of `groups` (series name, its cells' summaries and run directories) for
    /// metric `y`, read from each cell's `metrics.csv`.
    pub fn read(
        y: &str,
        groups: Vec<(String, Vec<(&Summary, &Path)>)>,
    ) -> Result<Self, TrainError> {
        let mut curves = Vec::new();
        for (name, cells) in groups {
            let mut of_series = Vec::new();
            for (summary, dir) in cells {
                let reported = metric(summary, y);
                let path = dir.join(METRICS_FILE);
                of_series.push(read_curve(&path, y, reported, summary.wall_seconds)?);
            }
            curves.push((name, of_series));
        }
        let end = curves
            .iter()
            .flat_map(|(_, c)| c.iter().map(|c| c.end))
            .fold(0.0, f64::max);
        // The last point is `end` itself: end * 60 / 60 may round one ulp below it, and there
        // the slowest cell would show its last epoch rather than the value it reported.
        let times: Vec<f64> = (1..=POINTS)
            .map(|i| match i {
                POINTS => end,
                _ => end * i as f64 / POINTS as f64,
            })
            .collect();
        let lines = curves
            .into_iter()
            .map(|(name, cells)| {
                let means = times
                    .iter()
                    .map(|&t| {
                        let at: Vec<f64> = cells.iter().filter_map(|c| c.at(t)).collect();
                        (!at.is_empty()).then(|| at.iter().sum::<f64>() / at.len() as f64)
                    })
                    .collect();
                (name, means)
            })
            .collect();
        Ok(Self { times, lines })
    }

    /// The lines as plot series (time points without a value left out).
    pub fn series(&self) -> Vec<Series> {
        self.lines
            .iter()
            .map(|(name, means)| Series {
                name: name.clone(),
                points: self
                    .times
                    .iter()
                    .zip(means)
                    .filter_map(|(&t, m)| m.map(|m| (t, m)))
                    .collect(),
            })
            .collect()
    }

    /// A markdown table of the lines: a row at every tenth of the time axis.
    pub fn table(&self) -> String {
        let row = |cells: Vec<String>| format!("| {} |\n", cells.join(" | "));
        let mut md = row(std::iter::once("seconds".to_string())
            .chain(self.lines.iter().map(|l| l.0.clone()))
            .collect());
        md.push_str(&row(vec!["---".to_string(); self.lines.len() + 1]));
        let every = POINTS / 10;
        for i in (every - 1..POINTS).step_by(every) {
            let mut cells = vec![format_seconds(self.times[i])];
            for (_, means) in &self.lines {
                cells.push(means[i].map(|m| format!("{m:.3}")).unwrap_or_default());
            }
            md.push_str(&row(cells));
        }
        md
    }
}
