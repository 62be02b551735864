//! The particle derivatives (Lanson & Vila 2005, eqs. (2)–(4); `docs/theory.md` §3–4), written
//! on the pair loop of [`crate::Pairs`]: the plain SPH derivative `D^{h,ε}`, the renormalized
//! derivative `D_h` with `B_i` (exact for linear functions), the same sum with the scheme's
//! antisymmetric pair vectors, and the adjoint `D*_h`.
//!
//! All are gather-form loops, parallel over particles: particle `i` sums over its own neighbour
//! list in a fixed order, so the result is bitwise the same for any number of threads. They write
//! into a caller-provided output slice and allocate nothing.

use crate::{Field, MIN_LEN, PairBlock, Pairs, Particles};
use rayon::prelude::*;
use rsph_geometry::Vector;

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
        .for_each_init(PairBlock::default, |g, (i, o)| {
            let mut acc = F::zero_grad::<V>();
            p.for_each_kernel_block(i, g, |r, s, js| {
                for ((&rk, &sk), &j) in r.iter().zip(s).zip(js) {
                    let j = j as usize;
                    f[j].accumulate(p.volumes[j], rk * sk, &mut acc);
                }
            });
            *o = acc;
        });
}

/// The renormalized derivative `D_{h,α} f(x_i) = B_i Σ_j w_j (f(x_j) − f(x_i)) ∇ζ^ε(x_i − x_j)`
/// (Lanson & Vila 2005, eq. (2)): exact for linear functions on any set with invertible `E_i`.
/// With stored consistent vectors, `Σ_j w_j (f(x_j) − f(x_i)) Ã_ij`, exact for linear functions
/// by construction (`docs/theory.md` §11). See [`Pairs::gradient_at`].
///
/// # Panics
/// If `f` or `out` do not have one entry per particle.
pub fn derivative<V: Vector, F: Field>(pairs: &Pairs<'_, V>, f: &[F], out: &mut [F::Grad<V>]) {
    check_len(&pairs.particles, f.len(), out.len());
    out.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each_init(PairBlock::default, |g, (i, o)| {
            *o = pairs.gradient_at(i, f, g, |_| {});
        });
}

/// `Σ_j w_j (f(x_j) − f(x_i)) A_ij` with the scheme's antisymmetric pair vectors
/// `A_ij = B_ij ∇ζ^ε(x_i − x_j)`, `B_ij = (B_i + B_j)/2` (or the stored `Ã_ij`): the centred
/// part of the scheme's flux difference (`docs/theory.md` §4).
///
/// # Panics
/// If `f` or `out` do not have one entry per particle.
pub fn pair_derivative<V: Vector, F: Field>(pairs: &Pairs<'_, V>, f: &[F], out: &mut [F::Grad<V>]) {
    pair_sum(pairs, f, out, F::minus);
}

/// The adjoint (transposed) operator `D*_{h,α} f(x_i) = Σ_j w_j (f(x_j) + f(x_i)) A_ij^α`
/// (Lanson & Vila 2005, eq. (4)). With `(φ, ψ)_h = Σ_i w_i φ_i ψ_i`:
/// `(D_h φ, ψ)_h = −(φ, D*_h ψ)_h` for the [`pair_derivative`] `D_h`, and
/// `Σ_i w_i D*_h f(x_i) = 0`.
///
/// # Panics
/// If `f` or `out` do not have one entry per particle.
pub fn adjoint<V: Vector, F: Field>(pairs: &Pairs<'_, V>, f: &[F], out: &mut [F::Grad<V>]) {
    pair_sum(pairs, f, out, F::plus);
}

/// `Σ_j w_j A_ij` for every particle: zero on a lattice, `O(1)` on a jittered set with volumes
/// `h^d` (`docs/theory.md` §4). `D*_h f = D_h f + 2 f_i Σ_j w_j A_ij`.
///
/// # Panics
/// If `out` does not have one entry per particle.
pub fn zero_order_defect<V: Vector>(pairs: &Pairs<'_, V>, out: &mut [V]) {
    let p = &pairs.particles;
    check_len(p, out.len(), out.len());
    out.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each_init(PairBlock::default, |g, (i, o)| {
            let mut acc = V::ZERO;
            pairs.for_each_vector_block(i, g, |blk, js| {
                for (&a, &j) in blk.a.iter().zip(js) {
                    acc += a * p.volumes[j as usize];
                }
            });
            *o = acc;
        });
}

fn pair_sum<V: Vector, F: Field>(
    pairs: &Pairs<'_, V>,
    f: &[F],
    out: &mut [F::Grad<V>],
    combine: fn(F, F) -> F,
) {
    let p = &pairs.particles;
    check_len(p, f.len(), out.len());
    out.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each_init(PairBlock::default, |g, (i, o)| {
            let fi = f[i];
            let mut acc = F::zero_grad::<V>();
            pairs.for_each_vector_block(i, g, |blk, js| {
                for (&a, &j) in blk.a.iter().zip(js) {
                    let j = j as usize;
                    combine(f[j], fi).accumulate(p.volumes[j], a, &mut acc);
                }
            });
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
