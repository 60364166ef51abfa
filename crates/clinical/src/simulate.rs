//! `fairl cop simulate`: synthetic force-plate sessions for demos and tests.
//!
//! A COP point (in cm, patient frame) follows a sequence of instructions: each direction in turn,
//! each followed by a return to the origin, `repeats` times. It is steered towards a target at
//! `reach` in the instructed direction with first-order velocity dynamics plus velocity noise,
//! and the instruction changes when the target is reached or after `max_hold` seconds (as a
//! physician would). An impairment m in [0, 1] of a direction shortens the reach (by m / 2),
//! turns the heading by m x `deviation` degrees and multiplies the velocity noise by 1 + 2m.
//! Each patient gets an unstimulated session `Pu` and a stimulated one `Ps` in which the
//! impairments of the `stimulated` directions are reduced by the share `stimulation`.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use fairl_mdp::env::pose::{unit, Instruction};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use fairl_trainer::error::TrainError;
use fairl_trainer::output::write_atomic;

/// Settings of a simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulateConfig {
    /// Number of patients P; each gets an unstimulated session `Pu` and a stimulated one `Ps`.
    pub patients: usize,
    /// Seed of every random choice (impaired direction, noise); the same settings and seed write
    /// the same files.
    pub seed: u64,
    /// 4 (forward, backward, left, right) or 8 (plus the diagonals).
    pub directions: usize,
    /// Samples per second.
    pub sample_rate: f64,
    /// Distance of the targets from the origin (cm).
    pub reach: f64,
    /// Top speed (cm/s).
    pub speed: f64,
    /// Standard deviation of the velocity noise, as a share of `speed`.
    pub noise: f64,
    /// Standard deviation of the measurement noise (cm).
    pub jitter: f64,
    /// Heading error (degrees) of a fully impaired direction.
    pub deviation: f64,
    /// How many times the instruction sequence is given.
    pub repeats: usize,
    /// Longest time (s) an instruction is held.
    pub max_hold: f64,
    /// (direction, impairment in [0, 1]) for every patient; empty: each patient gets one random
    /// direction impaired at [`DEFAULT_IMPAIRMENT`].
    pub impairments: Vec<(Instruction, f64)>,
    /// Share of an impairment that stimulation removes, in [0, 1].
    pub stimulation: f64,
    /// Directions whose impairment stimulation reduces; empty: every impaired direction.
    pub stimulated: Vec<Instruction>,
}

/// The file listing the simulated impairments.
pub const IMPAIRMENTS_FILE: &str = "impairments.toml";

/// The impairment of the random default.
pub const DEFAULT_IMPAIRMENT: f64 = 0.8;

impl Default for SimulateConfig {
    fn default() -> Self {
        Self {
            patients: 1,
            seed: 0,
            directions: 8,
            sample_rate: 100.0,
            reach: 8.0,
            speed: 5.0,
            noise: 0.4,
            jitter: 0.01,
            deviation: 90.0,
            repeats: 2,
            max_hold: 5.0,
            impairments: Vec::new(),
            stimulation: 0.75,
            stimulated: Vec::new(),
        }
    }
}

/// What a simulation wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// The session files, `1u.csv`, `1s.csv`, `2u.csv`, ...
    pub files: Vec<PathBuf>,
    /// (session, direction, impairment) of every impaired direction.
    pub impairments: Vec<(String, Instruction, f64)>,
}

impl SimulateConfig {
    /// Range checks; the message names the setting.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        if self.patients == 0 {
            return Err("patients must be at least 1".into());
        }
        if self.directions != 4 && self.directions != 8 {
            return Err(invalid!("directions = {} must be 4 or 8", self.directions));
        }
        for (name, v) in [
            ("sample_rate", self.sample_rate),
            ("reach", self.reach),
            ("speed", self.speed),
            ("max_hold", self.max_hold),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(invalid!("{name} = {v} must be a positive number"));
            }
        }
        for (name, v) in [
            ("noise", self.noise),
            ("jitter", self.jitter),
            ("deviation", self.deviation),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(invalid!("{name} = {v} must be >= 0"));
            }
        }
        if self.repeats == 0 {
            return Err("repeats must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.stimulation) {
            return Err(invalid!(
                "stimulation = {} must lie in [0, 1]",
                self.stimulation
            ));
        }
        for &(i, m) in &self.impairments {
            if !self.instructions().contains(&i) {
                return Err(invalid!(
                    "impairment of {i}: not one of the {} instructed directions",
                    self.directions
                ));
            }
            if !(0.0..=1.0).contains(&m) {
                return Err(invalid!("impairment {i}={m} must lie in [0, 1]"));
            }
        }
        Ok(())
    }

    /// The instructed directions in the order they are given.
    pub fn instructions(&self) -> Vec<Instruction> {
        let n = if self.directions == 4 { 4 } else { 8 };
        Instruction::ALL[..n].to_vec()
    }

    /// Writes the sessions of every patient into `out` (created if needed).
    pub fn run(&self, out: &Path) -> Result<Simulation, TrainError> {
        self.validate()?;
        std::fs::create_dir_all(out).map_err(|e| TrainError::io(out, e))?;
        let mut sim = Simulation {
            files: Vec::new(),
            impairments: Vec::new(),
        };
        let dirs = self.instructions();
        for patient in 1..=self.patients {
            let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
            rng.set_stream(patient as u64 * 3);
            let impaired: Vec<(Instruction, f64)> = if self.impairments.is_empty() {
                vec![(dirs[rng.random_range(0..dirs.len())], DEFAULT_IMPAIRMENT)]
            } else {
                self.impairments.clone()
            };
            // Which way an impaired heading turns is a trait of the patient.
            let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
            for (suffix, stimulated) in [("u", false), ("s", true)] {
                let session = format!("{patient}{suffix}");
                let levels: Vec<(Instruction, f64)> = impaired
                    .iter()
                    .map(|&(i, m)| {
                        let helped = self.stimulated.is_empty() || self.stimulated.contains(&i);
                        let m = if stimulated && helped {
                            m * (1.0 - self.stimulation)
                        } else {
                            m
                        };
                        (i, m)
                    })
                    .collect();
                let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
                rng.set_stream(patient as u64 * 3 + 1 + stimulated as u64);
                let csv = self.session(&levels, side, &mut rng);
                let path = out.join(format!("{session}.csv"));
                write_atomic(&path, csv.as_bytes())?;
                sim.files.push(path);
                for (i, m) in levels {
                    if m > 0.0 {
                        sim.impairments.push((session.clone(), i, m));
                    }
                }
            }
        }
        // TOML rather than CSV, so that `fairl cop analyze DIR/*.csv` does not pick it up.
        let mut truth = String::from("# Impairment in [0, 1] of each direction, per session.\n");
        let mut last: Option<&str> = None;
        for (s, i, m) in &sim.impairments {
            if last != Some(s.as_str()) {
                let _ = writeln!(truth, "[\"{s}\"]");
                last = Some(s);
            }
            let _ = writeln!(truth, "{i} = {m}");
        }
        write_atomic(&out.join(IMPAIRMENTS_FILE), truth.as_bytes())?;
        Ok(sim)
    }

    /// One session as CSV text: `time,x,y,instruction`.
    fn session(&self, levels: &[(Instruction, f64)], side: f64, rng: &mut ChaCha8Rng) -> String {
        let dt = 1.0 / self.sample_rate;
        let tau: f64 = 0.15;
        let sigma = self.noise * self.speed * (2.0f64 / tau).sqrt();
        let mut gauss = || {
            // Box-Muller; 1 - u keeps the logarithm finite.
            let (u, v): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let mut out = String::from("time,x,y,instruction\n");
        let (mut p, mut vel, mut t) = ([0.0f64; 2], [0.0f64; 2], 0.0f64);
        let mut emit = |t: f64, p: [f64; 2], label: &str, g: &mut dyn FnMut() -> f64| {
            let (x, y) = (p[0] + self.jitter * g(), p[1] + self.jitter * g());
            let _ = writeln!(out, "{t:.4},{x:.4},{y:.4},{label}");
        };
        // Half a second of rest before the first instruction: no label.
        for _ in 0..(0.5 * self.sample_rate) as usize {
            emit(t, p, "", &mut gauss);
            t += dt;
        }
        let mut plan = Vec::new();
        for _ in 0..self.repeats {
            for &d in &self.instructions() {
                plan.push(d);
                plan.push(Instruction::Origin);
            }
        }
        for instruction in plan {
            let m = levels
                .iter()
                .find(|(i, _)| *i == instruction)
                .map_or(0.0, |l| l.1);
            let target = match instruction.direction() {
                Some(d) => {
                    let u = unit(d);
                    let turn = side * m * self.deviation.to_radians();
                    let (c, s) = (turn.cos(), turn.sin());
                    let amp = self.reach * (1.0 - 0.5 * m);
                    [amp * (c * u[0] - s * u[1]), amp * (s * u[0] + c * u[1])]
                }
                None => [0.0, 0.0],
            };
            let noise = sigma * (1.0 + 2.0 * m);
            let mut held = 0.0;
            while held < self.max_hold {
                let (ex, ey) = (target[0] - p[0], target[1] - p[1]);
                let dist = ex.hypot(ey);
                if dist < 0.1 * self.reach {
                    break;
                }
                let gain = self.speed * (dist / (0.25 * self.reach)).min(1.0) / dist;
                let cmd = [ex * gain, ey * gain];
                for k in 0..2 {
                    vel[k] += (cmd[k] - vel[k]) * (dt / tau).min(1.0) + noise * dt.sqrt() * gauss();
                    p[k] += vel[k] * dt;
                }
                emit(t, p, instruction.name(), &mut gauss);
                t += dt;
                held += dt;
            }
        }
        out
    }
}
