//! Checkpoints of a run (`checkpoint.rsphck`, and `last_good.rsphck` when a step fails): the
//! solver's snapshot and the configuration in the typed fields of the `rsph-io` format, and the
//! restore from one.

use super::observer::Observer;
use anyhow::{Context, Result};
use rsph_solver::{DynSimulation, FlatSnapshot};
use std::path::{Path, PathBuf};

/// Writes `dir/<stem>.rsphck` from the state of `sim` and the configuration text.
pub(crate) fn write(dir: &Path, stem: &str, sim: &dyn DynSimulation, config: &str) -> Result<()> {
    let s = sim.snapshot();
    let ck = rsph_io::Checkpoint {
        dim: s.dimension,
        components: s.components,
        step: s.step as u64,
        time: s.time,
        positions: s.positions,
        volumes: s.volumes,
        states: s.states,
        reference_positions: s.reference_positions,
        spacetime_error_squared: s.spacetime_error_squared,
        configuration: config.to_owned(),
    };
    let path = dir.join(format!("{stem}.rsphck"));
    ck.write(&path)
        .with_context(|| format!("writing {}", path.display()))
}

/// Continues `sim` from the checkpoint at `path`.
///
/// # Errors
/// A file that cannot be read or is not a checkpoint of this format, or a checkpoint of another
/// dimension, state size or particle count.
pub(crate) fn restore(sim: &mut dyn DynSimulation, path: &Path) -> Result<()> {
    let ck = rsph_io::Checkpoint::read(path)
        .with_context(|| format!("reading checkpoint {}", path.display()))?;
    let step = usize::try_from(ck.step)
        .with_context(|| format!("checkpoint {}: step {}", path.display(), ck.step))?;
    sim.restore(FlatSnapshot {
        dimension: ck.dim,
        components: ck.components,
        time: ck.time,
        step,
        positions: ck.positions,
        volumes: ck.volumes,
        states: ck.states,
        reference_positions: ck.reference_positions,
        spacetime_error_squared: ck.spacetime_error_squared,
    })
    .with_context(|| format!("restoring checkpoint {}", path.display()))
}

/// Writes the checkpoints a run asks for: at every output time with `output.checkpoint`, at
/// the final time, when the step limit stops the run, and the last good state when a step
/// fails.
pub(crate) struct Checkpoints {
    dir: PathBuf,
    config: String,
    every_frame: bool,
}

impl Checkpoints {
    /// Checkpoints into `dir`, storing the configuration text `config`.
    pub(crate) fn new(dir: &Path, config: String, every_frame: bool) -> Self {
        Self {
            dir: dir.to_owned(),
            config,
            every_frame,
        }
    }
}

impl Observer for Checkpoints {
    fn frame(&mut self, sim: &dyn DynSimulation, _k: usize, last: bool) -> Result<()> {
        if self.every_frame || last {
            write(&self.dir, "checkpoint", sim, &self.config)?;
        }
        Ok(())
    }
    fn interrupted(&mut self, sim: &dyn DynSimulation) -> Result<()> {
        write(&self.dir, "checkpoint", sim, &self.config)
    }
    fn failed(&mut self, sim: &dyn DynSimulation) {
        // Best effort: the solver's error is the one to report.
        let _ = write(&self.dir, "last_good", sim, &self.config);
    }
}
