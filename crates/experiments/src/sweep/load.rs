//! Reading a sweep file: expansion and validation of its cells ([`super::spec`]), then its
//! plots against the expanded axes ([`super::plots`]).

use std::collections::HashSet;
use std::path::Path;

use fairl_trainer::error::TrainError;

use super::plots::default_plots;
use super::spec::{self, Cell, Sweep};

impl Sweep {
    /// Reads and expands the sweep file at `path` (with its `[quick]` table when `quick`) and
    /// validates every cell's config and every plot.
    pub fn load(path: &Path, quick: bool) -> Result<Self, TrainError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        Self::parse(&text, path, quick)
    }

    /// As [`Sweep::load`], but checking no cell's config: for a process that runs one cell (a
    /// `--jobs` child), which checks its own with [`Sweep::check_cell`]. A sweep has thousands of
    /// cells, and checking them all costs each child more than a small cell's training.
    pub fn load_unchecked(path: &Path, quick: bool) -> Result<Self, TrainError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        Self::parse_checking(&text, path, quick, false)
    }

    /// Checks `cell`'s config (the base with the cell's overrides), as [`Sweep::load`] checks
    /// every cell's.
    pub fn check_cell(&self, cell: &Cell) -> Result<(), TrainError> {
        let base_text =
            std::fs::read_to_string(&self.base).map_err(|e| TrainError::io(&self.base, e))?;
        spec::check_cell(&base_text, &self.base, cell).map_err(|e| TrainError::Config {
            file: self.file.clone(),
            message: e.to_string(),
        })
    }

    /// As [`Sweep::load`] for the sweep text `text` located at `path` (the base config is found
    /// relative to its folder).
    pub fn parse(text: &str, path: &Path, quick: bool) -> Result<Self, TrainError> {
        Self::parse_checking(text, path, quick, true)
    }

    fn parse_checking(
        text: &str,
        path: &Path,
        quick: bool,
        check_cells: bool,
    ) -> Result<Self, TrainError> {
        let err = |message: String| TrainError::Config {
            file: path.to_path_buf(),
            message,
        };
        let (mut sweep, written) = Sweep::expand(text, path, quick, check_cells)?;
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
