//! The particle derivatives: the plain SPH derivative `D^{h,ε}`, the renormalized derivative
//! `D_h` (with `B_i` or with `B_ij`) and its adjoint `D*_h` (Lanson & Vila 2005, eqs. (2)–(4);
//! `docs/theory.md` §3–4).
//!
//! All are gather-form loops, parallel over particles: particle `i` sums over its own neighbour
//! list in a fixed order, so the result is bitwise the same for any number of threads. They write
//! into a caller-provided output slice and allocate nothing.

use crate::{Field, PairGeometry, Particles, Renormalization};
use rayon::prelude::*;
use rsph_geometry::{Matrix, Vector};

/// Particles per rayon task.
const MIN_LEN: usize = 512;

/// Which matrix renormalizes the kernel gradient in [`derivative`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Renormalized {
    /// `A_ij = B_i ∇ζ(x_i − x_j)`: exact for linear functions on any set with invertible `E_i`
    /// (Lanson & Vila 2005, eq. (2)–(3)).
    PerParticle,
    /// `A_ij = B_ij ∇ζ(x_i − x_j)`, `B_ij = (B_i + B_j)/2`: antisymmetric, the form the scheme uses.
    Pair,
}

/// The plain SPH derivative `D^{h,ε}_α f(x_i) = Σ_j w_j f(x_j) ∂α ζ^ε(x_i − x_j)`
/// (Lanson & Vila 2005, §2). Not exact even for constants on a disordered set.
///
/// # Panics
/// If `f` or `out` do not have one entry per particle.
pub fn sph_derivative<V: Vector, F: Field>(p: &Particles<'_, V>, f: &[F], out: &mut [F::Grad<V>]) {
    check_len(p, f.len(), out.len());
    out.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each(|(i, o)| {
            let xi = p.positions[i];
            let mut acc = F::zero_grad::<V>();
            for &j in p.neighbors.neighbors(i) {
                let j = j as usize;
                let r = p.domain.displacement(xi, p.positions[j]);
                f[j].accumulate(p.volumes[j], p.kernel_gradient(i, j, r), &mut acc);
            }
            *o = acc;
        });
}

/// The renormalized derivative `D_{h,α} f(x_i) = Σ_j w_j (f(x_j) − f(x_i)) A_ij^α`
/// (Lanson & Vila 2005, eq. (2)), with `A_ij` from `B_i` or `B_ij` (see [`Renormalized`]),
/// computed from the kernel on the fly.
///
/// # Panics
/// If `f` or `out` do not have one entry per particle, or `b` was computed for another set.
pub fn derivative<V: Vector, F: Field>(
    p: &Particles<'_, V>,
    b: &Renormalization<V>,
    mode: Renormalized,
    f: &[F],
    out: &mut [F::Grad<V>],
) {
    check_len(p, f.len(), out.len());
    assert_eq!(
        b.matrices().len(),
        p.len(),
        "renormalization computed for another particle set"
    );
    out.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each(|(i, o)| {
            let xi = p.positions[i];
            let fi = f[i];
            let mut acc = F::zero_grad::<V>();
            for &j in p.neighbors.neighbors(i) {
                let j = j as usize;
                let r = p.domain.displacement(xi, p.positions[j]);
                let bij = match mode {
                    Renormalized::PerParticle => b.matrix(i),
                    Renormalized::Pair => b.pair_matrix(i, j),
                };
                let a = bij.mul_vec(p.kernel_gradient(i, j, r));
                f[j].minus(fi).accumulate(p.volumes[j], a, &mut acc);
            }
            *o = acc;
        });
}

/// `D_{h,α} f(x_i) = Σ_j w_j (f(x_j) − f(x_i)) A_ij^α` with the stored symmetrised `A_ij` of a
/// [`PairGeometry`] (the same numbers as [`derivative`] with [`Renormalized::Pair`]).
///
/// # Panics
/// If the lengths do not match the particle set.
pub fn pair_derivative<V: Vector, F: Field>(
    p: &Particles<'_, V>,
    g: &PairGeometry<V>,
    f: &[F],
    out: &mut [F::Grad<V>],
) {
    pair_sum(p, g, f, out, F::minus);
}

/// The adjoint (transposed) operator `D*_{h,α} f(x_i) = Σ_j w_j (f(x_j) + f(x_i)) A_ij^α`
/// (Lanson & Vila 2005, eq. (4)). With `(φ, ψ)_h = Σ_i w_i φ_i ψ_i`:
/// `(D_h φ, ψ)_h = −(φ, D*_h ψ)_h` and `Σ_i w_i D*_h f(x_i) = 0`.
///
/// # Panics
/// If the lengths do not match the particle set.
pub fn adjoint<V: Vector, F: Field>(
    p: &Particles<'_, V>,
    g: &PairGeometry<V>,
    f: &[F],
    out: &mut [F::Grad<V>],
) {
    pair_sum(p, g, f, out, F::plus);
}

/// `Σ_j w_j A_ij` for every particle: zero on a lattice, `O(1)` on a jittered set with volumes
/// `h^d` (`docs/theory.md` §4). `D*_h f = D_h f + 2 f_i Σ_j w_j A_ij`.
///
/// # Panics
/// If `out` does not have one entry per particle.
pub fn zero_order_defect<V: Vector>(p: &Particles<'_, V>, g: &PairGeometry<V>, out: &mut [V]) {
    check_len(p, out.len(), out.len());
    assert_eq!(
        g.pair_vectors().len(),
        p.neighbors.num_pairs(),
        "pair geometry computed for another neighbour list"
    );
    let a = g.pair_vectors();
    out.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each(|(i, o)| {
            let mut acc = V::ZERO;
            for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                acc += a[k] * p.volumes[j as usize];
            }
            *o = acc;
        });
}

fn pair_sum<V: Vector, F: Field>(
    p: &Particles<'_, V>,
    g: &PairGeometry<V>,
    f: &[F],
    out: &mut [F::Grad<V>],
    combine: fn(F, F) -> F,
) {
    check_len(p, f.len(), out.len());
    assert_eq!(
        g.pair_vectors().len(),
        p.neighbors.num_pairs(),
        "pair geometry computed for another neighbour list"
    );
    let a = g.pair_vectors();
    out.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each(|(i, o)| {
            let fi = f[i];
            let mut acc = F::zero_grad::<V>();
            let range = p.neighbors.range(i);
            for (k, &j) in range.clone().zip(p.neighbors.neighbors(i)) {
                let j = j as usize;
                combine(f[j], fi).accumulate(p.volumes[j], a[k], &mut acc);
            }
            *o = acc;
        });
}

fn check_len<V: Vector>(p: &Particles<'_, V>, f: usize, out: usize) {
    assert!(
        f == p.len() && out == p.len(),
        "field has {f} values and output {out} slots for {} particles",
        p.len()
    );
}
