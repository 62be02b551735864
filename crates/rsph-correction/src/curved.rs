//! The constraints of a region with a curved boundary (`docs/theory.md` §13, "Consistent pair
//! coefficients"): the boundary joins the sums as one more neighbour of each particle near it,
//!
//! ```text
//! Σ_j C̃_ij + w_i b_i = 0,        Σ_j C̃_ij ⊗ (x_j − x_i) + w_i N_i = w_i I,
//! ```
//!
//! with the shared boundary vectors `b_i` (`rsph_operators::CurvedBoundary`) and
//! `N_i = 2 Σ_t b_{i,t} ⊗ (p_{i,t} − x_i)` over the tags `t` with closest points `p_{i,t}`: the
//! moment of a neighbour at the mirror point `2 p − x_i`, which is what the bracket with the
//! state reconstructed at `p` adds for linear data. `Σ_i w_i b_i = 0` holds by construction;
//! when no pair crosses a seam of the periodic box the rows are also tied by
//! `Σ_i w_i (I − N_i) = 2 Σ_i w_i b_i ⊗ x_i` and by the second moments
//! `Σ_i w_i [sym_{βγ}((δ − N_i)^{αβ} x^γ_i) − b^α_i x^β_i x^γ_i] = 0` (C̃ is antisymmetric and
//! the null vectors of the system are `λ_i = c + 2 μ·x_i + x_iᵀ A x_i`, `μ_i = μ + A x_i`), which
//! the moments meet only to `O(h²)`: the least change of the `N_i` of the boundary particles
//! of the form `|b_i| (P + Q x_i)` that meets them is added, so that the constraints are
//! compatible ([`BoundaryTargets::adjustment`] reports its size).

use rsph_geometry::{Matrix, Vector};
use rsph_operators::Particles;

/// The boundary's terms in the constraints (module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct BoundaryTargets<V: Vector> {
    pub(crate) zero: Vec<V>,
    pub(crate) first: Vec<V::Matrix>,
    adjustment: f64,
    /// Whether the rows are tied (no pair crosses a seam).
    pub(crate) tied: bool,
}

impl<V: Vector> BoundaryTargets<V> {
    /// The terms of the boundary entries `(i, b_i, p_i)` (one per particle and tag) of the set
    /// `p`.
    pub fn new(p: &Particles<'_, V>, entries: impl IntoIterator<Item = (usize, V, V)>) -> Self {
        let n = p.len();
        let mut zero = vec![V::ZERO; n];
        let mut first = vec![V::Matrix::ZERO; n];
        for (i, b, point) in entries {
            zero[i] += b;
            first[i] += b.outer(p.domain.displacement(point, p.positions[i])) * 2.0;
        }
        let crosses_seam = (0..n).any(|i| {
            let xi = p.positions[i];
            p.neighbors.neighbors(i).iter().any(|&j| {
                let xj = p.positions[j as usize];
                (p.domain.displacement(xj, xi) - (xj - xi)).norm_squared() > 0.0
            })
        });
        let adjustment = if crosses_seam {
            0.0
        } else {
            tie(p, &zero, &mut first)
        };
        Self {
            zero,
            first,
            adjustment,
            tied: !crosses_seam,
        }
    }

    /// `Σ_t b_{i,t}`.
    pub fn zero(&self, i: usize) -> V {
        self.zero[i]
    }

    /// `N_i`, with its share of the compatibility adjustment.
    pub fn first(&self, i: usize) -> V::Matrix {
        self.first[i]
    }

    /// `‖D‖₁ / Σ w_i`: the relative size of the moments' mismatch that was shared among the
    /// boundary particles (0 when a pair crosses a seam and the rows are not tied).
    pub fn adjustment(&self) -> f64 {
        self.adjustment
    }
}

/// Meets the ties of the rows (module documentation) by the least change
/// `N_i^{αβ} += |b_i| Σ_k c^{αβ}_k φ_k(x_i − x̄)`, `φ = (1, x^1, …, x^d)`, `x̄` the centroid;
/// returns `max |change| / max(1, max |N_i|)`.
fn tie<V: Vector>(p: &Particles<'_, V>, zero: &[V], first: &mut [V::Matrix]) -> f64 {
    let d = V::DIM;
    let n = p.len();
    let volume: f64 = p.volumes.iter().sum();
    let centre = p
        .positions
        .iter()
        .zip(p.volumes)
        .fold(V::ZERO, |c, (&x, &w)| c + x * (w / volume));
    let x: Vec<V> = p.positions.iter().map(|&x| x - centre).collect();
    let phi = |i: usize, k: usize| if k == 0 { 1.0 } else { x[i].get(k - 1) };
    // Conditions per α: tie 1 per β, tie 2 per β ≤ γ; unknowns c_{β,k}.
    let pairs: Vec<(usize, usize)> = (0..d).flat_map(|b| (b..d).map(move |g| (b, g))).collect();
    let rows = d + pairs.len();
    let cols = d * (1 + d);
    let mut change = 0.0f64;
    let mut largest = 1.0f64;
    for al in 0..d {
        // Residuals of the ties with the current N.
        let mut rhs = vec![0.0; rows];
        for i in 0..n {
            let w = p.volumes[i];
            for be in 0..d {
                let delta = if al == be { 1.0 } else { 0.0 };
                rhs[be] -=
                    w * (delta - first[i].get(al, be)) - 2.0 * w * zero[i].get(al) * x[i].get(be);
            }
            for (r, &(be, ga)) in pairs.iter().enumerate() {
                let m = |b: usize| (if al == b { 1.0 } else { 0.0 }) - first[i].get(al, b);
                let sym = 0.5 * (m(be) * x[i].get(ga) + m(ga) * x[i].get(be));
                rhs[d + r] -= w * (sym - zero[i].get(al) * x[i].get(be) * x[i].get(ga));
            }
        }
        // The ties' change under N^{αβ}_i += |b_i| φ_k(x_i) c_{β,k}: tie 1 row β gains
        // −Σ w |b| φ_k c_{β,k}; tie 2 row (β, γ) gains −½ Σ w |b| φ_k (c_{β,k} x^γ + c_{γ,k} x^β).
        let mut a = vec![0.0; rows * cols];
        for i in 0..n {
            let s = p.volumes[i] * zero[i].norm();
            if s == 0.0 {
                continue;
            }
            for k in 0..=d {
                for be in 0..d {
                    a[be * cols + be * (1 + d) + k] -= s * phi(i, k);
                }
                for (r, &(be, ga)) in pairs.iter().enumerate() {
                    a[(d + r) * cols + be * (1 + d) + k] -= 0.5 * s * phi(i, k) * x[i].get(ga);
                    a[(d + r) * cols + ga * (1 + d) + k] -= 0.5 * s * phi(i, k) * x[i].get(be);
                }
            }
        }
        // Least-norm c = Aᵀ (A Aᵀ)⁻¹ rhs.
        let mut g = vec![0.0; rows * rows];
        for r in 0..rows {
            for q in 0..rows {
                g[r * rows + q] = (0..cols).map(|c| a[r * cols + c] * a[q * cols + c]).sum();
            }
        }
        let Some(y) = solve_dense(&mut g, rhs, rows) else {
            continue;
        };
        let c: Vec<f64> = (0..cols)
            .map(|col| (0..rows).map(|r| a[r * cols + col] * y[r]).sum())
            .collect();
        for i in 0..n {
            let s = zero[i].norm();
            if s == 0.0 {
                continue;
            }
            for be in 0..d {
                let v: f64 = (0..=d)
                    .map(|k| c[be * (1 + d) + k] * phi(i, k))
                    .sum::<f64>()
                    * s;
                let old = first[i].get(al, be);
                largest = largest.max(old.abs());
                change = change.max(v.abs());
                first[i] = V::Matrix::from_fn(|r, q| {
                    if r == al && q == be {
                        old + v
                    } else {
                        first[i].get(r, q)
                    }
                });
            }
        }
    }
    change / largest
}

/// Solves the symmetric positive definite `g y = b` (`n × n`, row-major) by Gaussian
/// elimination with partial pivoting; `None` when singular.
pub(crate) fn solve_dense(g: &mut [f64], mut b: Vec<f64>, n: usize) -> Option<Vec<f64>> {
    for c in 0..n {
        let piv = (c..n).max_by(|&r, &q| g[r * n + c].abs().total_cmp(&g[q * n + c].abs()))?;
        if !(g[piv * n + c].abs() > 0.0) {
            return None;
        }
        if piv != c {
            for k in 0..n {
                g.swap(c * n + k, piv * n + k);
            }
            b.swap(c, piv);
        }
        for r in c + 1..n {
            let f = g[r * n + c] / g[c * n + c];
            for k in c..n {
                g[r * n + k] -= f * g[c * n + k];
            }
            b[r] -= f * b[c];
        }
    }
    for c in (0..n).rev() {
        let s: f64 = (c + 1..n).map(|k| g[c * n + k] * b[k]).sum();
        b[c] = (b[c] - s) / g[c * n + c];
    }
    Some(b)
}
