//! The particle state and its time evolution (`docs/theory.md` §2, §5–7).

use crate::boundary::{BoundaryFlux, Conditions, cfl_share};
use crate::diagnostics::{self, Diagnostics};
use crate::fixed::FixedPairs;
use crate::muscl::Slopes;
use crate::partition::{Communicator, Part};
use crate::scheme;

mod boundary;
mod migrate;
mod step;
use crate::{
    DAMPING_REACH, Integrator, KernelWidth, PairCorrection, Reconstruction, SolverError,
    SolverOptions, TimeStepBounds,
};
use rayon::prelude::*;
use rsph_correction::{BoundaryTargets, ConsistentPairs, CorrectionReport, ImagePairs};
use rsph_geometry::{CellGrid, Domain, NeighborList, ParticleSet, Vector};
use rsph_kernels::Kernel;
use rsph_models::{Model, State};
use rsph_operators::{
    BoundaryVectors, CurvedBoundary, Exterior, MIN_LEN, Pairs, Particles, Renormalization,
    retain_widened_pairs, voronoi_widths,
};
use std::sync::Arc;

/// An exact solution `u(x, t)` owned by a simulation (for error norms).
pub type ExactSolutionFn<V, const P: usize> = Box<dyn Fn(V, f64) -> State<P> + Send + Sync>;

/// Everything needed to continue a run bitwise: the particle state, the time and step, the
/// positions at the last neighbour build (the neighbour order depends on them) and the running
/// space–time error. Written into checkpoints; see [`Simulation::snapshot`] and
/// [`Simulation::restore`].
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot<V: Vector, const P: usize> {
    /// Time.
    pub time: f64,
    /// Steps taken.
    pub step: usize,
    /// Positions.
    pub positions: Vec<V>,
    /// Weights.
    pub volumes: Vec<f64>,
    /// States.
    pub states: Vec<State<P>>,
    /// Positions at the last neighbour-list build.
    pub reference_positions: Vec<V>,
    /// `Σ_n Δt_n Σ_i w_i |u_i^n − u(x_i^n, t^n)|²` so far.
    pub spacetime_error_squared: f64,
    /// What has left through the faces so far ([`Simulation::boundary_flux`]; zero without
    /// boundaries).
    pub boundary_flux: BoundaryFlux<P>,
}

/// Positions, weights and states of all particles at one stage.
#[derive(Clone, Debug)]
struct Stage<V: Vector, const P: usize> {
    x: Vec<V>,
    w: Vec<f64>,
    u: Vec<State<P>>,
    /// What has left through the boundary since `t = 0` (time-integrated with the stage's
    /// integrator, so that `Σ w u + flux.mass` is conserved).
    flux: BoundaryFlux<P>,
}

/// The neighbour lists and renormalization of the current particle positions.
#[derive(Clone, Debug)]
struct Geometry<V: Vector> {
    neighbors: NeighborList,
    grid: CellGrid,
    renorm: Renormalization<V>,
    /// Positions at the last neighbour build (Verlet skin).
    reference: Vec<V>,
    /// Neighbour search radius: the kernel support times `1 + skin` (times the largest width
    /// factor with per-particle widths).
    radius: f64,
    /// The per-particle width factors `s_i` (`docs/theory.md` §3), with
    /// [`KernelWidth::Voronoi`]; the lists then hold only the pairs inside their own support.
    widths: Option<Vec<f64>>,
    /// The consistent pair vectors `Ã_ij` and the report of their last build
    /// (`docs/theory.md` §11), with [`PairCorrection::Consistent`].
    pairs: Option<(ConsistentPairs<V>, CorrectionReport)>,
    /// The mirror images across the box's faces and the boundary vectors `b_i`
    /// (`docs/theory.md` §12), with boundary conditions.
    boundary: Option<(Exterior<V>, BoundaryVectors<V>)>,
    /// The curved boundary of a region (`docs/theory.md` §13), with its conditions.
    curved: Option<CurvedBoundary<V>>,
    /// Whether this is the whole set of a distributed run ([`Geometry::whole`]), which keeps
    /// the consistent vectors of the mirror images for its shares.
    whole: bool,
    /// Those vectors (a bounded box, the consistent pair coefficients, the whole set).
    images: Option<ImagePairs<V>>,
    /// The curved boundary's vectors per particle (the consistent pair coefficients, the
    /// whole set): their shared parts divide by densities summed over every particle.
    curved_vectors: Option<Vec<Vec<rsph_operators::CurvedVector<V>>>>,
    /// In a distributed run, the particles whose MUSCL slopes a stage needs: the owned ones
    /// and their neighbours (`crate::partition::near`); empty until formed for the current
    /// lists.
    near: Vec<bool>,
}

/// A run of the scheme on one particle set: the model, the kernel, the particles and their
/// states, with the time integrator and the diagnostics.
///
/// Fixed particles (`a = 0`): neighbours and `B_i` are computed once, and so is the CFL time step
/// when the coefficients are constant. Moving particles: positions and weights follow
/// `dx/dt = a`, `dw/dt = w div a` (Lanson & Vila 2005, eq. (5)); `B_i` is recomputed at every
/// stage, the neighbour lists only when a particle has moved more than half the Verlet skin.
pub struct Simulation<V: Vector, M: Model<V, P>, const P: usize> {
    model: M,
    domain: Domain<V>,
    kernel: Kernel,
    options: SolverOptions,
    state: Stage<V, P>,
    time: f64,
    step: usize,
    geometry: Geometry<V>,
    moving: bool,
    /// `(min Δx_i, max ρ(M_ij), max ‖B0_i‖)` when it cannot change (fixed particles, constant
    /// coefficients).
    cached_cfl: Option<(f64, f64, f64)>,
    /// Per-pair `M⁺`, `M⁻` for models without closed-form `|M|` (fixed particles, constant
    /// coefficients).
    pair_cache: Option<scheme::PairCache<P>>,
    /// The stored geometry of the undirected pairs (fixed particles, constant coefficients,
    /// closed-form models, [`SolverOptions::store_pairs`]).
    fixed_pairs: Option<FixedPairs<V, P>>,
    /// Gradients and local bounds of the MUSCL reconstruction (`docs/theory.md` §10).
    slopes: Option<Slopes<V, P>>,
    rhs: Vec<State<P>>,
    stages: [Stage<V, P>; 2],
    exact: Option<ExactSolutionFn<V, P>>,
    /// The conditions on the faces of the box ([`Simulation::with_boundary`]).
    conditions: Option<Conditions<V, P>>,
    spacetime_error_squared: f64,
    /// `max_i |u_i|` of the initial state (or of the first state that is not zero): the scale
    /// of the growth guard ([`GROWTH_LIMIT`]).
    scale: f64,
    last: Diagnostics<P>,
    initial: Diagnostics<P>,
    /// This rank's share of a distributed run ([`Simulation::new_distributed`]).
    part: Option<Part>,
    /// The whole particle set of a distributed run with the consistent pair coefficients:
    /// [`Simulation::with_boundary`] solves for them on it again, with the boundary.
    whole_set: Option<ParticleSet<V>>,
}

/// A step that makes `max_i |u_i|` larger than this factor times its initial value is refused
/// as an instability ([`SolverError::Growth`]), long before the state overflows. A stable run
/// of a Friedrichs system with a damping `B0 ≥ 0` never grows that much: its energy is bounded
/// by the initial one plus what the sources and the boundary data bring in.
pub const GROWTH_LIMIT: f64 = 1e8;

/// `max_i |u_i|` (Euclidean norm per particle) and the particle where it is reached (the
/// first such); over all ranks of a distributed run, with the global index.
fn largest<const P: usize>(u: &[State<P>], part: Option<&Part>) -> (f64, usize) {
    let owned = part.map(Part::owned);
    let (m, i) = u
        .par_iter()
        .with_min_len(MIN_LEN)
        .enumerate()
        .filter(|&(i, _)| owned.is_none_or(|o| o[i]))
        .map(|(i, ui)| (ui.iter().map(|c| c * c).sum::<f64>().sqrt(), i))
        .reduce(
            || (0.0, usize::MAX),
            |a, b| {
                if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
                    b
                } else {
                    a
                }
            },
        );
    match part {
        None => (m, i.min(u.len().saturating_sub(1))),
        Some(p) => {
            let m_all = p.max(m);
            let at = (m == m_all && i != usize::MAX).then_some(i);
            (m_all, p.first(at).unwrap_or(0))
        }
    }
}

impl<V: Vector, M: Model<V, P>, const P: usize> Simulation<V, M, P> {
    /// Sets up a run at `t = 0` with `u_i = u0(x_i)`.
    ///
    /// # Errors
    /// [`SolverError::BadOption`] for out-of-range options, [`SolverError::InvalidOption`] for a
    /// kernel of another dimension;
    /// [`SolverError::InvalidInitialState`] when `u0` is not finite at some particle or a
    /// particle lies outside a bounded axis; [`rsph_geometry::GeometryError::CoincidentParticles`]
    /// when two particles share a position once wrapped into the box;
    /// geometry and renormalization errors (search radius too large for the box, singular `E_i`).
    pub fn new(
        model: M,
        domain: Domain<V>,
        kernel: Kernel,
        particles: ParticleSet<V>,
        u0: impl Fn(V) -> State<P> + Sync,
        options: SolverOptions,
    ) -> Result<Self, SolverError> {
        Self::build(model, domain, kernel, particles, u0, options, None)
    }

    /// Sets up one rank's share of a distributed run (`docs/scaling.md`): every rank passes
    /// the whole particle set and the run's [`Communicator`]; the set is decomposed
    /// ([`Part::split_with_list`]) and the rank keeps the particles it owns with their halo.
    /// Every rank calls this, then every method that steps or reports, in the same order: they
    /// exchange the halo's states and reduce over the ranks. The states of the owned particles
    /// are bitwise those of the serial run, the diagnostics equal to round-off; errors name
    /// particles by their global index.
    ///
    /// What depends on the whole set is computed on the whole set, on every rank, as the serial
    /// run computes it, and each rank keeps its share: the per-particle kernel widths and the
    /// consistent pair coefficients (their solve is therefore not distributed: it costs every
    /// rank the serial set-up's time and memory). With the consistent coefficients the share
    /// keeps the whole set's positions and volumes: [`Simulation::with_boundary`] solves for
    /// them again with the boundary's terms.
    ///
    /// # Errors
    /// As [`Simulation::new`], [`rsph_geometry::GeometryError::Decomposition`] for more ranks
    /// than particles, and [`SolverError::BadOption`] for what is not distributed yet: the
    /// consistent pair coefficients of moving particles.
    ///
    /// Moving particles migrate between the ranks, and the halo follows them, whenever the
    /// neighbour lists are rebuilt (`docs/scaling.md`, "Moving particles").
    pub fn new_distributed(
        model: M,
        domain: Domain<V>,
        kernel: Kernel,
        particles: ParticleSet<V>,
        u0: impl Fn(V) -> State<P> + Sync,
        options: SolverOptions,
        comm: Arc<dyn Communicator>,
    ) -> Result<Self, SolverError> {
        let consistent = matches!(options.pair_correction, PairCorrection::Consistent(_));
        let moving = model.has_transport();
        if moving && consistent {
            return Err(SolverError::BadOption {
                option: "pair_correction",
                message: "the consistent pair coefficients of moving particles are not \
                          available in distributed runs yet: they are solved on the whole set, \
                          on every rank, at set-up, and cannot follow the particles"
                    .to_owned(),
            });
        }
        options.validate()?;
        if kernel.dim() != V::DIM {
            return Err(kernel_dimension::<V>(&kernel));
        }
        let whole = Geometry::whole(&domain, &kernel, &particles, &options, moving, None)?;
        let (local, part) = Part::split_with_list(&domain, &particles, &whole.neighbors, comm)?;
        let mut sim = Self::build(
            model,
            domain,
            kernel,
            local,
            u0,
            options,
            Some((part, whole)),
        )?;
        // `with_boundary` solves for the consistent coefficients again, with the boundary.
        sim.whole_set = consistent.then_some(particles);
        Ok(sim)
    }

    fn build(
        model: M,
        domain: Domain<V>,
        kernel: Kernel,
        particles: ParticleSet<V>,
        u0: impl Fn(V) -> State<P> + Sync,
        options: SolverOptions,
        distributed: Option<(Part, Geometry<V>)>,
    ) -> Result<Self, SolverError> {
        options.validate()?;
        let (part, whole) = distributed.unzip();
        let name = |i: usize| part.as_ref().map_or(i, |p| p.global(i));
        if kernel.dim() != V::DIM {
            return Err(kernel_dimension::<V>(&kernel));
        }
        let (x, w) = particles.into_parts();
        let x = wrapped(&domain, x, name)?;
        let u: Vec<State<P>> = x
            .par_iter()
            .with_min_len(MIN_LEN)
            .map(|&xi| u0(xi))
            .collect();
        if let Some(i) = u.iter().position(|ui| !ui.iter().all(|c| c.is_finite())) {
            return Err(SolverError::InvalidInitialState(format!(
                "initial state {:?} at particle {} ({:?}) is not finite",
                u[i],
                name(i),
                x[i]
            )));
        }
        let moving = model.has_transport();
        let (widths, radius) = match &whole {
            // A share of a distributed run: the whole set's widths and radius.
            Some(whole) => (
                whole.widths.as_ref().map(|s| {
                    let local = &part.as_ref().expect("with the whole set").local().global;
                    local.iter().map(|&g| s[g as usize]).collect()
                }),
                whole.radius,
            ),
            None => widths_and_radius(&domain, &kernel, &x, &options, moving)?,
        };
        let n = x.len();
        let mut geometry = Geometry::empty(n, radius, widths);
        // Only moving particles need the positions of the last build (Verlet skin).
        if moving {
            geometry.reference.clone_from(&x);
        }
        geometry.list(&domain, &kernel, &x)?;
        let owned = part.as_ref().map(Part::owned);
        update_renormalization(
            &domain,
            &kernel,
            (&x, &w),
            &mut geometry,
            &options,
            part.as_ref(),
            whole.as_ref(),
        )
        .map_err(|e| rename(e, &name))?;
        let state = Stage {
            x,
            w,
            u,
            flux: BoundaryFlux::default(),
        };
        let (mut first, _) =
            diagnostics::compute(0, 0.0, (&state.x, &state.w), &state.u, None, owned);
        if let Some(p) = &part {
            diagnostics::reduce(&mut first, p);
        }
        let (scale, _) = largest(&state.u, part.as_ref());
        let mut sim = Self {
            model,
            domain,
            kernel,
            options,
            // Explicit Euler needs one buffer, the Runge–Kutta schemes two.
            stages: [
                state.clone(),
                if options.integrator == Integrator::Euler {
                    Stage {
                        x: Vec::new(),
                        w: Vec::new(),
                        u: Vec::new(),
                        flux: BoundaryFlux::default(),
                    }
                } else {
                    state.clone()
                },
            ],
            rhs: vec![[0.0; P]; n],
            state,
            time: 0.0,
            step: 0,
            geometry,
            moving,
            cached_cfl: None,
            pair_cache: None,
            fixed_pairs: None,
            slopes: match options.reconstruction {
                Reconstruction::Constant => None,
                Reconstruction::Muscl { limiter, bounded } => {
                    Some(Slopes::new(n, limiter, bounded))
                }
            },
            exact: None,
            conditions: None,
            spacetime_error_squared: 0.0,
            scale,
            last: first.clone(),
            initial: first,
            part,
            whole_set: None,
        };
        sim.fixed_geometry();
        Ok(sim)
    }

    /// For fixed particles: the stage buffers take the positions and weights of the state (they
    /// never change afterwards), and the CFL quantities and the pair matrices of a general
    /// constant-coefficient model are computed once.
    fn fixed_geometry(&mut self) {
        if self.moving {
            return;
        }
        for s in self.stages.iter_mut().filter(|s| !s.x.is_empty()) {
            s.x.clone_from(&self.state.x);
            s.w.clone_from(&self.state.w);
        }
        if self.model.constant_flux() {
            self.cached_cfl = Some(self.cfl_quantities());
            // A constant condition: the cache is compiled only for the models that need it.
            if M::CLOSED_FORM {
                self.fixed_pairs = None;
                if self.options.store_pairs {
                    let p = self
                        .geometry
                        .particles(&self.domain, &self.kernel, &self.state);
                    let muscl = self.slopes.is_some();
                    self.fixed_pairs = FixedPairs::build(&self.geometry.pairs(p), muscl);
                }
                return;
            }
            let p = self
                .geometry
                .particles(&self.domain, &self.kernel, &self.state);
            let pairs = self.geometry.pairs(p);
            self.pair_cache = Some(scheme::PairCache::build(&pairs, &self.model, 0.0));
        }
    }

    /// Attaches an exact solution: diagnostics then include the L2 error at every step and the
    /// space–time L2 error (`docs/theory.md` §8).
    pub fn with_exact_solution(mut self, exact: ExactSolutionFn<V, P>) -> Self {
        self.exact = Some(exact);
        self.refresh_diagnostics();
        self.initial = self.last.clone();
        self
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }
    /// The box.
    pub fn domain(&self) -> &Domain<V> {
        &self.domain
    }
    /// Whether the particles move with the model's transport field (then the neighbour lists
    /// are rebuilt as they go).
    pub fn moving(&self) -> bool {
        self.moving
    }

    /// The kernel.
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }
    /// The options.
    pub fn options(&self) -> &SolverOptions {
        &self.options
    }
    /// Positions `x_i`.
    pub fn positions(&self) -> &[V] {
        &self.state.x
    }
    /// Weights `w_i`.
    pub fn volumes(&self) -> &[f64] {
        &self.state.w
    }
    /// States `u_i`.
    pub fn states(&self) -> &[State<P>] {
        &self.state.u
    }
    /// Current time.
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Steps taken.
    pub fn steps(&self) -> usize {
        self.step
    }
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.state.x.len()
    }
    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.state.x.is_empty()
    }
    /// The neighbour lists in use.
    pub fn neighbors(&self) -> &NeighborList {
        &self.geometry.neighbors
    }
    /// The per-particle width factors `s_i` of [`KernelWidth::Voronoi`] (`docs/theory.md` §3).
    pub fn kernel_widths(&self) -> Option<&[f64]> {
        self.geometry.widths.as_deref()
    }
    /// The renormalization in use.
    pub fn renormalization(&self) -> &Renormalization<V> {
        &self.geometry.renorm
    }
    /// Diagnostics of the current state.
    pub fn diagnostics(&self) -> &Diagnostics<P> {
        &self.last
    }
    /// Diagnostics of the initial state.
    pub fn initial_diagnostics(&self) -> &Diagnostics<P> {
        &self.initial
    }
    /// The discrete L1 error `Σ_i w_i Σ_k |u_ik − u_k(x_i, t)|` of the current state (`None`
    /// without an exact solution), summed in particle order.
    pub fn l1_error(&self) -> Option<f64> {
        let exact = self.exact.as_ref()?;
        let st = &self.state;
        let owned = self.part.as_ref().map(Part::owned);
        let mut e1 = [(0..st.x.len())
            .filter(|&i| owned.is_none_or(|o| o[i]))
            .map(|i| {
                let e = exact(st.x[i], self.time);
                st.w[i] * (0..P).map(|k| (st.u[i][k] - e[k]).abs()).sum::<f64>()
            })
            .sum()];
        if let Some(p) = &self.part {
            p.communicator().sum(&mut e1);
        }
        Some(e1[0])
    }

    /// The space–time L2 error `sqrt(Σ_n Δt_n Σ_i w_i |u_i^n − u(x_i^n, t^n)|²)` over the steps
    /// taken so far (left end point of each step; `docs/theory.md` §8). `None` without an exact
    /// solution.
    pub fn spacetime_l2_error(&self) -> Option<f64> {
        self.exact
            .as_ref()
            .map(|_| self.spacetime_error_squared.sqrt())
    }

    /// Heap memory held by the simulation, in bytes (states, stage buffers, neighbour lists,
    /// renormalization matrices, pair cache and reconstruction slopes).
    pub fn memory_bytes(&self) -> usize {
        let stage = |s: &Stage<V, P>| {
            s.x.capacity() * std::mem::size_of::<V>() + s.w.capacity() * 8 + s.u.capacity() * 8 * P
        };
        stage(&self.state)
            + self.stages.iter().map(stage).sum::<usize>()
            + self.rhs.capacity() * 8 * P
            + self.geometry.neighbors.memory_bytes()
            + std::mem::size_of_val(self.geometry.renorm.matrices())
            + self.pair_cache.as_ref().map_or(0, |c| c.memory_bytes())
            + self.fixed_pairs.as_ref().map_or(0, |c| c.memory_bytes())
            + self.slopes.as_ref().map_or(0, |s| s.memory_bytes())
            + self.geometry.reference.capacity() * std::mem::size_of::<V>()
            + self.geometry.near.capacity()
            + self
                .geometry
                .widths
                .as_ref()
                .map_or(0, |w| w.capacity() * 8)
            + self
                .geometry
                .pairs
                .as_ref()
                .map_or(0, |(p, _)| p.memory_bytes())
            + self.whole_set.as_ref().map_or(0, |s| {
                std::mem::size_of_val(s.positions()) + std::mem::size_of_val(s.volumes())
            })
    }

    /// What the last build of the consistent pair vectors did (iterations, constraint
    /// residuals, size of the correction), with [`PairCorrection::Consistent`].
    pub fn correction_report(&self) -> Option<&CorrectionReport> {
        self.geometry.pairs.as_ref().map(|(_, r)| r)
    }

    /// The state needed to continue this run bitwise.
    ///
    /// Distributed runs: collective; the whole run in global order on rank 0, and on the other
    /// ranks a snapshot without particles (the time, step and sums only).
    pub fn snapshot(&self) -> Snapshot<V, P> {
        if let Some(part) = &self.part {
            return self.gathered_snapshot(part);
        }
        Snapshot {
            time: self.time,
            step: self.step,
            positions: self.state.x.clone(),
            volumes: self.state.w.clone(),
            states: self.state.u.clone(),
            reference_positions: if self.moving {
                self.geometry.reference.clone()
            } else {
                self.state.x.clone()
            },
            spacetime_error_squared: self.spacetime_error_squared,
            boundary_flux: self.state.flux,
        }
    }

    /// The whole run's snapshot on rank 0 (owned particles gathered by global index).
    fn gathered_snapshot(&self, part: &Part) -> Snapshot<V, P> {
        let d = V::DIM;
        let stride = 1 + d + 1 + P + d;
        // Moving particles: the positions of the last build (the lists are built from them).
        let reference = if self.moving {
            &self.geometry.reference
        } else {
            &self.state.x
        };
        let mut mine = Vec::with_capacity(stride * self.len());
        for i in (0..self.len()).filter(|&i| part.owned()[i]) {
            mine.push(part.global(i) as f64);
            migrate::pack(
                &mut mine,
                self.state.x[i],
                self.state.w[i],
                &self.state.u[i],
            );
            mine.extend((0..d).map(|a| reference[i].get(a)));
        }
        let all = part.communicator().gather(&mine);
        let n = if part.is_root() { part.total() } else { 0 };
        let (mut x, mut w, mut u) = (vec![V::ZERO; n], vec![0.0; n], vec![[0.0; P]; n]);
        let mut reference = vec![V::ZERO; n];
        for r in all.chunks_exact(stride) {
            let g = r[0] as usize;
            x[g] = V::from_fn(|a| r[1 + a]);
            w[g] = r[1 + d];
            u[g].copy_from_slice(&r[2 + d..2 + d + P]);
            reference[g] = V::from_fn(|a| r[2 + d + P + a]);
        }
        Snapshot {
            time: self.time,
            step: self.step,
            reference_positions: reference,
            positions: x,
            volumes: w,
            states: u,
            spacetime_error_squared: self.spacetime_error_squared,
            boundary_flux: self.state.flux,
        }
    }

    /// Continues from a snapshot of a run with the same model, kernel, particle count and
    /// options: rebuilds the neighbour lists from the snapshot's reference positions and the
    /// renormalization from its positions, so the continued run is bitwise the uninterrupted one.
    ///
    /// Distributed runs: every rank passes the whole run's snapshot (of any number of ranks,
    /// or of a serial run) and keeps what it holds.
    ///
    /// # Errors
    /// [`SolverError::InvalidInitialState`] when the sizes differ or a value is not finite.
    pub fn restore(&mut self, snap: Snapshot<V, P>) -> Result<(), SolverError> {
        let sizes = [
            snap.positions.len(),
            snap.volumes.len(),
            snap.states.len(),
            snap.reference_positions.len(),
        ];
        match &self.part {
            Some(part) if sizes.iter().any(|&s| s != part.total()) => {
                return Err(SolverError::InvalidInitialState(format!(
                    "the snapshot holds {sizes:?} particles, the distributed run {}",
                    part.total()
                )));
            }
            None if sizes.iter().any(|&s| s != self.len()) => {
                return Err(SolverError::InvalidInitialState(format!(
                    "snapshot sizes {sizes:?} do not match the {} particles of this run",
                    self.len()
                )));
            }
            _ => {}
        }
        let bad = snap
            .positions
            .iter()
            .chain(&snap.reference_positions)
            .position(|x| !x.is_finite_vector());
        let bad = bad.or_else(|| {
            snap.volumes
                .iter()
                .position(|w| !(w.is_finite() && *w > 0.0))
        });
        let bad = bad.or_else(|| {
            snap.states
                .iter()
                .position(|u| !u.iter().all(|c| c.is_finite()))
        });
        if let Some(i) = bad {
            return Err(SolverError::InvalidInitialState(format!(
                "snapshot value {i} is not finite (or a weight ≤ 0)"
            )));
        }
        if !(snap.time.is_finite() && snap.spacetime_error_squared.is_finite()) {
            return Err(SolverError::InvalidInitialState(
                "snapshot time or error is not finite".to_owned(),
            ));
        }
        // A share keeps what it holds: for moving particles, the share is formed again around
        // the snapshot's reference positions (the run may have had another number of ranks).
        let snap = match &self.part {
            Some(_) if self.moving => self.redistribute_snapshot(snap)?,
            Some(part) => {
                let pick = |g: &u32| *g as usize;
                let global = &part.local().global;
                Snapshot {
                    positions: global.iter().map(|g| snap.positions[pick(g)]).collect(),
                    volumes: global.iter().map(|g| snap.volumes[pick(g)]).collect(),
                    states: global.iter().map(|g| snap.states[pick(g)]).collect(),
                    reference_positions: global
                        .iter()
                        .map(|g| snap.reference_positions[pick(g)])
                        .collect(),
                    ..snap
                }
            }
            None => snap,
        };
        let g = &mut self.geometry;
        g.list(&self.domain, &self.kernel, &snap.reference_positions)?;
        if self.moving {
            g.reference = snap.reference_positions;
        }
        // A cold build, as at setup: for fixed particles the same bits as the original run.
        g.pairs = None;
        self.state = Stage {
            x: snap.positions,
            w: snap.volumes,
            u: snap.states,
            flux: snap.boundary_flux,
        };
        self.renormalize()?;
        self.time = snap.time;
        self.step = snap.step;
        self.spacetime_error_squared = snap.spacetime_error_squared;
        self.fixed_geometry();
        self.refresh_diagnostics();
        Ok(())
    }

    /// `(min_i Δx_i, max_ij ρ(M_ij))` of Lanson & Vila 2005, eq. (9), and `max_i ‖B0(x_i)‖`
    /// at the current state.
    fn cfl_quantities(&self) -> (f64, f64, f64) {
        let p = self
            .geometry
            .particles(&self.domain, &self.kernel, &self.state);
        let (model, t) = (&self.model, self.time);
        let boundary = self.geometry.boundary.as_ref().map(|(_, v)| v);
        let particles = (&self.state.x[..], &self.state.w[..]);
        let owned = self.part.as_ref().map(Part::owned);
        let (dx, speed) = scheme::cfl_quantities(&self.geometry.pairs(p), model, t, owned, |i| {
            boundary.map_or((0.0, 0.0), |v| cfl_share(v, model, t, particles, i))
        });
        let damping = self
            .state
            .x
            .par_iter()
            .with_min_len(MIN_LEN)
            .enumerate()
            .filter(|&(i, _)| owned.is_none_or(|o| o[i]))
            .map(|(_, &x)| model.damping_norm(x, t))
            .reduce(|| 0.0, f64::max);
        match &self.part {
            None => (dx, speed, damping),
            Some(part) => (part.min(dx), part.max(speed), part.max(damping)),
        }
    }

    /// The time step `Δt = min(CFL · min_i Δx_i / max_ij ρ(M_ij), min(CFL, 1) · 2 / ‖B0‖)`: the CFL
    /// condition of Lanson & Vila 2005, eq. (9) (`CFL = 1 − β`), and the damping bound of
    /// `docs/theory.md` §7 ("Damping and the time step"). Infinite when nothing propagates and
    /// nothing is damped.
    pub fn stable_time_step(&self) -> f64 {
        self.time_step_bounds().step()
    }

    /// The two restrictions of [`Simulation::stable_time_step`] at the current state.
    pub fn time_step_bounds(&self) -> TimeStepBounds {
        let (dx, speed, damping) = self.cached_cfl.unwrap_or_else(|| self.cfl_quantities());
        let cfl = self.options.cfl;
        TimeStepBounds {
            propagation: if speed > 0.0 {
                cfl * dx / speed
            } else {
                f64::INFINITY
            },
            damping_norm: damping,
            damping: if damping > 0.0 {
                // Euler's reach along the negative axis is 2 whatever the CFL number.
                cfl.min(1.0) * DAMPING_REACH / damping
            } else {
                f64::INFINITY
            },
        }
    }

    /// The exact solution attached with [`Simulation::with_exact_solution`].
    pub fn exact_solution(&self) -> Option<&(dyn Fn(V, f64) -> State<P> + Send + Sync)> {
        self.exact.as_deref()
    }

    /// `B_i` (with the images of the faces, and `Ã_ij`) of the current positions.
    fn renormalize(&mut self) -> Result<(), SolverError> {
        self.renormalize_with(None)
    }

    /// As [`Simulation::renormalize`]; a share of a distributed run takes `Ã_ij` from the
    /// `whole` set's geometry.
    fn renormalize_with(&mut self, whole: Option<&Geometry<V>>) -> Result<(), SolverError> {
        let part = self.part.as_ref();
        update_renormalization(
            &self.domain,
            &self.kernel,
            (&self.state.x, &self.state.w),
            &mut self.geometry,
            &self.options,
            part,
            whole,
        )
        .map_err(|e| rename(e, &|i| part.map_or(i, |p| p.global(i))))
    }

    /// This rank's share of a distributed run ([`Simulation::new_distributed`]).
    pub fn part(&self) -> Option<&Part> {
        self.part.as_ref()
    }

    fn refresh_diagnostics(&mut self) {
        let exact = self
            .exact
            .as_deref()
            .map(|f| f as diagnostics::ExactFn<'_, V, P>);
        let owned = self.part.as_ref().map(Part::owned);
        let (mut d, _) = diagnostics::compute(
            self.step,
            self.time,
            (&self.state.x, &self.state.w),
            &self.state.u,
            exact,
            owned,
        );
        if let Some(p) = &self.part {
            diagnostics::reduce(&mut d, p);
        }
        self.last = d;
    }
}

impl<V: Vector> Geometry<V> {
    /// The particle set of stage `s` with these neighbour lists (and widths).
    fn particles<'a, const P: usize>(
        &'a self,
        domain: &'a Domain<V>,
        kernel: &'a Kernel,
        s: &'a Stage<V, P>,
    ) -> Particles<'a, V> {
        Particles::new(domain, &s.x, &s.w, &self.neighbors, kernel)
            .with_widths(self.widths.as_deref())
    }

    /// The pair vectors of the scheme on `p`: the consistent `Ã_ij` when they are built, else
    /// the paper's `A_ij`.
    fn pairs<'a>(&'a self, p: Particles<'a, V>) -> Pairs<'a, V> {
        Pairs::with(
            p,
            &self.renorm,
            self.pairs.as_ref().map(|(c, _)| c.as_slice()),
        )
    }

    /// Lists the neighbours within the search radius; with per-particle widths, keeps the pairs
    /// inside their support `κ ε max(s_i, s_j)`.
    ///
    /// Without a skin or widths, pairs whose distance is within [`EDGE_TOLERANCE`] of the
    /// support radius are dropped as well: they lie on the edge of the support up to the
    /// round-off of the positions, and whether the search keeps them depends on that round-off
    /// (on a lattice at `η = 1` the pairs at distance `2h = κε` are kept at some resolutions and
    /// not at others: 12 instead of 8 neighbours at 144²).
    /// The geometry of `n` particles before their lists are built: search `radius`, the
    /// per-particle width factors, `B_i = I`, no boundary.
    fn empty(n: usize, radius: f64, widths: Option<Vec<f64>>) -> Self {
        Self {
            neighbors: NeighborList::default(),
            grid: CellGrid::default(),
            renorm: Renormalization::identity(n),
            reference: Vec::new(),
            radius,
            widths,
            pairs: None,
            boundary: None,
            curved: None,
            whole: false,
            images: None,
            curved_vectors: None,
            near: Vec::new(),
        }
    }

    /// The geometry of the whole set of a distributed run, as the serial run of fixed
    /// particles builds it: the kernel widths, the search radius, the neighbour lists and, with
    /// the consistent pair coefficients, `B_i`, `Ã_ij` and, with `boundary` (the mirror images
    /// of the box's faces and the curved boundary, not built yet), the consistent vectors of
    /// the boundary.
    fn whole(
        domain: &Domain<V>,
        kernel: &Kernel,
        particles: &ParticleSet<V>,
        options: &SolverOptions,
        moving: bool,
        boundary: Option<(Exterior<V>, Option<CurvedBoundary<V>>)>,
    ) -> Result<Self, SolverError> {
        let x = wrapped(domain, particles.positions().to_vec(), |i| i)?;
        let (widths, radius) = widths_and_radius(domain, kernel, &x, options, moving)?;
        let (boundary, curved) = match boundary {
            Some((exterior, curved)) => (Some((exterior, BoundaryVectors::default())), curved),
            None => (None, None),
        };
        let mut g = Self {
            boundary,
            curved,
            whole: true,
            ..Self::empty(x.len(), radius, widths)
        };
        g.list(domain, kernel, &x)?;
        if matches!(options.pair_correction, PairCorrection::Consistent(_)) {
            let w = particles.volumes();
            update_renormalization(domain, kernel, (&x, w), &mut g, options, None, None)?;
        }
        Ok(g)
    }

    fn list(&mut self, domain: &Domain<V>, kernel: &Kernel, x: &[V]) -> Result<(), SolverError> {
        self.near.clear();
        self.grid
            .build(domain, x, self.radius, &mut self.neighbors)?;
        if let Some(s) = &self.widths {
            retain_widened_pairs(&mut self.neighbors, domain, x, kernel, s);
        } else if self.radius == kernel.support_radius() {
            let edge = self.radius * (1.0 - EDGE_TOLERANCE);
            let edge2 = edge * edge;
            self.neighbors
                .retain(|i, j| domain.displacement(x[i], x[j]).norm_squared() < edge2);
        }
        Ok(())
    }
}

/// Relative distance to the support radius under which a pair counts as lying on the edge of
/// the support and is left out of the lists of fixed particles ([`Geometry::list`]).
///
/// Why 1e-9: the round-off of a distance between two positions of size `L` is about
/// `1e-16 L`, i.e. `1e-16 L/r` relative to a distance `r`; with `r ≥ 2h` that stays below
/// 1e-10 up to 10⁶ particles per side, so every pair on the edge up to round-off falls inside
/// the tolerance. What a dropped pair carried is the kernel gradient near the edge of the
/// support: for the Wendland and B-spline kernels `φ'(q)` vanishes there like `(1 − q/κ)^m`
/// with `m ≥ 2` (Wendland C2: `m = 3`; cubic spline: `m = 2`), so its share is at most
/// `(1e-9)²` of a pair inside — far below the round-off of the sums. The truncated Gaussian
/// (`docs/theory.md` §3) does not vanish at its cut; there the pairs dropped are the ones whose
/// presence was decided by round-off anyway.
pub(crate) const EDGE_TOLERANCE: f64 = 1e-9;

/// Whether the neighbour lists of stage `s` are due for a rebuild: some particle (of any rank)
/// moved more than half the skin since the last build.
fn rebuild_due<V: Vector, const P: usize>(
    domain: &Domain<V>,
    kernel: &Kernel,
    s: &Stage<V, P>,
    g: &Geometry<V>,
    part: Option<&Part>,
) -> bool {
    let owned = part.map(Part::owned);
    let max_move =
        s.x.par_iter()
            .zip(g.reference.par_iter())
            .enumerate()
            .filter(|&(i, _)| owned.is_none_or(|o| o[i]))
            .map(|(_, (&x, &r))| domain.displacement(x, r).norm())
            .reduce(|| 0.0, f64::max);
    let max_move = part.map_or(max_move, |p| p.max(max_move));
    let skin = g.radius - kernel.support_radius();
    2.0 * max_move >= skin
}

/// Rebuilds the neighbour lists when `rebuild` ([`rebuild_due`]), then recomputes `B_i` (and
/// `Ã_ij`).
fn refresh_geometry<V: Vector, const P: usize>(
    domain: &Domain<V>,
    kernel: &Kernel,
    s: &Stage<V, P>,
    g: &mut Geometry<V>,
    options: &SolverOptions,
    (part, rebuild): (Option<&Part>, bool),
) -> Result<(), SolverError> {
    if rebuild {
        g.list(domain, kernel, &s.x)?;
        g.reference.clone_from(&s.x);
    }
    update_renormalization(domain, kernel, (&s.x, &s.w), g, options, part, None)
        .map_err(|e| rename(e, &|i| part.map_or(i, |p| p.global(i))))
}

/// A renormalization error naming its particle by `name(i)` (the global index in a
/// distributed run).
fn rename(e: SolverError, name: &dyn Fn(usize) -> usize) -> SolverError {
    match e {
        SolverError::Operator(rsph_operators::OperatorError::SingularRenormalization {
            particle,
            position,
            neighbors,
            rcond,
            threshold,
            count,
        }) => SolverError::Operator(rsph_operators::OperatorError::SingularRenormalization {
            particle: name(particle),
            position,
            neighbors,
            rcond,
            threshold,
            count,
        }),
        e => e,
    }
}

/// Whether some pair of `p` crosses a seam of its periodic box.
fn reaches_across_seams<V: Vector>(p: &Particles<'_, V>) -> bool {
    (0..p.len()).into_par_iter().any(|i| {
        let xi = p.positions[i];
        p.neighbors.neighbors(i).iter().any(|&j| {
            let xj = p.positions[j as usize];
            (p.domain.displacement(xj, xi) - (xj - xi)).norm_squared() > 0.0
        })
    })
}

/// The error of a kernel of another dimension than the domain's.
fn kernel_dimension<V: Vector>(kernel: &Kernel) -> SolverError {
    SolverError::InvalidOption(format!(
        "kernel dimension {} does not match the {}D domain",
        kernel.dim(),
        V::DIM
    ))
}

/// The positions wrapped into the box, after checking that none lies outside a bounded axis
/// and that no two coincide; `name` gives a particle's index in the errors.
fn wrapped<V: Vector>(
    domain: &Domain<V>,
    x: Vec<V>,
    name: impl Fn(usize) -> usize,
) -> Result<Vec<V>, SolverError> {
    if let Some(i) = x.iter().position(|&xi| !domain.contains(xi)) {
        return Err(SolverError::InvalidInitialState(format!(
            "particle {} at {:?} lies outside the box",
            name(i),
            x[i]
        )));
    }
    let x: Vec<V> = x.into_iter().map(|xi| domain.wrap(xi)).collect();
    if let Some((first, second)) = rsph_geometry::coincident_particles(domain, &x) {
        return Err(rsph_geometry::GeometryError::CoincidentParticles {
            first: name(first),
            second: name(second),
            position: format!("{:?}", x[first]),
        }
        .into());
    }
    Ok(x)
}

/// The per-particle width factors of [`KernelWidth::Voronoi`] (`docs/theory.md` §3) and the
/// neighbour search radius: the kernel support times the largest width factor, times
/// `1 + skin` for moving particles.
fn widths_and_radius<V: Vector>(
    domain: &Domain<V>,
    kernel: &Kernel,
    x: &[V],
    options: &SolverOptions,
    moving: bool,
) -> Result<(Option<Vec<f64>>, f64), SolverError> {
    let skin = if moving { options.skin } else { 0.0 };
    let widths = match options.kernel_width {
        KernelWidth::Uniform => None,
        KernelWidth::Voronoi if moving => {
            return Err(SolverError::BadOption {
                option: "kernel_width",
                message: "kernel width 'voronoi' is computed once, for fixed particles; \
                              this model moves them"
                    .to_owned(),
            });
        }
        KernelWidth::Voronoi => Some(voronoi_widths(domain, x)?),
    };
    let widest = widths
        .as_deref()
        .map_or(1.0, |s| s.iter().copied().fold(1.0, f64::max));
    let radius = kernel.support_radius() * widest * (1.0 + skin);
    if let Some(s) = widths.as_deref()
        && let Some(axis) =
            (0..V::DIM).find(|&a| domain.is_periodic(a) && 2.0 * radius >= domain.length().get(a))
    {
        let i = (0..s.len()).fold(0, |m, i| if s[i] > s[m] { i } else { m });
        return Err(SolverError::BadOption {
            option: "kernel_width",
            message: format!(
                "kernel width 'voronoi': particle {i} at {:?} has the width factor {:.3}, \
                     so its support {radius:.3e} exceeds half the periodic box on axis {axis}; \
                     the set is too sparse there for this kernel (use more particles)",
                x[i], s[i],
            ),
        });
    }
    Ok((widths, radius))
}

fn update_renormalization<V: Vector>(
    domain: &Domain<V>,
    kernel: &Kernel,
    (x, w): (&[V], &[f64]),
    g: &mut Geometry<V>,
    options: &SolverOptions,
    part: Option<&Part>,
    whole: Option<&Geometry<V>>,
) -> Result<(), SolverError> {
    let checked = part.map(Part::owned);
    let p = Particles::new(domain, x, w, &g.neighbors, kernel).with_widths(g.widths.as_deref());
    if let Some((exterior, _)) = &mut g.boundary {
        exterior.rebuild(&p)?;
    }
    if let Some(c) = &mut g.curved {
        match part {
            None => c.rebuild(&p)?,
            // Each rank reaches part of the boundary; together they must reach all of it.
            Some(part) => {
                c.rebuild_unchecked(&p)?;
                let mut density = c.densities().to_vec();
                part.communicator().max(&mut density);
                c.check_covered(&density)?;
            }
        }
    }
    let exterior = g.boundary.as_ref().map(|(e, _)| e);
    if options.renormalize {
        g.renorm
            .recompute_checked(&p, options.renormalization, exterior, checked)?;
    } else {
        g.renorm = Renormalization::identity(x.len());
    }
    let consistent = match options.pair_correction {
        PairCorrection::Consistent(c) => Some(c),
        PairCorrection::Paper => None,
    };
    // A share of a distributed run takes the whole set's vectors of its pairs, solved at set-up
    // as the serial run solves them (`Geometry::whole`).
    let share = part.zip(whole);
    if part.is_some() && consistent.is_some() && share.is_none() {
        return Err(SolverError::BadOption {
            option: "pair_correction",
            message: "the consistent pair coefficients of a distributed run are computed on the \
                      whole set at set-up; they cannot be recomputed on a share"
                .to_owned(),
        });
    }
    let restricted = |whole: &Geometry<V>, part: &Part, neighbors: &NeighborList| {
        whole
            .pairs
            .as_ref()
            .map(|(pairs, report)| {
                let global = &part.local().global;
                Ok::<_, SolverError>((
                    pairs.restrict(&whole.neighbors, neighbors, global)?,
                    *report,
                ))
            })
            .transpose()
    };
    match (&mut g.boundary, consistent) {
        // A region with a curved boundary (docs/theory.md §13): the constraints with the
        // boundary's terms, the shared boundary vectors.
        (Some((exterior, vectors)), Some(c)) if g.curved.is_some() => {
            let curved = g.curved.as_ref().expect("matched");
            let shared: Vec<Vec<rsph_operators::CurvedVector<V>>> = match share {
                // The shared vectors divide by the nodes' densities over every particle: the
                // whole set's.
                Some((part, whole)) => {
                    let all = whole.curved_vectors.as_ref().ok_or_else(|| {
                        SolverError::InvalidOption(
                            "the whole set of a distributed run has no curved vectors".to_owned(),
                        )
                    })?;
                    let global = &part.local().global;
                    global.iter().map(|&k| all[k as usize].clone()).collect()
                }
                None => (0..p.len())
                    .into_par_iter()
                    .with_min_len(MIN_LEN)
                    .map(|i| curved.vectors(&p, i))
                    .collect(),
            };
            g.pairs = match share {
                Some((part, whole)) => restricted(whole, part, &g.neighbors)?,
                None => {
                    let targets = BoundaryTargets::new(
                        &p,
                        shared
                            .iter()
                            .enumerate()
                            .flat_map(|(i, v)| v.iter().map(move |e| (i, e.shared, e.point))),
                    );
                    Some(ConsistentPairs::build_with_boundary(
                        &p, &g.renorm, &c, &targets,
                    )?)
                }
            };
            let first = exterior.faces().len();
            *vectors = BoundaryVectors::compute(&p, &g.renorm, exterior).with_curved(
                p.len(),
                first,
                |i| {
                    shared[i]
                        .iter()
                        .map(|e| (e.tag, e.shared, e.point))
                        .collect()
                },
            );
            if g.whole {
                g.curved_vectors = Some(shared);
            }
        }
        // The consistent vectors of a bounded box: the interior pairs and the images from the
        // unfolded box (docs/theory.md §12, "Consistent pair coefficients").
        (Some((exterior, vectors)), Some(c)) => {
            let images = match (share, &mut g.pairs) {
                (Some((part, whole)), _) => {
                    g.pairs = restricted(whole, part, &g.neighbors)?;
                    let images = whole.images.as_ref().ok_or_else(|| {
                        SolverError::InvalidOption(
                            "the whole set of a distributed run has no image pairs".to_owned(),
                        )
                    })?;
                    images.restrict(&part.local().global)
                }
                // Moving particles: warm started from the previous multipliers.
                (None, Some((pairs, report))) => {
                    let (images, r) = pairs.rebuild_bounded(&p, &g.renorm, &c)?;
                    *report = r;
                    images
                }
                (None, None) => {
                    let (pairs, images, r) = ConsistentPairs::build_bounded(&p, &g.renorm, &c)?;
                    g.pairs = Some((pairs, r));
                    images
                }
            };
            if g.whole {
                g.images = Some(images.clone());
            }
            let a = |i: usize, k: u32, faces: u8| images.get(i, k, faces).unwrap_or(V::ZERO);
            *vectors = BoundaryVectors::compute_with_pairs(&p, &g.renorm, exterior, Some(&a));
        }
        (Some((exterior, vectors)), None) => {
            *vectors = BoundaryVectors::compute(&p, &g.renorm, exterior);
            if let Some(curved) = &g.curved {
                let first = exterior.faces().len();
                *vectors = std::mem::take(vectors)
                    .with_curved(p.len(), first, |i| curved.paper_vectors(&p, &g.renorm, i));
            }
        }
        (None, Some(_)) if share.is_some() => {
            let (part, whole) = share.expect("matched");
            g.pairs = restricted(whole, part, &g.neighbors)?;
        }
        // A bounded box without conditions yet: the consistent vectors wait for them
        // (`Simulation::with_boundary`); stepping without them is refused.
        (None, Some(_)) if (0..V::DIM).any(|a| !domain.is_periodic(a)) => g.pairs = None,
        // A set that does not reach across the seams is bounded (a region's particles): its
        // constraints are incompatible without the boundary's terms (docs/theory.md §13).
        (None, Some(_)) if !reaches_across_seams(&p) => g.pairs = None,
        (None, Some(c)) => match &mut g.pairs {
            Some((pairs, report)) => *report = pairs.rebuild(&p, &g.renorm, &c)?,
            None => g.pairs = Some(ConsistentPairs::build(&p, &g.renorm, &c)?),
        },
        (None, None) => {}
    }
    Ok(())
}
