//! Reading a sweep file: expansion and validation of its cells ([`super::spec`]), then its
//! plots against the expanded axes ([`super::plots`]).

use std::collections::HashSet;
use std::path::Path;

use fairl_trainer::error::TrainError;

use super::plots::default_plots;
use super::spec::Sweep;

impl Sweep {
    /// Reads and expands the sweep file at `path` (with its `[quick]` table when `quick`) and
    /// validates every cell's config and every plot.
    pub fn load(path: &Path, quick: bool) -> Result<Self, TrainError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        Self::parse(&text, path, quick)
    }

    /// As [`Sweep::load`] for the sweep text `text` located at `path` (the base config is found
    /// relative to its folder).
    pub fn parse(text: &str, path: &Path, quick: bool) -> Result<Self, TrainError> {
        let err = |message: String| TrainError::Config {
            file: path.to_path_buf(),
            message,
        };
        let (mut sweep, written) = Sweep::expand(text, path, quick)?;
        let plots = if written.is_empty() {
            default_plots(&sweep)
        } else {
            written
        };
        sweep.plots = plots
            .into_iter()
            .map(|p| p.resolve(&sweep))
            .collect::<Result<_, _>>()
            .map_err(|e| err(e.0))?;
        let mut files = HashSet::new();
        for p in &sweep.plots {
            let f = p.file.clone().unwrap_or_default();
            if !files.insert(f.clone()) {
                return Err(err(format!("two plots write {f}; give one a `file`")));
            }
        }
        Ok(sweep)
    }
}
