//! The stabilised renormalized weak particle scheme of Lanson & Vila (2005) for Friedrichs
//! systems: the centred `D*_h` flux with coefficients at the pair midpoints, the upwind numerical
//! viscosity `|M_ij| (u_j − u_i)`, damping and sources, the CFL time step, Lagrangian transport of
//! positions and weights, and explicit Euler (the paper's integrator) or SSP Runge–Kutta 2/3.
//! `docs/theory.md` §5–8 states the scheme with the two corrections rsph makes to the paper's
//! eq. (8).
//!
//! ```
//! use rsph_geometry::{Distribution, Domain};
//! use rsph_kernels::{Kernel, KernelKind};
//! use rsph_models::{Model, Mat, Variable, VariableKind};
//! use rsph_solver::{Simulation, SolverOptions};
//!
//! /// 1D advection `∂t u + ∂x u = 0` written directly against the model trait.
//! struct Advection;
//! impl Model<f64, 1> for Advection {
//!     fn name(&self) -> &'static str { "advection" }
//!     fn variables(&self) -> Vec<Variable> {
//!         vec![Variable { name: "u", offset: 0, len: 1, kind: VariableKind::Scalar }]
//!     }
//!     fn flux_matrix(&self, _axis: usize, _x: f64, _t: f64) -> Mat<1> { [[1.0]] }
//!     fn normal_flux_abs(&self, _x: f64, _t: f64, n: f64, u: &[f64; 1]) -> [f64; 1] { [n.abs() * u[0]] }
//!     fn max_speed(&self, _x: f64, _t: f64, n: f64) -> f64 { n.abs() }
//! }
//!
//! let domain = Domain::<f64>::unit_periodic();
//! let set = Distribution::Lattice.generate(&domain, &[200])?;
//! let kernel = Kernel::new(KernelKind::WendlandC2, 1, 1.5 * set.spacing())?;
//! let tau = std::f64::consts::TAU;
//! let mut sim = Simulation::new(Advection, domain, kernel, set, |x| [(tau * x).sin()], SolverOptions::default())?
//!     .with_exact_solution(Box::new(move |x, t| [(tau * (x - t)).sin()]));
//! sim.advance_to(1.0, |_| {})?;
//! let d = sim.diagnostics();
//! assert!(d.l2_error.unwrap() < 0.2);            // first order, diffusive
//! assert!((d.mass[0] - 0.0).abs() < 1e-13);      // conservation
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! A distributed run (`docs/scaling.md`) is one [`Simulation::new_distributed`] per rank over a
//! [`Communicator`] — MPI in the `rsph` command line; here a single rank, whose share is the
//! whole set, and whose states are bitwise the serial run's:
//!
//! ```
//! use rsph_geometry::{DVec2, Distribution, Domain};
//! use rsph_kernels::{Kernel, KernelKind};
//! use rsph_models::Acoustics;
//! use rsph_solver::{Communicator, Simulation, SolverOptions};
//! use std::sync::Arc;
//!
//! /// One rank: nothing to exchange, reductions are the identity.
//! struct Alone;
//! impl Communicator for Alone {
//!     fn rank(&self) -> usize { 0 }
//!     fn size(&self) -> usize { 1 }
//!     fn exchange(&self, _: &[(usize, &[f64])], _: &mut [(usize, &mut [f64])]) {}
//!     fn sum(&self, _: &mut [f64]) {}
//!     fn min(&self, _: &mut [f64]) {}
//!     fn max(&self, _: &mut [f64]) {}
//!     fn gather(&self, values: &[f64]) -> Vec<f64> { values.to_vec() }
//! }
//!
//! let domain = Domain::<DVec2>::unit_periodic();
//! let set = Distribution::Lattice.generate(&domain, &[32, 32])?;
//! let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing())?;
//! let u0 = |x: DVec2| [(6.0 * x.x).sin(), 0.0, 0.0];
//! let model = Acoustics::new(1.0)?;
//! let options = SolverOptions::default();
//! let alone = Arc::new(Alone);
//! let mut shared = Simulation::new_distributed(model, domain, kernel, set.clone(), u0, options, alone)?;
//! let mut serial = Simulation::new(model, domain, kernel, set, u0, options)?;
//! shared.advance_to(0.1, |_| {})?;
//! serial.advance_to(0.1, |_| {})?;
//! assert_eq!(shared.states(), serial.states());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod boundary;
mod diagnostics;
mod dynamic;
mod fixed;
mod muscl;
mod partition;
mod scheme;
mod simulation;

pub use boundary::{Boundary, BoundaryData, BoundaryFlux, BoundaryPoints};
pub use diagnostics::{Diagnostics, ExactFn};
pub use dynamic::{DiagnosticsView, DynSimulation, FlatSnapshot};
pub use muscl::Limiter;
pub use partition::{Communicator, HALO_DEPTH, Part, REPARTITION_IMBALANCE};
pub use rsph_correction::{CorrectionOptions, CorrectionReport, CorrectionSolver};
pub use rsph_geometry::Face;
pub use rsph_models::Condition;
pub use rsph_operators::{RenormalizationOptions, SingularPolicy};
pub use simulation::{ExactSolutionFn, GROWTH_LIMIT, Simulation, Snapshot};

use std::fmt;
use std::str::FromStr;

/// The time integrator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum Integrator {
    /// Explicit Euler: the paper's scheme (Lanson & Vila 2005, eq. (8)).
    #[default]
    Euler,
    /// Two-stage strong-stability-preserving Runge–Kutta (convex combination of Euler steps).
    SspRk2,
    /// Three-stage strong-stability-preserving Runge–Kutta.
    SspRk3,
}

impl Integrator {
    /// The configuration name: `euler`, `ssp-rk2`, `ssp-rk3`.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Euler => "euler",
            Integrator::SspRk2 => "ssp-rk2",
            Integrator::SspRk3 => "ssp-rk3",
        }
    }

    /// The largest CFL number [`SolverOptions::validate`] accepts with this integrator: the
    /// largest value of the scan of `docs/performance.md` ("CFL number": 2D acoustics, 48²
    /// particles, 4000 first-order and 1000 MUSCL steps) that was stable on the lattice and on
    /// the jittered sets with every reconstruction. Explicit Euler and SSP-RK2: 1.5 (both fail
    /// at 2); SSP-RK3: 2 (stable on the lattice and on jittered sets with and without MUSCL;
    /// random sets with the bounded MUSCL reconstruction fail at 2 and need 1.5; the unlimited
    /// κ = 1/3 blend, [`Limiter::ThirdOrder`], fails at 2 on the η = 0.75 lattice and holds at
    /// 1.9 there with random initial data, so `scheme.preset = "fast"` runs it at 1.8). The paper's
    /// sufficient condition is `CFL < 1` (Lanson & Vila 2005, eq. (9); `docs/theory.md` §7).
    pub fn max_cfl(self) -> f64 {
        match self {
            Integrator::Euler | Integrator::SspRk2 => 1.5,
            Integrator::SspRk3 => 2.0,
        }
    }
}

impl fmt::Display for Integrator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Integrator {
    type Err = SolverError;
    fn from_str(s: &str) -> Result<Self, SolverError> {
        [Integrator::Euler, Integrator::SspRk2, Integrator::SspRk3]
            .into_iter()
            .find(|i| i.name() == s)
            .ok_or_else(|| {
                SolverError::InvalidOption(format!(
                    "unknown integrator '{s}' (known: euler, ssp-rk2, ssp-rk3)"
                ))
            })
    }
}

/// How far explicit Euler's stability region `|1 + z| ≤ 1` reaches along the negative real
/// axis: `Δt λ ≤ 2` for a decay rate `λ`. SSP-RK2 and SSP-RK3 are convex combinations of
/// Euler steps of size `Δt`, so the same bound holds for them (`docs/theory.md` §7).
pub const DAMPING_REACH: f64 = 2.0;

/// The restrictions of the explicit time step (`docs/theory.md` §7): the step is the smaller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeStepBounds {
    /// `CFL · min_i Δx_i / max_ij ρ(M_ij)` (Lanson & Vila 2005, eq. (9)); infinite when
    /// nothing propagates.
    pub propagation: f64,
    /// `‖B0‖ = max_i ‖B0(x_i, t)‖₂`, 0 without a zero-order term.
    pub damping_norm: f64,
    /// `min(CFL, 1) · 2 / ‖B0‖` ([`DAMPING_REACH`]); infinite without a zero-order term.
    pub damping: f64,
}

impl TimeStepBounds {
    /// `min(propagation, damping)`.
    pub fn step(&self) -> f64 {
        self.propagation.min(self.damping)
    }

    /// What probably made a step of size `dt` unstable, for error messages.
    pub fn likely_cause(&self, dt: f64) -> String {
        let z = dt * self.damping_norm;
        let numbers = format!(
            "Δt = {dt:.3e}; CFL bound {:.3e}, damping bound {:.3e} (‖B0‖ = {:.3e}, Δt‖B0‖ = {z:.3})",
            self.propagation, self.damping, self.damping_norm
        );
        if dt > self.step() * (1.0 + 1e-9) {
            format!("{numbers}: the step exceeds the stable bound")
        } else if self.damping <= self.propagation {
            format!(
                "{numbers}: the step is set by the zero-order term B0, a stiff source of growth or rotation if it is not a damping (symmetric, positive semi-definite) — check the model's parameters, or lower the CFL number"
            )
        } else {
            format!(
                "{numbers}: the step is set by the CFL condition — the CFL number is probably too large for this particle set"
            )
        }
    }
}

/// The states the pair flux is evaluated on (`docs/theory.md` §6 and §10).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Reconstruction {
    /// `u_i` and `u_j`: the paper's first-order scheme (Lanson & Vila 2005, eq. (8)).
    #[default]
    Constant,
    /// MUSCL: linear states extrapolated to the pair midpoint with the renormalized gradient,
    /// limited pairwise (second order on smooth data; needs SSP-RK2 or SSP-RK3).
    Muscl {
        /// The pairwise slope limiter.
        limiter: Limiter,
        /// Also bound every increment `δ` so that `u_i − δ` stays within the range of `u` over
        /// `i` and its neighbours; with a limiter other than `Unlimited` this creates no new
        /// extrema on a lattice at CFL ≤ 1/2 (`docs/theory.md` §10).
        bounded: bool,
    },
}

impl Reconstruction {
    /// The configuration name: `none` or `muscl`.
    pub fn name(self) -> &'static str {
        match self {
            Reconstruction::Constant => "none",
            Reconstruction::Muscl { .. } => "muscl",
        }
    }
}

/// The pair vectors of the scheme (`docs/theory.md` §6 and §11).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum PairCorrection {
    /// `A_ij = B_ij ∇ζ^ε(x_i − x_j)`: the paper's operator (Lanson & Vila 2005, eq. (4)).
    #[default]
    Paper,
    /// `Ã_ij`, the paper's pair vectors with the minimal antisymmetric correction that makes
    /// `Σ_j w_j Ã_ij = 0` and `Σ_j w_j Ã_ij ⊗ (x_j − x_i) = I` at every particle
    /// (`docs/theory.md` §11): constants are preserved and the energy can only decrease on
    /// any set. Needs a periodic box; computed once for fixed particles, at every stage (warm
    /// started) for moving ones.
    Consistent(CorrectionOptions),
}

impl PairCorrection {
    /// The configuration name: `none` or `consistent`.
    pub fn name(self) -> &'static str {
        match self {
            PairCorrection::Paper => "none",
            PairCorrection::Consistent(_) => "consistent",
        }
    }
}

/// Options of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverOptions {
    /// The CFL number `1 − β` of Lanson & Vila 2005, eq. (9), in `(0, Integrator::max_cfl]`
    /// (1.5 for Euler and SSP-RK2, 2 for SSP-RK3). Default 0.5: stable with a margin on
    /// lattices and disordered sets (`docs/theory.md` §7, `docs/performance.md` "CFL number").
    pub cfl: f64,
    /// The time integrator.
    pub integrator: Integrator,
    /// Renormalize the kernel gradient (`B_i = E_i^{-1}`); `false` uses `B_i = I`, the plain
    /// difference-form SPH gradient, for comparisons.
    pub renormalize: bool,
    /// Criterion and policy for singular `E_i`.
    pub renormalization: RenormalizationOptions,
    /// Verlet skin for moving particles, as a fraction of the kernel support: neighbour lists are
    /// built with radius `(1 + skin) κ ε` and rebuilt once a particle has moved half the skin.
    pub skin: f64,
    /// An upper bound on the time step (for runs where nothing propagates). Default: infinite.
    pub max_dt: f64,
    /// The states of the pair flux: the paper's (default) or MUSCL.
    pub reconstruction: Reconstruction,
    /// The pair vectors: the paper's (default) or consistent ones.
    pub pair_correction: PairCorrection,
    /// The smoothing length of each pair: `ε` (default) or per-particle Voronoi widths.
    pub kernel_width: KernelWidth,
    /// Store the pair geometry of fixed particles and evaluate each undirected pair's flux
    /// once (default `true`; bitwise the same results, `docs/performance.md` "Time to
    /// accuracy"), at about 64 B per undirected pair (2D first order) more memory.
    pub store_pairs: bool,
}

/// The smoothing length of each pair (`docs/theory.md` §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum KernelWidth {
    /// `ε` for every pair: the paper's kernel.
    #[default]
    Uniform,
    /// `ε_ij = ε max(s_i, s_j)` with the Voronoi width factors `s_i ≥ 1` of
    /// [`rsph_operators::voronoi_widths`]: every Voronoi neighbour inside the support, so that
    /// uniformly random sets stay connected. 1D and 2D, fixed particles, consistent pair
    /// vectors.
    Voronoi,
}

impl KernelWidth {
    /// The configuration name: `uniform` or `voronoi`.
    pub fn name(self) -> &'static str {
        match self {
            KernelWidth::Uniform => "uniform",
            KernelWidth::Voronoi => "voronoi",
        }
    }
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            cfl: 0.5,
            integrator: Integrator::Euler,
            renormalize: true,
            renormalization: RenormalizationOptions::default(),
            skin: 0.2,
            max_dt: f64::INFINITY,
            reconstruction: Reconstruction::Constant,
            pair_correction: PairCorrection::Paper,
            kernel_width: KernelWidth::Uniform,
            store_pairs: true,
        }
    }
}

impl SolverOptions {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`SolverError::BadOption`] naming the option.
    pub fn validate(&self) -> Result<(), SolverError> {
        let bad =
            |option: &'static str, message: String| Err(SolverError::BadOption { option, message });
        self.renormalization.validate()?;
        if let PairCorrection::Consistent(c) = &self.pair_correction {
            c.validate()?;
        }
        let max_cfl = self.integrator.max_cfl();
        if !(self.cfl.is_finite() && self.cfl > 0.0 && self.cfl <= max_cfl) {
            return bad(
                "cfl",
                format!(
                    "{} is outside (0, {max_cfl}], the range measured stable with the {} \
                     integrator (docs/performance.md, \"CFL number\"; ssp-rk3 allows up to 2)",
                    self.cfl, self.integrator
                ),
            );
        }
        if !(self.skin.is_finite() && self.skin >= 0.0) {
            return bad("skin", format!("{} is not a finite number ≥ 0", self.skin));
        }
        if !(self.max_dt > 0.0) {
            return bad(
                "max_dt",
                format!("{} is not a positive time step", self.max_dt),
            );
        }
        if matches!(self.reconstruction, Reconstruction::Muscl { .. })
            && self.integrator == Integrator::Euler
        {
            return bad(
                "reconstruction",
                "MUSCL reconstruction with explicit Euler is unstable for wave problems \
                 (docs/theory.md §10); choose the ssp-rk2 or ssp-rk3 integrator"
                    .to_owned(),
            );
        }
        if self.kernel_width == KernelWidth::Voronoi
            && !matches!(self.pair_correction, PairCorrection::Consistent(_))
        {
            return bad(
                "kernel_width",
                "voronoi widths change the pair vectors, which the scheme then needs \
                 consistent (docs/theory.md §3); set the pair correction to 'consistent'"
                    .to_owned(),
            );
        }
        Ok(())
    }
}

/// Errors of the solver.
#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    /// An option of [`SolverOptions`] out of range, or inconsistent with another.
    #[error("solver option `{option}`: {message}")]
    BadOption {
        /// The field of [`SolverOptions`] at fault.
        option: &'static str,
        /// What is wrong.
        message: String,
    },
    /// An invalid argument of a call (a time before the current one, a kernel of another
    /// dimension, …).
    #[error("invalid solver option: {0}")]
    InvalidOption(String),
    /// Bad initial data.
    #[error("invalid initial state: {0}")]
    InvalidInitialState(String),
    /// A NaN or an infinity appeared; the state is left at the last good step.
    #[error(
        "non-finite state after step {step} (from t = {time}) at particle {particle} \
         ({position}); the state is kept at the last good step; {cause}"
    )]
    NonFinite {
        /// The step that failed.
        step: usize,
        /// Its start time.
        time: f64,
        /// The first bad particle.
        particle: usize,
        /// Its position before the step.
        position: String,
        /// The time step and its bounds, and what probably went wrong
        /// ([`TimeStepBounds::likely_cause`]).
        cause: String,
    },
    /// The state grew by more than [`GROWTH_LIMIT`] times its initial size: the step is
    /// unstable. The state is left at the last step before.
    #[error(
        "unstable: step {step} (from t = {time}) makes |u| = {magnitude:.3e} at particle \
         {particle} ({position}), more than {limit:.0e} times the initial {reference:.3e}; the \
         state is kept at step {kept}; {cause}",
        limit = GROWTH_LIMIT,
        kept = step - 1
    )]
    Growth {
        /// The step that failed.
        step: usize,
        /// Its start time.
        time: f64,
        /// The particle of the largest state.
        particle: usize,
        /// Its position before the step.
        position: String,
        /// `max_i |u_i|` after the step.
        magnitude: f64,
        /// `max_i |u_i|` of the initial state.
        reference: f64,
        /// As for [`SolverError::NonFinite`].
        cause: String,
    },
    /// Neighbour search.
    #[error(transparent)]
    Geometry(#[from] rsph_geometry::GeometryError),
    /// Renormalization.
    #[error(transparent)]
    Operator(#[from] rsph_operators::OperatorError),
    /// The consistent pair coefficients.
    #[error(transparent)]
    Correction(#[from] rsph_correction::CorrectionError),
}
