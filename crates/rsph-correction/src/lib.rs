//! Consistent pair coefficients for the renormalized particle operators of `rsph-operators`
//! (beyond the paper; `docs/theory.md` §11): the minimal antisymmetric correction `δ_ij` of the
//! pair coefficients `C_ij = w_i w_j A_ij` such that `C̃ = C + δ` is exact for constants and for
//! linear functions at every particle:
//!
//! ```text
//! Σ_j C̃_ij = 0,        Σ_j C̃_ij ⊗ (x_j − x_i) = w_i I        (every particle i).
//! ```
//!
//! On a periodic box ([`ConsistentPairs::build`]); in a closed box the two constraints contradict
//! each other (§11, "Why the box must be periodic") unless the mirror images of the faces join
//! the sums ([`ConsistentPairs::build_bounded`], [`ImagePairs`]; `docs/theory.md` §12,
//! "Consistent pair coefficients"). With the weight `ω_ij = |C_ij|` the minimiser of
//! `Σ_{pairs} |δ_ij|² / ω_ij` is, per space direction α,
//!
//! ```text
//! δ^α_ij = ω_ij (λ^α_i − λ^α_j + (x_j − x_i)·(μ^α_i + μ^α_j)),
//! ```
//!
//! where the multipliers `(λ^α_i, μ^α_i) ∈ R^{1+d}` solve `G Ω Gᵀ (λ, μ)^α = r^α`, a positive
//! semi-definite system with the block sparsity of the neighbour graph whose null space is the
//! constant `λ` (§11). The stored pair vectors are `Ã_ij = A_ij + δ_ij / (w_i w_j)`
//! ([`ConsistentPairs`]); as the pair vectors of `rsph_operators::Pairs`
//! ([`ConsistentPairs::pairs`]) they give the operators of `rsph-operators`, among them the
//! corrected derivative `D̃ f(x_i) = (1/w_i) Σ_j C̃_ij (f(x_j) − f(x_i))`
//! (`rsph_operators::pair_derivative`).
//!
//! The system is solved ([`CorrectionSolver`], §11 "Solvers") by a matrix-free block-Jacobi
//! preconditioned conjugate gradient (the default; gather form, bitwise identical for any thread
//! count), or, with the `sparse-cholesky` feature (faer, off by default), by a sparse Cholesky
//! factorisation in nested-dissection order or by the conjugate gradient preconditioned by a
//! two-level cycle whose coarse space is periodic cubic B-splines (§11, "The two-level solver",
//! "The coarse hierarchy"). Each solve is followed by refinement rounds on the corrected vectors
//! (§11, "Refinement on the corrected vectors").
//!
//! ```
//! use rsph_correction::ConsistentPairs;
//! use rsph_geometry::{DVec2, Distribution, Domain, NeighborList, Vector};
//! use rsph_kernels::{Kernel, KernelKind};
//! use rsph_operators::{Particles, Renormalization, pair_derivative};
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
//! pair_derivative(&pairs.pairs(p), &f, &mut grad);
//! assert!(grad.iter().all(|g| g.norm() < 1e-12));
//!
//! // And for linear functions away from the seam, where f(x, y) = 3x − 2y jumps.
//! let f: Vec<f64> = set.positions().iter().map(|x| 3.0 * x.x - 2.0 * x.y).collect();
//! pair_derivative(&pairs.pairs(p), &f, &mut grad);
//! let centre = set.positions().iter().position(|x| (x.x - 0.5).abs() < 0.05 && (x.y - 0.5).abs() < 0.05).unwrap();
//! assert!((grad[centre] - DVec2::new(3.0, -2.0)).norm() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod bounded;
mod cg;
#[cfg(feature = "sparse-cholesky")]
mod cholesky;
mod curved;
mod error;
#[cfg(feature = "sparse-cholesky")]
mod multilevel;
mod solve;
mod system;
#[cfg(test)]
mod testing;

pub use bounded::{ImagePair, ImagePairs};
pub use curved::BoundaryTargets;
pub use error::CorrectionError;

use rsph_geometry::{NeighborList, Vector};
use rsph_operators::{Pairs, Particles, Renormalization};
use solve::{Kept, Prepared};
use system::System;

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
        /// Iteration limit; [`CorrectionError::CorrectionNotConverged`] beyond it.
        max_iterations: usize,
    },
    /// Sparse Cholesky factorisation (`LLᵀ`, geometric nested-dissection ordering) of the
    /// assembled system, with the null space removed by pinning `λ_0 = 0`, followed by up to
    /// two steps of iterative refinement. Needs the `sparse-cholesky` feature (else
    /// [`CorrectionError::InvalidOption`]).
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
        /// Iteration limit; [`CorrectionError::CorrectionNotConverged`] beyond it.
        max_iterations: usize,
    },
}

/// Options of [`ConsistentPairs::build`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectionOptions {
    /// The solver. Default: conjugate gradient, tolerance `1e-12`, at most 20 000 iterations.
    pub solver: CorrectionSolver,
    /// Whether [`ConsistentPairs::rebuild`] starts the conjugate gradient from the stored
    /// multipliers of the previous build (moving particles). Default `true`.
    pub warm_start: bool,
}

impl CorrectionOptions {
    /// Checks the iterative solvers' settings: a finite tolerance `> 0` and at least one
    /// iteration.
    ///
    /// # Errors
    /// [`CorrectionError::BadOption`] naming the field.
    pub fn validate(&self) -> Result<(), CorrectionError> {
        if let CorrectionSolver::ConjugateGradient {
            tolerance,
            max_iterations,
        }
        | CorrectionSolver::TwoLevel {
            tolerance,
            max_iterations,
        } = self.solver
        {
            if !(tolerance.is_finite() && tolerance > 0.0) {
                return Err(CorrectionError::BadOption {
                    option: "tolerance",
                    message: format!("{tolerance} is not finite and > 0"),
                });
            }
            if max_iterations == 0 {
                return Err(CorrectionError::BadOption {
                    option: "max_iterations",
                    message: "must be ≥ 1".to_owned(),
                });
            }
        }
        Ok(())
    }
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
/// (`Ã_ji = −Ã_ij`), with `A_ij = B_ij ∇ζ^ε(x_i − x_j)` as in [`rsph_operators::Pairs`]
/// (`docs/theory.md` §11).
///
/// Memory: `8 d` bytes per directed pair plus `8 d (1 + d)` per particle for the multipliers
/// kept for warm starts.
#[derive(Clone, Debug)]
pub struct ConsistentPairs<V: Vector> {
    a: Vec<V>,
    multipliers: Vec<f64>,
    /// What the solver keeps across rebuilds (the coarse level of a two-level build).
    kept: Kept,
}

/// Largest number of refinement rounds after the first solve.
const MAX_REFINEMENTS: usize = 5;

/// The factor by which one conjugate-gradient round lowers the constraint residual.
const ROUND_REDUCTION: f64 = 1e-8;

impl<V: Vector> ConsistentPairs<V> {
    /// Computes the correction from cold multipliers (`λ = 0`).
    ///
    /// # Errors
    /// - [`CorrectionError::NonPeriodicAxis`] when an axis of the box is not periodic (the two
    ///   constraints contradict each other in a closed box, `docs/theory.md` §11);
    /// - [`CorrectionError::DegenerateNeighbourhood`] when a particle's weighted neighbours do
    ///   not span R^d affinely (its constraints cannot be met);
    /// - [`CorrectionError::DisconnectedPairs`] when the pairs split the particles into groups;
    /// - [`CorrectionError::CorrectionNotConverged`] when the conjugate gradient reaches its
    ///   iteration limit, or the Cholesky solution misses `1e-8`;
    /// - [`CorrectionError::CholeskyFailed`] when a sparse factorisation fails;
    /// - [`CorrectionError::InvalidOption`] for a bad tolerance, or Cholesky without the
    ///   `sparse-cholesky` feature.
    pub fn build(
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        options: &CorrectionOptions,
    ) -> Result<(Self, CorrectionReport), CorrectionError> {
        let mut s = Self {
            a: Vec::new(),
            multipliers: Vec::new(),
            kept: Kept::default(),
        };
        let report = s.solve(p, b, options, None, None)?;
        Ok((s, report))
    }

    /// As [`ConsistentPairs::build`] in a region with a curved boundary: the constraints with
    /// the boundary's terms `targets` (`docs/theory.md` §13, [`BoundaryTargets`]). The box must
    /// be periodic (the region's shapes lie inside it).
    ///
    /// # Errors
    /// As [`ConsistentPairs::build`].
    pub fn build_with_boundary(
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        options: &CorrectionOptions,
        targets: &BoundaryTargets<V>,
    ) -> Result<(Self, CorrectionReport), CorrectionError> {
        let mut s = Self {
            a: Vec::new(),
            multipliers: Vec::new(),
            kept: Kept::default(),
        };
        let report = s.solve(p, b, options, None, Some(targets))?;
        Ok((s, report))
    }

    /// As [`ConsistentPairs::build`], the conjugate gradient starting from `initial`
    /// multipliers (layout of [`ConsistentPairs::multipliers`]; e.g. those of the previous time
    /// step). Ignored by the Cholesky solver.
    ///
    /// # Errors
    /// As [`ConsistentPairs::build`]; [`CorrectionError::InvalidOption`] when `initial` does not
    /// have `N d (1 + d)` entries.
    pub fn build_from(
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        options: &CorrectionOptions,
        initial: &[f64],
    ) -> Result<(Self, CorrectionReport), CorrectionError> {
        let mut s = Self {
            a: Vec::new(),
            multipliers: Vec::new(),
            kept: Kept::default(),
        };
        let report = s.solve(p, b, options, Some(initial), None)?;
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
    ) -> Result<CorrectionReport, CorrectionError> {
        let m = V::DIM * (1 + V::DIM);
        if options.warm_start && self.multipliers.len() == p.len() * m {
            let initial = std::mem::take(&mut self.multipliers);
            let r = self.solve(p, b, options, Some(&initial), None);
            if self.multipliers.is_empty() {
                self.multipliers = initial;
            }
            r
        } else {
            self.solve(p, b, options, None, None)
        }
    }

    /// The vectors of a subset of the particles, laid out like the subset's own lists: particle
    /// `l` of the subset is particle `global[l]` of the set these were built on, whose lists are
    /// `whole`; `local` lists the subset's pairs by subset index, each of which `whole` must
    /// hold (a subset's lists built at the same radius hold the pairs between its particles).
    /// The values are copied, not recomputed: a distributed run's share reads the whole set's
    /// vectors bitwise. The multipliers follow their particles; a two-level solver's coarse
    /// level is not kept.
    ///
    /// # Errors
    /// [`CorrectionError::PairNotInSet`] naming the first pair of `local` that `whole` does not
    /// list; [`CorrectionError::InvalidOption`] when the lengths disagree.
    pub fn restrict(
        &self,
        whole: &NeighborList,
        local: &NeighborList,
        global: &[u32],
    ) -> Result<Self, CorrectionError> {
        if whole.offsets().last().copied().unwrap_or(0) != self.a.len()
            || local.len() != global.len()
        {
            return Err(CorrectionError::InvalidOption(format!(
                "restricting {} pair vectors: the whole lists hold {} pairs, the subset has {} \
                 particles and {} global indices",
                self.a.len(),
                whole.offsets().last().copied().unwrap_or(0),
                local.len(),
                global.len()
            )));
        }
        let mut a = Vec::with_capacity(local.indices().len());
        for (l, &g) in global.iter().enumerate() {
            let g = g as usize;
            let (listed, start) = (whole.neighbors(g), whole.range(g).start);
            // Both lists ascend (the subset's order is the whole set's): one merge.
            let mut k = 0;
            for &m in local.neighbors(l) {
                let target = global[m as usize];
                while k < listed.len() && listed[k] < target {
                    k += 1;
                }
                if k == listed.len() || listed[k] != target {
                    return Err(CorrectionError::PairNotInSet {
                        particle: g,
                        neighbour: target as usize,
                    });
                }
                a.push(self.a[start + k]);
            }
        }
        let m = V::DIM * (1 + V::DIM);
        let multipliers = if self.multipliers.len() == whole.len() * m {
            global
                .iter()
                .flat_map(|&g| &self.multipliers[g as usize * m..(g as usize + 1) * m])
                .copied()
                .collect()
        } else {
            Vec::new()
        };
        Ok(Self {
            a,
            multipliers,
            kept: Kept::default(),
        })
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
    /// The corrected vectors as the pair vectors of the operators on `p`, the set they were
    /// built for.
    ///
    /// # Panics
    /// If `p` has another neighbour list.
    pub fn pairs<'a>(&'a self, p: Particles<'a, V>) -> Pairs<'a, V> {
        Pairs::stored(p, &self.a)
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
        targets: Option<&BoundaryTargets<V>>,
    ) -> Result<CorrectionReport, CorrectionError> {
        for axis in 0..V::DIM {
            if !p.domain.is_periodic(axis) {
                return Err(CorrectionError::NonPeriodicAxis { axis });
            }
        }
        assert_eq!(
            b.matrices().len(),
            p.len(),
            "renormalization computed for another particle set"
        );
        options.validate()?;
        let d = V::DIM;
        let m = d * (1 + d);
        let n = p.len();
        if let Some(init) = initial
            && init.len() != n * m
        {
            return Err(CorrectionError::InvalidOption(format!(
                "{} initial multipliers given, {} needed ({n} particles × {m})",
                init.len(),
                n * m
            )));
        }
        let mut sys = System::with_targets(p, b, &mut self.a, targets)?;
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
        // A warm-started two-level build reuses the coarse level kept from an earlier one.
        let mut prepared = Prepared::new(options.solver, initial.is_some(), &self.kept, n);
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
            let round = prepared.solve_round(&sys, &round_options, &mut lambda)?;
            stalled = round.stalled;
            iterations += round.iterations;
            factor_nonzeros = factor_nonzeros.max(round.factor_nonzeros);
            extra_bytes = usize::max(extra_bytes, round.workspace_bytes);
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
        prepared.keep(&mut self.kept, n, iterations);
        let report = CorrectionReport {
            reused_coarse_level: prepared.reused_coarse_level(),
            coarse_levels: prepared.coarse_levels(),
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
            return Err(CorrectionError::CorrectionNotConverged {
                iterations,
                residual: res,
                tolerance: 1e-8,
            });
        }
        // An iterative solve that stalled in its last round and left the constraints above the
        // tolerance has not converged.
        if stalled && !(res <= target) {
            return Err(CorrectionError::CorrectionNotConverged {
                iterations,
                residual: res,
                tolerance: target,
            });
        }
        Ok(report)
    }
}
