//! Reading `transitions.csv` into the CSR layout.
//!
//! Files written by fairl (and most others) are grouped by (state, action) in increasing order;
//! those are built straight into the CSR arrays in one streaming pass, at about 8 bytes per
//! entry. Any other row order is accepted too: when the first pass meets a pair out of order it
//! stops, and a second pass collects all entries with their lines and sorts them (about 24 bytes
//! per entry). Both passes report the same problems.
//!
//! A (state, action) pair without rows is unavailable (variable action sets, the docs of
//! [`crate::mdp`]) and gets an empty CSR row. Each state is checked once its rows have gone by
//! (`Progress`): a state without any row must be terminal in `mdp.toml`, and a terminal state
//! lists either every action (the format before variable action sets, whose rows planning
//! ignores) or none. Empty rows are only added for states that pass, so a header that claims
//! many states with a short file is refused before its offsets are allocated.

use std::path::Path;

use super::csvio::{short, CsvInput, RESERVE_CAP};
use super::ROW_SUM_TOLERANCE;
use crate::error::MdpError;
use crate::mdp::Transitions;

const COLUMNS: [&str; 4] = ["state", "action", "next_state", "prob"];

/// One parsed, range-checked row.
#[derive(Clone, Copy)]
struct Entry {
    row: usize,
    line: usize,
    next: u32,
    prob: f32,
}

struct Input {
    csv: CsvInput,
    cols: [usize; 4],
    states: usize,
    actions: usize,
}

impl Input {
    fn open(path: &Path, states: usize, actions: usize) -> Result<Self, MdpError> {
        let mut csv = CsvInput::open_required(path)?;
        let cols = csv.columns(COLUMNS)?;
        Ok(Self {
            csv,
            cols,
            states,
            actions,
        })
    }

    fn next(&mut self) -> Result<Option<Entry>, MdpError> {
        if !self.csv.next()? {
            return Ok(None);
        }
        let (c, [cs, ca, cn, cp]) = (&self.csv, self.cols);
        let state = c.index_below(cs, "state", self.states, "states")?;
        let action = c.index_below(ca, "action", self.actions, "actions")?;
        let next = c.index_below(cn, "next_state", self.states, "states")? as u32;
        let prob = c.float32(cp, "prob")?;
        if prob < 0.0 {
            return Err(c.err(format!(
                "state {state} action {action}: negative probability {prob}"
            )));
        }
        Ok(Some(Entry {
            row: state * self.actions + action,
            line: c.line,
            next,
            prob,
        }))
    }
}

/// Reads and validates `transitions.csv` for an MDP of the given size, whose terminal states
/// (`mdp.toml`'s `terminal`, in range) are `terminal`.
pub(crate) fn read_transitions(
    path: &Path,
    states: usize,
    actions: usize,
    terminal: &[u32],
) -> Result<Transitions, MdpError> {
    let mut terminal = terminal.to_vec();
    terminal.sort_unstable();
    terminal.dedup();
    let progress = Progress {
        path,
        actions,
        terminal: &terminal,
        state: 0,
        count: 0,
        first_line: None,
    };
    match read_grouped(path, states, actions, progress.clone())? {
        Some(t) => Ok(t),
        None => read_any_order(path, states, actions, progress),
    }
}

/// The state whose rows are going by, checked when the next state's rows begin.
#[derive(Clone)]
struct Progress<'a> {
    path: &'a Path,
    actions: usize,
    /// Sorted and deduplicated; searched rather than expanded to S flags, which a header could
    /// make huge.
    terminal: &'a [u32],
    state: usize,
    /// The available actions of `state` seen so far.
    count: usize,
    /// The first line of `state`'s rows.
    first_line: Option<usize>,
}

impl Progress<'_> {
    /// Before the group of `row` (rows ascending), whose first line is `line`, is appended:
    /// checks every state that ends before it and pads the CSR with empty rows up to `row`.
    fn enter(&mut self, csr: &mut Csr, row: usize, line: usize) -> Result<(), MdpError> {
        while self.state < row / self.actions {
            self.close(csr)?;
        }
        pad(csr, row);
        self.count += 1;
        self.first_line = Some(self.first_line.map_or(line, |l| l.min(line)));
        Ok(())
    }

    /// After the last group: checks the remaining states, padding the CSR to `states` states.
    fn finish(&mut self, csr: &mut Csr, states: usize) -> Result<(), MdpError> {
        while self.state < states {
            self.close(csr)?;
        }
        Ok(())
    }

    /// Checks `state` now that all its rows have gone by, pads it to its last action and moves
    /// on to the next state.
    fn close(&mut self, csr: &mut Csr) -> Result<(), MdpError> {
        let (s, n, all) = (self.state, self.count, self.actions);
        let terminal = self.terminal.binary_search(&(s as u32)).is_ok();
        if terminal && n > 0 && n < all {
            return Err(MdpError::dataset(
                self.path,
                self.first_line,
                format!(
                    "state {s} is terminal (mdp.toml `terminal`) but lists {n} of the {all} \
                     actions: list every action of a terminal state (its rows are ignored) or \
                     none, or remove it from `terminal`"
                ),
            ));
        }
        if !terminal && n == 0 {
            return Err(MdpError::dataset(
                self.path,
                None,
                format!(
                    "state {s} has no transitions, so no available action: give it at least one \
                     (state, action) row, or list it in mdp.toml's `terminal` if an episode ends \
                     there"
                ),
            ));
        }
        pad(csr, (s + 1) * all);
        (self.state, self.count, self.first_line) = (s + 1, 0, None);
        Ok(())
    }
}

/// Appends empty rows (unavailable pairs) until the CSR has `rows` rows.
fn pad(csr: &mut Csr, rows: usize) {
    let end = csr.next.len();
    while csr.offsets.len() - 1 < rows {
        csr.offsets.push(end);
    }
}

/// The growing CSR arrays.
struct Csr {
    offsets: Vec<usize>,
    next: Vec<u32>,
    probs: Vec<f32>,
}

/// Checks one complete (state, action) group (already sorted by successor) and appends it.
/// Duplicates are an error at once; a bad sum is returned so the caller can decide when to raise it.
fn push_group(
    csr: &mut Csr,
    group: &[Entry],
    actions: usize,
    path: &Path,
) -> Result<Option<MdpError>, MdpError> {
    let Some(first) = group.first() else {
        return Ok(None);
    };
    let (s, a) = (first.row / actions, first.row % actions);
    if let Some(w) = group.windows(2).find(|w| w[0].next == w[1].next) {
        let line = w[0].line.max(w[1].line);
        return Err(MdpError::dataset(
            path,
            Some(line),
            format!(
                "state {s} action {a}: duplicate next_state {} (also on line {})",
                w[0].next,
                w[0].line.min(w[1].line)
            ),
        ));
    }
    let sum: f64 = group.iter().map(|e| e.prob as f64).sum();
    let problem = ((sum - 1.0).abs() > ROW_SUM_TOLERANCE).then(|| {
        let line = group.iter().map(|e| e.line).min();
        MdpError::dataset(
            path,
            line,
            format!(
                "state {s} action {a}: probabilities sum to {}, expected 1",
                short(sum)
            ),
        )
    });
    csr.next.extend(group.iter().map(|e| e.next));
    csr.probs.extend(group.iter().map(|e| e.prob));
    csr.offsets.push(csr.next.len());
    Ok(problem)
}

fn finish(path: &Path, states: usize, actions: usize, csr: Csr) -> Result<Transitions, MdpError> {
    let Csr {
        offsets,
        mut next,
        mut probs,
    } = csr;
    next.shrink_to_fit();
    probs.shrink_to_fit();
    Transitions::new(states, actions, offsets, next, probs)
        .map_err(|e| MdpError::dataset(path, None, e.to_string()))
}

/// One streaming pass for a file grouped by (state, action) in increasing order; `Ok(None)` when
/// a pair turns up out of order (the caller then falls back to [`read_any_order`]).
fn read_grouped(
    path: &Path,
    states: usize,
    actions: usize,
    mut progress: Progress,
) -> Result<Option<Transitions>, MdpError> {
    let mut input = Input::open(path, states, actions)?;
    let rows = states * actions;
    let mut csr = Csr {
        offsets: Vec::with_capacity(rows.min(RESERVE_CAP) + 1),
        next: Vec::with_capacity(rows.min(RESERVE_CAP)),
        probs: Vec::with_capacity(rows.min(RESERVE_CAP)),
    };
    csr.offsets.push(0);
    let mut group: Vec<Entry> = Vec::new();
    // A bad sum or a state's problem (see `Progress`) is only an error if the file turns out to
    // be grouped (a later out-of-order row could complete it), so the first one is kept until
    // the end. After it the offsets are no longer padded (the arrays are then never used), so
    // they only ever grow with the data and the terminal states, whatever the header claims.
    let mut deferred: Option<MdpError> = None;
    while let Some(e) = input.next()? {
        match group.last() {
            Some(last) if e.row == last.row => {}
            Some(last) if e.row < last.row => return Ok(None),
            _ => {
                if !group.is_empty() {
                    group.sort_by_key(|g| g.next);
                    let problem = push_group(&mut csr, &group, actions, path)?;
                    deferred = deferred.or(problem);
                    group.clear();
                }
                if deferred.is_none() {
                    deferred = progress.enter(&mut csr, e.row, e.line).err();
                }
            }
        }
        group.push(e);
    }
    group.sort_by_key(|g| g.next);
    if let Some(problem) = push_group(&mut csr, &group, actions, path)? {
        deferred = deferred.or(Some(problem));
    }
    if deferred.is_none() {
        deferred = progress.finish(&mut csr, states).err();
    }
    if let Some(problem) = deferred {
        return Err(problem);
    }
    finish(path, states, actions, csr).map(Some)
}

/// Collects every entry with its line, sorts by (state, action, next_state) and checks groups in
/// that order.
fn read_any_order(
    path: &Path,
    states: usize,
    actions: usize,
    mut progress: Progress,
) -> Result<Transitions, MdpError> {
    let mut input = Input::open(path, states, actions)?;
    let mut entries = Vec::new();
    while let Some(e) = input.next()? {
        entries.push(e);
    }
    entries.sort_unstable_by_key(|e| (e.row, e.next, e.line));
    let rows = states * actions;
    let mut csr = Csr {
        offsets: Vec::with_capacity(rows.min(entries.len()) + 1),
        next: Vec::with_capacity(entries.len()),
        probs: Vec::with_capacity(entries.len()),
    };
    csr.offsets.push(0);
    for group in entries.chunk_by(|a, b| a.row == b.row) {
        let line = group.iter().map(|e| e.line).min().unwrap_or(0);
        progress.enter(&mut csr, group[0].row, line)?;
        if let Some(problem) = push_group(&mut csr, group, actions, path)? {
            return Err(problem);
        }
    }
    progress.finish(&mut csr, states)?;
    finish(path, states, actions, csr)
}
