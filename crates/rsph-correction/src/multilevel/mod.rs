//! The two-level preconditioner of [`crate::CorrectionSolver::TwoLevel`] (`docs/theory.md` §11,
//! "The two-level solver", "The coarse hierarchy"): the symmetric cycle of damped block Jacobi
//! and a coarse correction, and the coarse levels behind it. The coarse space holds the
//! multipliers of a smooth field `φ = Σ_K c_K B_K` in periodic cubic B-splines on a grid of
//! spacing `H`, `λ_i = φ(x_i)`, `μ_i = ∇φ(x_i)/2` — the near-null modes of `K`, whose pair
//! brackets are the trapezoidal-rule errors of `φ` (`splines`). The coarse matrix `Pᵀ K P` is
//! assembled in one sweep over the pairs (`assembly`), coarsened on grids of spacing `2H`,
//! `4H`, … by the two-scale relation of the B-splines (`grid`), and the coarsest is factorised
//! by sparse Cholesky in nested-dissection order; the levels between are smoothed by damped
//! Jacobi in a symmetric V-cycle (this module).

mod assembly;
mod grid;
mod splines;
#[cfg(test)]
mod testing;

use crate::CorrectionError;
use crate::cholesky::Factor;
use crate::system::{CHUNK, System};
use grid::{Grid, Nodes};
use rayon::prelude::*;
use rsph_geometry::Vector;
use splines::Splines;

/// Coarse cells per mean particle spacing of [`crate::CorrectionSolver::TwoLevel`].
pub(crate) const COARSE_RATIO: f64 = 2.0;

/// The coarse levels: the B-spline space, the hierarchy of its grids with their matrices, and
/// the factor of the coarsest.
pub(crate) struct Coarse {
    space: Splines,
    /// From the grid of `space` down, each on half as many nodes per axis as the one before;
    /// the coarsest is `coarsest`.
    levels: Vec<Level>,
    coarsest: Nodes,
    factor: Factor,
}

/// One coarse level above the coarsest: its matrix and its damped Jacobi smoother.
struct Level {
    matrix: Grid,
    /// `ω / A[K, K]`.
    smoother: Vec<f64>,
    /// Jacobi steps before and after the correction from the next level.
    steps: usize,
}

/// Jacobi steps and damping `ω λ̂` on the B-spline grid, whose products are the costliest
/// (their time is that of streaming its band from memory), and on the levels below it
/// (`docs/theory.md` §11, "The coarse hierarchy").
const FIRST_LEVEL_SMOOTHING: (usize, f64) = (1, 1.6);
const LEVEL_SMOOTHING: (usize, f64) = (2, 4.0 / 3.0);

/// The relative diagonal shift of the coarse matrix of a bounded set ([`Grid::regularize`]).
const TIED_SHIFT: f64 = 1e-10;

/// Power iterations behind the damping of a level's smoother.
const POWER_STEPS: usize = 10;

/// Most nodes of a coarsest level (factorised): `4096` in 1D and 2D, `512` in 3D, where the
/// band of a row is `9³` nodes wide.
fn coarsest_nodes(d: usize) -> usize {
    if d == 3 { 512 } else { 4096 }
}

/// Work arrays of one coarse correction.
pub(crate) struct Scratch {
    local: Vec<f64>,
    /// Per level: right-hand side, solution, residual (`nodes × d`).
    b: Vec<Vec<f64>>,
    x: Vec<Vec<f64>>,
    r: Vec<Vec<f64>>,
    rhs: faer::Mat<f64>,
}

impl Coarse {
    /// Builds the B-spline space with cells about `ratio` mean spacings wide, assembles
    /// `Pᵀ K P`, coarsens it by subdivision while the grid has more than
    /// [`coarsest_nodes`] nodes and an even number of nodes per axis, and factorises the
    /// coarsest matrix. `None` when the grid would have fewer than 4 cells on an axis.
    pub(crate) fn build<V: Vector>(
        sys: &System<'_, '_, V>,
        ratio: f64,
    ) -> Result<Option<Self>, CorrectionError> {
        // A bounded set (a region's particles) keeps a coarsest level four times larger: its
        // V-cycle, with the shifted coarse matrices, took 542 iterations where the factorised
        // level took 73 (lattice-clipped disks of 18 000 and 8 000 particles).
        let coarsest = if sys.is_tied() {
            4 * coarsest_nodes(V::DIM)
        } else {
            coarsest_nodes(V::DIM)
        };
        Self::build_to(sys, ratio, coarsest)
    }

    /// [`Coarse::build`] with the coarsest level at most `coarsest` nodes (where the grid
    /// halves).
    pub(crate) fn build_to<V: Vector>(
        sys: &System<'_, '_, V>,
        ratio: f64,
        coarsest: usize,
    ) -> Result<Option<Self>, CorrectionError> {
        let Some(space) = Splines::new(sys.p, ratio) else {
            return Ok(None);
        };
        let mut grid = space.matrix(sys);
        // Nodes no particle reaches (inside a region's holes) are decoupled in every set; the
        // diagonal shift is for bounded sets only (unchanged entries otherwise).
        grid.regularize(if sys.is_tied() { TIED_SHIFT } else { 0.0 });
        let mut levels = Vec::new();
        while grid.nodes > coarsest {
            let Some(next) = grid.coarsen() else {
                break;
            };
            let (diag, bound) = grid.diagonal().ok_or_else(|| {
                CorrectionError::CholeskyFailed(format!(
                    "coarse level {} of the two-level solver ({} B-spline nodes): a diagonal \
                     entry is not positive",
                    levels.len() + 1,
                    grid.nodes
                ))
            })?;
            // Damping c/λ̂ with λ̂ = min(Gershgorin bound, 1.25 × Rayleigh-quotient estimate)
            // and c = 1.6 or 4/3: ω λ_max < 2 unless λ_max exceeds the estimate 1.56-fold
            // (`docs/theory.md` §11, "The coarse hierarchy").
            let (steps, c) = if levels.is_empty() {
                FIRST_LEVEL_SMOOTHING
            } else {
                LEVEL_SMOOTHING
            };
            let estimate = grid.largest_eigenvalue(&diag, POWER_STEPS);
            let omega = c / bound.min(1.25 * estimate);
            let smoother = diag.iter().map(|a| omega / a).collect();
            levels.push(Level {
                matrix: std::mem::replace(&mut grid, next),
                smoother,
                steps,
            });
        }
        let factor = grid.factor().map_err(|e| match e {
            CorrectionError::CholeskyFailed(what) => CorrectionError::CholeskyFailed(format!(
                "coarsest level of the two-level solver ({} B-spline nodes): {what}",
                grid.nodes
            )),
            other => other,
        })?;
        Ok(Some(Self {
            space,
            levels,
            coarsest: grid.grid(),
            factor,
        }))
    }

    /// Work arrays for [`Coarse::correct`].
    pub(crate) fn scratch(&self) -> Scratch {
        let d = self.space.d;
        let per_level = || {
            self.levels
                .iter()
                .map(|l| l.matrix.nodes)
                .chain([self.coarsest.count()])
                .map(|n| vec![0.0; n * d])
                .collect::<Vec<_>>()
        };
        Scratch {
            local: vec![0.0; self.space.nodes * 4usize.pow(d as u32) * d],
            b: per_level(),
            x: per_level(),
            r: per_level(),
            rhs: faer::Mat::zeros(self.coarsest.count(), d),
        }
    }

    /// The node grid of level `l` (`levels.len()` is the coarsest).
    fn grid(&self, l: usize) -> Nodes {
        self.levels
            .get(l)
            .map_or(self.coarsest, |level| level.matrix.grid())
    }

    /// `z += P B Pᵀ r`, with `B` the symmetric V-cycle of the coarse levels: on each level
    /// damped Jacobi steps (one on the B-spline grid, two below), the correction from the next
    /// level, as many steps again; on the coarsest the exact solve (`docs/theory.md` §11, "The coarse hierarchy"). With a single
    /// level, `B = (Pᵀ K P)⁻¹`.
    pub(crate) fn correct(
        &self,
        r: &[f64],
        z: &mut [f64],
        s: &mut Scratch,
    ) -> Result<(), CorrectionError> {
        self.space.restrict(r, &mut s.b[0], &mut s.local);
        self.cycle(s)?;
        self.space.prolong_add(&s.x[0], z);
        Ok(())
    }

    /// `x₀ = B b₀` on the B-spline grid (`s.b[0]`, `s.x[0]`), by the V-cycle of
    /// [`Coarse::correct`].
    fn cycle(&self, s: &mut Scratch) -> Result<(), CorrectionError> {
        let d = self.space.d;
        let last = self.levels.len();
        // Down: smooth from zero, restrict the residual.
        for (l, level) in self.levels.iter().enumerate() {
            let (b, x, res) = (&s.b[l], &mut s.x[l], &mut s.r[l]);
            x.par_chunks_mut(d)
                .zip(b.par_chunks(d))
                .zip(level.smoother.par_iter())
                .with_min_len(CHUNK)
                .for_each(|((x, b), w)| {
                    for q in 0..d {
                        x[q] = w * b[q];
                    }
                });
            for _ in 1..level.steps {
                level.smooth(b, x, res, d);
            }
            level.matrix.apply(x, res, d);
            res.par_iter_mut()
                .zip(b.par_iter())
                .with_min_len(CHUNK)
                .for_each(|(q, b)| *q = b - *q);
            self.grid(l)
                .restrict(&self.grid(l + 1), &s.r[l], &mut s.b[l + 1], d);
        }
        // The coarsest level, exactly (node 0 pinned).
        let nodes = self.coarsest.count();
        for k in 0..nodes {
            for al in 0..d {
                s.rhs[(k, al)] = if k == 0 { 0.0 } else { s.b[last][k * d + al] };
            }
        }
        self.factor.solve_in_place(s.rhs.as_mut())?;
        for k in 0..nodes {
            for al in 0..d {
                s.x[last][k * d + al] = s.rhs[(k, al)];
            }
        }
        // Up: add the correction from below, smooth.
        for (l, level) in self.levels.iter().enumerate().rev() {
            let (upper, lower) = s.x.split_at_mut(l + 1);
            self.grid(l)
                .prolong_add(&self.grid(l + 1), &lower[0], &mut upper[l], d);
            for _ in 0..level.steps {
                level.smooth(&s.b[l], &mut s.x[l], &mut s.r[l], d);
            }
        }
        Ok(())
    }

    /// Coarse levels, the B-spline grid and the coarsest included.
    pub(crate) fn levels(&self) -> usize {
        self.levels.len() + 1
    }

    /// Stored entries of the coarsest factor.
    pub(crate) fn factor_entries(&self) -> usize {
        self.factor.entries()
    }

    /// Heap bytes of the coarse levels.
    pub(crate) fn memory_bytes(&self) -> usize {
        let s = &self.space;
        s.cell.capacity() * 12
            + s.fraction.capacity() * 24
            + (s.bucket_start.capacity() + s.bucket.capacity() / 2) * 8
            + self
                .levels
                .iter()
                .map(|l| l.matrix.bytes() + l.smoother.capacity() * 8)
                .sum::<usize>()
            + self.factor.bytes()
    }
}

impl Level {
    /// One damped Jacobi step `x += ω D⁻¹ (b − A x)`, with `r` as work.
    fn smooth(&self, b: &[f64], x: &mut [f64], r: &mut [f64], d: usize) {
        self.matrix.apply(x, r, d);
        x.par_chunks_mut(d)
            .zip(r.par_chunks(d))
            .zip(b.par_chunks(d))
            .zip(self.smoother.par_iter())
            .with_min_len(CHUNK)
            .for_each(|(((x, r), b), w)| {
                for q in 0..d {
                    x[q] += w * (b[q] - r[q]);
                }
            });
    }
}

/// Damping of the block-Jacobi smoother of the two-level cycle. `xᵀ K x ≤ 2 xᵀ D x` (each
/// pair bracket is a sum of one term per end, and `(a + b)² ≤ 2a² + 2b²`), so
/// `ω λ_max(D⁻¹ K) ≤ 1.6 < 2` and the cycle is symmetric positive definite on any set
/// (`docs/theory.md` §11, "The two-level solver"); 0.8 took the fewest iterations among
/// 0.3 … 0.9 on a jittered 128² set.
const SMOOTHING: f64 = 0.8;

/// The symmetric two-level cycle `z = B r` of [`crate::CorrectionSolver::TwoLevel`]: one damped
/// block-Jacobi step, the coarse correction of the remaining residual, one more damped
/// block-Jacobi step (`docs/theory.md` §11).
pub(crate) struct Cycle {
    residual: Vec<f64>,
}

impl Cycle {
    /// The cycle for `len` multipliers.
    pub(crate) fn new(len: usize) -> Self {
        Self {
            residual: vec![0.0; len],
        }
    }

    /// `z = B r`, given `z = D⁻¹ r` on entry.
    pub(crate) fn apply<V: Vector>(
        &mut self,
        sys: &System<'_, '_, V>,
        coarse: &Coarse,
        scratch: &mut Scratch,
        r: &[f64],
        z: &mut [f64],
    ) -> Result<(), CorrectionError> {
        z.par_iter_mut()
            .with_min_len(CHUNK)
            .for_each(|v| *v *= SMOOTHING);
        self.remaining(sys, r, z);
        coarse.correct(&self.residual, z, scratch)?;
        self.remaining(sys, r, z);
        sys.precondition_to(&self.residual, Some(SMOOTHING), z);
        Ok(())
    }

    /// `residual = r − K z`.
    fn remaining<V: Vector>(&mut self, sys: &System<'_, '_, V>, r: &[f64], z: &[f64]) {
        sys.residual_of(r, z, &mut self.residual);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cg::conjugate_gradient;
    use crate::testing::{dot, pseudo_random, with_random_system};

    #[test]
    fn the_two_level_cycle_is_symmetric_positive_definite() {
        // ⟨B r, s⟩ = ⟨r, B s⟩ to round-off and ⟨B r, r⟩ > 0, for the cycle of the solver on a
        // random set: with the coarse matrix factorised (one coarse level), and with the
        // V-cycle down to a grid of 16 nodes (three levels: 16², 8², 4²).
        cycle_is_spd(24, 4096, 1);
        cycle_is_spd(32, 16, 3);
    }

    fn cycle_is_spd(n: usize, coarsest: usize, levels: usize) {
        with_random_system(n, |sys| {
            let coarse = Coarse::build_to(sys, COARSE_RATIO, coarsest)
                .unwrap()
                .unwrap();
            assert_eq!(coarse.levels(), levels);
            let mut scratch = coarse.scratch();
            let len = sys.p.len() * 6;
            let mut cycle = Cycle::new(len);
            let mut apply = |r: &[f64]| {
                let mut z = vec![0.0; len];
                sys.precondition(r, &mut z);
                cycle.apply(sys, &coarse, &mut scratch, r, &mut z).unwrap();
                z
            };
            // The roughest mode, by power iteration on D⁻¹ K: with a damping past 2/λ_max the
            // smoother amplifies it and ⟨B r, r⟩ turns negative on r = K v.
            let mut v = pseudo_random(len, 99);
            let (mut kv, mut next) = (vec![0.0; len], vec![0.0; len]);
            for _ in 0..40 {
                sys.apply(&v, &mut kv);
                sys.precondition(&kv, &mut next);
                let norm = dot(&next, &next).sqrt();
                v.iter_mut().zip(&next).for_each(|(v, n)| *v = n / norm);
            }
            sys.apply(&v, &mut kv);
            assert!(dot(&apply(&kv), &kv) > 0.0);
            for seed in 0..6 {
                let r = pseudo_random(len, 2 * seed);
                let q = pseudo_random(len, 2 * seed + 1);
                let (br, bq) = (apply(&r), apply(&q));
                let (x1, x2) = (dot(&br, &q), dot(&r, &bq));
                let size = dot(&br, &br).sqrt() * dot(&q, &q).sqrt();
                assert!((x1 - x2).abs() <= 1e-10 * size, "seed {seed}: {x1} vs {x2}");
                assert!(dot(&br, &r) > 0.0, "seed {seed}");
            }
        });
    }

    #[test]
    fn the_v_cycle_contracts_the_error_in_energy() {
        // On the B-spline grid of a random set with three levels (16², 8², 4² nodes): the
        // V-cycle B is symmetric and its error propagation E = I − B A contracts in the energy
        // norm, ‖E x‖_A < ‖x‖_A, on random vectors and on the roughest mode of D⁻¹ A (found by
        // power iteration), which a smoother damped past 2/λ_max amplifies.
        with_random_system(32, |sys| {
            let coarse = Coarse::build_to(sys, COARSE_RATIO, 16).unwrap().unwrap();
            assert_eq!(coarse.levels(), 3);
            let a = &coarse.levels[0].matrix;
            let len = a.nodes * 2;
            let mut s = coarse.scratch();
            let mut apply_b = |b: &[f64]| {
                s.b[0].copy_from_slice(b);
                coarse.cycle(&mut s).unwrap();
                s.x[0].clone()
            };
            let product = |x: &[f64]| {
                let mut y = vec![0.0; len];
                a.apply(x, &mut y, 2);
                y
            };
            let energy = |x: &[f64]| dot(x, &product(x));
            let (diag, _) = a.diagonal().unwrap();
            let mut rough = pseudo_random(len, 7);
            for _ in 0..200 {
                let mut y = product(&rough);
                y.iter_mut()
                    .enumerate()
                    .for_each(|(k, v)| *v /= diag[k / 2]);
                let norm = dot(&y, &y).sqrt();
                rough = y.iter().map(|v| v / norm).collect();
            }
            let mut vectors: Vec<Vec<f64>> = (0..4).map(|k| pseudo_random(len, 20 + k)).collect();
            vectors.push(rough);
            for (k, x) in vectors.iter().enumerate() {
                let bax = apply_b(&product(x));
                let ex: Vec<f64> = x.iter().zip(&bax).map(|(x, b)| x - b).collect();
                let (before, after) = (energy(x), energy(&ex));
                assert!(after < before, "vector {k}: {after:e} ≥ {before:e}");
            }
            let (r, q) = (pseudo_random(len, 40), pseudo_random(len, 41));
            let (br, bq) = (apply_b(&r), apply_b(&q));
            let (x1, x2) = (dot(&br, &q), dot(&r, &bq));
            assert!((x1 - x2).abs() <= 1e-10 * dot(&br, &br).sqrt() * dot(&q, &q).sqrt());
        });
    }

    #[test]
    fn the_conjugate_gradient_ends_where_its_true_residual_stalls() {
        // Asked for 2e-15, below what round-off lets the true residual reach from a cold start
        // on this set (measured: 6.5e-15 on the second right-hand side), the recursive
        // residual still gets there (38 iterations); the true one, checked at each restart,
        // does not. The solve must end (flagged as stalled, for the refinement rounds to go
        // on) instead of restarting until the iteration limit. (At 1e-15 the recursive
        // residual of this set never gets there and the iteration runs to its limit.)
        with_random_system(24, |sys| {
            let coarse = Coarse::build(sys, COARSE_RATIO).unwrap().unwrap();
            let mut scratch = coarse.scratch();
            let mut cycle = Cycle::new(sys.rhs.len());
            let mut lambda = vec![0.0; sys.rhs.len()];
            let outcome = conjugate_gradient(sys, &mut lambda, 2e-15, 5000, &mut |r, z| {
                cycle.apply(sys, &coarse, &mut scratch, r, z)
            })
            .unwrap();
            let iterations = outcome.iterations;
            assert!(outcome.stalled);
            assert!(iterations < 1000, "{iterations} iterations");
            let mut r = vec![0.0; lambda.len()];
            sys.true_residual(&lambda, &mut r);
            let res = sys.residual_norm(&r);
            assert!(res[0].max(res[1]) < 1e-12, "{res:?}");
        });
    }
}
