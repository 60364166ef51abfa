//! The `fairl` Python module: a thin layer over the library crates (no algorithm lives here).
//!
//! numpy arrays become a [`fairl_mdp::Dataset`], `train` runs the same code path as
//! `fairl train` (a run directory, temporary unless `out` is given), and a [`run::Run`] reads
//! that directory back into numpy arrays. Every error of the library becomes a Python exception
//! with the library's message (`ValueError` for bad input, `OSError` for files); nothing panics
//! across the boundary.

mod convert;
mod dataset;
mod errors;
mod run;

use pyo3::prelude::*;

/// fairl: inverse reinforcement learning in large state spaces (Li & Burdick's FAIRL).
#[pymodule]
fn fairl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<dataset::Dataset>()?;
    m.add_class::<run::Run>()?;
    m.add_function(wrap_pyfunction!(dataset::generate, m)?)?;
    m.add_function(wrap_pyfunction!(run::train, m)?)?;
    m.add("FairlError", m.py().get_type::<errors::FairlError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
