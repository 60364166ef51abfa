//! `[[plot]]` tables of a sweep file: which metric against which axis, one line per combination
//! of the series axes, each point the mean over the cells it covers (seeds and any other axis).

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use fairl_trainer::output::Summary;

pub use super::plot_spec::{PlotScale, PlotSpec, CURVE_X, CURVE_Y, METRICS, SUMMARY_X};
use super::spec::{AxisKind, Sweep};

/// The value of metric or summary field `name` of a cell (None when absent, e.g. pearson
/// without a ground truth).
pub fn metric(s: &Summary, name: &str) -> Option<f64> {
    match name {
        "pearson" => s.pearson,
        "evd" => s.evd,
        "valid_nll" => Some(s.valid_nll),
        "train_nll" => Some(s.train_nll),
        "epochs" => Some(s.epochs as f64),
        "best_epoch" => Some(s.best_epoch as f64),
        "seconds_per_epoch" => Some(s.seconds_per_epoch),
        "train_seconds" => Some(s.train_seconds),
        "wall_seconds" => s.wall_seconds,
        "states" => Some(s.states as f64),
        "pairs" => Some((s.train_pairs + s.valid_pairs) as f64),
        "train_pairs" => Some(s.train_pairs as f64),
        "route_jaccard" => s.routes.as_ref().map(|r| r.route_jaccard),
        "route_match" => s.routes.as_ref().map(|r| r.route_match),
        "heldout_nll" => s.routes.as_ref().map(|r| r.heldout_nll),
        _ => None,
    }
}

fn last_segment(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

fn numeric_field(sweep: &Sweep, field: &str) -> bool {
    sweep.axis_of(field).is_some_and(|(a, i)| {
        a.kind != AxisKind::Variant && a.values.iter().all(|v| v.labels[i].parse::<f64>().is_ok())
    })
}

impl PlotSpec {
    /// Checks the names against `sweep` and fills in the defaults.
    pub fn resolve(mut self, sweep: &Sweep) -> Result<PlotSpec, InvalidSetting> {
        let fields = sweep.fields();
        let curve = self.is_curve();
        let x_axis = if curve || SUMMARY_X.contains(&self.x.as_str()) {
            None
        } else {
            let (axis, _) = sweep.axis_of(&self.x).ok_or_else(|| {
                invalid!(
                    "plot x = \"{}\" is neither a grid key nor one of {}, {CURVE_X}",
                    self.x,
                    SUMMARY_X.join(", ")
                )
            })?;
            if !numeric_field(sweep, &self.x) {
                return Err(invalid!(
                    "plot x = \"{}\" has values that are not numbers",
                    self.x
                ));
            }
            Some(axis.name.clone())
        };
        if curve && !CURVE_Y.contains(&self.y.as_str()) {
            return Err(invalid!(
                "plot y = \"{}\" is not a column of metrics.csv, which a plot against x = \"{CURVE_X}\" reads: one of {}",
                self.y,
                CURVE_Y.join(", ")
            ));
        }
        if !METRICS.contains(&self.y.as_str()) {
            return Err(invalid!(
                "plot y = \"{}\" is not one of {}",
                self.y,
                METRICS.join(", ")
            ));
        }
        if let Some(split) = &self.split {
            if !fields.iter().any(|(f, _)| f == split) || *split == self.x {
                return Err(invalid!(
                    "plot split = \"{split}\" must be a grid key other than x"
                ));
            }
        }
        let series = match self.series.take() {
            Some(names) => {
                let mut out = Vec::new();
                for n in names {
                    if let Some(a) = sweep.axes.iter().find(|a| a.name == n) {
                        out.extend(a.fields.iter().cloned());
                    } else if fields.iter().any(|(f, _)| *f == n) {
                        out.push(n);
                    } else {
                        return Err(invalid!("plot series `{n}` is not a grid key"));
                    }
                }
                out
            }
            None => fields
                .iter()
                .filter(|(f, seed)| {
                    let axis = sweep.axis_of(f).map(|(a, _)| a.name.clone());
                    !seed
                        && Some(f.to_string()) != self.split
                        && match &x_axis {
                            Some(x) => axis.as_ref() != Some(x),
                            None if curve => true,
                            None => !numeric_field(sweep, f),
                        }
                })
                .map(|(f, _)| f.to_string())
                .collect(),
        };
        if series.contains(&self.x) {
            return Err(invalid!("plot x = \"{}\" is also a series", self.x));
        }
        if let Some(split) = self.split.as_ref().filter(|s| series.contains(s)) {
            return Err(invalid!("plot split = \"{split}\" is also a series"));
        }
        self.series = Some(series);
        let x_short = last_segment(&self.x).to_string();
        if self.file.is_none() {
            self.file = Some(format!("{}-vs-{x_short}.svg", self.y));
        }
        let file = self.file.as_deref().unwrap_or_default();
        if !file.ends_with(".svg") || file.contains(['/', '\\']) || file.starts_with('.') {
            return Err(invalid!(
                "plot file = \"{file}\" must be a plain file name ending in .svg"
            ));
        }
        if self.title.is_none() {
            self.title = Some(format!("{}: {} vs {x_short}", sweep.name, self.y));
        }
        if sweep.quick {
            // The quick variant's worlds are smaller than the titles written for the full one.
            self.title = self.title.map(|t| format!("{t} [quick]"));
        }
        self.x_label.get_or_insert(if curve {
            "seconds (wall clock)".into()
        } else {
            x_short
        });
        self.y_label.get_or_insert_with(|| self.y.clone());
        Ok(self)
    }

    /// Whether the plot shows a metric of every epoch against training seconds
    /// ([`super::curves`](crate::sweep::curves)) rather than a metric of every cell against x.
    pub fn is_curve(&self) -> bool {
        self.x == CURVE_X
    }

    /// The series fields after [`PlotSpec::resolve`].
    pub fn series_fields(&self) -> &[String] {
        self.series.as_deref().unwrap_or_default()
    }
}

/// Without `[[plot]]` tables: pearson, evd and seconds per epoch against the first numeric
/// non-seed grid key, if there is one.
pub fn default_plots(sweep: &Sweep) -> Vec<PlotSpec> {
    let Some((x, _)) = sweep
        .fields()
        .into_iter()
        .find(|(f, seed)| !seed && numeric_field(sweep, f))
    else {
        return Vec::new();
    };
    [
        ("pearson", PlotScale::Linear),
        ("evd", PlotScale::Linear),
        ("seconds_per_epoch", PlotScale::Log),
    ]
    .into_iter()
    .map(|(y, scale)| PlotSpec {
        x: x.to_string(),
        y: y.into(),
        series: None,
        split: None,
        scale,
        title: None,
        file: None,
        x_label: None,
        y_label: None,
    })
    .collect()
}
