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
        boundary_flux: s.boundary_flux,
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
        boundary_flux: ck.boundary_flux,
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rsph_geometry::{Distribution, Domain};
    use rsph_kernels::{Kernel, KernelKind};
    use rsph_models::Acoustics;
    use rsph_solver::{Simulation, SolverOptions};

    /// 1D acoustics on `n` lattice particles.
    pub(crate) fn acoustics(n: usize) -> Box<dyn DynSimulation> {
        let domain = Domain::<f64>::unit_periodic();
        let set = Distribution::Lattice.generate(&domain, &[n]).unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, 1, 1.5 * set.spacing()).unwrap();
        let u0 = |x: f64| [(6.0 * x).sin(), 0.5 * (6.0 * x).cos()];
        let options = SolverOptions::default();
        let model = Acoustics::new(1.0).unwrap();
        Box::new(Simulation::new(model, domain, kernel, set, u0, options).unwrap())
    }

    #[test]
    fn a_checkpoint_continues_the_run_bitwise_and_refuses_another_one() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = acoustics(50);
        a.advance_steps(1.0, 7, &mut |_| {}).unwrap();
        write(
            dir.path(),
            "checkpoint",
            &*a,
            "[model]\nname = \"acoustics\"\n",
        )
        .unwrap();
        let path = dir.path().join("checkpoint.rsphck");
        let stored = rsph_io::Checkpoint::read(&path).unwrap();
        assert_eq!(stored.configuration, "[model]\nname = \"acoustics\"\n");
        assert_eq!(stored.step, 7);
        let mut b = acoustics(50);
        restore(&mut *b, &path).unwrap();
        assert_eq!(a.snapshot(), b.snapshot());
        for s in [&mut a, &mut b] {
            s.advance_steps(1.0, 5, &mut |_| {}).unwrap();
        }
        assert_eq!(a.states(), b.states());
        assert_eq!(a.steps(), 12);
        // Another particle count: refused, naming the file.
        let mut c = acoustics(40);
        let e = format!("{:#}", restore(&mut *c, &path).unwrap_err());
        assert!(
            e.contains("checkpoint.rsphck") && e.contains("50 particles"),
            "{e}"
        );
    }
}
