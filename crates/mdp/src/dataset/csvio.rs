//! Streaming CSV input with errors that name the file and line, and float output that reads back
//! bit-exactly.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use csv::{ByteRecord, ReaderBuilder, Trim};

use crate::error::MdpError;

/// Cap on capacities reserved from sizes announced in `mdp.toml` before the data confirms them,
/// so that a corrupt header can never trigger a huge allocation.
pub(crate) const RESERVE_CAP: usize = 1 << 22;

/// A CSV file read record by record into one reused buffer.
pub(crate) struct CsvInput {
    pub path: PathBuf,
    reader: csv::Reader<File>,
    record: ByteRecord,
    width: usize,
    /// 1-based line of the current record (1 = header).
    pub line: usize,
}

impl CsvInput {
    /// Opens `path`; `Ok(None)` when it does not exist.
    pub fn open(path: &Path) -> Result<Option<Self>, MdpError> {
        let file = match File::open(path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(MdpError::dataset(path, None, format!("cannot open: {e}"))),
        };
        // Fields are trimmed by `field` and `header` instead of the reader's `Trim::All`, which
        // doubled the time to read a 25-million-line transitions.csv.
        let reader = ReaderBuilder::new()
            .has_headers(true)
            .flexible(true)
            .trim(Trim::None)
            .buffer_capacity(1 << 16)
            .from_reader(file);
        Ok(Some(Self {
            path: path.to_path_buf(),
            reader,
            record: ByteRecord::new(),
            width: 0,
            line: 1,
        }))
    }

    /// Opens a required file: a missing one is an error naming it.
    pub fn open_required(path: &Path) -> Result<Self, MdpError> {
        Self::open(path)?.ok_or_else(|| MdpError::dataset(path, None, "required file is missing"))
    }

    /// An error at the current line.
    pub fn err(&self, message: impl Into<String>) -> MdpError {
        MdpError::dataset(&self.path, Some(self.line), message)
    }

    /// An error without a line (a problem of the file as a whole).
    pub fn err_file(&self, message: impl Into<String>) -> MdpError {
        MdpError::dataset(&self.path, None, message)
    }

    fn csv_err(&self, e: csv::Error) -> MdpError {
        let line = e.position().map(|p| p.line() as usize).or(Some(self.line));
        MdpError::dataset(&self.path, line, format!("malformed CSV: {e}"))
    }

    /// The header's column names (trimmed); an empty file is an error.
    pub fn header(&mut self, expected: &str) -> Result<Vec<String>, MdpError> {
        self.line = 1;
        let header = match self.reader.byte_headers() {
            Ok(h) => h.clone(),
            Err(e) => return Err(self.csv_err(e)),
        };
        if header.is_empty() || (header.len() == 1 && header[0].trim_ascii().is_empty()) {
            return Err(self.err(format!("empty file: expected a header line `{expected}`")));
        }
        let mut names = Vec::with_capacity(header.len());
        for field in header.iter() {
            match std::str::from_utf8(field) {
                Ok(name) => names.push(name.trim().to_string()),
                Err(_) => return Err(self.err("header is not valid UTF-8")),
            }
        }
        self.width = names.len();
        Ok(names)
    }

    /// Maps the expected column names to their positions in the header (any order); missing,
    /// duplicate or unexpected columns are errors on line 1.
    pub fn columns<const K: usize>(&mut self, expected: [&str; K]) -> Result<[usize; K], MdpError> {
        Ok(self.columns_and_optional(expected, None)?.0)
    }

    /// [`CsvInput::columns`] with one more column that may be absent: its position, or `None`.
    pub fn columns_and_optional<const K: usize>(
        &mut self,
        expected: [&str; K],
        optional: Option<&str>,
    ) -> Result<([usize; K], Option<usize>), MdpError> {
        let mut list = expected.join(",");
        if let Some(o) = optional {
            list = format!("{list}[,{o}]");
        }
        let names = self.header(&list)?;
        for (i, name) in names.iter().enumerate() {
            if !expected.contains(&name.as_str()) && optional != Some(name.as_str()) {
                return Err(self.err(format!("unexpected column `{name}` (expected {list})")));
            }
            if names[..i].contains(name) {
                return Err(self.err(format!("duplicate column `{name}`")));
            }
        }
        let mut idx = [0; K];
        for (slot, want) in idx.iter_mut().zip(expected) {
            *slot = names
                .iter()
                .position(|n| n == want)
                .ok_or_else(|| self.err(format!("missing column `{want}` (expected {list})")))?;
        }
        let extra = optional.and_then(|o| names.iter().position(|n| n == o));
        Ok((idx, extra))
    }

    /// Reads the next record; `false` at the end. A record must have as many fields as the
    /// header.
    pub fn next(&mut self) -> Result<bool, MdpError> {
        match self.reader.read_byte_record(&mut self.record) {
            Ok(false) => Ok(false),
            Ok(true) => {
                self.line = self
                    .record
                    .position()
                    .map_or(self.line + 1, |p| p.line() as usize);
                if self.record.len() != self.width {
                    return Err(self.err(format!(
                        "expected {} fields, found {}",
                        self.width,
                        self.record.len()
                    )));
                }
                Ok(true)
            }
            Err(e) => Err(self.csv_err(e)),
        }
    }

    /// Field `col` without surrounding ASCII whitespace.
    fn field(&self, col: usize) -> &[u8] {
        self.record.get(col).unwrap_or(b"").trim_ascii()
    }

    fn shown(&self, col: usize) -> String {
        let text = String::from_utf8_lossy(self.field(col));
        if text.chars().count() > 40 {
            format!("{}...", text.chars().take(40).collect::<String>())
        } else {
            text.into_owned()
        }
    }

    /// A non-negative integer field.
    pub fn index(&self, col: usize, name: &str) -> Result<u64, MdpError> {
        parse_u64(self.field(col)).ok_or_else(|| {
            self.err(format!(
                "column `{name}`: `{}` is not a non-negative integer",
                self.shown(col)
            ))
        })
    }

    /// A non-negative integer field that must be below `limit` (what = e.g. "states").
    pub fn index_below(
        &self,
        col: usize,
        name: &str,
        limit: usize,
        what: &str,
    ) -> Result<usize, MdpError> {
        let v = self.index(col, name)?;
        match usize::try_from(v) {
            Ok(v) if v < limit => Ok(v),
            _ => Err(self.err(format!("{name} {v} is out of range ({what} = {limit})"))),
        }
    }

    /// A finite f64 field.
    pub fn float64(&self, col: usize, name: &str) -> Result<f64, MdpError> {
        let v: Option<f64> = std::str::from_utf8(self.field(col))
            .ok()
            .and_then(|s| s.parse().ok());
        self.finite(col, name, v)
    }

    /// A finite f32 field (parsed directly as f32, so that shortest round-trip text gives back
    /// the exact value).
    pub fn float32(&self, col: usize, name: &str) -> Result<f32, MdpError> {
        let v: Option<f32> = std::str::from_utf8(self.field(col))
            .ok()
            .and_then(|s| s.parse().ok());
        self.finite(col, name, v).map(|v| v as f32)
    }

    fn finite<T: Into<f64> + Copy>(
        &self,
        col: usize,
        name: &str,
        v: Option<T>,
    ) -> Result<f64, MdpError> {
        match v.map(Into::into) {
            Some(v) if v.is_finite() => Ok(v),
            Some(_) => Err(self.err(format!(
                "column `{name}`: `{}` is not a finite number",
                self.shown(col)
            ))),
            None => Err(self.err(format!(
                "column `{name}`: `{}` is not a number",
                self.shown(col)
            ))),
        }
    }
}

/// Parses ASCII digits (an optional leading `+`) into a u64 without allocating.
fn parse_u64(bytes: &[u8]) -> Option<u64> {
    let digits = bytes.strip_prefix(b"+").unwrap_or(bytes);
    if digits.is_empty() {
        return None;
    }
    digits.iter().try_fold(0u64, |acc, &b| {
        if b.is_ascii_digit() {
            acc.checked_mul(10)?.checked_add(u64::from(b - b'0'))
        } else {
            None
        }
    })
}

/// Writes an f32 in Rust's shortest round-trip form; very small or large magnitudes use the
/// (equally exact) exponent form so that no line grows to dozens of zeros.
pub(crate) fn write_f32(w: &mut impl Write, v: f32) -> io::Result<()> {
    let a = v.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) {
        write!(w, "{v}")
    } else {
        write!(w, "{v:e}")
    }
}

/// Writes an f64 like [`write_f32`].
pub(crate) fn write_f64(w: &mut impl Write, v: f64) -> io::Result<()> {
    let a = v.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) {
        write!(w, "{v}")
    } else {
        write!(w, "{v:e}")
    }
}

/// Formats a sum for a message: up to nine decimals, trailing zeros trimmed.
pub(crate) fn short(x: f64) -> String {
    let s = format!("{x:.9}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".to_string()
    } else {
        s.to_string()
    }
}
