//! The `[[plot]]` table of a sweep file as written (resolved against the sweep's axes by
//! [`super::plots`]), and the names a plot may use.

use serde::{Deserialize, Serialize};

use fairl_plot::Scale;

/// The metrics of a cell that results and plots can show (fields of `summary.json`).
pub const METRICS: &[&str] = &[
    "pearson",
    "evd",
    "valid_nll",
    "train_nll",
    "epochs",
    "best_epoch",
    "seconds_per_epoch",
    "train_seconds",
    "wall_seconds",
    "route_jaccard",
    "route_match",
    "heldout_nll",
];

/// The x of a curve plot: cumulative training seconds, from each cell's `metrics.csv`.
pub const CURVE_X: &str = "seconds";

/// The metrics a curve plot can show: the per-epoch columns of `metrics.csv`.
pub const CURVE_Y: &[&str] = &["pearson", "evd", "valid_nll", "train_nll"];

/// Plot x values taken from a cell's summary instead of its labels.
pub const SUMMARY_X: &[&str] = &["states", "pairs", "train_pairs"];

/// Axis scaling of a plot's y axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlotScale {
    /// A linear y axis (the default).
    #[default]
    Linear,
    /// A logarithmic y axis; points with a value <= 0 are left out.
    Log,
}

impl From<PlotScale> for Scale {
    fn from(s: PlotScale) -> Scale {
        match s {
            PlotScale::Linear => Scale::Linear,
            PlotScale::Log => Scale::Log,
        }
    }
}

/// One `[[plot]]`: `y` against `x`, one line per combination of `series`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    /// A numeric grid key (e.g. `data.generate.trajectories`) or `states`, `pairs`,
    /// `train_pairs` from the cells' summaries; or `seconds`: a curve of y at every epoch (a
    /// column of `metrics.csv`) against the seconds so far ([`super::curves`]).
    pub x: String,
    /// One of [`METRICS`].
    #[serde(default = "default_y")]
    pub y: String,
    /// Grid keys or axis names whose combinations are the lines. Default: every non-seed field
    /// except those of x's axis (for a summary x: except the numeric ones).
    #[serde(default)]
    pub series: Option<Vec<String>>,
    /// A grid key: one plot per value of it (file `<file>-<value>.svg`), so that many lines
    /// stay readable.
    #[serde(default)]
    pub split: Option<String>,
    /// The y axis's scaling: `linear` (default) or `log`.
    #[serde(default)]
    pub scale: PlotScale,
    /// The plot's title; default `<sweep name>: <y> vs <x>` (x's last key segment), with ` [quick]`
    /// appended in a quick sweep.
    #[serde(default)]
    pub title: Option<String>,
    /// SVG file name in the output folder; default `<y>-vs-<x>.svg`.
    #[serde(default)]
    pub file: Option<String>,
    /// The x axis label; default the last segment of `x` (`trajectories` for
    /// `data.generate.trajectories`).
    #[serde(default)]
    pub x_label: Option<String>,
    /// The y axis label; default `y`.
    #[serde(default)]
    pub y_label: Option<String>,
}

fn default_y() -> String {
    "pearson".into()
}
