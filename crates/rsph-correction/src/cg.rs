//! The block-Jacobi preconditioned conjugate gradient for the multipliers (`docs/theory.md`
//! §11, "Solvers"), the d right-hand sides in one sweep, with an optional coarse correction
//! added to the preconditioner (the two-level solver), restarted from the true residual when
//! the recursive one meets the tolerance.

use crate::CorrectionError;
use crate::system::{CHUNK, System};
use rayon::prelude::*;
use rsph_geometry::Vector;

/// `z += (coarse correction of r)`, added to the block-Jacobi preconditioner of the conjugate
/// gradient (nothing for [`crate::CorrectionSolver::ConjugateGradient`]).
pub(crate) type CoarseCorrection<'a> =
    dyn FnMut(&[f64], &mut [f64]) -> Result<(), CorrectionError> + 'a;

/// How a conjugate gradient ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Outcome {
    /// Iterations done.
    pub(crate) iterations: usize,
    /// Whether the solve ended because its true residual stopped decreasing (the next
    /// refinement round goes on from the recomputed defect).
    pub(crate) stalled: bool,
}

/// Block-Jacobi preconditioned conjugate gradient on `sys` from `lambda`, the d right-hand sides
/// in one sweep, `coarse` added to the preconditioner.
///
/// # Errors
/// [`CorrectionError::CorrectionNotConverged`] at the iteration limit, or when the iteration
/// stagnates without lowering the true residual; the errors of `coarse`.
pub(crate) fn conjugate_gradient<V: Vector>(
    sys: &System<'_, '_, V>,
    lambda: &mut [f64],
    tolerance: f64,
    max_iterations: usize,
    coarse: &mut CoarseCorrection<'_>,
) -> Result<Outcome, CorrectionError> {
    let d = V::DIM;
    let bs = 1 + d;
    let m = d * bs;
    let len = lambda.len();
    let mut r = vec![0.0; len];
    let mut z = vec![0.0; len];
    let mut dir = vec![0.0; len];
    let mut q = vec![0.0; len];
    sys.true_residual(lambda, &mut r);
    let mut res = sys.residual_norm(&r);
    let mut restarted = res;
    let mut iterations = 0;
    let not_converged =
        |iterations: usize, res: [f64; 3]| CorrectionError::CorrectionNotConverged {
            iterations,
            residual: res.into_iter().take(d).fold(0.0, f64::max),
            tolerance,
        };
    // The recursive residual drifts from the true one: when it meets the tolerance the true
    // residual is checked, and the iteration restarted from it if it does not.
    loop {
        let mut done: [bool; 3] = std::array::from_fn(|al| al >= d || res[al] <= tolerance);
        if done.iter().all(|&x| x) {
            return Ok(Outcome {
                iterations,
                stalled: false,
            });
        }
        if iterations >= max_iterations {
            return Err(not_converged(iterations, res));
        }
        sys.project(&mut r);
        sys.precondition(&r, &mut z);
        coarse(&r, &mut z)?;
        sys.project(&mut z);
        dir.copy_from_slice(&z);
        let mut rho = sys.dots(&r, &z);
        let mut stagnated = false;
        while !done.iter().all(|&x| x) && iterations < max_iterations {
            iterations += 1;
            sys.apply(&dir, &mut q);
            let pq = sys.dots(&dir, &q);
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
            let new_res = sys.residual_norm(&r);
            for al in 0..d {
                if !done[al] {
                    res[al] = new_res[al];
                    done[al] = res[al] <= tolerance;
                }
            }
            sys.project(&mut r);
            sys.precondition(&r, &mut z);
            coarse(&r, &mut z)?;
            sys.project(&mut z);
            let rho_new = sys.dots(&r, &z);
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
        sys.true_residual(lambda, &mut r);
        res = sys.residual_norm(&r);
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
            return Ok(Outcome {
                iterations,
                stalled: true,
            });
        }
        restarted = res;
    }
}
