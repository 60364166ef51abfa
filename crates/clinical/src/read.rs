//! Reading force-plate exports: one CSV per session (or several sessions told apart by a session
//! column), validated row by row. Every problem is an error naming the file and the line.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use csv::{ReaderBuilder, StringRecord, Trim};
use fairl_mdp::env::pose::Instruction;
use fairl_mdp::MdpError;

use crate::config::{is_ignored, InputConfig};
use fairl_trainer::error::TrainError;

/// One COP sample, in the patient frame (right, forward).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// 1-based line in the file (the header is line `skip_lines + 1`).
    pub line: usize,
    /// Time stamp, in the unit of the time column (it never decreases within a session).
    pub time: f64,
    /// (right, forward) COP coordinates.
    pub pos: [f64; 2],
    /// The instruction in force; `None` for an empty (or ignored) label.
    pub label: Option<Instruction>,
}

/// The samples of one session, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The file the samples were read from.
    pub file: PathBuf,
    /// Session id (`1u`, `1s`, ...).
    pub session: String,
    /// The samples, in file order.
    pub samples: Vec<Sample>,
}

impl Recording {
    /// An error about this recording, naming the file and, when given, the line.
    pub fn error(&self, line: Option<usize>, message: impl Into<String>) -> TrainError {
        MdpError::dataset(&self.file, line, message).into()
    }
}

/// Instruction labels with the configured aliases on top of the built-in parsing.
#[derive(Debug, Clone, Default)]
pub struct Labels {
    aliases: BTreeMap<String, Option<Instruction>>,
}

/// Lower case, words joined by `-`, so that aliases match however they are spaced.
fn normalise(label: &str) -> String {
    label
        .to_lowercase()
        .split(|c: char| c == '-' || c == '_' || c == '/' || c.is_whitespace())
        .filter(|w| !w.is_empty())
        .collect::<Vec<_>>()
        .join("-")
}

impl Labels {
    /// The aliases of `[input.aliases]` (validated by the config).
    pub fn new(aliases: &BTreeMap<String, String>) -> Self {
        let aliases = aliases
            .iter()
            .map(|(k, v)| {
                let target = if is_ignored(v) {
                    None
                } else {
                    Instruction::parse_label(v)
                };
                (normalise(k), target)
            })
            .collect();
        Self { aliases }
    }

    /// `Ok(None)` for an empty or ignored label, an error for an unknown one.
    pub fn resolve(&self, label: &str) -> Result<Option<Instruction>, UnknownLabel> {
        let key = normalise(label);
        if key.is_empty() {
            return Ok(None);
        }
        if let Some(&target) = self.aliases.get(&key) {
            return Ok(target);
        }
        Instruction::parse_label(label)
            .map(Some)
            .ok_or(UnknownLabel)
    }
}

/// A label that is neither an instruction nor an alias.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownLabel;

/// Reads every file; a session id may appear in one file only.
pub fn read_recordings(
    files: &[PathBuf],
    input: &InputConfig,
) -> Result<Vec<Recording>, TrainError> {
    let mut out: Vec<Recording> = Vec::new();
    for file in files {
        for rec in read_file(file, input)? {
            if let Some(other) = out.iter().find(|r| r.session == rec.session) {
                return Err(rec.error(
                    None,
                    format!(
                        "session `{}` also appears in {}; give each session its own id",
                        rec.session,
                        other.file.display()
                    ),
                ));
            }
            out.push(rec);
        }
    }
    Ok(out)
}

/// Column indices of the configured names.
struct Columns {
    time: usize,
    instruction: usize,
    session: Option<usize>,
    /// x, y; or Fx, Fy, Fz, Mx, My with the plate.
    values: Vec<(usize, String)>,
}

fn find_columns(
    path: &Path,
    header: &StringRecord,
    line: usize,
    input: &InputConfig,
) -> Result<Columns, TrainError> {
    let names: Vec<&str> = header.iter().collect();
    let find = |key: &str, name: &str| -> Result<usize, TrainError> {
        // An exact match first, then one that ignores case.
        names
            .iter()
            .position(|n| *n == name)
            .or_else(|| names.iter().position(|n| n.eq_ignore_ascii_case(name)))
            .ok_or_else(|| {
                MdpError::dataset(
                    path,
                    Some(line),
                    format!(
                        "missing column `{name}` (input.{key}); the header has: {}",
                        names.join(", ")
                    ),
                )
                .into()
            })
    };
    let values = match &input.plate {
        None => vec![("x", &input.x), ("y", &input.y)],
        Some(p) => vec![
            ("plate.fx", &p.fx),
            ("plate.fy", &p.fy),
            ("plate.fz", &p.fz),
            ("plate.mx", &p.mx),
            ("plate.my", &p.my),
        ],
    };
    Ok(Columns {
        time: find("time", &input.time)?,
        instruction: find("instruction", &input.instruction)?,
        session: match &input.session {
            Some(s) => Some(find("session", s)?),
            None => None,
        },
        values: values
            .into_iter()
            .map(|(key, name)| Ok((find(key, name)?, name.clone())))
            .collect::<Result<_, TrainError>>()?,
    })
}

/// Reads one file into its sessions (one, named after the file, without a session column).
pub fn read_file(path: &Path, input: &InputConfig) -> Result<Vec<Recording>, TrainError> {
    let at =
        |line: Option<usize>, m: String| -> TrainError { MdpError::dataset(path, line, m).into() };
    let bytes = std::fs::read(path).map_err(|e| at(None, format!("cannot read: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| at(None, format!("not UTF-8 text: {e}")))?;
    // Skip the preamble by lines; line numbers below add it back.
    let mut body = text.as_str();
    for skipped in 0..input.skip_lines {
        match body.find('\n') {
            Some(i) => body = &body[i + 1..],
            None => {
                return Err(at(
                    None,
                    format!(
                        "has {skipped} lines, fewer than input.skip_lines = {}",
                        input.skip_lines
                    ),
                ))
            }
        }
    }
    let offset = input.skip_lines;
    let mut reader = ReaderBuilder::new()
        .delimiter(input.delimiter.as_bytes()[0])
        .trim(Trim::All)
        .has_headers(true)
        .flexible(false)
        .from_reader(body.as_bytes());
    let csv_err = |e: csv::Error| -> TrainError {
        let line = e.position().map(|p| p.line() as usize + offset);
        let message = match e.kind() {
            csv::ErrorKind::UnequalLengths {
                expected_len, len, ..
            } => {
                format!("{len} fields where the header has {expected_len}")
            }
            _ => e.to_string(),
        };
        at(line, message)
    };
    let header = reader.headers().map_err(csv_err)?.clone();
    let header_line = offset + 1;
    if header.iter().all(|h| h.is_empty()) {
        return Err(at(Some(header_line), "empty file: no header".into()));
    }
    let cols = find_columns(path, &header, header_line, input)?;
    let labels = Labels::new(&input.aliases);
    let file_session = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "session".into());
    let mut sessions: Vec<Recording> = Vec::new();
    let mut record = StringRecord::new();
    loop {
        match reader.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(csv_err(e)),
        }
        let line = record.position().map(|p| p.line() as usize).unwrap_or(0) + offset;
        if record.iter().all(|f| f.is_empty()) {
            continue; // a blank line
        }
        let number = |(col, name): &(usize, String)| -> Result<f64, TrainError> {
            let raw = &record[*col];
            match raw.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(v) => Err(at(Some(line), format!("column `{name}` is {v}"))),
                Err(_) if raw.is_empty() => {
                    Err(at(Some(line), format!("column `{name}` is empty")))
                }
                Err(_) => Err(at(
                    Some(line),
                    format!("column `{name}`: `{raw}` is not a number"),
                )),
            }
        };
        let time = number(&(cols.time, input.time.clone()))?;
        let values = cols
            .values
            .iter()
            .map(number)
            .collect::<Result<Vec<f64>, _>>()?;
        let (x, y) = match &input.plate {
            None => (values[0], values[1]),
            Some(p) => {
                let (fx, fy, fz, mx, my) = (values[0], values[1], values[2], values[3], values[4]);
                if fz.abs() <= p.min_fz {
                    return Err(at(
                        Some(line),
                        format!("vertical force `{}` = {fz}: the COP is undefined (nobody on the plate?)", p.fz),
                    ));
                }
                ((-p.height * fx - my) / fz, (p.height * fy + mx) / fz)
            }
        };
        if !(x.is_finite() && y.is_finite()) {
            // Only possible from the plate formula, with a vanishing Fz.
            return Err(at(
                Some(line),
                format!("the centre of pressure ({x}, {y}) is not finite"),
            ));
        }
        let pos = [input.right.pick(x, y), input.forward.pick(x, y)];
        let raw_label = &record[cols.instruction];
        let label = labels.resolve(raw_label).map_err(|UnknownLabel| {
            at(
                Some(line),
                format!(
                    "unknown instruction `{raw_label}` in column `{}`; expected one of {} \
                     (or add it to [input.aliases])",
                    input.instruction,
                    Instruction::ALL.map(|i| i.name()).join(", ")
                ),
            )
        })?;
        let session = match cols.session {
            Some(c) if record[c].is_empty() => {
                return Err(at(Some(line), "empty session id".into()))
            }
            Some(c) => record[c].to_string(),
            None => file_session.clone(),
        };
        let rec = match sessions.iter().position(|r| r.session == session) {
            Some(i) => &mut sessions[i],
            None => {
                sessions.push(Recording {
                    file: path.to_path_buf(),
                    session,
                    samples: Vec::new(),
                });
                sessions.last_mut().expect("just pushed")
            }
        };
        if let Some(prev) = rec.samples.last() {
            if time < prev.time {
                return Err(at(
                    Some(line),
                    format!(
                        "time goes backwards: {time} after {} on line {} (session `{}`)",
                        prev.time, prev.line, rec.session
                    ),
                ));
            }
        }
        rec.samples.push(Sample {
            line,
            time,
            pos,
            label,
        });
    }
    if sessions.is_empty() {
        return Err(at(None, "no data rows after the header".into()));
    }
    Ok(sessions)
}
