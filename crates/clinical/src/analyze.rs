//! `fairl cop analyze`: recordings in, one FAIRL run per (session, instruction) segment, scores,
//! table and plots out.
//!
//! ```text
//! OUT/cop.toml                       the resolved config
//! OUT/scores.csv, OUT/scores.md      the table (rows sessions, columns instructions)
//! OUT/segments.csv                   one row per segment: pairs, visited states, score, status
//! OUT/analysis.json                  grid boxes, segments and warnings
//! OUT/plots/SESSION-trajectory.svg   the COP path coloured by instruction
//! OUT/plots/SESSION-reward.svg       each segment's learned reward over the grid
//! OUT/segments/SESSION-INSTRUCTION/data/   the segment's dataset (pose MDP + its demos)
//! OUT/segments/SESSION-INSTRUCTION/run/    its `fairl train` run directory
//! ```

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use fairl_mdp::env::pose::{Instruction, PoseMdp};
use fairl_mdp::{Dataset, Demonstrations};
use serde::Serialize;

use crate::config::CopConfig;
use crate::plot::{self, RewardPanel};
use crate::read::{read_recordings, Recording};
use crate::score::{csv_field, score, Cell, ScoreTable};
use crate::segments::{self, GridMap, Segment};
use fairl_trainer::error::TrainError;
use fairl_trainer::output::write_atomic;
use fairl_trainer::run::{self, Prepared};
use fairl_trainer::train::{Observer, Silent};

/// Where progress and warnings go while an analysis runs.
pub trait AnalyzeLog {
    /// A skipped segment or another problem that does not stop the analysis.
    fn warn(&mut self, message: &str);
    /// Progress (a segment starts or ends).
    fn info(&mut self, _message: &str) {}
    /// The observer of each segment's training (none by default).
    fn observer(&mut self) -> Option<&mut dyn Observer> {
        None
    }
}

/// Ignores everything (warnings still end up in the [`Analysis`]).
pub struct QuietLog;
impl AnalyzeLog for QuietLog {
    fn warn(&mut self, _message: &str) {}
}

/// One row of `segments.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentReport {
    /// Session id (`1u`, `1s`, ...).
    pub session: String,
    /// The instruction the segment's moves were made under.
    pub instruction: Instruction,
    /// The file of the recording the segment comes from.
    pub file: PathBuf,
    /// First line of the samples behind the segment's moves (1-based, as in the file).
    pub first_line: usize,
    /// Last line of the samples behind the segment's moves.
    pub last_line: usize,
    /// Number of trajectories: runs of consecutive moves under the instruction.
    pub trajectories: usize,
    /// Number of (state, action) pairs over all the trajectories.
    pub pairs: usize,
    /// Number of distinct states the moves reached, the states the score is computed over.
    pub visited_states: usize,
    /// The Pearson correlation with the ideal reward; `None` when the segment was skipped or the
    /// correlation is undefined (see `status`).
    pub score: Option<f64>,
    /// `scored`, `undefined` (the correlation is undefined) or `skipped` (too few pairs).
    pub status: String,
    /// Wall-clock seconds the segment's training took (0 when it was skipped).
    pub train_seconds: f64,
    /// The segment's run directory, relative to the output folder.
    pub run: Option<PathBuf>,
}

/// Everything an analysis produced (also written to `analysis.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Analysis {
    /// The output folder the analysis wrote to.
    pub out: PathBuf,
    /// Number of states of the pose MDP (G x G x 8).
    pub states: usize,
    /// Session id and its grid box.
    pub grids: Vec<(String, GridMap)>,
    /// One report per segment, sessions in the order read and instructions in the column order of
    /// Table I (as in `segments.csv`).
    pub segments: Vec<SegmentReport>,
    /// Every warning given during the analysis, in order (clamped samples, skipped segments,
    /// undefined scores).
    pub warnings: Vec<String>,
    /// Wall-clock seconds the whole analysis took.
    pub seconds: f64,
    /// The scores of every session and instruction (`scores.csv`, `scores.md`); not in
    /// `analysis.json`.
    #[serde(skip)]
    pub table: ScoreTable,
}

/// A session ready for training: its recording, grid box, centre and segments.
struct Prepped {
    rec: Recording,
    clamped: usize,
    map: GridMap,
    centre: [f64; 2],
    segments: Vec<Segment>,
}

/// A segment's learned reward (none when it was skipped) and score (NaN when undefined).
struct Learned {
    instruction: Instruction,
    reward: Option<Vec<f32>>,
    score: f64,
}

/// A name usable as a folder name.
fn safe_name(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Reads and validates everything; nothing is written.
fn prepare(
    config: &CopConfig,
    files: &[PathBuf],
    pose: &PoseMdp,
) -> Result<Vec<Prepped>, TrainError> {
    if files.is_empty() {
        return Err(TrainError::Invalid("no recordings given".into()));
    }
    let recordings = read_recordings(files, &config.input)?;
    let maps = segments::grid_maps(&config.grid, &recordings);
    recordings
        .into_iter()
        .zip(maps)
        .map(|(rec, map)| {
            let positions = segments::smoothed(&rec, config.grid.smoothing);
            let (moves, clamped) = segments::moves(&rec, &positions, &map);
            if moves.is_empty() {
                return Err(segments::no_movement(&rec, &map));
            }
            let segs = segments::segments(&rec, &moves, pose);
            if segs.is_empty() {
                return Err(rec.error(
                    None,
                    format!(
                        "session `{}`: no move was made under an instruction (is the `{}` column empty?)",
                        rec.session, config.input.instruction
                    ),
                ));
            }
            let centre = segments::centre(&config.grid, &rec, &map);
            Ok(Prepped {
                rec,
                clamped,
                map,
                centre,
                segments: segs,
            })
        })
        .collect()
}

/// Runs the whole pipeline into `out` (which must be new or empty, unless `force`).
pub fn analyze(
    config: &CopConfig,
    files: &[PathBuf],
    out: &Path,
    force: bool,
    log: &mut dyn AnalyzeLog,
) -> Result<Analysis, TrainError> {
    let started = Instant::now();
    let pose = PoseMdp::new(config.grid.size)?;
    let sessions = prepare(config, files, &pose)?;
    let mut warnings = Vec::new();
    let mut warn = |log: &mut dyn AnalyzeLog, m: String| {
        log.warn(&m);
        warnings.push(m);
    };
    for p in &sessions {
        let clamped = p.clamped;
        if clamped > 0 {
            warn(
                log,
                format!(
                    "{}: session `{}`: {clamped} samples lie outside grid.bounds and were clamped to its border",
                    p.rec.file.display(),
                    p.rec.session
                ),
            );
        }
    }
    run::create_run_dir(out, force)?;
    write_atomic(&out.join("cop.toml"), config.to_toml().as_bytes())?;
    let mdp = pose.mdp(config.gamma())?;
    let features = pose.features();
    let mut table = ScoreTable::default();
    let mut reports = Vec::new();
    let mut shared_data: Option<PathBuf> = None;
    let total: usize = sessions.iter().map(|p| p.segments.len()).sum();
    let mut done = 0;
    let mut rewards: Vec<Vec<Learned>> = Vec::new();
    for p in &sessions {
        table.add_session(&p.rec.session);
        let mut session_rewards = Vec::new();
        for seg in &p.segments {
            done += 1;
            let mut report = SegmentReport {
                session: seg.session.clone(),
                instruction: seg.instruction,
                file: seg.file.clone(),
                first_line: seg.lines.0,
                last_line: seg.lines.1,
                trajectories: seg.trajectories.len(),
                pairs: seg.pairs(),
                visited_states: seg.visited.len(),
                score: None,
                status: "skipped".into(),
                train_seconds: 0.0,
                run: None,
            };
            if seg.pairs() < config.train.min_pairs {
                warn(
                    log,
                    format!(
                        "{}:{}-{}: segment {} has {} pairs, fewer than train.min_pairs = {}; skipped",
                        seg.file.display(),
                        seg.lines.0,
                        seg.lines.1,
                        seg.name(),
                        seg.pairs(),
                        config.train.min_pairs
                    ),
                );
                table.set(&seg.session, seg.instruction, Cell::Missing);
                reports.push(report);
                session_rewards.push(Learned {
                    instruction: seg.instruction,
                    reward: None,
                    score: f64::NAN,
                });
                continue;
            }
            log.info(&format!(
                "[{done}/{total}] {}: {} pairs in {} trajectories",
                seg.name(),
                seg.pairs(),
                seg.trajectories.len()
            ));
            let rel = PathBuf::from("segments").join(format!(
                "{}-{}",
                safe_name(&seg.session),
                seg.instruction
            ));
            let data_dir = out.join(&rel).join("data");
            let demos = Demonstrations::new(seg.trajectories.clone());
            let dataset = Dataset::new(mdp.clone(), features.clone(), demos, None, None)?;
            write_dataset(&dataset, &data_dir, shared_data.as_deref())?;
            shared_data.get_or_insert(data_dir.clone());
            let abs_data = fs::canonicalize(&data_dir).unwrap_or(data_dir.clone());
            let experiment = config.experiment(&abs_data)?;
            let run_dir = out.join(&rel).join("run");
            let mut silent = Silent;
            let observer: &mut dyn Observer = match log.observer() {
                Some(o) => o,
                None => &mut silent,
            };
            let summary = run::train(
                Prepared {
                    config: experiment,
                    dataset,
                    embed_data: false,
                    road_files: None,
                },
                &run_dir,
                false,
                observer,
            )?;
            let reward = read_reward(&run_dir.join("reward.csv"), pose.states())?;
            let s = score(&pose, &seg.visited, &reward, seg.instruction, p.centre);
            report.train_seconds = summary.train_seconds;
            report.run = Some(rel.join("run"));
            report.score = s;
            match s {
                Some(v) => {
                    report.status = "scored".into();
                    table.set(&seg.session, seg.instruction, Cell::Score(v));
                }
                None => {
                    report.status = "undefined".into();
                    table.set(&seg.session, seg.instruction, Cell::Missing);
                    warn(
                        log,
                        format!(
                            "{}:{}-{}: segment {}: the correlation is undefined (fewer than two \
                             visited states, or a constant ideal or learned reward over them)",
                            seg.file.display(),
                            seg.lines.0,
                            seg.lines.1,
                            seg.name()
                        ),
                    );
                }
            }
            log.info(&format!(
                "[{done}/{total}] {}: score {}  ({:.1} s)",
                seg.name(),
                s.map(|v| format!("{v:.3}")).unwrap_or_else(|| "n/a".into()),
                summary.train_seconds
            ));
            session_rewards.push(Learned {
                instruction: seg.instruction,
                reward: Some(reward),
                score: s.unwrap_or(f64::NAN),
            });
            reports.push(report);
        }
        rewards.push(session_rewards);
    }
    write_atomic(&out.join("scores.csv"), table.to_csv().as_bytes())?;
    write_atomic(&out.join("scores.md"), table.to_markdown().as_bytes())?;
    write_atomic(&out.join("segments.csv"), segments_csv(&reports).as_bytes())?;
    if config.plot.enabled {
        let dir = out.join("plots");
        fs::create_dir_all(&dir).map_err(|e| TrainError::io(&dir, e))?;
        for (p, session_rewards) in sessions.iter().zip(&rewards) {
            let name = safe_name(&p.rec.session);
            plot::trajectory(&dir.join(format!("{name}-trajectory.svg")), &p.rec, &p.map)?;
            let panels: Vec<RewardPanel> = session_rewards
                .iter()
                .filter_map(|l| {
                    let seg = p.segments.iter().find(|g| g.instruction == l.instruction)?;
                    Some(RewardPanel {
                        instruction: l.instruction,
                        reward: l.reward.as_deref()?,
                        visited: &seg.visited,
                        score: l.score,
                    })
                })
                .collect();
            if !panels.is_empty() {
                let path = dir.join(format!("{name}-reward.svg"));
                plot::rewards(
                    &path,
                    &p.rec.session,
                    &pose,
                    &p.map,
                    p.centre,
                    &panels,
                    config.plot.max_cells,
                )?;
            }
        }
    }
    let analysis = Analysis {
        out: out.to_path_buf(),
        states: pose.states(),
        grids: sessions
            .iter()
            .map(|p| (p.rec.session.clone(), p.map))
            .collect(),
        segments: reports,
        warnings,
        seconds: started.elapsed().as_secs_f64(),
        table,
    };
    let json = serde_json::to_string_pretty(&analysis).expect("analysis serialises");
    write_atomic(&out.join("analysis.json"), json.as_bytes())?;
    Ok(analysis)
}

/// Writes a segment's dataset; the files every segment shares (the pose MDP and its features)
/// are hard-linked (or copied) from `shared` when one was written already.
fn write_dataset(data: &Dataset, dir: &Path, shared: Option<&Path>) -> Result<(), TrainError> {
    use fairl_mdp::dataset::{DEMOS_FILE, FEATURES_FILE, MDP_FILE, TRANSITIONS_FILE};
    let Some(shared) = shared else {
        return Ok(data.write(dir)?);
    };
    fs::create_dir_all(dir).map_err(|e| TrainError::io(dir, e))?;
    for name in [FEATURES_FILE, TRANSITIONS_FILE, MDP_FILE] {
        let (from, to) = (shared.join(name), dir.join(name));
        if fs::hard_link(&from, &to).is_err() {
            fs::copy(&from, &to).map_err(|e| TrainError::io(&to, e))?;
        }
    }
    let mut csv = String::from("trajectory,step,state,action\n");
    for t in &data.demos.trajectories {
        for (i, s) in t.steps.iter().enumerate() {
            let _ = writeln!(csv, "{},{i},{},{}", t.id, s.state, s.action);
        }
    }
    write_atomic(&dir.join(DEMOS_FILE), csv.as_bytes())
}

/// A run's `reward.csv` (`state,reward`, states in order).
fn read_reward(path: &Path, states: usize) -> Result<Vec<f32>, TrainError> {
    let reward = fairl_trainer::output::read_state_column(path, states)?;
    Ok(reward.into_iter().map(|r| r as f32).collect())
}

fn segments_csv(reports: &[SegmentReport]) -> String {
    let mut out = String::from(
        "session,instruction,file,first_line,last_line,trajectories,pairs,visited_states,score,status,train_seconds,run\n",
    );
    for r in reports {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            csv_field(&r.session),
            r.instruction,
            csv_field(&r.file.display().to_string()),
            r.first_line,
            r.last_line,
            r.trajectories,
            r.pairs,
            r.visited_states,
            r.score.map(|s| s.to_string()).unwrap_or_default(),
            r.status,
            r.train_seconds,
            r.run
                .as_ref()
                .map(|p| csv_field(&p.display().to_string()))
                .unwrap_or_default()
        );
    }
    out
}
