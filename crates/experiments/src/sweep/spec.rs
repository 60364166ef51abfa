//! Sweep files: a base config and a grid of overrides, expanded into cells and validated before
//! anything runs.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::keys::check_keys;
use super::plot_spec::PlotSpec;
pub use super::shard::Shard;
use fairl_trainer::config::ExperimentConfig;
use fairl_trainer::error::TrainError;

/// The sweep file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    base: PathBuf,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    grid: toml::Table,
    #[serde(default)]
    variants: BTreeMap<String, toml::Table>,
    #[serde(default)]
    seeds: Option<Vec<String>>,
    #[serde(default)]
    quick: Option<toml::Table>,
    #[serde(default, rename = "plot")]
    plots: Vec<PlotSpec>,
}

/// How a grid axis sets config keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AxisKind {
    /// `"section.key" = [v1, v2]`: one config key.
    Key,
    /// `"a.x,b.y" = [[x1, y1], [x2, y2]]`: several keys that change together.
    Zip,
    /// `name = ["label", ...]` with a `[variants.name]` table: named bundles of overrides.
    Variant,
}

/// One value of an axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisValue {
    /// One label per field of the axis (the results' columns).
    pub labels: Vec<String>,
    /// `section.key=value` overrides this value applies.
    pub overrides: Vec<String>,
    /// Its part of the cell folder name.
    pub slug: String,
}

/// One dimension of the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// The grid key as written.
    pub name: String,
    /// How the axis sets config keys: one key, several that change together, or named variants.
    pub kind: AxisKind,
    /// The results' columns this axis fills: its config keys, or its name for variants.
    pub fields: Vec<String>,
    /// Every config key the axis sets.
    pub keys: Vec<String>,
    /// The axis's values, each a set of overrides.
    pub values: Vec<AxisValue>,
    /// Results are averaged over seed axes (mean and standard deviation).
    pub seed: bool,
}

/// One experiment of the grid: an ordinary run directory under `OUT/cells/<slug>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Position in the grid's fixed order (the cartesian product, first axis outermost).
    pub index: usize,
    /// Folder name: stable (it depends only on the cell's own labels) and filesystem-safe.
    pub slug: String,
    /// One label per field of [`Sweep::fields`].
    pub labels: Vec<String>,
    /// The overrides of the base config: the sweep's `set` first, then each axis in order, then
    /// the `[quick]` table's `set` in a quick sweep.
    pub overrides: Vec<String>,
}

/// An expanded, validated sweep. It is also the manifest `sweep.json` of an output folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// The sweep file's `name`, or its file stem; with `-quick` appended in a quick sweep.
    pub name: String,
    /// The sweep file and the base config it names (absolute).
    pub file: PathBuf,
    /// The base config that every cell's overrides apply to (absolute).
    pub base: PathBuf,
    /// Expanded with the `[quick]` table.
    pub quick: bool,
    /// The grid's dimensions; the cells are their cartesian product, the first axis outermost.
    pub axes: Vec<Axis>,
    /// The `[[plot]]` tables (or the default plots when there are none), resolved against the axes:
    /// series, file names, titles and labels filled in.
    pub plots: Vec<PlotSpec>,
    /// Every cell of the grid, in [`Cell::index`] order (those of `only`, when it is set).
    pub cells: Vec<Cell>,
    /// The `--only FIELD=VALUE` arguments that restricted `cells` ([`Sweep::restricted`]); empty
    /// for the whole grid, which is what an output folder's manifest holds.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub only: Vec<String>,
}

impl Sweep {
    /// The sweep of the sweep text `text` located at `path`, every cell's config validated,
    /// without its plots (`plots` is empty), and the `[[plot]]` tables as written; see
    /// [`Sweep::parse`].
    pub(super) fn expand(
        text: &str,
        path: &Path,
        quick: bool,
        check_cells: bool,
    ) -> Result<(Self, Vec<PlotSpec>), TrainError> {
        let err = |message: String| TrainError::Config {
            file: path.to_path_buf(),
            message,
        };
        let file: SweepFile = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        let folder = path.parent().unwrap_or(Path::new("."));
        let base = absolute(&folder.join(&file.base));
        let base_text = std::fs::read_to_string(&base).map_err(|e| {
            err(format!(
                "base = \"{}\": {} ({e})",
                file.base.display(),
                base.display()
            ))
        })?;
        let base_table: toml::Table = toml::from_str(&base_text)
            .map_err(|e| err(format!("base config {}: {e}", base.display())))?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into());
        let mut name = file.name.clone().unwrap_or(stem);
        let set = file.set.clone();

        // Grid keys in the order they are written: toml's tables are sorted by key, so the
        // order comes from the keys' positions in the text.
        let order = grid_order(text).map_err(|e| err(e.0))?;
        let mut grid = Vec::new();
        flatten("", &file.grid, &mut grid);
        grid.sort_by_key(|(k, _)| order.get(k).copied().unwrap_or(usize::MAX));
        if grid.is_empty() {
            return Err(err(
                "the sweep has an empty grid: add a [grid] table such as \"train.seed\" = [0, 1, 2]"
                    .into(),
            ));
        }
        // The [quick] table's `set` goes after the grid's overrides, so that it wins over
        // variants (a variant's `train.epochs` must not undo a quick run's).
        let mut quick_set = Vec::new();
        if quick {
            let mut q = file
                .quick
                .clone()
                .ok_or_else(|| err("--quick: the sweep file has no [quick] table".into()))?;
            if let Some(extra) = q.remove("set") {
                let extra: Vec<String> = extra
                    .try_into()
                    .map_err(|e| err(format!("quick.set: {e}")))?;
                quick_set = extra;
            }
            let mut replace = Vec::new();
            flatten("", &q, &mut replace);
            for (key, values) in replace {
                let slot = grid.iter_mut().find(|(k, _)| *k == key).ok_or_else(|| {
                    err(format!(
                        "[quick] `{key}` is not a key of [grid]; [quick] replaces grid values"
                    ))
                })?;
                slot.1 = values;
            }
            name.push_str("-quick");
        }
        for used in file.variants.keys() {
            if !grid.iter().any(|(k, _)| k == used) {
                return Err(err(format!(
                    "[variants.{used}] is not used: add `{used} = [labels...]` to [grid]"
                )));
            }
        }

        check_keys(&base_table, &set).map_err(|e| err(format!("set: {e}")))?;
        check_keys(&base_table, &quick_set).map_err(|e| err(format!("quick.set: {e}")))?;
        let mut axes = Vec::new();
        for (key, values) in &grid {
            let axis = build_axis(key, values, &file.variants).map_err(|e| err(e.0))?;
            for v in &axis.values {
                let mut all = set.clone();
                all.extend(v.overrides.iter().cloned());
                all.extend(quick_set.iter().cloned());
                check_keys(&base_table, &all)
                    .map_err(|e| err(format!("grid `{key}` = {}: {e}", v.labels.join(", "))))?;
            }
            axes.push(axis);
        }
        check_conflicts(&axes).map_err(|e| err(e.0))?;
        mark_seeds(&mut axes, file.seeds.as_deref()).map_err(|e| err(e.0))?;

        let mut cells = expand(&axes, &set).map_err(|e| err(e.0))?;
        for cell in &mut cells {
            cell.overrides.extend(quick_set.iter().cloned());
        }
        if check_cells {
            for cell in &cells {
                check_cell(&base_text, &base, cell).map_err(|e| err(e.to_string()))?;
            }
        }
        let sweep = Sweep {
            name,
            file: absolute(path),
            base,
            quick,
            axes,
            plots: Vec::new(),
            cells,
            only: Vec::new(),
        };
        Ok((sweep, file.plots))
    }

    /// The results' columns: the fields of every axis, in order, with whether each is a seed.
    pub fn fields(&self) -> Vec<(&str, bool)> {
        self.axes
            .iter()
            .flat_map(|a| a.fields.iter().map(move |f| (f.as_str(), a.seed)))
            .collect()
    }

    /// The cells of `shard`, in order.
    pub fn shard(&self, shard: Shard) -> impl Iterator<Item = &Cell> {
        self.cells.iter().filter(move |c| shard.contains(c.index))
    }

    /// A digest of the texts of the sweep file and its base config as they are on disk now: the
    /// same in every process of one binary while neither changes. `--jobs` children re-read
    /// both, and compare this with their parent's, so that a cell never runs a config its
    /// parent did not plan.
    pub fn source_digest(&self) -> Result<u64, TrainError> {
        use std::hash::{Hash, Hasher};
        let mut hasher = std::hash::DefaultHasher::new();
        for path in [&self.file, &self.base] {
            std::fs::read(path)
                .map_err(|e| TrainError::io(path, e))?
                .hash(&mut hasher);
        }
        Ok(hasher.finish())
    }

    /// The cell with folder name `slug`.
    pub fn cell(&self, slug: &str) -> Option<&Cell> {
        self.cells.iter().find(|c| c.slug == slug)
    }

    /// The axis owning field `field`, and the field's position within it.
    pub fn axis_of(&self, field: &str) -> Option<(&Axis, usize)> {
        self.axes
            .iter()
            .find_map(|a| a.fields.iter().position(|f| f == field).map(|i| (a, i)))
    }
}

pub(crate) fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Position in `text` of every leaf key under `[grid]`, as a dotted path.
fn grid_order(text: &str) -> Result<HashMap<String, usize>, InvalidSetting> {
    fn walk(prefix: &str, table: &toml::de::DeTable<'_>, out: &mut HashMap<String, usize>) {
        for (k, v) in table.iter() {
            let key = join(prefix, k.get_ref());
            match v.get_ref().as_table() {
                Some(t) => walk(&key, t, out),
                None => {
                    out.insert(key, k.span().start);
                }
            }
        }
    }
    let doc = toml::de::DeTable::parse(text).map_err(|e| e.to_string())?;
    let mut out = HashMap::new();
    if let Some(grid) = doc
        .get_ref()
        .get("grid")
        .and_then(|g| g.get_ref().as_table())
    {
        walk("", grid, &mut out);
    }
    Ok(out)
}

/// The override `key=value` of a variant's entry; the empty string `""` removes the key (see
/// [`fairl_trainer::overrides::apply`]).
fn assignment(key: &str, value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) if s.is_empty() => format!("{key}="),
        v => format!("{key}={v}"),
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// The leaves of `table` as dotted keys, so that `train.seed = [...]` (a nested table in TOML)
/// and `"train.seed" = [...]` mean the same.
fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let key = join(prefix, k);
        match v {
            toml::Value::Table(t) => flatten(&key, t, out),
            other => out.push((key, other.clone())),
        }
    }
}

/// The label of a value in the results: strings bare, everything else as TOML.
fn label(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A filesystem-safe rendering of a value: arrays joined with `x` (`[64, 64]` is `64x64`).
fn slug_value(v: &toml::Value) -> String {
    match v {
        toml::Value::Array(a) => a.iter().map(slug_value).collect::<Vec<_>>().join("x"),
        other => label(other)
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || matches!(c, '.' | '-') {
                    c
                } else {
                    '_'
                }
            })
            .collect(),
    }
}

fn build_axis(
    name: &str,
    values: &toml::Value,
    variants: &BTreeMap<String, toml::Table>,
) -> Result<Axis, InvalidSetting> {
    let list = values
        .as_array()
        .ok_or_else(|| invalid!("grid `{name}` must be a list of values, e.g. [1, 2]"))?;
    if list.is_empty() {
        return Err(invalid!("grid `{name}` has no values"));
    }
    let mut axis = Axis {
        name: name.to_string(),
        kind: AxisKind::Key,
        fields: Vec::new(),
        keys: Vec::new(),
        values: Vec::new(),
        seed: false,
    };
    if let Some(table) = variants.get(name) {
        axis.kind = AxisKind::Variant;
        axis.fields = vec![name.to_string()];
        for v in list {
            let l = v.as_str().ok_or_else(|| {
                invalid!("grid `{name}`: {v} is not a label of [variants.{name}]")
            })?;
            let bundle = table.get(l).and_then(|b| b.as_table()).ok_or_else(|| {
                let known: Vec<&str> = table.keys().map(String::as_str).collect();
                format!(
                    "grid `{name}`: `{l}` is not in [variants.{name}] (it has {})",
                    known.join(", ")
                )
            })?;
            let mut sets = Vec::new();
            flatten("", bundle, &mut sets);
            for (k, _) in &sets {
                if !axis.keys.contains(k) {
                    axis.keys.push(k.clone());
                }
            }
            axis.values.push(AxisValue {
                labels: vec![l.to_string()],
                overrides: sets.iter().map(|(k, v)| assignment(k, v)).collect(),
                slug: slug_value(v),
            });
        }
    } else if name.contains(',') {
        axis.kind = AxisKind::Zip;
        axis.keys = name.split(',').map(|k| k.trim().to_string()).collect();
        for k in &axis.keys {
            if !k.contains('.') || k.split('.').any(str::is_empty) {
                return Err(invalid!(
                    "grid `{name}`: `{k}` is not a config key such as train.seed"
                ));
            }
        }
        axis.fields = axis.keys.clone();
        for v in list {
            let parts: Vec<toml::Value> = match v {
                toml::Value::Array(a) if a.len() == axis.keys.len() => a.clone(),
                toml::Value::Array(a) => {
                    return Err(invalid!(
                        "grid `{name}`: {v} has {} values for {} keys",
                        a.len(),
                        axis.keys.len()
                    ))
                }
                // A single value sets every key (e.g. one seed for the data and the training).
                scalar => vec![scalar.clone(); axis.keys.len()],
            };
            axis.values.push(AxisValue {
                labels: parts.iter().map(label).collect(),
                overrides: axis
                    .keys
                    .iter()
                    .zip(&parts)
                    .map(|(k, p)| format!("{k}={p}"))
                    .collect(),
                slug: {
                    let mut slugs: Vec<String> = parts.iter().map(slug_value).collect();
                    // One value for every key (a shared seed) is written once.
                    slugs.dedup();
                    slugs.join("+")
                },
            });
        }
    } else if name.contains('.') {
        axis.keys = vec![name.to_string()];
        axis.fields = axis.keys.clone();
        for v in list {
            axis.values.push(AxisValue {
                labels: vec![label(v)],
                overrides: vec![format!("{name}={v}")],
                slug: slug_value(v),
            });
        }
    } else {
        return Err(invalid!(
            "grid `{name}` is neither a config key (section.key, e.g. train.seed) nor the name \
             of a [variants.{name}] table"
        ));
    }
    let mut seen = HashSet::new();
    for v in &axis.values {
        if !seen.insert(&v.labels) {
            return Err(invalid!(
                "grid `{name}` lists {} twice",
                v.labels.join(", ")
            ));
        }
    }
    Ok(axis)
}

/// A config key set by two axes would make the cell depend on the order of the axes.
fn check_conflicts(axes: &[Axis]) -> Result<(), InvalidSetting> {
    let mut owner: HashMap<&str, &str> = HashMap::new();
    for a in axes {
        for k in &a.keys {
            if let Some(first) = owner.insert(k, &a.name) {
                return Err(invalid!(
                    "config key `{k}` is set by two grid axes, `{first}` and `{}`",
                    a.name
                ));
            }
        }
    }
    Ok(())
}

/// Seed axes: those named by `seeds`, or by default every non-variant axis whose keys all end in
/// `.seed`.
fn mark_seeds(axes: &mut [Axis], seeds: Option<&[String]>) -> Result<(), InvalidSetting> {
    match seeds {
        Some(names) => {
            for n in names {
                let axis = axes
                    .iter_mut()
                    .find(|a| a.name == *n)
                    .ok_or_else(|| invalid!("seeds: `{n}` is not a key of [grid]"))?;
                axis.seed = true;
            }
        }
        None => {
            for a in axes.iter_mut() {
                a.seed = a.kind != AxisKind::Variant
                    && a.keys.iter().all(|k| k.rsplit('.').next() == Some("seed"));
            }
        }
    }
    Ok(())
}

/// The short name of an axis in folder names: the last segment of each key (`trajectories`), or
/// the variant's name; the full key where two axes would share one.
fn short_names(axes: &[Axis]) -> Vec<String> {
    let short = |a: &Axis| match a.kind {
        AxisKind::Variant => a.name.clone(),
        _ => {
            let mut segments: Vec<&str> = a
                .keys
                .iter()
                .map(|k| k.rsplit('.').next().unwrap_or(k))
                .collect();
            segments.dedup();
            segments.join("+")
        }
    };
    let names: Vec<String> = axes.iter().map(short).collect();
    names
        .iter()
        .zip(axes)
        .map(|(n, a)| {
            if names.iter().filter(|m| *m == n).count() > 1 {
                a.keys.join("+")
            } else {
                n.clone()
            }
        })
        .collect()
}

/// The cartesian product of the axes, first axis outermost.
/// `cell`'s config parsed from the base's text `base_text`: the error names the cell.
pub(super) fn check_cell(base_text: &str, base: &Path, cell: &Cell) -> Result<(), InvalidSetting> {
    ExperimentConfig::parse(base_text, base, &cell.overrides)
        .map(|_| ())
        .map_err(|e| invalid!("cell {}: {e}", cell.slug))
}

fn expand(axes: &[Axis], set: &[String]) -> Result<Vec<Cell>, InvalidSetting> {
    let shorts = short_names(axes);
    let total: usize = axes.iter().map(|a| a.values.len()).product();
    let mut cells = Vec::with_capacity(total);
    let mut seen: HashMap<String, usize> = HashMap::new();
    for index in 0..total {
        let mut rest = index;
        let mut picks = vec![0; axes.len()];
        for (i, a) in axes.iter().enumerate().rev() {
            picks[i] = rest % a.values.len();
            rest /= a.values.len();
        }
        let mut cell = Cell {
            index,
            slug: String::new(),
            labels: Vec::new(),
            overrides: set.to_vec(),
        };
        let mut parts = Vec::new();
        for ((a, &p), short) in axes.iter().zip(&picks).zip(&shorts) {
            let v = &a.values[p];
            cell.labels.extend(v.labels.iter().cloned());
            cell.overrides.extend(v.overrides.iter().cloned());
            parts.push(format!("{short}={}", v.slug));
        }
        cell.slug = parts.join(",");
        if cell.slug.len() > 200 {
            return Err(invalid!(
                "cell folder name {} is longer than 200 characters; use shorter values or variants",
                cell.slug
            ));
        }
        if let Some(other) = seen.insert(cell.slug.clone(), index) {
            return Err(invalid!(
                "cells {other} and {index} would share the folder {}: make their values distinct",
                cell.slug
            ));
        }
        cells.push(cell);
    }
    Ok(cells)
}
