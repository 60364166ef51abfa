//! `geometry.csv` of a road dataset: where each state (a directed segment) lies, for maps.
//!
//! ```text
//! state,x0,y0,x1,y1
//! 0,12.5,-3.25,112.5,-1
//! ```
//!
//! One row per state in state order: the segment's start and end point in metres (x east, y
//! north; the projection of [`super::osm`] or the city's plane), to the centimetre.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::MdpError;
use crate::io::write_atomic;

/// The file name inside a dataset directory.
pub const GEOMETRY_FILE: &str = "geometry.csv";

const HEADER: &str = "state,x0,y0,x1,y1";

/// Writes `dir/geometry.csv` atomically.
pub fn write_geometry(dir: &Path, geometry: &[[f64; 4]]) -> Result<(), MdpError> {
    let mut text = String::with_capacity(geometry.len() * 40 + HEADER.len() + 1);
    text.push_str(HEADER);
    text.push('\n');
    for (s, g) in geometry.iter().enumerate() {
        // Centimetres are plenty for a map and keep a million-segment file near 40 MB.
        let [x0, y0, x1, y1] = g.map(|v| (v * 100.0).round() / 100.0);
        writeln!(text, "{s},{x0},{y0},{x1},{y1}").expect("writing to a String");
    }
    write_atomic(&dir.join(GEOMETRY_FILE), text.as_bytes())
}

/// Reads `dir/geometry.csv`: `None` when the file is absent. Errors name the file and the
/// line (the header is line 1): a wrong header, a row without five fields, a state out of
/// order, a coordinate that is not a finite number.
pub fn read_geometry(dir: &Path) -> Result<Option<Vec<[f64; 4]>>, MdpError> {
    let path = dir.join(GEOMETRY_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| MdpError::io(&path, e))?;
    let bad = |line: usize, message: String| MdpError::dataset(&path, Some(line), message);
    let mut lines = text.lines();
    match lines.next().map(str::trim) {
        Some(HEADER) => {}
        other => {
            return Err(bad(
                1,
                format!(
                    "header is `{}`, expected `{HEADER}`",
                    other.unwrap_or_default()
                ),
            ))
        }
    }
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let number = i + 2;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != 5 {
            return Err(bad(
                number,
                format!("{} fields, expected 5 ({HEADER})", fields.len()),
            ));
        }
        if fields[0].parse::<usize>().ok() != Some(out.len()) {
            return Err(bad(
                number,
                format!(
                    "state `{}` where state {} was expected (one row per state, in order)",
                    fields[0],
                    out.len()
                ),
            ));
        }
        let mut row = [0.0; 4];
        for (v, f) in row.iter_mut().zip(&fields[1..]) {
            *v = match f.parse::<f64>() {
                Ok(x) if x.is_finite() => x,
                _ => return Err(bad(number, format!("`{f}` is not a finite coordinate"))),
            };
        }
        out.push(row);
    }
    Ok(Some(out))
}
