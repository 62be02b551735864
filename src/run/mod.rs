//! From a [`RunConfig`] to a finished run. The modules follow the life of a run:
//!
//! - [`registry`]: the model of the configuration becomes a concrete `Simulation<V, M, P>`,
//!   built once per (dimension, model, state size) and used as a `DynSimulation` from then on,
//!   with [`setup`] (box, particles, kernel, solver options) and [`initial`] (initial condition,
//!   exact solution);
//! - [`observer`]: the stepping from output time to output time, and the observers that watch
//!   it — [`series`] (`diagnostics.csv`), [`frames`] (`.vtu`, `.pvd`, particle CSV),
//!   [`checkpoint`] (checkpoints and restarts), the error history and the progress bar;
//! - [`summary`]: `summary.json` and the description of `rsph check`.

mod boundary;
mod checkpoint;
mod frames;
mod initial;
mod observer;
mod outdir;
mod probes;
mod registry;
mod resources;
mod series;
mod setup;
mod summary;

pub use resources::{MemoryEstimate, THREADS_PER_CORE, available_memory, check_threads};
pub use summary::{BoundaryOutflow, CorrectionSummary, RunSummary};

use crate::config::RunConfig;
use anyhow::{Context, Result};
use observer::{DriveError, Ending, ErrorHistory, FrameTimes, Observer, Progress, drive};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Where and how a run writes its files.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Output directory; `None` writes nothing (studies, tests).
    pub out_dir: Option<PathBuf>,
    /// Continue from this checkpoint (written by a run whose configuration differs from this
    /// one at most in the keys of [`crate::config::RESTART_MAY_CHANGE`]).
    pub restart: Option<PathBuf>,
    /// Remove the files of another run found in the output directory instead of refusing to
    /// run there (files that rsph does not write are never removed).
    pub overwrite: bool,
    /// Stop after this many steps (writes a checkpoint if the output asks for one), for tests of
    /// restart and for partial runs.
    pub stop_after_steps: Option<usize>,
    /// Show a progress bar on a terminal.
    pub progress: bool,
    /// Called with each warning as it arises (the command line prints them on standard
    /// error); they are also collected in [`RunResult::warnings`].
    pub warn: Option<fn(&str)>,
    /// The ranks of a distributed run (`docs/scaling.md`); `None`, or a single rank, runs
    /// serially.
    pub ranks: Option<Ranks>,
}

/// The ranks of a distributed run: every rank calls [`run`] with the same configuration and
/// options and its own transport (MPI with the feature `mpi`: [`crate::mpi`]).
#[derive(Clone)]
pub struct Ranks(pub std::sync::Arc<dyn rsph_solver::Communicator>);

impl std::fmt::Debug for Ranks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "rank {} of {}", self.0.rank(), self.0.size())
    }
}

/// Every rank learns `value` of rank 0 (values ≥ 0; the others pass anything).
fn from_root(comm: &dyn rsph_solver::Communicator, value: f64) -> f64 {
    let mut v = [if comm.rank() == 0 { value } else { 0.0 }];
    comm.sum(&mut v);
    v[0]
}

/// The warnings of a run or a check ([`RunConfig::warnings`], and those of the build: particles
/// wrapped into the box, options the model does not use), passed on as they arise and kept.
pub(crate) struct Warnings {
    sink: Option<fn(&str)>,
    list: std::cell::RefCell<Vec<String>>,
}

impl Warnings {
    /// The configuration's own warnings, passed to `sink`.
    pub(crate) fn new(config: &RunConfig, sink: Option<fn(&str)>) -> Self {
        let w = Self {
            sink,
            list: Default::default(),
        };
        for m in config.warnings() {
            w.warn(m);
        }
        w
    }

    /// One more warning.
    pub(crate) fn warn(&self, message: String) {
        if let Some(f) = self.sink {
            f(&message);
        }
        self.list.borrow_mut().push(message);
    }

    fn into_list(self) -> Vec<String> {
        self.list.into_inner()
    }
}

/// The result of a run: the summary, plus the final states for callers that compare runs.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// The summary.
    pub summary: RunSummary,
    /// Final positions, `N × d` values (in a distributed run: of this rank's particles, owned
    /// and halo — [`rsph_solver::Part`]).
    pub positions: Vec<f64>,
    /// Final states, `N × p` values (in a distributed run: as for the positions; the run's
    /// states are those of the owned particles, `Part::owned`).
    pub states: Vec<f64>,
    /// The L2 error at each output time `(t, error)`, when an exact solution exists.
    pub errors: Vec<(f64, f64)>,
    /// The unknowns as `(name, offset, components)`, in state order.
    pub variables: Vec<(String, usize, usize)>,
    /// The warnings of the run ([`RunOptions::warn`]).
    pub warnings: Vec<String>,
}

/// Runs a configuration.
///
/// # Errors
/// Any configuration, setup, numerical or I/O problem, with context naming the key, file,
/// step or particle at fault.
pub fn run(config: &RunConfig, options: &RunOptions) -> Result<RunResult> {
    let comm = options
        .ranks
        .as_ref()
        .map(|r| r.0.clone())
        .filter(|c| c.size() > 1);
    let root = comm.as_ref().is_none_or(|c| c.rank() == 0);
    // Rank 0 speaks for the run.
    let warnings = Warnings::new(config, options.warn.filter(|_| root));
    let schedule = FrameTimes::new(config.output.interval, config.time.final_time)?;
    // The checkpoint is checked against the configuration before anything is built.
    let checkpoint = match &options.restart {
        Some(path) => Some((checkpoint::open_for_restart(path, config)?, path)),
        None => None,
    };
    // The output directory is checked (and, with `overwrite`, cleared) before the build too,
    // by rank 0 alone in a distributed run (the others learn what it found).
    let prepared = match &options.out_dir {
        Some(dir) if root => Some(outdir::prepare(
            dir,
            config,
            options.restart.as_deref(),
            options.overwrite,
        )),
        Some(_) => None,
        None => None,
    };
    let prepared = match (&comm, prepared) {
        (None, p) => p.transpose()?,
        (Some(c), p) => {
            let code = match &p {
                Some(Ok(outdir::Prepared::Fresh)) => 1.0,
                Some(Ok(outdir::Prepared::Continued)) => 2.0,
                Some(Err(_)) => 3.0,
                None => 0.0,
            };
            // Every rank learns the outcome before rank 0 reports its error.
            let code = from_root(c.as_ref(), code);
            let prepared = p.transpose()?;
            match code {
                1.0 => Some(outdir::Prepared::Fresh),
                2.0 => Some(outdir::Prepared::Continued),
                3.0 => anyhow::bail!("rank 0 could not prepare the output directory"),
                _ => prepared,
            }
        }
    };
    let registry::Built {
        mut sim,
        h,
        abs_mass,
        ..
    } = registry::build(config, &warnings, comm.clone())?;
    let restarted = checkpoint.is_some();
    if let Some((ck, path)) = checkpoint {
        checkpoint::restore(sim.as_mut(), ck, path)?;
    }
    let first_dt = sim.stable_time_step();
    warn_of_many_steps(&*sim, config.time.final_time, &warnings);
    let mut outputs = match (&options.out_dir, prepared) {
        (Some(dir), Some(prepared)) => Some(Outputs::open(
            config,
            dir,
            &schedule,
            &*sim,
            restarted.then_some(prepared),
        )?),
        _ => None,
    };
    let mut history = ErrorHistory::default();
    let mut progress = Progress::new(options.progress && root, config.time.final_time);
    let mut observers: Vec<&mut dyn Observer> = vec![&mut history];
    if let Some(o) = outputs.as_mut() {
        observers.extend(o.observers());
    }
    if let Some(p) = progress.as_mut() {
        observers.push(p);
    }
    let steps_before = sim.steps();
    let start = Instant::now();
    let ending = drive(
        sim.as_mut(),
        &schedule,
        options.stop_after_steps,
        restarted,
        &mut observers,
    );
    let wall = start.elapsed().as_secs_f64();
    drop(observers);
    drop(progress);
    let ending = match ending {
        Ok(e) => e,
        Err(DriveError::Observer(e)) => return Err(e),
        Err(DriveError::Solver(e)) => {
            let stopped = match &outputs {
                Some(_) if checkpoint::keeps_last_good(&e) => {
                    "run stopped (the last good state is in checkpoint last_good.rsphck)"
                }
                Some(_) => "run stopped (no last_good.rsphck: the state was already growing)",
                None => "run stopped",
            };
            return Err(anyhow::Error::new(e).context(stopped));
        }
    };
    let summary = summary::summarize(
        &*sim,
        h,
        abs_mass,
        &summary::Timing {
            wall,
            steps: sim.steps() - steps_before,
            first_dt,
        },
    );
    if let Some(o) = &outputs
        && ending == Ending::Finished
        && root
    {
        o.write_summary(&summary)?;
    }
    Ok(RunResult {
        summary,
        positions: sim.positions_flat(),
        states: sim.states().to_vec(),
        errors: history.0,
        variables: sim
            .variables()
            .iter()
            .map(|v| (v.name.to_owned(), v.offset, v.len))
            .collect(),
        warnings: warnings.into_list(),
    })
}

/// Steps beyond which the time step is worth a warning.
const MANY_STEPS: f64 = 1e7;

/// Warns when the first time step, held to `t_end`, needs more than [`MANY_STEPS`] steps,
/// naming the bound that sets it (a stiff damping makes it tiny: `docs/theory.md` §7).
fn warn_of_many_steps(sim: &dyn rsph_solver::DynSimulation, t_end: f64, warnings: &Warnings) {
    let b = sim.time_step_bounds();
    let steps = (t_end - sim.time()) / b.step();
    if steps > MANY_STEPS {
        let by = if b.damping < b.propagation {
            format!(
                "the damping bound CFL·2/‖B0‖ with ‖B0‖ = {:.3e}",
                b.damping_norm
            )
        } else {
            "the CFL condition".to_owned()
        };
        warnings.warn(format!(
            "key `time.final`: the time step {:.3e}, set by {by}, needs about {steps:.1e} steps \
             to t = {t_end}",
            b.step()
        ));
    }
}

/// Builds everything a run needs (particles, neighbours, renormalization, model, initial data)
/// without stepping, and describes it: `rsph check`. Warnings go to `warn` as they arise, as
/// in [`run`].
///
/// # Errors
/// As [`run`].
pub fn check(config: &RunConfig, warn: Option<fn(&str)>) -> Result<String> {
    let warnings = Warnings::new(config, warn);
    FrameTimes::new(config.output.interval, config.time.final_time)?;
    let built = registry::build(config, &warnings, None)?;
    warn_of_many_steps(&*built.sim, config.time.final_time, &warnings);
    let memory = format!(
        "memory: estimated {} before the build ({:.0} bytes per particle), {} measured after it, \
         {} available",
        resources::Bytes(built.memory.bytes()),
        built.memory.bytes_per_particle,
        resources::Bytes(built.sim.memory_bytes() as f64),
        built
            .available
            .map_or_else(|| "unknown".to_owned(), |a| resources::Bytes(a).to_string())
    );
    let geometry = built
        .geometry
        .as_ref()
        .map_or_else(String::new, |g| format!("\n{g}"));
    Ok(format!(
        "{}{geometry}\n{memory}",
        summary::describe(&*built.sim, built.h)
    ))
}

/// The files of a run in its output directory, as observers. In a distributed run rank 0
/// writes the files of the whole run (configuration, series, summary, checkpoints, indices)
/// and every rank its pieces of the frames and of `boundary.pvtu`.
struct Outputs {
    dir: PathBuf,
    series: Option<series::Series>,
    probes: Option<probes::Probes>,
    frames: frames::Frames,
    checkpoints: checkpoint::Checkpoints,
}

impl Outputs {
    /// Opens the files of the run in `dir`, prepared by [`outdir::prepare`]; `sim` is at its
    /// first state (the initial one, or the checkpoint's for a restart, which `restart` says
    /// how `dir` was prepared for).
    fn open(
        c: &RunConfig,
        dir: &Path,
        schedule: &FrameTimes,
        sim: &dyn rsph_solver::DynSimulation,
        restart: Option<outdir::Prepared>,
    ) -> Result<Self> {
        let resume = restart.map(|prepared| frames::Resume {
            time: sim.time(),
            continued: prepared == outdir::Prepared::Continued,
        });
        let root = sim.part().is_none_or(|p| p.is_root());
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating output directory {}", dir.display()))?;
        let text = c.to_toml();
        if root {
            std::fs::write(dir.join("config.toml"), &text)
                .with_context(|| format!("writing {}/config.toml", dir.display()))?;
        }
        let variables = sim.variables();
        if c.output.vtu {
            frames::write_boundary(dir, sim, c)?;
            if root {
                frames::write_curves(dir, c)?;
            }
        }
        let series = match root {
            true => Some(series::Series::open(
                dir,
                sim,
                &variables,
                resume.map(|_| sim.steps()),
            )?),
            false => None,
        };
        Ok(Self {
            dir: dir.to_owned(),
            series,
            probes: probes::Probes::open(
                dir,
                &c.probe,
                sim,
                &variables,
                resume.map(|_| sim.steps()),
            )?,
            frames: frames::Frames::open(c, dir, schedule, variables, resume, root)?,
            checkpoints: checkpoint::Checkpoints::new(dir, text, c.output.checkpoint),
        })
    }

    fn observers(&mut self) -> Vec<&mut dyn Observer> {
        let mut v: Vec<&mut dyn Observer> = Vec::new();
        if let Some(s) = self.series.as_mut() {
            v.push(s);
        }
        if let Some(p) = self.probes.as_mut() {
            v.push(p);
        }
        v.push(&mut self.frames);
        v.push(&mut self.checkpoints);
        v
    }

    fn write_summary(&self, summary: &RunSummary) -> Result<()> {
        let path = self.dir.join("summary.json");
        let text = serde_json::to_string_pretty(summary).context("serialising the summary")?;
        std::fs::write(&path, text + "\n").with_context(|| format!("writing {}", path.display()))
    }
}
