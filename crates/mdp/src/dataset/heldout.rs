//! `heldout.csv`: trips kept out of training, for route metrics and the held-out likelihood.
//!
//! The same columns as `demos.csv` (`trajectory,step,state,action[,goal]`), read with the same
//! checks against the dataset's MDP. A generator writes it beside the dataset (road networks do);
//! [`Dataset::read`] leaves it alone, so a dataset without it reads as before.

use std::path::Path;

use super::read::read_demos;
use super::write::write_demos_to;
use super::{Dataset, HELDOUT_FILE};
use crate::demos::Demonstrations;
use crate::error::MdpError;
use crate::io::write_atomic_with;

impl Dataset {
    /// Reads `dir/heldout.csv` against this dataset's MDP: `None` when the file is absent.
    ///
    /// Errors name the file and line as [`Dataset::read`] does; held-out trips must carry
    /// destinations exactly when the training demonstrations do.
    pub fn read_heldout(&self, dir: &Path) -> Result<Option<Demonstrations>, MdpError> {
        let path = dir.join(HELDOUT_FILE);
        if !path.is_file() {
            return Ok(None);
        }
        let demos = read_demos(&path, &self.mdp.transitions)?;
        if demos.has_goals() != self.demos.has_goals() {
            let why = if self.demos.has_goals() {
                "has no `goal` column while demos.csv has one"
            } else {
                "has a `goal` column while demos.csv has none"
            };
            return Err(MdpError::dataset(path, Some(1), why));
        }
        Ok(Some(demos))
    }

    /// Writes `heldout` as `dir/heldout.csv`, atomically (the dataset itself is written by
    /// [`Dataset::write`]).
    pub fn write_heldout(dir: &Path, heldout: &Demonstrations) -> Result<(), MdpError> {
        write_atomic_with(&dir.join(HELDOUT_FILE), |w| write_demos_to(w, heldout))
    }
}
