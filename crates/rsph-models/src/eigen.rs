//! Symmetric eigendecomposition of small dense matrices (p ≤ ~12) by the cyclic Jacobi method.
//!
//! For a symmetric `M = R Λ Rᵀ` (R orthogonal, Λ = diag(λ_k)) this module gives
//! `|M| = R |Λ| Rᵀ`, `M⁺ = R max(Λ, 0) Rᵀ`, `M⁻ = R min(Λ, 0) Rᵀ` and `ρ(M) = max_k |λ_k|`
//! (docs/theory.md §6). It is the fallback of [`crate::Model::normal_flux_abs`] for systems
//! without a closed form; built-in models never call it in the hot loop.
//!
//! Cyclic Jacobi applies plane rotations `Jᵀ A J` that zero one off-diagonal entry at a time,
//! sweeping over all pairs `(p, q)`, `p < q`, until every off-diagonal entry is below
//! `ε ‖M‖_F / 10`. Convergence is quadratic and the result is backward stable: the computed
//! eigenvalues are exact for a matrix within a few ulps of `M` in norm. On stack arrays it is
//! faster than faer's dense solver up to p ≈ 9 (figures in docs/models.md).

use crate::{Mat, State};

/// Upper bound on the number of sweeps (converged matrices stop after 3–7).
const MAX_SWEEPS: usize = 50;

/// The eigendecomposition `M = R Λ Rᵀ` of a symmetric matrix.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SymmetricEigen<const P: usize> {
    /// Eigenvalues `λ_0 ≤ λ_1 ≤ … ≤ λ_{p−1}`.
    pub values: [f64; P],
    /// The orthogonal matrix `R`; column `k` (entries `vectors[·][k]`) is the unit eigenvector
    /// of `λ_k`.
    pub vectors: Mat<P>,
}

impl<const P: usize> SymmetricEigen<P> {
    /// Decomposes the symmetric matrix `m` (only its symmetric part `(m + mᵀ)/2` matters).
    ///
    /// Non-finite entries give non-finite eigenvalues; nothing panics.
    pub fn new(m: &Mat<P>) -> Self {
        let mut a: Mat<P> =
            std::array::from_fn(|r| std::array::from_fn(|c| 0.5 * (m[r][c] + m[c][r])));
        let mut v: Mat<P> =
            std::array::from_fn(|r| std::array::from_fn(|c| if r == c { 1.0 } else { 0.0 }));
        // Entries below `small ≈ ε ‖M‖_F / 10` are negligible: the rotations themselves commit
        // errors of order ε ‖M‖_F, so rotating them away would not improve the result. A sweep
        // skips them, and the iteration stops once every off-diagonal entry is negligible.
        let norm = a.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
        // Exact scaling by the power of two 2^⌊log2 ‖M‖_F⌋ (its exponent bits), so that the
        // scaled norm lies in [1, 2) and the rotations can neither overflow nor underflow.
        let scale = match f64::from_bits(norm.to_bits() & 0x7FF0_0000_0000_0000) {
            s if s > 0.0 && s.is_finite() => s,
            _ => 1.0,
        };
        let inv_scale = 1.0 / scale;
        for x in a.iter_mut().flatten() {
            *x *= inv_scale;
        }
        let small = 0.1 * f64::EPSILON;
        for _ in 0..MAX_SWEEPS {
            let mut done = true;
            for p in 0..P {
                for q in p + 1..P {
                    // NaN counts as not converged, so it propagates to the result.
                    if a[p][q].abs() > small || a[p][q].is_nan() {
                        done = false;
                        rotate(&mut a, &mut v, p, q);
                    }
                }
            }
            if done || norm.is_nan() {
                break;
            }
        }
        let mut values: [f64; P] = std::array::from_fn(|k| a[k][k] * scale);
        // Selection sort of the eigenpairs by increasing eigenvalue (p is tiny).
        for k in 0..P {
            let mut best = k;
            for j in k + 1..P {
                if values[j] < values[best] {
                    best = j;
                }
            }
            if best != k {
                values.swap(k, best);
                for row in v.iter_mut() {
                    row.swap(k, best);
                }
            }
        }
        Self { values, vectors: v }
    }

    /// The unit eigenvector `r_k` of `λ_k`.
    pub fn vector(&self, k: usize) -> State<P> {
        std::array::from_fn(|r| self.vectors[r][k])
    }

    /// `R f(Λ) Rᵀ = Σ_k f(λ_k) r_k r_kᵀ`.
    pub fn map(&self, f: impl Fn(f64) -> f64) -> Mat<P> {
        let fl: [f64; P] = std::array::from_fn(|k| f(self.values[k]));
        let r = &self.vectors;
        std::array::from_fn(|i| {
            std::array::from_fn(|j| (0..P).map(|k| r[i][k] * fl[k] * r[j][k]).sum())
        })
    }

    /// `ρ(M) = max_k |λ_k|`.
    pub fn spectral_radius(&self) -> f64 {
        // NaN is sticky, so a non-finite matrix never yields a finite speed.
        self.values
            .iter()
            .map(|l| l.abs())
            .fold(0.0, |acc, l| if l > acc || l.is_nan() { l } else { acc })
    }
}

/// One Jacobi rotation zeroing `a[p][q]`: `A ← Jᵀ A J`, `V ← V J` with
/// `J = [[c, s], [−s, c]]` in the `(p, q)` plane and `t = s/c` the smaller root of
/// `t² + 2θt − 1 = 0`, `θ = α/β`, `α = a_qq − a_pp`, `β = 2 a_pq`. With `r = √(α² + β²)`:
/// `t = sgn(α) β/(|α| + r)`, `c = (|α| + r)/w`, `s = sgn(α) β/w`, `w = √(2r(r + |α|))`
/// (two square roots and one division on the critical path; `A` is scaled to `‖A‖_F = 1`, so
/// nothing overflows).
#[inline]
fn rotate<const P: usize>(a: &mut Mat<P>, v: &mut Mat<P>, p: usize, q: usize) {
    let apq = a[p][q];
    let alpha = a[q][q] - a[p][p];
    let beta = 2.0 * apq;
    let r = (alpha * alpha + beta * beta).sqrt();
    let sum = alpha.abs() + r;
    let sb = if alpha < 0.0 { -beta } else { beta };
    let inv_w = 1.0 / (2.0 * r * sum).sqrt();
    let (c, s, t) = (sum * inv_w, sb * inv_w, sb / sum);
    for k in 0..P {
        if k != p && k != q {
            let akp = a[k][p];
            let akq = a[k][q];
            let np = c * akp - s * akq;
            let nq = s * akp + c * akq;
            a[k][p] = np;
            a[p][k] = np;
            a[k][q] = nq;
            a[q][k] = nq;
        }
        let vkp = v[k][p];
        let vkq = v[k][q];
        v[k][p] = c * vkp - s * vkq;
        v[k][q] = s * vkp + c * vkq;
    }
    a[p][p] -= t * apq;
    a[q][q] += t * apq;
    a[p][q] = 0.0;
    a[q][p] = 0.0;
}

/// The eigendecomposition of a symmetric matrix (see [`SymmetricEigen::new`]).
pub fn symmetric_eigen<const P: usize>(m: &Mat<P>) -> SymmetricEigen<P> {
    SymmetricEigen::new(m)
}

/// `|M| = R |Λ| Rᵀ = M⁺ − M⁻` of a symmetric matrix.
pub fn abs_matrix<const P: usize>(m: &Mat<P>) -> Mat<P> {
    SymmetricEigen::new(m).map(f64::abs)
}

/// `M⁺ = R max(Λ, 0) Rᵀ`.
pub fn positive_part<const P: usize>(m: &Mat<P>) -> Mat<P> {
    SymmetricEigen::new(m).map(|l| l.max(0.0))
}

/// `M⁻ = R min(Λ, 0) Rᵀ`.
pub fn negative_part<const P: usize>(m: &Mat<P>) -> Mat<P> {
    SymmetricEigen::new(m).map(|l| l.min(0.0))
}

/// The spectral radius `ρ(M) = max_k |λ_k|` of a symmetric matrix.
pub fn spectral_radius<const P: usize>(m: &Mat<P>) -> f64 {
    SymmetricEigen::new(m).spectral_radius()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// splitmix64, enough for reproducible test matrices.
    fn next(state: &mut u64) -> f64 {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    fn random_symmetric<const P: usize>(seed: &mut u64) -> Mat<P> {
        let mut m = [[0.0; P]; P];
        for r in 0..P {
            for c in r..P {
                let x = next(seed);
                m[r][c] = x;
                m[c][r] = x;
            }
        }
        m
    }

    fn check_decomposition<const P: usize>(seed: &mut u64) {
        let m: Mat<P> = random_symmetric(seed);
        let e = SymmetricEigen::new(&m);
        // Reconstruction R Λ Rᵀ = M and orthogonality RᵀR = I, entries of size O(1):
        // a backward-stable method gives errors of a few p·ε ≈ 1e-15; 1e-13 leaves margin.
        let back = e.map(|l| l);
        for r in 0..P {
            for c in 0..P {
                assert!((back[r][c] - m[r][c]).abs() < 1e-13, "P={P} ({r},{c})");
                let dot: f64 = (0..P).map(|k| e.vectors[k][r] * e.vectors[k][c]).sum();
                let id = if r == c { 1.0 } else { 0.0 };
                assert!((dot - id).abs() < 1e-13);
            }
        }
        for k in 1..P {
            assert!(e.values[k - 1] <= e.values[k]);
        }
        // |M|² = M² (independent of the eigenvectors' signs and of the ordering).
        let a = abs_matrix(&m);
        for r in 0..P {
            for c in 0..P {
                let a2: f64 = (0..P).map(|k| a[r][k] * a[k][c]).sum();
                let m2: f64 = (0..P).map(|k| m[r][k] * m[k][c]).sum();
                assert!((a2 - m2).abs() < 1e-12);
            }
        }
        // M⁺ + M⁻ = M.
        let (pp, nn) = (positive_part(&m), negative_part(&m));
        for r in 0..P {
            for c in 0..P {
                assert!((pp[r][c] + nn[r][c] - m[r][c]).abs() < 1e-13);
            }
        }
    }

    #[test]
    fn random_matrices_all_sizes() {
        let mut seed = 12345;
        for _ in 0..50 {
            check_decomposition::<1>(&mut seed);
            check_decomposition::<2>(&mut seed);
            check_decomposition::<3>(&mut seed);
            check_decomposition::<4>(&mut seed);
            check_decomposition::<6>(&mut seed);
            check_decomposition::<9>(&mut seed);
            check_decomposition::<12>(&mut seed);
        }
    }

    #[test]
    fn known_spectrum() {
        // [[2, 1], [1, 2]] has eigenvalues 1 and 3 with eigenvectors (1, ∓1)/√2.
        let e = SymmetricEigen::new(&[[2.0, 1.0], [1.0, 2.0]]);
        assert!((e.values[0] - 1.0).abs() < 1e-15 && (e.values[1] - 3.0).abs() < 1e-15);
        assert!((e.vectors[0][1].abs() - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15);
        // Diagonal, zero and repeated-eigenvalue matrices.
        let d = SymmetricEigen::new(&[[3.0, 0.0, 0.0], [0.0, -5.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_eq!(d.values, [-5.0, 1.0, 3.0]);
        assert_eq!(spectral_radius(&[[0.0; 4]; 4]), 0.0);
        assert_eq!(spectral_radius(&[[2.0, 0.0], [0.0, 2.0]]), 2.0);
    }

    #[test]
    fn non_finite_input_does_not_panic() {
        let e = SymmetricEigen::new(&[[f64::NAN, 1.0], [1.0, 0.0]]);
        assert!(e.values.iter().any(|v| v.is_nan()));
        assert!(!spectral_radius(&[[f64::INFINITY, 0.0], [0.0, 1.0]]).is_finite());
    }
}
