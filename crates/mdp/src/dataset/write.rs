//! Writing a dataset directory, one file at a time, each atomically.

use std::fs;
use std::io::{self, Write};
use std::path::Path;

use super::csvio::{write_f32, write_f64};
use super::{
    Dataset, MdpHeader, DEMOS_FILE, FEATURES_FILE, MDP_FILE, OBJECTS_FILE, REWARD_FILE,
    TRANSITIONS_FILE,
};
use crate::demos::Demonstrations;
use crate::error::MdpError;
use crate::io::write_atomic_with;

impl Dataset {
    /// Writes the dataset directory (docs/datasets.md), creating `dir` if needed.
    ///
    /// The dataset is validated first. Each file is written to a temporary name in `dir`,
    /// flushed to disk and renamed over the final name, so a crash never leaves a half-written
    /// file; `mdp.toml` is written last. An optional file the dataset lacks (`reward.csv`,
    /// `objects.csv`) is removed if an earlier dataset left one in `dir`. Floats use Rust's
    /// shortest round-trip form, so [`Dataset::read`] gives back an equal dataset.
    pub fn write(&self, dir: &Path) -> Result<(), MdpError> {
        self.validate()?;
        fs::create_dir_all(dir).map_err(|e| MdpError::io(dir, e))?;
        write_atomic_with(&dir.join(FEATURES_FILE), |w| self.write_features(w))?;
        write_atomic_with(&dir.join(TRANSITIONS_FILE), |w| self.write_transitions(w))?;
        write_atomic_with(&dir.join(DEMOS_FILE), |w| self.write_demos(w))?;
        match &self.reward {
            Some(reward) => write_atomic_with(&dir.join(REWARD_FILE), |w| {
                w.write_all(b"state,reward\n")?;
                for (s, &r) in reward.iter().enumerate() {
                    write!(w, "{s},")?;
                    write_f64(w, r)?;
                    w.write_all(b"\n")?;
                }
                Ok(())
            })?,
            None => remove_stale(dir, REWARD_FILE)?,
        }
        match &self.objects {
            Some(objects) => write_atomic_with(&dir.join(OBJECTS_FILE), |w| {
                w.write_all(b"x,y,inner,outer\n")?;
                for o in objects {
                    writeln!(w, "{},{},{},{}", o.x, o.y, o.inner, o.outer)?;
                }
                Ok(())
            })?,
            None => remove_stale(dir, OBJECTS_FILE)?,
        }
        let header = MdpHeader {
            states: self.mdp.states(),
            actions: self.mdp.actions(),
            gamma: self.mdp.gamma,
            name: self.mdp.name.clone(),
            grid: self.mdp.grid,
            terminal: self.mdp.terminal().to_vec(),
        };
        let text = toml::to_string(&header)
            .map_err(|e| MdpError::invalid(format!("cannot encode {MDP_FILE}: {e}")))?;
        write_atomic_with(&dir.join(MDP_FILE), |w| w.write_all(text.as_bytes()))
    }

    fn write_features(&self, w: &mut impl Write) -> io::Result<()> {
        // The csv writer quotes names that contain commas, quotes or newlines.
        let mut header = csv::Writer::from_writer(Vec::new());
        header
            .write_record(self.features.names())
            .map_err(io::Error::other)?;
        w.write_all(
            &header
                .into_inner()
                .map_err(|e| io::Error::other(e.to_string()))?,
        )?;
        for row in self.features.data().chunks_exact(self.features.dim()) {
            for (j, &v) in row.iter().enumerate() {
                if j > 0 {
                    w.write_all(b",")?;
                }
                write_f32(w, v)?;
            }
            w.write_all(b"\n")?;
        }
        Ok(())
    }

    fn write_transitions(&self, w: &mut impl Write) -> io::Result<()> {
        w.write_all(b"state,action,next_state,prob\n")?;
        let t = &self.mdp.transitions;
        let mut line = Vec::with_capacity(64);
        for s in 0..t.states() {
            for a in 0..t.actions() {
                // The "s,a," prefix is shared by every successor of the pair.
                line.clear();
                write!(line, "{s},{a},")?;
                let prefix = line.len();
                let (next, probs) = t.successors(s, a);
                for (&n, &p) in next.iter().zip(probs) {
                    line.truncate(prefix);
                    write!(line, "{n},")?;
                    write_f32(&mut line, p)?;
                    line.push(b'\n');
                    w.write_all(&line)?;
                }
            }
        }
        Ok(())
    }

    fn write_demos(&self, w: &mut impl Write) -> io::Result<()> {
        write_demos_to(w, &self.demos)
    }
}

/// `demos.csv`'s format: the `goal` column only when the trajectories have destinations.
pub(super) fn write_demos_to(w: &mut impl Write, demos: &Demonstrations) -> io::Result<()> {
    let goals = demos.has_goals();
    w.write_all(if goals {
        b"trajectory,step,state,action,goal\n".as_slice()
    } else {
        b"trajectory,step,state,action\n".as_slice()
    })?;
    for traj in &demos.trajectories {
        for (i, step) in traj.steps.iter().enumerate() {
            write!(w, "{},{i},{},{}", traj.id, step.state, step.action)?;
            match step.goal {
                Some(g) if goals => writeln!(w, ",{g}")?,
                _ => writeln!(w)?,
            }
        }
    }
    Ok(())
}

fn remove_stale(dir: &Path, name: &str) -> Result<(), MdpError> {
    let path = dir.join(name);
    match fs::remove_file(&path) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => Err(MdpError::io(path, e)),
        _ => Ok(()),
    }
}
