//! `--shard I/N`: a job array's part of a sweep.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use std::str::FromStr;

/// `--shard I/N`: the cells whose index is `I - 1` modulo `N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based.
    pub index: usize,
    /// Number of parts the sweep is split into (`N`).
    pub count: usize,
}

impl Shard {
    /// Every cell.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// Whether the cell with 0-based position `index` in the sweep belongs to this shard.
    pub fn contains(&self, index: usize) -> bool {
        index % self.count == self.index - 1
    }
}

impl FromStr for Shard {
    type Err = InvalidSetting;
    /// Parses `I/N` with `1 <= I <= N`.
    fn from_str(s: &str) -> Result<Self, InvalidSetting> {
        let bad = || format!("`{s}` is not I/N (for example 2/8: the second of 8 parts)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let i: usize = i.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if n == 0 {
            return Err(invalid!(
                "shard {s}: the number of parts must be at least 1"
            ));
        }
        if !(1..=n).contains(&i) {
            return Err(invalid!("shard {s}: the part must lie in 1..={n}"));
        }
        Ok(Shard { index: i, count: n })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}
