//! `--only FIELD=VALUE`: a sweep restricted to some of its cells, such as one row of a table or
//! one round of a tuning, with reports of those cells alone.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use std::fmt;
use std::str::FromStr;

use super::spec::Sweep;

/// One `--only` argument: a results column of the sweep (an axis field such as `method` or
/// `data.generate.trajectories`) and one of its values.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Only {
    /// The results column, e.g. `method`.
    pub field: String,
    /// Its value as results.csv writes it, e.g. `maxent`.
    pub value: String,
}

impl FromStr for Only {
    type Err = InvalidSetting;
    /// Parses `FIELD=VALUE`.
    fn from_str(s: &str) -> Result<Self, InvalidSetting> {
        match s.split_once('=') {
            Some((field, value)) if !field.trim().is_empty() && !value.trim().is_empty() => {
                Ok(Only {
                    field: field.trim().to_string(),
                    value: value.trim().to_string(),
                })
            }
            _ => Err(invalid!(
                "`{s}` is not FIELD=VALUE (for example method=maxent: the cells whose method is maxent)"
            )),
        }
    }
}

impl fmt::Display for Only {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}={}", self.field, self.value)
    }
}

impl Sweep {
    /// This sweep with only the cells that `only` selects: for every field it names, a cell's
    /// value must be one of the values given for that field (so `method=a method=b` keeps both
    /// methods, and `method=a data.generate.trajectories=16` one row). The restriction is kept in
    /// [`Sweep::only`] for the reports' command line. A field the sweep does not have, or a value
    /// no cell has, is refused with a message naming the argument and what there is instead.
    pub fn restricted(&self, only: &[Only]) -> Result<Sweep, InvalidSetting> {
        let fields: Vec<&str> = self.fields().into_iter().map(|(f, _)| f).collect();
        let mut wanted: Vec<(usize, Vec<&str>)> = Vec::new();
        for o in only {
            let position = fields.iter().position(|f| *f == o.field).ok_or_else(|| {
                invalid!(
                    "--only {o}: the sweep `{}` has no field `{}` (its fields: {})",
                    self.name,
                    o.field,
                    fields.join(", ")
                )
            })?;
            let mut values: Vec<&str> = Vec::new();
            for cell in &self.cells {
                let label = cell.labels[position].as_str();
                if !values.contains(&label) {
                    values.push(label);
                }
            }
            if !values.contains(&o.value.as_str()) {
                return Err(invalid!(
                    "--only {o}: no cell of the sweep `{}` has {} = {} (its values: {})",
                    self.name,
                    o.field,
                    o.value,
                    values.join(", ")
                ));
            }
            match wanted.iter_mut().find(|(p, _)| *p == position) {
                Some((_, vs)) => vs.push(&o.value),
                None => wanted.push((position, vec![&o.value])),
            }
        }
        let cells = self
            .cells
            .iter()
            .filter(|c| {
                wanted
                    .iter()
                    .all(|(p, vs)| vs.contains(&c.labels[*p].as_str()))
            })
            .cloned()
            .collect();
        Ok(Sweep {
            cells,
            only: only.iter().map(ToString::to_string).collect(),
            ..self.clone()
        })
    }
}
