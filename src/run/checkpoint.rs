//! Checkpoints of a run (`checkpoint.rsphck`, and `last_good.rsphck` when a step fails): the
//! solver's snapshot and the configuration in the typed fields of the `rsph-io` format, and the
//! restore from one after checking that this run may continue it.

use super::observer::Observer;
use crate::config::RunConfig;
use anyhow::{Context, Result, anyhow, bail};
use rsph_io::Checkpoint;
use rsph_solver::{DynSimulation, FlatSnapshot, SolverError};
use std::path::{Path, PathBuf};

/// Whether the state a failed step leaves is worth `last_good.rsphck`: not after an
/// instability ([`SolverError::Growth`]), whose last state has itself been growing for many
/// steps.
pub(crate) fn keeps_last_good(error: &SolverError) -> bool {
    !matches!(error, SolverError::Growth { .. })
}

/// Writes `dir/<stem>.rsphck` from the state of `sim` and the configuration text.
pub(crate) fn write(dir: &Path, stem: &str, sim: &dyn DynSimulation, config: &str) -> Result<()> {
    // Distributed runs: every rank takes part in the snapshot, rank 0 holds and writes it (the
    // whole run in global order: it restarts on any number of ranks).
    let s = sim.snapshot();
    if sim.part().is_some_and(|p| !p.is_root()) {
        return Ok(());
    }
    let ck = Checkpoint {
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

/// Largest step number a checkpoint may hold: step numbers are written exactly in
/// `diagnostics.csv` up to 2^53.
pub(crate) const MAX_STEP: u64 = 1 << 53;

/// Reads the checkpoint at `path` for a restart of the run `config`, and checks that this run
/// may continue it: the configuration stored in it differs from `config` only in the keys a
/// restart may change ([`crate::config::RESTART_MAY_CHANGE`]), its time is finite,
/// non-negative and before `time.final`, and its step is plausible.
///
/// # Errors
/// A file that cannot be read or is not a checkpoint; a checkpoint without a configuration, of
/// another configuration (with the list of the differing keys), at or past the final time, or
/// with an impossible time or step.
pub(crate) fn open_for_restart(path: &Path, config: &RunConfig) -> Result<Checkpoint> {
    let ck =
        Checkpoint::read(path).with_context(|| format!("reading checkpoint {}", path.display()))?;
    let at = || format!("checkpoint {}", path.display());
    if ck.configuration.trim().is_empty() {
        bail!(
            "{}: holds no run configuration, so it cannot be checked against this run's; \
             only checkpoints written by `rsph run` can be restarted",
            at()
        );
    }
    let differences = config
        .restart_differences(&ck.configuration)
        .map_err(|e| anyhow!("{}: the stored configuration is not valid TOML: {e}", at()))?;
    if !differences.is_empty() {
        let list: Vec<String> = differences.iter().map(ToString::to_string).collect();
        bail!(
            "{}: written by a run of another configuration; a restart may change only \
             time.final and the output.* keys, but {} differ: {}",
            at(),
            if list.len() == 1 {
                "this key".to_owned()
            } else {
                format!("these {} keys", list.len())
            },
            list.join(", ")
        );
    }
    if !(ck.time.is_finite() && ck.time >= 0.0) {
        bail!("{}: time {} is not a finite time ≥ 0", at(), ck.time);
    }
    if ck.step > MAX_STEP {
        bail!("{}: step {} is beyond 2^53", at(), ck.step);
    }
    if (ck.step == 0) != (ck.time == 0.0) {
        bail!(
            "{}: step {} at time {} (a run is at step 0 exactly at t = 0)",
            at(),
            ck.step,
            ck.time
        );
    }
    let t_end = config.time.final_time;
    if ck.time >= t_end {
        bail!(
            "{}: at t = {} (step {}), at or past time.final = {t_end}: there is nothing to \
             continue (raise time.final to run further)",
            at(),
            ck.time,
            ck.step
        );
    }
    Ok(ck)
}

/// Continues `sim` from the checkpoint `ck` read from `path`.
///
/// # Errors
/// A checkpoint of another dimension, state size or particle count, or with non-finite values.
pub(crate) fn restore(sim: &mut dyn DynSimulation, ck: Checkpoint, path: &Path) -> Result<()> {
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
    fn failed(&mut self, sim: &dyn DynSimulation, error: &SolverError) {
        if !keeps_last_good(error) {
            return;
        }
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

    /// A failed step leaves `last_good.rsphck` only when the state it keeps is not the end of
    /// a growth (issue 22, defect 9: it held values of 1e292).
    #[test]
    fn no_last_good_checkpoint_after_an_instability() {
        let sim = acoustics(20);
        let at = |step| SolverError::NonFinite {
            step,
            time: 0.0,
            particle: 0,
            position: "0".into(),
            cause: String::new(),
        };
        let grown = SolverError::Growth {
            step: 9,
            time: 0.0,
            particle: 0,
            position: "0".into(),
            magnitude: 1e9,
            reference: 1.0,
            cause: String::new(),
        };
        let dir = tempfile::tempdir().unwrap();
        let mut ck = Checkpoints::new(dir.path(), "[model]\n".into(), false);
        ck.failed(&*sim, &grown);
        assert!(!dir.path().join("last_good.rsphck").exists());
        ck.failed(&*sim, &at(3));
        assert!(dir.path().join("last_good.rsphck").exists());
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
        restore(&mut *b, Checkpoint::read(&path).unwrap(), &path).unwrap();
        assert_eq!(a.snapshot(), b.snapshot());
        for s in [&mut a, &mut b] {
            s.advance_steps(1.0, 5, &mut |_| {}).unwrap();
        }
        assert_eq!(a.states(), b.states());
        assert_eq!(a.steps(), 12);
        // Another particle count: refused, naming the file.
        let mut c = acoustics(40);
        let e = format!(
            "{:#}",
            restore(&mut *c, Checkpoint::read(&path).unwrap(), &path).unwrap_err()
        );
        assert!(
            e.contains("checkpoint.rsphck") && e.contains("50 particles"),
            "{e}"
        );
    }
}
