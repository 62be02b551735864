//! From a [`RunConfig`] to a finished run: builds the box, the particles, the kernel, the model
//! and the initial condition, instantiates the right `Simulation<V, M, P>`, advances it through
//! the output schedule and writes frames, diagnostics, checkpoints and the summary.

use crate::config::{DistributionName, RunConfig};
use anyhow::{Context, Result, anyhow, bail};
use rsph_geometry::{DVec2, DVec3, Distribution, Domain, ParticleSet, Vector};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::catalogue::{self, ParameterDefault};
use rsph_models::exact::{box_wave_vector, gaussian_pulse, plane_wave};
use rsph_models::{
    Acoustics, Advection, CompressiveAdvection, Damping, Elastodynamics, ExactSolution, General,
    LagrangianAdvection, LinearizedEuler, Maxwell, MaxwellTe, MaxwellTm, Model, State,
    VariableAcoustics, VariableKind, Waves,
};
use rsph_solver::{
    CorrectionOptions, CorrectionReport, CorrectionSolver, ExactSolutionFn, Integrator,
    KernelWidth, Limiter, PairCorrection, Reconstruction, RenormalizationOptions, Simulation,
    SingularPolicy, Snapshot, SolverOptions,
};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// What a finished run reports (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunSummary {
    /// Model name.
    pub model: String,
    /// Space dimension.
    pub dimension: usize,
    /// Number of particles.
    pub particles: usize,
    /// Steps taken (in this run and before a restart).
    pub steps: usize,
    /// Final time reached.
    pub final_time: f64,
    /// Wall time of the time loop in this process, seconds.
    pub wall_seconds: f64,
    /// `particles × steps / wall_seconds` (steps of this process).
    pub particle_steps_per_second: f64,
    /// `max_c |Σ_i w_i u_ic(T) − Σ_i w_i u_ic(0)| / Σ_i w_i Σ_c |u_ic(0)|`.
    pub mass_relative_drift: f64,
    /// `E(T) / E(0)` with `E = Σ_i w_i |u_i|²`.
    pub energy_ratio: f64,
    /// Discrete L2 error at the final time over all components (null without exact solution).
    pub l2_error: Option<f64>,
    /// Space–time L2 error over the run (null without exact solution).
    pub spacetime_l2_error: Option<f64>,
    /// Discrete L1 error `Σ_i w_i Σ_k |u_ik − u_k(x_i, T)|` at the final time.
    pub l1_error: Option<f64>,
    /// Mean number of neighbours per particle.
    pub neighbors_per_particle: f64,
    /// Particles whose `E_i` needed the singular policy.
    pub renormalization_corrected: usize,
    /// Smallest reciprocal condition number of the `E_i`.
    pub renormalization_min_rcond: f64,
    /// With `scheme.pair_correction = "consistent"`: the last build of the consistent pair
    /// vectors (iterations, constraint residuals, size of the correction).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub correction: Option<CorrectionSummary>,
    /// The first time step.
    pub first_dt: f64,
    /// The characteristic spacing h.
    pub h: f64,
    /// Heap memory of the simulation per particle, bytes.
    pub bytes_per_particle: f64,
    /// Threads of the rayon pool.
    pub threads: usize,
}

/// The last build of the consistent pair vectors (`docs/theory.md` §11).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorrectionSummary {
    /// Conjugate-gradient iterations (refinement steps for Cholesky).
    pub iterations: usize,
    /// `max_i |Σ_j C̃_ij|_∞ / Σ_j |C_ij|`.
    pub zero_order_residual: f64,
    /// `max_i |Σ_j C̃_ij ⊗ (x_j − x_i) − w_i I|_∞ / w_i`.
    pub first_order_residual: f64,
    /// The larger of both measures before the correction.
    pub initial_residual: f64,
    /// `max |δ_ij| / max |C_ij|`.
    pub max_relative_correction: f64,
}

impl From<&CorrectionReport> for CorrectionSummary {
    fn from(r: &CorrectionReport) -> Self {
        Self {
            iterations: r.iterations,
            zero_order_residual: r.zero_order_residual,
            first_order_residual: r.first_order_residual,
            initial_residual: r.initial_residual,
            max_relative_correction: r.max_relative_correction,
        }
    }
}

/// Where and how a run writes its files.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Output directory; `None` writes nothing (studies, tests).
    pub out_dir: Option<PathBuf>,
    /// Continue from this checkpoint.
    pub restart: Option<PathBuf>,
    /// Stop after this many steps (writes a checkpoint if the output asks for one), for tests of
    /// restart and for partial runs.
    pub stop_after_steps: Option<usize>,
    /// Show a progress bar on a terminal.
    pub progress: bool,
}

/// The result of a run: the summary, plus the final states (flattened `N × p`) for callers that
/// compare runs.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// The summary.
    pub summary: RunSummary,
    /// Final positions, `N × d` values.
    pub positions: Vec<f64>,
    /// Final states, `N × p` values.
    pub states: Vec<f64>,
    /// The L2 error at each output time `(t, error)`, when an exact solution exists.
    pub errors: Vec<(f64, f64)>,
    /// The unknowns as `(name, offset, components)`, in state order.
    pub variables: Vec<(String, usize, usize)>,
}

/// Runs a configuration.
///
/// # Errors
/// Any configuration, setup, numerical or I/O problem, with context naming the key, file,
/// step or particle at fault.
pub fn run(config: &RunConfig, options: &RunOptions) -> Result<RunResult> {
    match dispatch(config, options, Mode::Run)? {
        Outcome::Ran(r) => Ok(*r),
        Outcome::Checked(_) => bail!("internal error: a run was only checked"),
    }
}

/// Builds everything a run needs (particles, neighbours, renormalization, model, initial data)
/// without stepping, and describes it: `rsph check`.
///
/// # Errors
/// As [`run`].
pub fn check(config: &RunConfig) -> Result<String> {
    match dispatch(config, &RunOptions::default(), Mode::Check)? {
        Outcome::Checked(s) => Ok(s),
        Outcome::Ran(_) => bail!("internal error: a check ran"),
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Mode {
    Run,
    Check,
}

enum Outcome {
    Ran(Box<RunResult>),
    Checked(String),
}

fn dispatch(c: &RunConfig, o: &RunOptions, mode: Mode) -> Result<Outcome> {
    match c.domain.dimension {
        1 => f64::dispatch(c, o, mode),
        2 => DVec2::dispatch(c, o, mode),
        3 => DVec3::dispatch(c, o, mode),
        d => bail!("key `domain.dimension`: {d} is not 1, 2 or 3"),
    }
}

/// Everything that does not depend on the model.
struct Setup<V: Vector> {
    domain: Domain<V>,
    particles: ParticleSet<V>,
    kernel: Kernel,
    solver: SolverOptions,
}

fn setup<V: Vector>(c: &RunConfig) -> Result<Setup<V>> {
    let lower = c.domain.lower();
    let length = c.domain.length();
    let domain = Domain::new(
        V::from_fn(|a| lower[a]),
        V::from_fn(|a| length[a]),
        c.domain.periodic(),
    )
    .context("key `domain`")?;
    let p = &c.particles;
    let n = p.per_side.unwrap_or(0);
    let per_axis = vec![n; V::DIM];
    let seed = p.seed.unwrap_or(1);
    let particles = match p.distribution {
        DistributionName::Lattice => Distribution::Lattice.generate(&domain, &per_axis),
        DistributionName::Jittered => Distribution::Jittered {
            amplitude: p.jitter.unwrap_or(0.2),
            seed,
        }
        .generate(&domain, &per_axis),
        DistributionName::Random => {
            let mut counts = vec![1; V::DIM];
            counts[0] = n.pow(V::DIM as u32);
            Distribution::Random { seed }.generate(&domain, &counts)
        }
        DistributionName::Hexagonal => Distribution::Hexagonal.generate(&domain, &per_axis),
        DistributionName::Mapped => Distribution::Mapped {
            amplitude: p.amplitude.unwrap_or(0.3),
        }
        .generate(&domain, &per_axis),
        DistributionName::File => {
            let path = p
                .file
                .as_ref()
                .ok_or_else(|| anyhow!("key `particles.file` is required"))?;
            let data = rsph_io::read_particles(path, Some(V::DIM))
                .with_context(|| format!("key `particles.file`: reading {}", path.display()))?;
            let x = data
                .positions
                .iter()
                .map(|q| V::from_fn(|a| q[a]))
                .collect();
            ParticleSet::new(x, data.volumes)
        }
    }
    .context("key `particles`")?;
    if particles.is_empty() {
        bail!("key `particles`: the particle set is empty");
    }
    let kind: KernelKind = c.kernel.name.parse().context("key `kernel.name`")?;
    let eps = c.kernel.eta * particles.spacing();
    let kernel = Kernel::new(kind, V::DIM, eps).context("key `kernel.eta`")?;
    let particles = match p.volumes.as_deref() {
        Some("kernel-sum") => {
            let nl = rsph_geometry::NeighborList::build(
                &domain,
                particles.positions(),
                kernel.support_radius(),
            )
            .context("key `particles.volumes`")?;
            let pp = rsph_operators::Particles::new(
                &domain,
                particles.positions(),
                particles.volumes(),
                &nl,
                &kernel,
            );
            let w = rsph_operators::kernel_sum_volumes(&pp);
            ParticleSet::new(particles.positions().to_vec(), w)
                .context("key `particles.volumes`")?
        }
        Some("voronoi") => {
            let w = rsph_operators::voronoi_volumes(&domain, particles.positions())
                .context("key `particles.volumes`")?;
            ParticleSet::new(particles.positions().to_vec(), w)
                .context("key `particles.volumes`")?
        }
        _ => particles,
    };
    let policy = match c.scheme.singular.as_str() {
        "identity" => SingularPolicy::Identity,
        "regularize" => SingularPolicy::Regularize {
            lambda: c.scheme.lambda,
        },
        _ => SingularPolicy::Error,
    };
    let solver = SolverOptions {
        cfl: c.time.cfl,
        integrator: c
            .time
            .integrator
            .parse::<Integrator>()
            .context("key `time.integrator`")?,
        renormalize: c.scheme.renormalize,
        renormalization: RenormalizationOptions {
            min_rcond: c.scheme.min_rcond,
            policy,
        },
        skin: c.scheme.skin,
        max_dt: c.time.max_dt.unwrap_or(f64::INFINITY),
        reconstruction: match c.scheme.reconstruction.as_str() {
            "muscl" => Reconstruction::Muscl {
                limiter: c
                    .scheme
                    .limiter
                    .parse::<Limiter>()
                    .context("key `scheme.limiter`")?,
                bounded: c.scheme.bounded,
            },
            _ => Reconstruction::Constant,
        },
        pair_correction: match c.scheme.pair_correction.as_str() {
            "consistent" => PairCorrection::Consistent(CorrectionOptions {
                solver: match c.scheme.correction_solver.as_str() {
                    "cholesky" => CorrectionSolver::Cholesky,
                    "two-level" => CorrectionSolver::TwoLevel {
                        tolerance: c.scheme.correction_tolerance,
                        max_iterations: c.scheme.correction_max_iterations,
                    },
                    _ => CorrectionSolver::ConjugateGradient {
                        tolerance: c.scheme.correction_tolerance,
                        max_iterations: c.scheme.correction_max_iterations,
                    },
                },
                warm_start: true,
            }),
            _ => PairCorrection::Paper,
        },
        kernel_width: match c.kernel.width.as_str() {
            "voronoi" => KernelWidth::Voronoi,
            _ => KernelWidth::Uniform,
        },
    };
    Ok(Setup {
        domain,
        particles,
        kernel,
        solver,
    })
}

/// Model parameters, checked against the catalogue.
struct Params<'a> {
    c: &'a RunConfig,
}

impl Params<'_> {
    fn info(&self) -> Result<&'static catalogue::ModelInfo> {
        let name = &self.c.model.name;
        let info = catalogue::find_model(name).ok_or_else(|| {
            let known: Vec<&str> = catalogue::catalogue().iter().map(|m| m.name).collect();
            anyhow!(
                "key `model.name`: unknown model '{name}' (known: {})",
                known.join(", ")
            )
        })?;
        let d = self.c.domain.dimension;
        if !info.dimensions.contains(&d) {
            bail!(
                "key `model.name`: model '{name}' exists in {:?}D, not in {d}D",
                info.dimensions
            );
        }
        for key in self.c.model.parameters.keys() {
            if !info.parameters.iter().any(|p| p.name == key) {
                let known: Vec<&str> = info.parameters.iter().map(|p| p.name).collect();
                bail!(
                    "key `model.{key}`: model '{name}' has no such parameter (known: {})",
                    known.join(", ")
                );
            }
        }
        Ok(info)
    }

    fn default(&self, key: &str) -> Option<ParameterDefault> {
        catalogue::find_model(&self.c.model.name)?
            .parameters
            .iter()
            .find(|p| p.name == key)
            .map(|p| p.default)
    }

    fn scalar(&self, key: &str) -> Result<f64> {
        match self.c.model.parameters.get(key) {
            Some(v) => {
                as_f64(v).ok_or_else(|| anyhow!("key `model.{key}`: expected a number, found {v}"))
            }
            None => match self.default(key) {
                Some(ParameterDefault::Scalar(s)) => Ok(s),
                _ => bail!("key `model.{key}` is required"),
            },
        }
    }

    fn vector<V: Vector>(&self, key: &str) -> Result<V> {
        let values: Vec<f64> = match self.c.model.parameters.get(key) {
            Some(toml::Value::Array(a)) => a
                .iter()
                .map(|v| {
                    as_f64(v)
                        .ok_or_else(|| anyhow!("key `model.{key}`: expected numbers, found {v}"))
                })
                .collect::<Result<_>>()?,
            Some(v) => match as_f64(v) {
                Some(s) if V::DIM == 1 => vec![s],
                _ => bail!(
                    "key `model.{key}`: expected an array of {} numbers, found {v}",
                    V::DIM
                ),
            },
            None => match self.default(key) {
                Some(ParameterDefault::Vector(v)) => v[..V::DIM].to_vec(),
                _ => bail!("key `model.{key}` is required"),
            },
        };
        if values.len() != V::DIM {
            bail!(
                "key `model.{key}`: {} entries for a {}D domain",
                values.len(),
                V::DIM
            );
        }
        Ok(V::from_fn(|a| values[a]))
    }

    fn choice(&self, key: &str) -> Result<String> {
        let options = match self.default(key) {
            Some(ParameterDefault::Choice { default, options }) => (default, options),
            _ => bail!("key `model.{key}` is not a choice"),
        };
        match self.c.model.parameters.get(key) {
            None => Ok(options.0.to_owned()),
            Some(toml::Value::String(s)) if options.1.contains(&s.as_str()) => Ok(s.clone()),
            Some(v) => bail!(
                "key `model.{key}`: {v} is not one of {}",
                options.1.join(", ")
            ),
        }
    }

    fn matrices(&self, key: &str) -> Result<Option<Vec<Vec<Vec<f64>>>>> {
        let Some(v) = self.c.model.parameters.get(key) else {
            return Ok(None);
        };
        let err = || {
            anyhow!("key `model.{key}`: expected a list of matrices (arrays of arrays of numbers)")
        };
        let outer = v.as_array().ok_or_else(err)?;
        outer
            .iter()
            .map(|m| {
                m.as_array()
                    .ok_or_else(err)?
                    .iter()
                    .map(|row| {
                        row.as_array()
                            .ok_or_else(err)?
                            .iter()
                            .map(|x| as_f64(x).ok_or_else(err))
                            .collect()
                    })
                    .collect()
            })
            .collect::<Result<_>>()
            .map(Some)
    }

    fn matrix(&self, key: &str) -> Result<Option<Vec<Vec<f64>>>> {
        let Some(v) = self.c.model.parameters.get(key) else {
            return Ok(None);
        };
        let err = || anyhow!("key `model.{key}`: expected a matrix (array of arrays of numbers)");
        v.as_array()
            .ok_or_else(err)?
            .iter()
            .map(|row| {
                row.as_array()
                    .ok_or_else(err)?
                    .iter()
                    .map(|x| as_f64(x).ok_or_else(err))
                    .collect()
            })
            .collect::<Result<_>>()
            .map(Some)
    }
}

fn as_f64(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// The initial condition and, when known, the exact solution.
struct Initial<V: Vector, const P: usize> {
    u0: Arc<dyn ExactSolution<V, P>>,
    exact: Option<Arc<dyn ExactSolution<V, P>>>,
}

impl<V: Vector, const P: usize> Initial<V, P> {
    fn exact_of(field: Arc<dyn ExactSolution<V, P>>) -> Self {
        Self {
            u0: field.clone(),
            exact: Some(field),
        }
    }
}

/// The initial condition of `[initial]` for a model without manufactured source.
fn initial<V: Vector, M: Model<V, P>, const P: usize>(
    c: &RunConfig,
    model: &M,
) -> Result<Initial<V, P>> {
    let i = &c.initial;
    let lengths = c.domain.length();
    let lengths = V::from_fn(|a| lengths[a]);
    let eigen = i.eigen.unwrap_or(P - 1);
    if eigen >= P {
        bail!("key `initial.eigen`: {eigen} is not an eigenpair index 0..{P}");
    }
    let amplitude = i.amplitude.unwrap_or(1.0);
    let waves: Waves<P> = match i.solution.as_str() {
        "plane-wave" => {
            let modes = i.modes.clone().unwrap_or_else(|| vec![1; V::DIM]);
            let k = box_wave_vector(lengths, &modes).context("key `initial.modes`")?;
            if k.norm() == 0.0 {
                bail!("key `initial.modes`: all zero, the plane wave has no direction");
            }
            plane_wave(model, k, eigen, amplitude, i.phase.unwrap_or(0.0))
                .context("key `initial`")?
        }
        "gaussian-pulse" => {
            let modes = i.modes.clone().unwrap_or_else(|| {
                let mut m = vec![0; V::DIM];
                m[0] = 1;
                m
            });
            let dir = V::from_fn(|a| f64::from(modes[a]));
            if dir.norm() == 0.0 {
                bail!("key `initial.modes`: all zero, the pulse has no direction");
            }
            // Periodic along the direction when it is an axis of the box.
            let axis = (0..V::DIM).filter(|&a| modes[a] != 0).collect::<Vec<_>>();
            let period =
                (axis.len() == 1 && c.domain.periodic()[axis[0]]).then(|| lengths.get(axis[0]));
            let l = lengths.get(axis[0]);
            gaussian_pulse(
                model,
                dir,
                eigen,
                amplitude,
                i.center.unwrap_or(0.5 * l),
                i.width.unwrap_or(0.05 * l),
                period,
            )
            .context("key `initial`")?
        }
        "manufactured" => bail!(
            "key `initial.solution`: \"manufactured\" needs a model with a manufactured source (variable-acoustics, advection-compressive), not '{}'",
            c.model.name
        ),
        "formula" => return formula_initial::<V, P>(c),
        other => bail!("key `initial.solution`: unknown solution '{other}'"),
    };
    Ok(Initial::exact_of(Arc::new(waves)))
}

/// Initial data from `initial.formula`: one expression per component in `x`, `y`, `z`, `t`
/// (with `t` present in any of them, the formulas are taken as the exact solution).
fn formula_initial<V: Vector, const P: usize>(c: &RunConfig) -> Result<Initial<V, P>> {
    let texts = c
        .initial
        .formula
        .as_ref()
        .ok_or_else(|| anyhow!("key `initial.formula` is required"))?;
    if texts.len() != P {
        bail!(
            "key `initial.formula`: {} formulas for a model with {P} unknowns",
            texts.len()
        );
    }
    let f = Formula::<P>::parse(texts, V::DIM)?;
    let has_t = f.has_time;
    let f: Arc<dyn ExactSolution<V, P>> = Arc::new(f);
    Ok(Initial {
        u0: f.clone(),
        exact: has_t.then_some(f),
    })
}

/// Parsed formulas; variables are mapped to `x`, `y`, `z`, `t` by name.
struct Formula<const P: usize> {
    exprs: Vec<(exmex::FlatEx<f64>, Vec<usize>)>,
    has_time: bool,
}

impl<const P: usize> Formula<P> {
    fn parse(texts: &[String], dim: usize) -> Result<Self> {
        use exmex::Express;
        let names = ["x", "y", "z", "t"];
        let mut has_time = false;
        let exprs = texts
            .iter()
            .enumerate()
            .map(|(k, text)| {
                let e = exmex::parse::<f64>(text).map_err(|e| anyhow!("key `initial.formula[{k}]`: {e}"))?;
                let slots = e
                    .var_names()
                    .iter()
                    .map(|v| match names.iter().position(|n| n == v) {
                        Some(3) => {
                            has_time = true;
                            Ok(3)
                        }
                        Some(a) if a < dim => Ok(a),
                        _ => bail!(
                            "key `initial.formula[{k}]`: unknown variable '{v}' in \"{text}\" (use {} and t)",
                            names[..dim].join(", ")
                        ),
                    })
                    .collect::<Result<Vec<_>>>()?;
                Ok((e, slots))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { exprs, has_time })
    }
}

impl<V: Vector, const P: usize> ExactSolution<V, P> for Formula<P> {
    fn value(&self, x: V, t: f64) -> State<P> {
        use exmex::Express;
        let xs = x.to_array3();
        let vars = [xs[0], xs[1], xs[2], t];
        std::array::from_fn(|k| {
            let (e, slots) = &self.exprs[k];
            let args: Vec<f64> = slots.iter().map(|&s| vars[s]).collect();
            e.eval(&args).unwrap_or(f64::NAN)
        })
    }
}

macro_rules! common_models {
    ($v:ty, $pa:literal, $pe:literal, $c:expr, $o:expr, $mode:expr, $p:expr, $info:expr) => {
        match $info.name {
            "advection" => {
                let m = Advection::<$v>::new($p.vector("velocity")?).context("key `model`")?;
                let i = initial(&$c, &m)?;
                execute::<$v, _, 1>($c, $o, $mode, m, i)
            }
            "advection-lagrangian" => {
                let m = LagrangianAdvection::<$v>::new($p.vector("velocity")?)
                    .context("key `model`")?;
                let i = initial(&$c, &m)?;
                execute::<$v, _, 1>($c, $o, $mode, m, i)
            }
            "advection-compressive" => {
                let m = CompressiveAdvection::<$v>::new(
                    $p.vector("velocity")?,
                    $p.scalar("amplitude")?,
                    $p.vector("wave_vector")?,
                )
                .context("key `model`")?;
                let m = if $p.choice("frame")? == "eulerian" {
                    m.eulerian()
                } else {
                    m
                };
                if $c.initial.solution != "manufactured" {
                    bail!(
                        "key `initial.solution`: model 'advection-compressive' needs \"manufactured\" (its exact solution has a source), not '{}'",
                        $c.initial.solution
                    );
                }
                let l = $c.domain.length();
                let field = m
                    .convergence_solution(<$v>::from_fn(|a| l[a]))
                    .context("key `initial`")?;
                let m = m.with_manufactured_source(field.clone());
                execute::<$v, _, 1>($c, $o, $mode, m, Initial::exact_of(Arc::new(field)))
            }
            "acoustics" => {
                let m = Acoustics::new($p.scalar("c0")?).context("key `model.c0`")?;
                let i = initial(&$c, &m)?;
                execute::<$v, _, $pa>($c, $o, $mode, m, i)
            }
            "elastodynamics" => {
                let m =
                    Elastodynamics::new($p.scalar("rho")?, $p.scalar("lambda")?, $p.scalar("mu")?)
                        .context("key `model`")?;
                let i = initial(&$c, &m)?;
                execute::<$v, _, $pe>($c, $o, $mode, m, i)
            }
            "linearized-euler" => {
                let m = LinearizedEuler::<$v>::new($p.scalar("c0")?, $p.vector("flow")?)
                    .context("key `model`")?;
                if $p.choice("frame")? == "lagrangian" {
                    let m = m.lagrangian().context("key `model`")?;
                    let i = initial(&$c, &m)?;
                    execute::<$v, _, $pa>($c, $o, $mode, m, i)
                } else {
                    let i = initial(&$c, &m)?;
                    execute::<$v, _, $pa>($c, $o, $mode, m, i)
                }
            }
            "variable-acoustics" => {
                let sigma = $p.scalar("sigma")?;
                let damping = match $p.choice("damping")?.as_str() {
                    "none" => Damping::None,
                    "velocity" => Damping::Velocity(sigma),
                    _ => Damping::All(sigma),
                };
                let m = VariableAcoustics::<$v, $pa>::new(
                    $p.scalar("mean_speed")?,
                    $p.scalar("amplitude")?,
                    $p.vector("wave_vector")?,
                    damping,
                )
                .context("key `model`")?;
                if $c.initial.solution == "manufactured" {
                    let l = $c.domain.length();
                    let field = m
                        .convergence_solution(<$v>::from_fn(|a| l[a]))
                        .context("key `initial`")?;
                    let m = m.with_manufactured_source(field.clone());
                    execute::<$v, _, $pa>($c, $o, $mode, m, Initial::exact_of(Arc::new(field)))
                } else {
                    let i = initial(&$c, &m)?;
                    execute::<$v, _, $pa>($c, $o, $mode, m, i)
                }
            }
            "general" => general::<$v>($c, $o, $mode, &$p),
            other => bail!(
                "key `model.name`: model '{other}' does not exist in {}D",
                <$v as Vector>::DIM
            ),
        }
    };
}

trait Dispatch: Vector {
    fn dispatch(c: &RunConfig, o: &RunOptions, mode: Mode) -> Result<Outcome>;
}

impl Dispatch for f64 {
    fn dispatch(c: &RunConfig, o: &RunOptions, mode: Mode) -> Result<Outcome> {
        let p = Params { c };
        let info = p.info()?;
        common_models!(f64, 2, 2, c, o, mode, p, info)
    }
}

impl Dispatch for DVec2 {
    fn dispatch(c: &RunConfig, o: &RunOptions, mode: Mode) -> Result<Outcome> {
        let p = Params { c };
        let info = p.info()?;
        let em = || Ok::<_, anyhow::Error>((p.scalar("epsilon")?, p.scalar("mu")?));
        match info.name {
            "maxwell-te" => {
                let (e, mu) = em()?;
                let m = MaxwellTe::new(e, mu).context("key `model`")?;
                let i = initial(c, &m)?;
                execute::<DVec2, _, 3>(c, o, mode, m, i)
            }
            "maxwell-tm" => {
                let (e, mu) = em()?;
                let m = MaxwellTm::new(e, mu).context("key `model`")?;
                let i = initial(c, &m)?;
                execute::<DVec2, _, 3>(c, o, mode, m, i)
            }
            _ => common_models!(DVec2, 3, 5, c, o, mode, p, info),
        }
    }
}

impl Dispatch for DVec3 {
    fn dispatch(c: &RunConfig, o: &RunOptions, mode: Mode) -> Result<Outcome> {
        let p = Params { c };
        let info = p.info()?;
        match info.name {
            "maxwell" => {
                let m =
                    Maxwell::new(p.scalar("epsilon")?, p.scalar("mu")?).context("key `model`")?;
                let i = initial(c, &m)?;
                execute::<DVec3, _, 6>(c, o, mode, m, i)
            }
            _ => common_models!(DVec3, 4, 9, c, o, mode, p, info),
        }
    }
}

/// The general constant-coefficient system: the state size comes from the matrices.
fn general<V: Vector>(
    c: &RunConfig,
    o: &RunOptions,
    mode: Mode,
    p: &Params<'_>,
) -> Result<Outcome> {
    let flux = p
        .matrices("flux")?
        .ok_or_else(|| anyhow!("key `model.flux` is required for the general model"))?;
    let sym = p.matrix("symmetriser")?;
    let size = flux.first().map_or(0, Vec::len);
    macro_rules! with_p {
        ($($n:literal),*) => {
            match size {
                $($n => {
                    let m = General::<V, $n>::new(&flux, sym.as_deref()).context("key `model.flux`")?;
                    let i = initial(c, &m)?;
                    execute::<V, _, $n>(c, o, mode, m, i)
                })*
                other => bail!("key `model.flux`: systems of {other} unknowns are not built in (1 to 6 are)"),
            }
        };
    }
    with_p!(1, 2, 3, 4, 5, 6)
}

/// Output files of a run.
struct Output {
    dir: PathBuf,
    pvd: Option<rsph_io::PvdWriter>,
    series: rsph_io::CsvSeriesWriter,
    encoding: rsph_io::Encoding,
}

/// The frame times: `interval, 2 interval, …` below `T`, and `T`.
fn frame_times(c: &RunConfig) -> Vec<f64> {
    let t_end = c.time.final_time;
    let mut times = Vec::new();
    if let Some(dt) = c.output.interval {
        let mut k = 1usize;
        while (k as f64) * dt < t_end * (1.0 - 1e-12) {
            times.push(k as f64 * dt);
            k += 1;
        }
    }
    times.push(t_end);
    times
}

fn execute<V: Vector, M: Model<V, P> + 'static, const P: usize>(
    c: &RunConfig,
    o: &RunOptions,
    mode: Mode,
    model: M,
    init: Initial<V, P>,
) -> Result<Outcome> {
    let s = setup::<V>(c)?;
    let h = s.particles.spacing();
    // Σ_i w_i Σ_c |u_ic(0)|, the scale of the mass drift.
    let u0 = init.u0.clone();
    let abs_mass: f64 = s
        .particles
        .positions()
        .iter()
        .zip(s.particles.volumes())
        .map(|(&x, w)| w * u0.value(x, 0.0).iter().map(|v| v.abs()).sum::<f64>())
        .sum();
    let variables = model.variables();
    let name = model.name();
    let mut sim = Simulation::new(
        model,
        s.domain,
        s.kernel,
        s.particles,
        |x| u0.value(x, 0.0),
        s.solver,
    )
    .context("setting up the simulation")?;
    if let Some(e) = init.exact.clone() {
        let f: ExactSolutionFn<V, P> = Box::new(move |x, t| e.value(x, t));
        sim = sim.with_exact_solution(f);
    }
    let initial = sim.initial_diagnostics().clone();
    if mode == Mode::Check {
        let r = sim.renormalization().report();
        let msg = format!(
            "{name} in {}D: {} particles, h = {h:.4e}, {:.1} neighbours per particle, rcond(E_i) ≥ {:.3e} \
             ({} treated by the singular policy), first Δt = {:.4e}",
            V::DIM,
            sim.len(),
            sim.neighbors().num_pairs() as f64 / sim.len() as f64,
            r.min_rcond,
            r.corrected,
            sim.stable_time_step()
        );
        let msg = match sim.correction_report() {
            Some(c) => format!(
                "{msg}; consistent pairs after {} iteration(s): constraint residuals {:.1e} / {:.1e} \
                 (from {:.1e}), max |δ|/|C| = {:.2}",
                c.iterations,
                c.zero_order_residual,
                c.first_order_residual,
                c.initial_residual,
                c.max_relative_correction
            ),
            None => msg,
        };
        return Ok(Outcome::Checked(msg));
    }
    if let Some(path) = &o.restart {
        let ck = rsph_io::Checkpoint::read(path)
            .with_context(|| format!("reading checkpoint {}", path.display()))?;
        sim.restore(
            snapshot_from_checkpoint::<V, P>(&ck, sim.len())
                .with_context(|| format!("checkpoint {}", path.display()))?,
        )
        .with_context(|| format!("restoring checkpoint {}", path.display()))?;
    }
    let first_dt = sim.stable_time_step();

    let mut out = match &o.out_dir {
        Some(dir) => Some(open_output(c, dir, &variables, o.restart.is_some())?),
        None => None,
    };
    let times = frame_times(c);
    if let Some(out) = out.as_mut()
        && o.restart.is_none()
    {
        write_frame(out, &sim, &variables, 0, c)?;
        write_series_row(out, &sim, 0.0)?;
    }
    let bar = progress_bar(o.progress, c.time.final_time);
    let start = Instant::now();
    let steps_before = sim.steps();
    let mut errors = Vec::new();
    if let Some(e) = sim.diagnostics().l2_error {
        errors.push((sim.time(), e));
    }
    let mut stopped = false;
    for (k, &t) in times.iter().enumerate() {
        if t <= sim.time() {
            continue;
        }
        let mut prev = sim.time();
        let mut io_error: Option<anyhow::Error> = None;
        let limit = o.stop_after_steps;
        let r = advance_segment(&mut sim, t, limit, |sim| {
            if let Some(out) = out.as_mut()
                && io_error.is_none()
                && let Err(e) = write_series_row(out, sim, sim.time() - prev)
            {
                io_error = Some(e);
            }
            prev = sim.time();
            if let Some(b) = &bar {
                b.set_position(
                    (1000.0 * sim.time() / c.time.final_time.max(f64::MIN_POSITIVE)) as u64,
                );
                b.set_message(format!("step {} t = {:.4e}", sim.steps(), sim.time()));
            }
        });
        let stop_now = match r {
            Ok(done) => !done,
            Err(e) => {
                if let Some(out) = out.as_mut() {
                    let _ = write_checkpoint(out, &sim, c, "last_good");
                }
                return Err(anyhow::Error::new(e).context(format!(
                    "run stopped{}",
                    if out.is_some() {
                        " (the last good state is in checkpoint last_good.rsphck)"
                    } else {
                        ""
                    }
                )));
            }
        };
        if let Some(e) = io_error {
            return Err(e);
        }
        if stop_now {
            stopped = true;
            if let Some(out) = out.as_mut() {
                write_checkpoint(out, &sim, c, "checkpoint")?;
            }
            break;
        }
        if let Some(e) = sim.diagnostics().l2_error {
            errors.push((sim.time(), e));
        }
        if let Some(out) = out.as_mut() {
            write_frame(out, &sim, &variables, k + 1, c)?;
            if c.output.checkpoint || k + 1 == times.len() {
                write_checkpoint(out, &sim, c, "checkpoint")?;
            }
        }
    }
    let wall = start.elapsed().as_secs_f64();
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let last = sim.diagnostics().clone();
    let mass_drift = (0..P)
        .map(|k| (last.mass[k] - initial.mass[k]).abs())
        .fold(0.0, f64::max)
        / if abs_mass > 0.0 { abs_mass } else { 1.0 };
    let steps_here = sim.steps() - steps_before;
    let report = sim.renormalization().report();
    let summary = RunSummary {
        model: name.to_owned(),
        dimension: V::DIM,
        particles: sim.len(),
        steps: sim.steps(),
        final_time: sim.time(),
        wall_seconds: wall,
        particle_steps_per_second: if wall > 0.0 {
            (sim.len() * steps_here) as f64 / wall
        } else {
            0.0
        },
        mass_relative_drift: mass_drift,
        energy_ratio: if initial.energy > 0.0 {
            last.energy / initial.energy
        } else {
            1.0
        },
        l2_error: last.l2_error,
        spacetime_l2_error: sim.spacetime_l2_error(),
        l1_error: sim.l1_error(),
        neighbors_per_particle: sim.neighbors().num_pairs() as f64 / sim.len() as f64,
        renormalization_corrected: report.corrected,
        renormalization_min_rcond: report.min_rcond,
        correction: sim.correction_report().map(CorrectionSummary::from),
        first_dt,
        h,
        bytes_per_particle: sim.memory_bytes() as f64 / sim.len() as f64,
        threads: rayon::current_num_threads(),
    };
    if let Some(out) = &out
        && !stopped
    {
        let path = out.dir.join("summary.json");
        let text = serde_json::to_string_pretty(&summary).context("serialising the summary")?;
        std::fs::write(&path, text + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    let positions = sim
        .positions()
        .iter()
        .flat_map(|x| (0..V::DIM).map(move |a| x.get(a)))
        .collect();
    let states = sim.states().iter().flatten().copied().collect();
    Ok(Outcome::Ran(Box::new(RunResult {
        summary,
        positions,
        states,
        errors,
        variables: variables
            .iter()
            .map(|v| (v.name.to_owned(), v.offset, v.len))
            .collect(),
    })))
}

/// Advances to `t` (or until the step limit); returns whether `t` was reached.
fn advance_segment<V: Vector, M: Model<V, P>, const P: usize>(
    sim: &mut Simulation<V, M, P>,
    t: f64,
    limit: Option<usize>,
    mut on_step: impl FnMut(&Simulation<V, M, P>),
) -> Result<bool, rsph_solver::SolverError> {
    match limit {
        None => {
            sim.advance_to(t, on_step)?;
            Ok(true)
        }
        Some(max) => {
            // Step by step with the same Δt rule as `advance_to`, stopping at the limit.
            while sim.time() < t {
                if sim.steps() >= max {
                    return Ok(false);
                }
                sim.advance_steps(t, 1, &mut on_step)?;
            }
            Ok(true)
        }
    }
}

fn progress_bar(show: bool, _t_end: f64) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !show || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(1000);
    let style = indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} ETA {eta}")
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    Some(bar)
}

fn open_output(
    c: &RunConfig,
    dir: &Path,
    variables: &[rsph_models::Variable],
    restart: bool,
) -> Result<Output> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating output directory {}", dir.display()))?;
    std::fs::write(dir.join("config.toml"), c.to_toml())
        .with_context(|| format!("writing {}/config.toml", dir.display()))?;
    let mut columns: Vec<String> = vec!["step".into(), "time".into(), "dt".into()];
    for what in ["mass", "min", "max"] {
        for v in variables {
            for k in 0..v.len {
                columns.push(if v.len == 1 {
                    format!("{what}_{}", v.name)
                } else {
                    format!("{what}_{}_{k}", v.name)
                });
            }
        }
    }
    columns.extend(["energy".into(), "l2_error".into()]);
    let path = dir.join("diagnostics.csv");
    let series = if restart {
        rsph_io::CsvSeriesWriter::append(&path, &columns)
    } else {
        rsph_io::CsvSeriesWriter::create(&path, &columns)
    }
    .with_context(|| format!("opening {}", path.display()))?;
    let pvd = if c.output.vtu {
        let path = dir.join("frames.pvd");
        let entries = if restart {
            // Frames already written before the checkpoint stay in the collection.
            frame_times(c)
                .iter()
                .enumerate()
                .map(|(k, &t)| (k + 1, t))
                .chain(std::iter::once((0, 0.0)))
                .filter(|(k, _)| dir.join(frame_name(*k)).exists())
                .map(|(k, t)| rsph_io::PvdEntry {
                    time: t,
                    file: frame_name(k),
                })
                .collect()
        } else {
            Vec::new()
        };
        let mut entries = entries;
        entries.sort_by(|a, b| a.time.total_cmp(&b.time));
        Some(
            rsph_io::PvdWriter::with_entries(&path, entries)
                .with_context(|| format!("writing {}", path.display()))?,
        )
    } else {
        None
    };
    let encoding = if c.output.compression == "zlib" {
        rsph_io::Encoding::Zlib
    } else {
        rsph_io::Encoding::Binary
    };
    Ok(Output {
        dir: dir.to_owned(),
        pvd,
        series,
        encoding,
    })
}

fn frame_name(k: usize) -> String {
    format!("frame_{k:05}.vtu")
}

fn write_series_row<V: Vector, M: Model<V, P>, const P: usize>(
    out: &mut Output,
    sim: &Simulation<V, M, P>,
    dt: f64,
) -> Result<()> {
    let d = sim.diagnostics();
    let mut row = vec![sim.steps() as f64, sim.time(), dt];
    row.extend_from_slice(&d.mass);
    row.extend_from_slice(&d.min);
    row.extend_from_slice(&d.max);
    row.push(d.energy);
    row.push(d.l2_error.unwrap_or(f64::NAN));
    out.series
        .write_row(&row)
        .with_context(|| format!("writing {}", out.series.path().display()))
}

fn write_frame<V: Vector, M: Model<V, P>, const P: usize>(
    out: &mut Output,
    sim: &Simulation<V, M, P>,
    variables: &[rsph_models::Variable],
    k: usize,
    c: &RunConfig,
) -> Result<()> {
    let points: Vec<[f64; 3]> = sim.positions().iter().map(|x| x.to_array3()).collect();
    let ids: Vec<u32> = (0..sim.len() as u32).collect();
    let u = sim.states();
    // Per variable: scalars as they are, vectors padded to 3 components.
    let columns = |src: &dyn Fn(usize) -> State<P>| -> Vec<(String, usize, Vec<f64>)> {
        variables
            .iter()
            .map(|v| {
                let comps = if v.kind == VariableKind::Scalar { 1 } else { 3 };
                let mut data = Vec::with_capacity(sim.len() * comps);
                for i in 0..sim.len() {
                    let s = src(i);
                    for k in 0..comps {
                        data.push(if k < v.len { s[v.offset + k] } else { 0.0 });
                    }
                }
                (v.name.to_owned(), comps, data)
            })
            .collect()
    };
    let mut fields = columns(&|i| u[i]);
    if let Some(exact) = sim.exact_solution() {
        let t = sim.time();
        let x = sim.positions();
        let err = columns(&|i| {
            let e = exact(x[i], t);
            std::array::from_fn(|k| u[i][k] - e[k])
        });
        fields.extend(
            err.into_iter()
                .map(|(n, c, d)| (format!("error_{n}"), c, d)),
        );
    }
    let mut data = rsph_io::PointData::new(&points);
    for (n, comps, values) in &fields {
        data.arrays
            .push(rsph_io::PointArray::new(n, *comps, values.as_slice()));
    }
    data.arrays
        .push(rsph_io::PointArray::scalar("volume", sim.volumes()));
    if let Some(w) = sim.kernel_widths() {
        data.arrays
            .push(rsph_io::PointArray::scalar("kernel_width", w));
    }
    data.arrays.push(rsph_io::PointArray::ids("id", &ids));
    let name = frame_name(k);
    if c.output.vtu {
        let path = out.dir.join(&name);
        rsph_io::write_vtu(&path, &data, out.encoding)
            .with_context(|| format!("writing {}", path.display()))?;
        if let Some(pvd) = out.pvd.as_mut() {
            pvd.add(sim.time(), &name)
                .with_context(|| format!("writing {}", pvd.path().display()))?;
        }
    }
    if c.output.csv_particles {
        let path = out.dir.join(format!("particles_{k:05}.csv"));
        rsph_io::write_particles_csv(&path, V::DIM, &data)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// Checkpoint layout: `states` holds the N × P states; `metadata` the configuration TOML, then
/// the reference positions and the space–time error as exact bit patterns.
fn write_checkpoint<V: Vector, M: Model<V, P>, const P: usize>(
    out: &Output,
    sim: &Simulation<V, M, P>,
    c: &RunConfig,
    stem: &str,
) -> Result<()> {
    let snap = sim.snapshot();
    let flat = |xs: &[V]| {
        xs.iter()
            .flat_map(|x| (0..V::DIM).map(move |a| x.get(a)))
            .collect::<Vec<f64>>()
    };
    let mut meta = c.to_toml();
    meta.push_str(&format!(
        "\n#rsph-spacetime-error-squared {:016x}\n",
        snap.spacetime_error_squared.to_bits()
    ));
    meta.push_str("#rsph-reference-positions");
    for v in flat(&snap.reference_positions) {
        meta.push_str(&format!(" {:016x}", v.to_bits()));
    }
    meta.push('\n');
    let ck = rsph_io::Checkpoint {
        dim: V::DIM,
        components: P,
        step: snap.step as u64,
        time: snap.time,
        positions: flat(&snap.positions),
        volumes: snap.volumes,
        states: snap.states.iter().flatten().copied().collect(),
        metadata: meta,
    };
    let path = out.dir.join(format!("{stem}.rsphck"));
    ck.write(&path)
        .with_context(|| format!("writing {}", path.display()))
}

fn snapshot_from_checkpoint<V: Vector, const P: usize>(
    ck: &rsph_io::Checkpoint,
    n: usize,
) -> Result<Snapshot<V, P>> {
    if ck.dim != V::DIM || ck.components != P || ck.len() != n {
        bail!(
            "it holds {} particles of {} unknowns in {}D; this run has {n} particles of {P} unknowns in {}D",
            ck.len(),
            ck.components,
            ck.dim,
            V::DIM
        );
    }
    let hex = |s: &str| {
        u64::from_str_radix(s, 16)
            .map(f64::from_bits)
            .map_err(|e| anyhow!("corrupt metadata: {e}"))
    };
    let mut err2 = None;
    let mut reference = None;
    for line in ck.metadata.lines() {
        if let Some(rest) = line.strip_prefix("#rsph-spacetime-error-squared ") {
            err2 = Some(hex(rest.trim())?);
        } else if let Some(rest) = line.strip_prefix("#rsph-reference-positions") {
            reference = Some(
                rest.split_whitespace()
                    .map(hex)
                    .collect::<Result<Vec<f64>>>()?,
            );
        }
    }
    let unflatten =
        |v: &[f64]| -> Vec<V> { v.chunks(V::DIM).map(|c| V::from_fn(|a| c[a])).collect() };
    let reference = reference.ok_or_else(|| anyhow!("no reference positions in its metadata"))?;
    if reference.len() != n * V::DIM {
        bail!("reference positions of the wrong length");
    }
    Ok(Snapshot {
        time: ck.time,
        step: ck.step as usize,
        positions: unflatten(&ck.positions),
        volumes: ck.volumes.clone(),
        states: ck
            .states
            .chunks(P)
            .map(|c| std::array::from_fn(|k| c[k]))
            .collect(),
        reference_positions: unflatten(&reference),
        spacetime_error_squared: err2
            .ok_or_else(|| anyhow!("no space–time error in its metadata"))?,
    })
}
