//! `train.batch_size`: a number of pairs, or `"all"` of them.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Observed (state, action) pairs per gradient step: `400` or `"all"` (one full-batch step per
/// epoch, whatever the number of training pairs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BatchSize {
    /// Every training pair in one batch.
    All,
    /// At most this many pairs per batch (at least 1).
    Pairs(usize),
}

impl BatchSize {
    /// Pairs per batch out of `pairs` training pairs (at least 1).
    pub fn pairs(&self, pairs: usize) -> usize {
        match *self {
            BatchSize::All => pairs.max(1),
            BatchSize::Pairs(n) => n.min(pairs).max(1),
        }
    }

    /// Gradient steps per epoch over `pairs` training pairs.
    pub fn steps(&self, pairs: usize) -> usize {
        pairs.div_ceil(self.pairs(pairs)).max(1)
    }

    /// Whether a batch holds all of `pairs` training pairs.
    pub fn is_full(&self, pairs: usize) -> bool {
        self.pairs(pairs) >= pairs
    }
}

impl Serialize for BatchSize {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            BatchSize::All => serializer.serialize_str("all"),
            BatchSize::Pairs(n) => serializer.serialize_u64(*n as u64),
        }
    }
}

impl<'de> Deserialize<'de> for BatchSize {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Number(i64),
            Word(String),
        }
        match Raw::deserialize(deserializer)
            .map_err(|_| D::Error::custom("expected a number of pairs (e.g. 400) or \"all\""))?
        {
            Raw::Number(n) if n >= 1 => Ok(BatchSize::Pairs(n as usize)),
            Raw::Number(n) => Err(D::Error::custom(format!(
                "batch_size = {n}: must be at least 1, or \"all\" for every pair in one batch"
            ))),
            Raw::Word(w) if w == "all" => Ok(BatchSize::All),
            Raw::Word(w) => Err(D::Error::custom(format!(
                "batch_size = {w:?}: expected a number of pairs (e.g. 400) or \"all\""
            ))),
        }
    }
}
