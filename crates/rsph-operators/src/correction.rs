//! Consistent pair coefficients (beyond the paper; `docs/theory.md` §11): the minimal
//! antisymmetric correction `δ_ij` of the pair coefficients `C_ij = w_i w_j A_ij` such that
//! `C̃ = C + δ` is exact for constants and for linear functions at every particle:
//!
//! ```text
//! Σ_j C̃_ij = 0,        Σ_j C̃_ij ⊗ (x_j − x_i) = w_i I        (every particle i).
//! ```
//!
//! With the weight `ω_ij = |C_ij|` the minimiser of `Σ_{pairs} |δ_ij|² / ω_ij` is, per space
//! direction α,
//!
//! ```text
//! δ^α_ij = ω_ij (λ^α_i − λ^α_j + (x_j − x_i)·(μ^α_i + μ^α_j)),
//! ```
//!
//! where the multipliers `(λ^α_i, μ^α_i) ∈ R^{1+d}` solve `G Ω Gᵀ (λ, μ)^α = r^α`, a positive
//! semi-definite system with the block sparsity of the neighbour graph whose null space is the
//! constant `λ` (§11). It is solved by a matrix-free block-Jacobi preconditioned conjugate
//! gradient (the default; gather form, bitwise identical for any thread count) or, with the
//! `sparse-cholesky` feature, by a sparse Cholesky factorisation.
//!
//! ```
//! use rsph_geometry::{DVec2, Distribution, Domain, NeighborList, Vector};
//! use rsph_kernels::{Kernel, KernelKind};
//! use rsph_operators::{ConsistentPairs, Particles, Renormalization, corrected_derivative};
//!
//! let domain = Domain::<DVec2>::unit_periodic();
//! let set = Distribution::Jittered { amplitude: 0.3, seed: 1 }.generate(&domain, &[16, 16])?;
//! let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing())?;
//! let neighbors = NeighborList::build(&domain, set.positions(), kernel.support_radius())?;
//! let p = Particles::new(&domain, set.positions(), set.volumes(), &neighbors, &kernel);
//! let b = Renormalization::compute(&p, Default::default())?;
//! let (pairs, report) = ConsistentPairs::build(&p, &b, &Default::default())?;
//! assert!(report.zero_order_residual < 1e-10 && report.first_order_residual < 1e-10);
//!
//! // D̃ is exact for constants at every particle, seam included.
//! let f = vec![2.5; set.len()];
//! let mut grad = vec![DVec2::ZERO; set.len()];
//! corrected_derivative(&p, &pairs, &f, &mut grad);
//! assert!(grad.iter().all(|g| g.norm() < 1e-12));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#[cfg(feature = "sparse-cholesky")]
mod coarse;

use crate::{Field, OperatorError, Particles, Renormalization};
use rayon::prelude::*;
use rsph_geometry::{Matrix, Vector};

/// Particles per parallel task (fixed, so that partial sums do not depend on the thread count).
const CHUNK: usize = 1024;

/// The linear solver for the multipliers (`docs/theory.md` §11).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CorrectionSolver {
    /// Matrix-free conjugate gradient preconditioned by the `(1+d) × (1+d)` diagonal blocks of
    /// `G Ω Gᵀ`, stopped when the relative constraint residual (see
    /// [`CorrectionReport::zero_order_residual`]) is below `tolerance` for all d right-hand sides.
    ///
    /// The system's condition number grows like `(kh)^{-6}` for the smoothest mode
    /// (`docs/theory.md` §11), so the iteration count grows like `N^{3/d}`: practical for small
    /// sets (a few thousand particles in 2D) and for warm starts, not for large cold builds.
    ConjugateGradient {
        /// Relative residual at which to stop (e.g. `1e-12`).
        tolerance: f64,
        /// Iteration limit; [`OperatorError::CorrectionNotConverged`] beyond it.
        max_iterations: usize,
    },
    /// Sparse Cholesky factorisation (`LLᵀ`, geometric nested-dissection ordering) of the
    /// assembled system, with the null space removed by pinning `λ_0 = 0`, followed by up to
    /// two steps of iterative refinement. Needs the `sparse-cholesky` feature (else
    /// [`OperatorError::InvalidOption`]).
    Cholesky,
    /// The conjugate gradient of [`CorrectionSolver::ConjugateGradient`] preconditioned by a
    /// symmetric two-level cycle: a damped block-Jacobi step, a coarse correction in periodic
    /// cubic B-splines of spacing about `2h`, which carry the near-null modes `(φ, ∇φ/2)` of
    /// the system, and a second damped block-Jacobi step (`docs/theory.md` §11, "The
    /// two-level solver"); the coarse matrix is factorised by sparse Cholesky up to 4096 nodes
    /// (512 in 3D), and beyond that coarsened by the B-spline subdivision into a symmetric
    /// V-cycle whose coarsest grid is factorised ("The coarse hierarchy"). Its iteration
    /// count does not grow with `N` (33–38 from 16² to 1000² particles in 2D). A grid of
    /// fewer than 4 coarse cells on an axis has no coarse level (block Jacobi alone). Needs the
    /// `sparse-cholesky` feature.
    TwoLevel {
        /// Relative residual at which to stop (e.g. `1e-12`).
        tolerance: f64,
        /// Iteration limit; [`OperatorError::CorrectionNotConverged`] beyond it.
        max_iterations: usize,
    },
}

impl CorrectionSolver {
    /// The solver of one refinement round: an iterative one stops at `floor` if that is above
    /// its tolerance, with the iterations `used` by earlier rounds taken from its limit.
    fn for_round(self, floor: f64, used: usize) -> Self {
        let round = |tolerance: f64, max_iterations: usize| {
            (
                tolerance.max(floor),
                max_iterations.saturating_sub(used).max(1),
            )
        };
        match self {
            Self::ConjugateGradient {
                tolerance,
                max_iterations,
            } => {
                let (tolerance, max_iterations) = round(tolerance, max_iterations);
                Self::ConjugateGradient {
                    tolerance,
                    max_iterations,
                }
            }
            Self::TwoLevel {
                tolerance,
                max_iterations,
            } => {
                let (tolerance, max_iterations) = round(tolerance, max_iterations);
                Self::TwoLevel {
                    tolerance,
                    max_iterations,
                }
            }
            Self::Cholesky => Self::Cholesky,
        }
    }
}

/// Coarse cells per mean particle spacing of [`CorrectionSolver::TwoLevel`].
#[cfg(feature = "sparse-cholesky")]
const COARSE_RATIO: f64 = 2.0;

/// Options of [`ConsistentPairs::build`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectionOptions {
    /// The solver. Default: conjugate gradient, tolerance `1e-12`, at most 20 000 iterations.
    pub solver: CorrectionSolver,
    /// Whether [`ConsistentPairs::rebuild`] starts the conjugate gradient from the stored
    /// multipliers of the previous build (moving particles). Default `true`.
    pub warm_start: bool,
}

impl Default for CorrectionOptions {
    fn default() -> Self {
        Self {
            solver: CorrectionSolver::ConjugateGradient {
                tolerance: 1e-12,
                max_iterations: 20_000,
            },
            warm_start: true,
        }
    }
}

/// What a build did and how well the constraints hold.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CorrectionReport {
    /// Conjugate-gradient iterations (refinement steps for Cholesky), over all rounds.
    pub iterations: usize,
    /// Solves of the multiplier system: 1 plus the refinement rounds on the corrected vectors
    /// (`docs/theory.md` §11), at most 6.
    pub rounds: usize,
    /// `max_i |Σ_j C̃_ij|_∞ / Σ_j |C_ij|` after the correction.
    pub zero_order_residual: f64,
    /// `max_i |Σ_j C̃_ij ⊗ (x_j − x_i) − w_i I|_∞ / w_i` after the correction.
    pub first_order_residual: f64,
    /// The same two measures before the correction (the larger of both).
    pub initial_residual: f64,
    /// `max_ij |δ_ij| / max_ij |C_ij|`: the size of the correction (of the first round; the
    /// later ones are of the size of the residual they remove).
    pub max_relative_correction: f64,
    /// Stored entries of the Cholesky factor: of the whole system for
    /// [`CorrectionSolver::Cholesky`], of the coarsest coarse matrix for
    /// [`CorrectionSolver::TwoLevel`], 0 for the conjugate gradient.
    pub factor_nonzeros: usize,
    /// Peak heap memory of the solver's work arrays (matrix and factor included), in bytes.
    pub workspace_bytes: usize,
    /// Whether the two-level solver reused the coarse level of an earlier build (moving
    /// particles, [`ConsistentPairs::rebuild`]).
    pub reused_coarse_level: bool,
    /// Grids of the coarse hierarchy of [`CorrectionSolver::TwoLevel`]: the B-spline grid
    /// and those below it, the last one factorised (1 when the B-spline grid is factorised
    /// itself); 0 for the other solvers and for sets too small for a coarse level.
    pub coarse_levels: usize,
}

/// The corrected pair vectors `Ã_ij = C̃_ij / (w_i w_j) = A_ij + δ_ij / (w_i w_j)`, one per
/// directed pair, laid out like the neighbour list's CSR indices (pair `k` of
/// `neighbors.range(i)` is `(i, neighbors.indices()[k])`), antisymmetric bitwise
/// (`Ã_ji = −Ã_ij`), with `A_ij = B_ij ∇ζ^ε(x_i − x_j)` as in [`crate::PairGeometry`]
/// (`docs/theory.md` §11).
///
/// Memory: `8 d` bytes per directed pair plus `8 d (1 + d)` per particle for the multipliers
/// kept for warm starts.
#[derive(Clone, Debug)]
pub struct ConsistentPairs<V: Vector> {
    a: Vec<V>,
    multipliers: Vec<f64>,
    #[cfg_attr(not(feature = "sparse-cholesky"), allow(dead_code))]
    kept: Option<KeptCoarse>,
}

/// The coarse level of a two-level build, kept for the rebuilds of moving particles: a stale
/// coarse level still gives a symmetric positive definite preconditioner, so it is reused until
/// the iteration count doubles against the build that made it.
#[derive(Clone)]
struct KeptCoarse {
    #[cfg(feature = "sparse-cholesky")]
    coarse: std::sync::Arc<coarse::Coarse>,
    particles: usize,
    iterations: usize,
}

impl std::fmt::Debug for KeptCoarse {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KeptCoarse")
            .field("particles", &self.particles)
            .field("iterations", &self.iterations)
            .finish_non_exhaustive()
    }
}

impl<V: Vector> ConsistentPairs<V> {
    /// Computes the correction from cold multipliers (`λ = 0`).
    ///
    /// # Errors
    /// - [`OperatorError::NonPeriodicAxis`] when an axis of the box is not periodic (the two
    ///   constraints contradict each other in a closed box, `docs/theory.md` §11);
    /// - [`OperatorError::DegenerateNeighbourhood`] when a particle's weighted neighbours do not
    ///   span R^d affinely (its constraints cannot be met);
    /// - [`OperatorError::CorrectionNotConverged`] when the conjugate gradient reaches its
    ///   iteration limit, or the Cholesky solution misses `1e-8`;
    /// - [`OperatorError::InvalidOption`] for a bad tolerance, or Cholesky without the
    ///   `sparse-cholesky` feature.
    pub fn build(
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        options: &CorrectionOptions,
    ) -> Result<(Self, CorrectionReport), OperatorError> {
        let mut s = Self {
            a: Vec::new(),
            multipliers: Vec::new(),
            kept: None,
        };
        let report = s.solve(p, b, options, None)?;
        Ok((s, report))
    }

    /// As [`ConsistentPairs::build`], the conjugate gradient starting from `initial`
    /// multipliers (layout of [`ConsistentPairs::multipliers`]; e.g. those of the previous time
    /// step). Ignored by the Cholesky solver.
    ///
    /// # Errors
    /// As [`ConsistentPairs::build`]; [`OperatorError::InvalidOption`] when `initial` does not
    /// have `N d (1 + d)` entries.
    pub fn build_from(
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        options: &CorrectionOptions,
        initial: &[f64],
    ) -> Result<(Self, CorrectionReport), OperatorError> {
        let mut s = Self {
            a: Vec::new(),
            multipliers: Vec::new(),
            kept: None,
        };
        let report = s.solve(p, b, options, Some(initial))?;
        Ok((s, report))
    }

    /// Recomputes in place for a moved set (same particles, new positions, volumes and
    /// neighbour lists), reusing the buffers and, when [`CorrectionOptions::warm_start`] is set
    /// and the particle count is unchanged, starting from the stored multipliers; the
    /// two-level solver then also reuses the coarse level of an earlier build until its
    /// iteration count doubles ([`CorrectionReport::reused_coarse_level`]).
    ///
    /// # Errors
    /// As [`ConsistentPairs::build`]. On error `self` is left in an unspecified but valid state.
    pub fn rebuild(
        &mut self,
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        options: &CorrectionOptions,
    ) -> Result<CorrectionReport, OperatorError> {
        let m = V::DIM * (1 + V::DIM);
        if options.warm_start && self.multipliers.len() == p.len() * m {
            let initial = std::mem::take(&mut self.multipliers);
            let r = self.solve(p, b, options, Some(&initial));
            if self.multipliers.is_empty() {
                self.multipliers = initial;
            }
            r
        } else {
            self.solve(p, b, options, None)
        }
    }

    /// `Ã_ij` of directed pair `k` (CSR order).
    #[inline]
    pub fn pair_vector(&self, k: usize) -> V {
        self.a[k]
    }
    /// All `Ã_ij`, in CSR order.
    pub fn as_slice(&self) -> &[V] {
        &self.a
    }
    /// The multipliers: for particle `i` and direction α, `λ^α_i` at `(i d + α)(1 + d)` followed
    /// by the d components of `μ^α_i`. Defined up to a constant in every `λ^α`.
    pub fn multipliers(&self) -> &[f64] {
        &self.multipliers
    }
    /// Heap memory in bytes.
    pub fn memory_bytes(&self) -> usize {
        self.a.capacity() * std::mem::size_of::<V>() + self.multipliers.capacity() * 8
    }

    fn solve(
        &mut self,
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        options: &CorrectionOptions,
        initial: Option<&[f64]>,
    ) -> Result<CorrectionReport, OperatorError> {
        for axis in 0..V::DIM {
            if !p.domain.is_periodic(axis) {
                return Err(OperatorError::NonPeriodicAxis { axis });
            }
        }
        assert_eq!(
            b.matrices().len(),
            p.len(),
            "renormalization computed for another particle set"
        );
        if let CorrectionSolver::ConjugateGradient { tolerance, .. }
        | CorrectionSolver::TwoLevel { tolerance, .. } = options.solver
            && !(tolerance.is_finite() && tolerance > 0.0)
        {
            return Err(OperatorError::InvalidOption(format!(
                "correction tolerance = {tolerance} must be finite and > 0"
            )));
        }
        let d = V::DIM;
        let m = d * (1 + d);
        let n = p.len();
        if let Some(init) = initial
            && init.len() != n * m
        {
            return Err(OperatorError::InvalidOption(format!(
                "{} initial multipliers given, {} needed ({n} particles × {m})",
                init.len(),
                n * m
            )));
        }
        let mut sys = System::new(p, b, &mut self.a)?;
        let mut lambda = vec![0.0; n * m];
        if let Some(init) = initial {
            lambda.copy_from_slice(init);
        }
        // The constraint residual the rounds aim at: the conjugate gradient's tolerance, or
        // 1e-12 for Cholesky (which accepts 1e-8 at the end).
        let target = match options.solver {
            CorrectionSolver::ConjugateGradient { tolerance, .. }
            | CorrectionSolver::TwoLevel { tolerance, .. } => tolerance,
            CorrectionSolver::Cholesky => 1e-12,
        };
        let mut total = Vec::new();
        let (mut iterations, mut factor_nonzeros, mut extra_bytes) = (0, 0, 0);
        let (mut max_c, mut max_delta) = (0.0, 0.0);
        let (mut zero, mut first) = (f64::INFINITY, f64::INFINITY);
        let mut rounds = 0;
        let mut stalled = false;
        // Refinement on the corrected vectors (docs/theory.md §11, "Solvers"): each round solves
        // for the defect the previous rounds left, so the new multipliers are small and their
        // brackets lose no digits to cancellation; the sum of the rounds' multipliers is the
        // minimal correction of the first right-hand side (the system is linear).
        let mut current = sys.initial_residual;
        let mut prepared = None;
        #[cfg_attr(not(feature = "sparse-cholesky"), allow(unused_mut))]
        let mut reused = false;
        #[cfg(feature = "sparse-cholesky")]
        if let (CorrectionSolver::TwoLevel { .. }, Some(_), Some(k)) =
            (options.solver, initial, &self.kept)
            && k.particles == n
        {
            prepared = Some(Prepared::TwoLevel(Some(k.coarse.clone())));
            reused = true;
        }
        while rounds <= MAX_REFINEMENTS {
            rounds += 1;
            // The conjugate gradient takes each round down by ROUND_REDUCTION (or to the
            // target): a long single solve to the target would stall where the multipliers
            // grow large and their brackets cancel.
            let round_options = CorrectionOptions {
                solver: options
                    .solver
                    .for_round(ROUND_REDUCTION * current, iterations),
                ..*options
            };
            let (it, nz, bytes) =
                solve_multipliers(&sys, &round_options, &mut lambda, &mut prepared)?;
            stalled = sys.stalled.load(std::sync::atomic::Ordering::Relaxed);
            iterations += it;
            factor_nonzeros = factor_nonzeros.max(nz);
            extra_bytes = usize::max(extra_bytes, bytes);
            let (c, dl) = sys.apply_correction(&lambda, &mut self.a);
            if total.is_empty() {
                (max_c, max_delta) = (c, dl);
                total = lambda.clone();
            } else {
                total.iter_mut().zip(&lambda).for_each(|(t, l)| *t += l);
            }
            let before = zero.max(first);
            (zero, first) = sys.residuals(&self.a);
            let res = zero.max(first);
            if res <= target || !(res < 0.5 * before) {
                break;
            }
            current = res;
            sys.set_defect(&self.a);
            lambda.fill(0.0);
        }
        self.multipliers = total;
        #[cfg(feature = "sparse-cholesky")]
        match (&prepared, reused, &self.kept) {
            (Some(Prepared::TwoLevel(Some(c))), false, _) => {
                self.kept = Some(KeptCoarse {
                    coarse: c.clone(),
                    particles: n,
                    iterations,
                })
            }
            (_, true, Some(k)) if iterations > 2 * k.iterations => self.kept = None,
            _ => {}
        }
        #[cfg(feature = "sparse-cholesky")]
        let coarse_levels = match &prepared {
            Some(Prepared::TwoLevel(Some(c))) => c.levels(),
            _ => 0,
        };
        #[cfg(not(feature = "sparse-cholesky"))]
        let coarse_levels = 0;
        let report = CorrectionReport {
            reused_coarse_level: reused,
            coarse_levels,
            iterations,
            rounds,
            zero_order_residual: zero,
            first_order_residual: first,
            initial_residual: sys.initial_residual,
            max_relative_correction: if max_c > 0.0 { max_delta / max_c } else { 0.0 },
            factor_nonzeros,
            workspace_bytes: extra_bytes + sys.memory_bytes() + 2 * n * m * 8,
        };
        // The conjugate gradient has met its tolerance on the multiplier system; the report
        // says how well the constraints hold. Cholesky has no tolerance of its own.
        let res = zero.max(first);
        if options.solver == CorrectionSolver::Cholesky && !(res <= 1e-8) {
            return Err(OperatorError::CorrectionNotConverged {
                iterations,
                residual: res,
                tolerance: 1e-8,
            });
        }
        // An iterative solve that stalled in its last round and left the constraints above the
        // tolerance has not converged.
        if stalled && !(res <= target) {
            return Err(OperatorError::CorrectionNotConverged {
                iterations,
                residual: res,
                tolerance: target,
            });
        }
        Ok(report)
    }
}

/// Checks that the pairs with `ω_ij > 0` connect all particles (union–find over the pairs).
fn connected<V: Vector>(p: &Particles<'_, V>, omega: &[f64]) -> Result<(), OperatorError> {
    let n = p.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn root(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            let up = parent[parent[i as usize] as usize];
            parent[i as usize] = up;
            i = up;
        }
        i
    }
    for i in 0..n {
        for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
            if omega[k] > 0.0 {
                let (a, b) = (root(&mut parent, i as u32), root(&mut parent, j));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
    }
    let roots: Vec<u32> = (0..n as u32).map(|i| root(&mut parent, i)).collect();
    let components = roots
        .iter()
        .enumerate()
        .filter(|&(i, &r)| r == i as u32)
        .count();
    match roots.iter().position(|&r| r != roots[0]) {
        Some(i) => Err(OperatorError::DisconnectedPairs {
            components,
            particle: i,
            position: format!("{:?}", p.positions[i]),
        }),
        None => Ok(()),
    }
}

/// `z += (coarse correction of r)`, added to the block-Jacobi preconditioner of the conjugate
/// gradient (nothing for [`CorrectionSolver::ConjugateGradient`]).
type CoarseCorrection<'a> = dyn FnMut(&[f64], &mut [f64]) -> Result<(), OperatorError> + 'a;

/// Largest number of refinement rounds after the first solve.
const MAX_REFINEMENTS: usize = 5;

/// The factor by which one conjugate-gradient round lowers the constraint residual.
const ROUND_REDUCTION: f64 = 1e-8;

/// One solve of `K λ = r` by the chosen solver, from `lambda`; returns (iterations or
/// refinement steps, factor entries, work bytes).
fn solve_multipliers<V: Vector>(
    sys: &System<'_, '_, V>,
    options: &CorrectionOptions,
    lambda: &mut [f64],
    prepared: &mut Option<Prepared>,
) -> Result<(usize, usize, usize), OperatorError> {
    match options.solver {
        CorrectionSolver::ConjugateGradient {
            tolerance,
            max_iterations,
        } => {
            let it =
                sys.conjugate_gradient(lambda, tolerance, max_iterations, &mut |_, _| Ok(()))?;
            // r, z, p, q and the preconditioner.
            Ok((it, 0, 4 * lambda.len() * 8 + sys.precond.len() * 8))
        }
        CorrectionSolver::TwoLevel {
            tolerance,
            max_iterations,
        } => {
            #[cfg(feature = "sparse-cholesky")]
            {
                if prepared.is_none() {
                    *prepared = Some(Prepared::TwoLevel(
                        coarse::Coarse::build(sys, COARSE_RATIO)?.map(std::sync::Arc::new),
                    ));
                }
                let coarse = match prepared.as_ref() {
                    Some(Prepared::TwoLevel(c)) => c.as_deref(),
                    _ => None,
                };
                let mut scratch = coarse.map(|c| (c.scratch(), Cycle::new(lambda.len())));
                let it =
                    sys.conjugate_gradient(lambda, tolerance, max_iterations, &mut |r, z| match (
                        coarse,
                        scratch.as_mut(),
                    ) {
                        (Some(c), Some((s, cycle))) => cycle.apply(sys, c, s, r, z),
                        _ => Ok(()),
                    })?;
                let bytes = coarse.map_or(0, |c| c.memory_bytes() + lambda.len() * 8);
                Ok((
                    it,
                    coarse.map_or(0, |c| c.factor_entries()),
                    4 * lambda.len() * 8 + sys.precond.len() * 8 + bytes,
                ))
            }
            #[cfg(not(feature = "sparse-cholesky"))]
            {
                let _ = (tolerance, max_iterations, prepared);
                Err(OperatorError::InvalidOption(
                    "the two-level correction solver needs the `sparse-cholesky` feature of \
                     rsph-operators; use the conjugate gradient"
                        .into(),
                ))
            }
        }
        CorrectionSolver::Cholesky => {
            #[cfg(feature = "sparse-cholesky")]
            {
                if prepared.is_none() {
                    *prepared = Some(Prepared::Cholesky(Box::new(sys.factor()?)));
                }
                match prepared.as_ref() {
                    Some(Prepared::Cholesky(f)) => sys.cholesky(lambda, f),
                    _ => unreachable!("the factor was just built"),
                }
            }
            #[cfg(not(feature = "sparse-cholesky"))]
            {
                let _ = prepared;
                Err(OperatorError::InvalidOption(
                    "the Cholesky correction solver needs the `sparse-cholesky` feature of \
                     rsph-operators; use the conjugate gradient"
                        .into(),
                ))
            }
        }
    }
}

/// Damping of the block-Jacobi smoother of the two-level cycle. `xᵀ K x ≤ 2 xᵀ D x` (each
/// pair bracket is a sum of one term per end, and `(a + b)² ≤ 2a² + 2b²`), so
/// `ω λ_max(D⁻¹ K) ≤ 1.6 < 2` and the cycle is symmetric positive definite on any set
/// (`docs/theory.md` §11, "The two-level solver"); 0.8 took the fewest iterations among
/// 0.3 … 0.9 on a jittered 128² set.
#[cfg(feature = "sparse-cholesky")]
const SMOOTHING: f64 = 0.8;

/// The symmetric two-level cycle `z = B r` of [`CorrectionSolver::TwoLevel`]: one damped
/// block-Jacobi step, the coarse correction of the remaining residual, one more damped
/// block-Jacobi step (`docs/theory.md` §11).
#[cfg(feature = "sparse-cholesky")]
struct Cycle {
    residual: Vec<f64>,
}

#[cfg(feature = "sparse-cholesky")]
impl Cycle {
    fn new(len: usize) -> Self {
        Self {
            residual: vec![0.0; len],
        }
    }

    /// `z = B r`, given `z = D⁻¹ r` on entry.
    fn apply<V: Vector>(
        &mut self,
        sys: &System<'_, '_, V>,
        coarse: &coarse::Coarse,
        scratch: &mut coarse::Scratch,
        r: &[f64],
        z: &mut [f64],
    ) -> Result<(), OperatorError> {
        z.par_iter_mut()
            .with_min_len(CHUNK)
            .for_each(|v| *v *= SMOOTHING);
        self.remaining(sys, r, z);
        coarse.correct(&self.residual, z, scratch)?;
        self.remaining(sys, r, z);
        sys.precondition_add(&self.residual, SMOOTHING, z);
        Ok(())
    }

    /// `residual = r − K z`.
    fn remaining<V: Vector>(&mut self, sys: &System<'_, '_, V>, r: &[f64], z: &[f64]) {
        sys.residual_of(r, z, &mut self.residual);
    }
}

/// The corrected derivative `D̃_α f(x_i) = Σ_j w_j (f(x_j) − f(x_i)) Ã_ij^α
/// = (1/w_i) Σ_j C̃^α_ij (f(x_j) − f(x_i))`, exact for constants and linear functions at every
/// particle of a periodic set (`docs/theory.md` §11). Gather form, parallel, bitwise identical
/// for any thread count.
///
/// # Panics
/// If the lengths do not match the particle set or `pairs` was built for another neighbour list.
pub fn corrected_derivative<V: Vector, F: Field>(
    p: &Particles<'_, V>,
    pairs: &ConsistentPairs<V>,
    f: &[F],
    out: &mut [F::Grad<V>],
) {
    assert!(
        f.len() == p.len() && out.len() == p.len(),
        "field has {} values and output {} slots for {} particles",
        f.len(),
        out.len(),
        p.len()
    );
    assert_eq!(
        pairs.a.len(),
        p.neighbors.num_pairs(),
        "consistent pairs built for another neighbour list"
    );
    out.par_iter_mut()
        .with_min_len(512)
        .enumerate()
        .for_each(|(i, o)| {
            let fi = f[i];
            let mut acc = F::zero_grad::<V>();
            for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                let j = j as usize;
                f[j].minus(fi)
                    .accumulate(p.volumes[j], pairs.a[k], &mut acc);
            }
            *o = acc;
        });
}

/// The system `G Ω Gᵀ λ = r` of one particle set, matrix-free.
struct System<'a, 'p, V: Vector> {
    p: &'a Particles<'p, V>,
    /// `ω_ij = |C_ij|` per directed pair.
    omega: Vec<f64>,
    /// Right-hand sides `r^α` (layout of the multipliers).
    rhs: Vec<f64>,
    /// Per-row scales of the residual: `Σ_j |C_ij|` (zero order), `w_i` (first order).
    scale0: Vec<f64>,
    /// Inverse diagonal blocks, `(1+d) × (1+d)` row-major, one after the other.
    precond: Vec<f64>,
    initial_residual: f64,
    /// Whether the last conjugate gradient ended because its true residual stopped decreasing.
    stalled: std::sync::atomic::AtomicBool,
}

impl<'a, 'p, V: Vector> System<'a, 'p, V> {
    /// Stores `A_ij` into `a`, computes `ω`, the right-hand sides and the preconditioner.
    fn new(
        p: &'a Particles<'p, V>,
        b: &Renormalization<V>,
        a: &mut Vec<V>,
    ) -> Result<Self, OperatorError> {
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let n = p.len();
        let pairs = p.neighbors.num_pairs();
        a.clear();
        a.resize(pairs, V::ZERO);
        let mut omega = vec![0.0; pairs];
        let offsets = p.neighbors.offsets();
        // Pair loop: A_ij and ω_ij, in chunks of particles.
        {
            let mut chunks = Vec::with_capacity(n.div_ceil(CHUNK));
            let (mut ra, mut ro) = (&mut a[..], &mut omega[..]);
            let mut first = 0;
            while first < n {
                let last = (first + CHUNK).min(n);
                let len = offsets[last] - offsets[first];
                let (a0, a1) = ra.split_at_mut(len);
                let (o0, o1) = ro.split_at_mut(len);
                chunks.push((first, last, a0, o0));
                (ra, ro) = (a1, o1);
                first = last;
            }
            chunks.into_par_iter().for_each(|(first, last, a, o)| {
                let mut k = 0;
                for i in first..last {
                    let xi = p.positions[i];
                    let wi = p.volumes[i];
                    for &j in p.neighbors.neighbors(i) {
                        let j = j as usize;
                        let r = p.domain.displacement(xi, p.positions[j]);
                        let v = b.pair_matrix(i, j).mul_vec(p.kernel_gradient(i, j, r));
                        a[k] = v;
                        o[k] = (wi * p.volumes[j]) * v.norm();
                        k += 1;
                    }
                }
            });
        }
        connected(p, &omega)?;
        // Per particle: scales, preconditioner.
        let mut scale0 = vec![0.0; n];
        let mut precond = vec![0.0; n * bs * bs];
        let bad: Vec<Option<usize>> = scale0
            .par_chunks_mut(CHUNK)
            .zip(precond.par_chunks_mut(CHUNK * bs * bs))
            .enumerate()
            .map(|(c, (s0, pc))| {
                let mut bad = None;
                for (li, i) in (c * CHUNK..(c * CHUNK + s0.len())).enumerate() {
                    let xi = p.positions[i];
                    let mut diag = [0.0; 16];
                    let mut sum_abs = 0.0;
                    for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                        let j = j as usize;
                        let s = p.domain.displacement(p.positions[j], xi);
                        let w = omega[k];
                        sum_abs += w;
                        let v = unit_and(s);
                        for x in 0..bs {
                            for y in 0..bs {
                                diag[x * 4 + y] += w * v[x] * v[y];
                            }
                        }
                    }
                    s0[li] = sum_abs;
                    match invert_spd(&diag, bs) {
                        Some(inv) if sum_abs > 0.0 => {
                            for x in 0..bs {
                                for y in 0..bs {
                                    pc[(li * bs + x) * bs + y] = inv[x * 4 + y];
                                }
                            }
                        }
                        _ => {
                            bad.get_or_insert(i);
                        }
                    }
                }
                bad
            })
            .collect();
        if let Some(i) = bad.into_iter().flatten().next() {
            return Err(OperatorError::DegenerateNeighbourhood {
                particle: i,
                position: format!("{:?}", p.positions[i]),
                neighbors: p.neighbors.neighbors(i).len(),
            });
        }
        let mut sys = Self {
            p,
            omega,
            rhs: vec![0.0; n * m],
            scale0,
            precond,
            initial_residual: 0.0,
            stalled: false.into(),
        };
        sys.set_defect(a);
        sys.initial_residual = sys.residual_norm(&sys.rhs).into_iter().fold(0.0, f64::max);
        Ok(sys)
    }

    /// The right-hand sides: the defect of the pair vectors `a` (`docs/theory.md` §11),
    /// `r^α_{i,0} = −Σ_j C^α_ij`, `r^α_{i,β} = w_i δ_αβ − Σ_j C^α_ij (x_j − x_i)^β` with
    /// `C_ij = w_i w_j a_ij`: of `A` for the first solve, of the corrected vectors for the
    /// refinement rounds.
    fn set_defect(&mut self, a: &[V]) {
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let p = self.p;
        let n = p.len();
        self.rhs
            .par_chunks_mut(m * CHUNK)
            .enumerate()
            .for_each(|(c, r)| {
                for (li, i) in (c * CHUNK..(c * CHUNK + r.len() / m)).enumerate() {
                    let xi = p.positions[i];
                    let wi = p.volumes[i];
                    let r = &mut r[li * m..(li + 1) * m];
                    r.fill(0.0);
                    for al in 0..d {
                        r[al * bs + 1 + al] = wi;
                    }
                    for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                        let j = j as usize;
                        let s = p.domain.displacement(p.positions[j], xi);
                        let c = a[k] * (wi * p.volumes[j]);
                        for al in 0..d {
                            let ca = c.get(al);
                            r[al * bs] -= ca;
                            for be in 0..d {
                                r[al * bs + 1 + be] -= ca * s.get(be);
                            }
                        }
                    }
                }
            });
        // The zero-order right-hand sides sum to zero (C is antisymmetric) up to round-off:
        // remove the round-off so that the system is compatible.
        for al in 0..d {
            let mean = self.rhs.iter().skip(al * bs).step_by(m).sum::<f64>() / n as f64;
            self.rhs
                .iter_mut()
                .skip(al * bs)
                .step_by(m)
                .for_each(|x| *x -= mean);
        }
    }

    fn memory_bytes(&self) -> usize {
        self.omega.capacity() * 8
            + self.rhs.capacity() * 8
            + self.scale0.capacity() * 8
            + self.precond.capacity() * 8
    }

    /// `out = G Ω Gᵀ x`: for every particle, `Σ_j y_ij (1, s_ij)` with
    /// `y_ij = ω_ij (λ_i − λ_j + s_ij·(μ_i + μ_j))`, `s_ij = x_j − x_i`.
    fn apply(&self, x: &[f64], out: &mut [f64]) {
        self.apply_from(None, x, out);
    }

    /// `out = b − G Ω Gᵀ x` in the same sweep.
    fn residual_of(&self, b: &[f64], x: &[f64], out: &mut [f64]) {
        self.apply_from(Some(b), x, out);
    }

    fn apply_from(&self, b: Option<&[f64]>, x: &[f64], out: &mut [f64]) {
        match V::DIM {
            1 => self.apply_blocks::<1, 2>(b, x, out),
            2 => self.apply_blocks::<2, 6>(b, x, out),
            _ => self.apply_blocks::<3, 12>(b, x, out),
        }
    }

    /// [`System::apply`] (or `b −` it) with the dimension `D` and the block `M = D (1 + D)` as
    /// constants, so that the per-pair arithmetic is fully unrolled and the accumulators stay
    /// in registers.
    fn apply_blocks<const D: usize, const M: usize>(
        &self,
        b: Option<&[f64]>,
        x: &[f64],
        out: &mut [f64],
    ) {
        let bs = 1 + D;
        let p = self.p;
        out.par_chunks_mut(M * CHUNK)
            .enumerate()
            .for_each(|(c, o)| {
                for (li, i) in (c * CHUNK..c * CHUNK + o.len() / M).enumerate() {
                    let xi = p.positions[i];
                    let ui: &[f64; M] = x[i * M..(i + 1) * M].try_into().expect("a block");
                    let mut acc = [0.0; M];
                    for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                        let w = self.omega[k];
                        let j = j as usize;
                        let sv = p.domain.displacement(p.positions[j], xi);
                        let s: [f64; D] = std::array::from_fn(|b| sv.get(b));
                        let uj: &[f64; M] = x[j * M..(j + 1) * M].try_into().expect("a block");
                        for al in 0..D {
                            let o = al * bs;
                            let mut y = ui[o] - uj[o];
                            for be in 0..D {
                                y += s[be] * (ui[o + 1 + be] + uj[o + 1 + be]);
                            }
                            y *= w;
                            acc[o] += y;
                            for be in 0..D {
                                acc[o + 1 + be] += y * s[be];
                            }
                        }
                    }
                    let o = &mut o[li * M..(li + 1) * M];
                    match b {
                        Some(b) => {
                            for ((o, b), a) in o.iter_mut().zip(&b[i * M..(i + 1) * M]).zip(&acc) {
                                *o = b - a;
                            }
                        }
                        None => o.copy_from_slice(&acc),
                    }
                }
            });
    }

    /// Per right-hand side, the relative max-norm of a residual vector.
    fn residual_norm(&self, r: &[f64]) -> [f64; 3] {
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let p = self.p;
        r.par_chunks(m * CHUNK)
            .enumerate()
            .map(|(c, r)| {
                let mut out = [0.0f64; 3];
                for (li, i) in (c * CHUNK..c * CHUNK + r.len() / m).enumerate() {
                    for al in 0..d {
                        let o = li * m + al * bs;
                        let mut v = r[o].abs() / self.scale0[i];
                        for be in 0..d {
                            v = v.max(r[o + 1 + be].abs() / p.volumes[i]);
                        }
                        out[al] = out[al].max(v);
                    }
                }
                out
            })
            .reduce(|| [0.0; 3], |a, b| std::array::from_fn(|k| a[k].max(b[k])))
    }

    /// Per right-hand side, `Σ_i a_i·b_i` over the particles (fixed chunks summed in order:
    /// bitwise independent of the thread count).
    fn dots(&self, a: &[f64], b: &[f64]) -> [f64; 3] {
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let partial: Vec<[f64; 3]> = a
            .par_chunks(m * CHUNK)
            .zip(b.par_chunks(m * CHUNK))
            .map(|(a, b)| {
                let mut s = [0.0; 3];
                for (x, y) in a.chunks_exact(m).zip(b.chunks_exact(m)) {
                    for al in 0..d {
                        for c in 0..bs {
                            s[al] += x[al * bs + c] * y[al * bs + c];
                        }
                    }
                }
                s
            })
            .collect();
        partial
            .iter()
            .fold([0.0; 3], |acc, s| std::array::from_fn(|k| acc[k] + s[k]))
    }

    /// `z = M⁻¹ r` with the inverse diagonal blocks.
    fn precondition(&self, r: &[f64], z: &mut [f64]) {
        self.precondition_to(r, None, z);
    }

    /// `z += c M⁻¹ r` in the same sweep.
    #[cfg_attr(not(feature = "sparse-cholesky"), allow(dead_code))]
    fn precondition_add(&self, r: &[f64], c: f64, z: &mut [f64]) {
        self.precondition_to(r, Some(c), z);
    }

    fn precondition_to(&self, r: &[f64], add: Option<f64>, z: &mut [f64]) {
        match V::DIM {
            1 => self.precondition_blocks::<1, 2>(r, add, z),
            2 => self.precondition_blocks::<2, 6>(r, add, z),
            _ => self.precondition_blocks::<3, 12>(r, add, z),
        }
    }

    fn precondition_blocks<const D: usize, const M: usize>(
        &self,
        r: &[f64],
        add: Option<f64>,
        z: &mut [f64],
    ) {
        let bs = 1 + D;
        z.par_chunks_mut(M * CHUNK)
            .zip(r.par_chunks(M * CHUNK))
            .zip(self.precond.par_chunks(bs * bs * CHUNK))
            .for_each(|((z, r), inv)| {
                for ((zi, ri), inv) in z
                    .chunks_exact_mut(M)
                    .zip(r.chunks_exact(M))
                    .zip(inv.chunks_exact(bs * bs))
                {
                    for al in 0..D {
                        for x in 0..bs {
                            let mut s = 0.0;
                            for y in 0..bs {
                                s += inv[x * bs + y] * ri[al * bs + y];
                            }
                            match add {
                                Some(c) => zi[al * bs + x] += c * s,
                                None => zi[al * bs + x] = s,
                            }
                        }
                    }
                }
            });
    }

    /// `r = rhs − K λ`.
    fn true_residual(&self, lambda: &[f64], r: &mut [f64]) {
        self.residual_of(&self.rhs, lambda, r);
    }

    /// Block-Jacobi preconditioned conjugate gradient, the d right-hand sides in one sweep.
    fn conjugate_gradient(
        &self,
        lambda: &mut [f64],
        tolerance: f64,
        max_iterations: usize,
        coarse: &mut CoarseCorrection<'_>,
    ) -> Result<usize, OperatorError> {
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let len = lambda.len();
        let mut r = vec![0.0; len];
        let mut z = vec![0.0; len];
        let mut dir = vec![0.0; len];
        let mut q = vec![0.0; len];
        self.true_residual(lambda, &mut r);
        let mut res = self.residual_norm(&r);
        let mut restarted = res;
        self.stalled
            .store(false, std::sync::atomic::Ordering::Relaxed);
        let mut iterations = 0;
        let not_converged =
            |iterations: usize, res: [f64; 3]| OperatorError::CorrectionNotConverged {
                iterations,
                residual: res.into_iter().take(d).fold(0.0, f64::max),
                tolerance,
            };
        // The recursive residual drifts from the true one: when it meets the tolerance the true
        // residual is checked, and the iteration restarted from it if it does not.
        loop {
            let mut done: [bool; 3] = std::array::from_fn(|al| al >= d || res[al] <= tolerance);
            if done.iter().all(|&x| x) {
                return Ok(iterations);
            }
            if iterations >= max_iterations {
                return Err(not_converged(iterations, res));
            }
            self.precondition(&r, &mut z);
            coarse(&r, &mut z)?;
            dir.copy_from_slice(&z);
            let mut rho = self.dots(&r, &z);
            let mut stagnated = false;
            while !done.iter().all(|&x| x) && iterations < max_iterations {
                iterations += 1;
                self.apply(&dir, &mut q);
                let pq = self.dots(&dir, &q);
                let step: [f64; 3] = std::array::from_fn(|al| {
                    if done[al] || !(pq[al] > 0.0) {
                        0.0
                    } else {
                        rho[al] / pq[al]
                    }
                });
                if step.iter().all(|&s| s == 0.0) {
                    stagnated = true;
                    break;
                }
                lambda
                    .par_chunks_mut(m * CHUNK)
                    .zip(r.par_chunks_mut(m * CHUNK))
                    .zip(dir.par_chunks(m * CHUNK).zip(q.par_chunks(m * CHUNK)))
                    .for_each(|((l, r), (p, q))| {
                        for k in 0..l.len() {
                            let a = step[(k % m) / bs];
                            l[k] += a * p[k];
                            r[k] -= a * q[k];
                        }
                    });
                let new_res = self.residual_norm(&r);
                for al in 0..d {
                    if !done[al] {
                        res[al] = new_res[al];
                        done[al] = res[al] <= tolerance;
                    }
                }
                self.precondition(&r, &mut z);
                coarse(&r, &mut z)?;
                let rho_new = self.dots(&r, &z);
                let beta: [f64; 3] = std::array::from_fn(|al| {
                    if done[al] || rho[al] == 0.0 {
                        0.0
                    } else {
                        rho_new[al] / rho[al]
                    }
                });
                rho = rho_new;
                dir.par_chunks_mut(m * CHUNK)
                    .zip(z.par_chunks(m * CHUNK))
                    .for_each(|(p, z)| {
                        for k in 0..p.len() {
                            let bta = beta[(k % m) / bs];
                            p[k] = z[k] + bta * p[k];
                        }
                    });
            }
            let before = res;
            self.true_residual(lambda, &mut r);
            res = self.residual_norm(&r);
            if stagnated && res.iter().zip(&before).all(|(a, b)| a >= b) {
                return Err(not_converged(iterations, res));
            }
            // The true residual stalls where the brackets of large multipliers cancel: when a
            // restart has not halved it on any right-hand side still above the tolerance, the
            // solve ends, and the next refinement round goes on from the exactly recomputed
            // defect (`docs/theory.md` §11, "Refinement on the corrected vectors").
            let open: Vec<usize> = (0..d).filter(|&al| res[al] > tolerance).collect();
            let met = done.iter().all(|&x| x);
            if met && !open.is_empty() && open.iter().all(|&al| !(res[al] <= 0.5 * restarted[al])) {
                self.stalled
                    .store(true, std::sync::atomic::Ordering::Relaxed);
                return Ok(iterations);
            }
            restarted = res;
        }
    }

    /// Overwrites `A_ij` by `Ã_ij = A_ij + δ_ij / (w_i w_j)`; returns `max |C_ij|` and
    /// `max |δ_ij|`.
    fn apply_correction(&self, lambda: &[f64], a: &mut [V]) -> (f64, f64) {
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let p = self.p;
        let n = p.len();
        let offsets = p.neighbors.offsets();
        let mut chunks = Vec::with_capacity(n.div_ceil(CHUNK));
        let mut ra = a;
        let mut first = 0;
        while first < n {
            let last = (first + CHUNK).min(n);
            let (a0, a1) = ra.split_at_mut(offsets[last] - offsets[first]);
            chunks.push((first, last, a0));
            ra = a1;
            first = last;
        }
        chunks
            .into_par_iter()
            .map(|(first, last, a)| {
                let mut max_c = 0.0f64;
                let mut max_delta = 0.0f64;
                let mut k = 0;
                for i in first..last {
                    let xi = p.positions[i];
                    let wi = p.volumes[i];
                    let ui = &lambda[i * m..(i + 1) * m];
                    for (kk, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                        let w = self.omega[kk];
                        max_c = max_c.max(w);
                        if w != 0.0 {
                            let j = j as usize;
                            let s = p.domain.displacement(p.positions[j], xi);
                            let uj = &lambda[j * m..(j + 1) * m];
                            let ww = wi * p.volumes[j];
                            let delta = V::from_fn(|al| {
                                let o = al * bs;
                                let mut y = ui[o] - uj[o];
                                for be in 0..d {
                                    y += s.get(be) * (ui[o + 1 + be] + uj[o + 1 + be]);
                                }
                                w * y
                            });
                            max_delta = max_delta.max(delta.norm());
                            a[k] += delta * (1.0 / ww);
                        }
                        k += 1;
                    }
                }
                (max_c, max_delta)
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)))
    }

    /// The true constraint residuals of the corrected pairs (zero order, first order).
    fn residuals(&self, a: &[V]) -> (f64, f64) {
        let d = V::DIM;
        let p = self.p;
        (0..p.len())
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|i| {
                let xi = p.positions[i];
                let wi = p.volumes[i];
                let mut zero = V::ZERO;
                let mut first = V::Matrix::ZERO;
                for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                    let j = j as usize;
                    let s = p.domain.displacement(p.positions[j], xi);
                    let ww = wi * p.volumes[j];
                    let c = a[k] * ww;
                    zero += c;
                    first += c.outer(s);
                }
                let z = (0..d).map(|al| zero.get(al).abs()).fold(0.0, f64::max) / self.scale0[i];
                let mut f = 0.0f64;
                for x in 0..d {
                    for y in 0..d {
                        let target = if x == y { wi } else { 0.0 };
                        f = f.max((first.get(x, y) - target).abs());
                    }
                }
                (z, f / wi)
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)))
    }
}

#[cfg(feature = "sparse-cholesky")]
impl<V: Vector> System<'_, '_, V> {
    /// Sparse Cholesky factor of the assembled system (lower triangle, CSC, `λ_0 = 0` pinned),
    /// in the nested-dissection order of [`dissection_order`].
    fn factor(&self) -> Result<Factor, OperatorError> {
        let d = V::DIM;
        let bs = 1 + d;
        let p = self.p;
        let n = p.len();
        let dofs = n * bs;
        // Column pointers: per particle j, bs columns with (bs − b) diagonal-block rows plus
        // bs rows per neighbour i > j.
        let upper: Vec<usize> = (0..n)
            .map(|j| {
                p.neighbors
                    .neighbors(j)
                    .iter()
                    .filter(|&&i| i as usize > j)
                    .count()
            })
            .collect();
        let mut col_ptr = Vec::with_capacity(dofs + 1);
        col_ptr.push(0usize);
        for j in 0..n {
            for b in 0..bs {
                let len = if j == 0 && b == 0 {
                    1
                } else {
                    (bs - b) + bs * upper[j]
                };
                col_ptr.push(col_ptr.last().copied().unwrap_or(0) + len);
            }
        }
        let nnz = *col_ptr.last().unwrap_or(&0);
        let mut row_idx = vec![0usize; nnz];
        let mut values = vec![0.0f64; nnz];
        let mut sorted: Vec<(usize, usize)> = Vec::new();
        for j in 0..n {
            let xj = p.positions[j];
            sorted.clear();
            sorted.extend(
                p.neighbors
                    .range(j)
                    .zip(p.neighbors.neighbors(j))
                    .filter(|&(_, &i)| i as usize > j)
                    .map(|(k, &i)| (i as usize, k)),
            );
            sorted.sort_unstable();
            // Diagonal block of particle j.
            let mut diag = [0.0; 16];
            for (k, &i) in p.neighbors.range(j).zip(p.neighbors.neighbors(j)) {
                let s = p.domain.displacement(p.positions[i as usize], xj);
                let v = unit_and(s);
                for x in 0..bs {
                    for y in 0..bs {
                        diag[x * 4 + y] += self.omega[k] * v[x] * v[y];
                    }
                }
            }
            for b in 0..bs {
                let col = j * bs + b;
                let mut at = col_ptr[col];
                if col == 0 {
                    row_idx[at] = 0;
                    values[at] = 1.0;
                    continue;
                }
                for a in b..bs {
                    row_idx[at] = j * bs + a;
                    values[at] = diag[a * 4 + b];
                    at += 1;
                }
                // Block (row i, column j) = ω (1, s_ij)(−1, s_ij)ᵀ with s_ij = x_j − x_i
                // = −s_ji, s_ji = x_i − x_j.
                for &(i, k) in &sorted {
                    let s_ji = p.domain.displacement(p.positions[i], xj);
                    let v = unit_and(-s_ji);
                    let mut u = unit_and(-s_ji);
                    u[0] = -1.0;
                    for a in 0..bs {
                        row_idx[at] = i * bs + a;
                        values[at] = self.omega[k] * v[a] * u[b];
                        at += 1;
                    }
                }
            }
        }
        let forward: Vec<usize> = dissection_order(p)
            .iter()
            .flat_map(|&i| (0..bs).map(move |b| i * bs + b))
            .collect();
        factorize(dofs, col_ptr, row_idx, values, forward)
    }

    /// Solves `K λ = r` with the factor, then refines with the matrix-free residual. Returns (refinement steps, factor
    /// entries, bytes).
    fn cholesky(
        &self,
        lambda: &mut [f64],
        f: &Factor,
    ) -> Result<(usize, usize, usize), OperatorError> {
        use faer::Mat;

        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let n = self.p.len();
        let dofs = n * bs;
        let bytes = f.bytes + dofs * d * 8 + n * m * 8 * 2;
        // Solve K λ = r, then refine with the matrix-free residual.
        let mut r = self.rhs.clone();
        let mut rhs = Mat::<f64>::zeros(dofs, d);
        let mut steps = 0;
        let mut best = f64::INFINITY;
        loop {
            for i in 0..n {
                for al in 0..d {
                    for c in 0..bs {
                        rhs[(i * bs + c, al)] = r[i * m + al * bs + c];
                    }
                }
            }
            rhs[(0, 0)] = 0.0;
            for al in 1..d {
                rhs[(0, al)] = 0.0;
            }
            f.solve_in_place(rhs.as_mut())?;
            for i in 0..n {
                for al in 0..d {
                    for c in 0..bs {
                        lambda[i * m + al * bs + c] += rhs[(i * bs + c, al)];
                    }
                }
            }
            self.true_residual(lambda, &mut r);
            let res = self.residual_norm(&r).into_iter().fold(0.0, f64::max);
            if steps >= 2 || !(res < 0.5 * best) || res < 1e-14 {
                break;
            }
            best = res;
            steps += 1;
        }
        Ok((steps, f.symbolic.len_val(), bytes))
    }
}

/// The sparse Cholesky factor of the multiplier system, kept across the refinement rounds
/// (the matrix does not change between them).
#[cfg(feature = "sparse-cholesky")]
struct Factor {
    symbolic: faer::sparse::linalg::cholesky::SymbolicCholesky<usize>,
    values: Vec<f64>,
    bytes: usize,
}

/// What a solver prepares once per build and reuses in every refinement round (the matrix
/// does not change between rounds).
enum Prepared {
    /// The factor of the whole system.
    #[cfg(feature = "sparse-cholesky")]
    Cholesky(Box<Factor>),
    /// The coarse level (`None` for a grid too small to have one).
    #[cfg(feature = "sparse-cholesky")]
    TwoLevel(Option<std::sync::Arc<coarse::Coarse>>),
}

#[cfg(feature = "sparse-cholesky")]
impl Factor {
    /// Heap bytes of the factor and of the assembled matrix it came from.
    fn bytes(&self) -> usize {
        self.bytes
    }

    /// `rhs ← L⁻ᵀ L⁻¹ rhs`, every column.
    fn solve_in_place(&self, rhs: faer::MatMut<'_, f64>) -> Result<(), OperatorError> {
        use faer::dyn_stack::{MemBuffer, MemStack};
        let par = faer::Par::Seq;
        let mut mem = MemBuffer::try_new(
            self.symbolic
                .solve_in_place_scratch::<f64>(rhs.ncols(), par),
        )
        .map_err(|_| {
            OperatorError::CholeskyFailed("out of memory for the solve workspace".into())
        })?;
        faer::sparse::linalg::cholesky::LltRef::<usize, f64>::new(&self.symbolic, &self.values)
            .solve_in_place_with_conj(faer::Conj::No, rhs, par, MemStack::new(&mut mem));
        Ok(())
    }
}

/// Sparse `LLᵀ` of the symmetric matrix given by its lower triangle (CSC), with the
/// elimination order `forward` (`forward[k]` is the unknown eliminated `k`-th).
#[cfg(feature = "sparse-cholesky")]
fn factorize(
    dofs: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    forward: Vec<usize>,
) -> Result<Factor, OperatorError> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt::factor::LltRegularization;
    use faer::perm::PermRef;
    use faer::sparse::linalg::cholesky::{SymmetricOrdering, factorize_symbolic_cholesky};
    use faer::sparse::{SparseColMat, SymbolicSparseColMat};
    use faer::{Par, Side};

    let fail = |what: String| OperatorError::CholeskyFailed(what);
    let nnz = values.len();
    let symbolic = SymbolicSparseColMat::new_checked(dofs, dofs, col_ptr, None, row_idx);
    let mat = SparseColMat::new(symbolic, values);
    let mut inverse = vec![0usize; dofs];
    for (k, &f) in forward.iter().enumerate() {
        inverse[f] = k;
    }
    let sym = factorize_symbolic_cholesky(
        mat.symbolic(),
        Side::Lower,
        SymmetricOrdering::Custom(PermRef::new_checked(&forward, &inverse, dofs)),
        Default::default(),
    )
    .map_err(|e| fail(format!("symbolic factorisation: {e:?}")))?;
    let par = Par::Seq;
    let mut l_values = vec![0.0f64; sym.len_val()];
    let mut mem =
        MemBuffer::try_new(sym.factorize_numeric_llt_scratch::<f64>(par, Default::default()))
            .map_err(|_| fail("out of memory for the factorisation workspace".into()))?;
    sym.factorize_numeric_llt::<f64>(
        &mut l_values,
        mat.as_ref(),
        Side::Lower,
        LltRegularization::default(),
        par,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .map_err(|e| fail(format!("numeric factorisation: {e:?}")))?;
    let bytes = nnz * 16 + sym.len_val() * 8 + mem.len();
    Ok(Factor {
        symbolic: sym,
        values: l_values,
        bytes,
    })
}

/// Particles per leaf of [`dissection_order`].
#[cfg(feature = "sparse-cholesky")]
const DISSECTION_LEAF: usize = 64;

/// Geometric nested dissection of the neighbour graph (`docs/theory.md` §11, "Solvers"): the
/// box is halved along its longest axis and the particles of a slab `[c, c + R)` one search
/// radius `R` wide (plus the slab at the seam, on an axis that still wraps around) separate
/// the two halves, since no pair spans more than `R`. The halves are ordered first, recursively,
/// and the separator last, so that the Cholesky fill stays within the fronts of the separators:
/// `O(N log N)` entries in 2D, against the `O(N^{1.2…1.3})` measured with minimum degree.
#[cfg(feature = "sparse-cholesky")]
fn dissection_order<V: Vector>(p: &Particles<'_, V>) -> Vec<usize> {
    let d = V::DIM;
    let (lower, length) = (p.domain.lower(), p.domain.length());
    // Coordinates in [0, L) on periodic axes, relative to the lower corner elsewhere.
    let u: Vec<[f64; 3]> = p
        .positions
        .iter()
        .map(|&x| {
            let x = p.domain.wrap(x);
            let mut c = [0.0; 3];
            for a in 0..d {
                c[a] = x.get(a) - lower.get(a);
            }
            c
        })
        .collect();
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    let mut wraps = [false; 3];
    for a in 0..d {
        (lo[a], hi[a]) = (
            u.iter().map(|c| c[a]).fold(f64::INFINITY, f64::min),
            u.iter().map(|c| c[a]).fold(f64::NEG_INFINITY, f64::max),
        );
        wraps[a] = p.domain.is_periodic(a);
        if wraps[a] {
            (lo[a], hi[a]) = (0.0, length.get(a));
        }
    }
    let mut idx: Vec<usize> = (0..p.len()).collect();
    let mut order = Vec::with_capacity(p.len());
    dissect(
        &u,
        d,
        p.neighbors.radius(),
        &mut idx,
        lo,
        hi,
        wraps,
        &mut order,
    );
    order
}

/// One level of [`dissection_order`] on the particles `idx` inside `[lo, hi)`.
#[cfg(feature = "sparse-cholesky")]
#[allow(clippy::too_many_arguments)]
fn dissect(
    u: &[[f64; 3]],
    d: usize,
    r: f64,
    idx: &mut [usize],
    lo: [f64; 3],
    hi: [f64; 3],
    wraps: [bool; 3],
    order: &mut Vec<usize>,
) {
    // The longest axis that leaves two non-empty halves beside the separator slab(s).
    let width = |a: usize| hi[a] - lo[a] - if wraps[a] { 2.0 * r } else { r };
    let axis = (0..d)
        .filter(|&a| width(a) > 2.0 * r)
        .max_by(|&a, &b| width(a).total_cmp(&width(b)));
    let Some(a) = axis else {
        order.extend_from_slice(idx);
        return;
    };
    if idx.len() <= DISSECTION_LEAF {
        order.extend_from_slice(idx);
        return;
    }
    let start = if wraps[a] { lo[a] + r } else { lo[a] };
    let cut = 0.5 * (start + hi[a] - r);
    // 0: lower half [start, cut), 1: upper half [cut + r, hi), 2: separator.
    let side = |i: usize| {
        let c = u[i][a];
        if c >= start && c < cut {
            0
        } else if c >= cut + r && c < hi[a] + if wraps[a] { 0.0 } else { f64::INFINITY } {
            1
        } else {
            2
        }
    };
    idx.sort_by_key(|&i| side(i));
    let n0 = idx.partition_point(|&i| side(i) == 0);
    let n1 = idx.partition_point(|&i| side(i) <= 1);
    let (lower_half, rest) = idx.split_at_mut(n0);
    let (upper_half, separator) = rest.split_at_mut(n1 - n0);
    let mut no_wrap = wraps;
    no_wrap[a] = false;
    let (mut hi0, mut lo1) = (hi, lo);
    (hi0[a], lo1[a]) = (cut, cut + r);
    let mut lo0 = lo;
    lo0[a] = start;
    dissect(u, d, r, lower_half, lo0, hi0, no_wrap, order);
    dissect(u, d, r, upper_half, lo1, hi, no_wrap, order);
    order.extend_from_slice(separator);
}

/// `(1, s)` padded to four entries.
#[inline]
fn unit_and<V: Vector>(s: V) -> [f64; 4] {
    let mut v = [0.0; 4];
    v[0] = 1.0;
    for be in 0..V::DIM {
        v[1 + be] = s.get(be);
    }
    v
}

/// Inverse of a symmetric positive definite `n × n` matrix (row-major in a 4 × 4 array) by
/// Cholesky; `None` when a pivot falls below `1e-12` of the largest diagonal entry after
/// scaling to unit diagonal (the block is singular: the neighbours do not span R^d affinely).
fn invert_spd(a: &[f64; 16], n: usize) -> Option<[f64; 16]> {
    // Symmetric diagonal scaling to unit diagonal, so the pivot test is scale-free.
    let mut sc = [0.0; 4];
    for i in 0..n {
        if !(a[i * 4 + i] > 0.0) || !a[i * 4 + i].is_finite() {
            return None;
        }
        sc[i] = 1.0 / a[i * 4 + i].sqrt();
    }
    let mut l = [0.0; 16];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * 4 + j] * sc[i] * sc[j];
            for k in 0..j {
                s -= l[i * 4 + k] * l[j * 4 + k];
            }
            if i == j {
                if !(s > 1e-12) {
                    return None;
                }
                l[i * 4 + i] = s.sqrt();
            } else {
                l[i * 4 + j] = s / l[j * 4 + j];
            }
        }
    }
    // inv(L) by forward substitution, then inv(A_scaled) = inv(L)ᵀ inv(L).
    let mut li = [0.0; 16];
    for c in 0..n {
        for i in c..n {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for k in c..i {
                s -= l[i * 4 + k] * li[k * 4 + c];
            }
            li[i * 4 + c] = s / l[i * 4 + i];
        }
    }
    let mut inv = [0.0; 16];
    for i in 0..n {
        for j in 0..n {
            let mut s = 0.0;
            for k in i.max(j)..n {
                s += li[k * 4 + i] * li[k * 4 + j];
            }
            inv[i * 4 + j] = s * sc[i] * sc[j];
        }
    }
    Some(inv)
}
