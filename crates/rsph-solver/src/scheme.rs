//! The stabilised spatial operator of the scheme (Lanson & Vila 2005, eq. (8) with the sign and
//! normalisation of `docs/theory.md` §6): for particle `i`,
//!
//! `R_i = Σ_j w_j |A_ij| [ M_ij (u_i + u_j) − |M_ij| (u_j − u_i) ]`,
//!
//! with `A_ij = B_ij ∇ζ^ε(x_i − x_j)`, `n_ij = A_ij/|A_ij|` and `M_ij = Σα F̃^α(x_ij, t) n_ij^α`.
//! The first term is the centred `D*_h` flux, the second the upwind numerical viscosity. The
//! semi-discrete scheme is `d/dt (w_i u_i) = w_i (−R_i + S_i − B0_i u_i)`.
//!
//! The pair quantities are recomputed on the fly from `B_i`, `B_j` and the kernel, which keeps the
//! memory at a few hundred bytes per particle and costs less than streaming stored pair vectors
//! (`docs/performance.md`). The loop is gather-form and parallel over particles: each particle
//! sums its own neighbours in a fixed order, so the result does not depend on the thread count.

use rayon::prelude::*;
use rsph_geometry::{Domain, Matrix, NeighborList, Vector};
use rsph_kernels::Kernel;
use rsph_models::{Mat, Model, State};
use rsph_operators::Renormalization;

/// Particles per rayon task in the particle loops.
pub(crate) const MIN_LEN: usize = 256;

/// Borrowed geometry of one evaluation of the operator.
#[derive(Clone, Copy)]
pub(crate) struct Frame<'a, V: Vector> {
    pub domain: &'a Domain<V>,
    pub kernel: &'a Kernel,
    pub positions: &'a [V],
    pub volumes: &'a [f64],
    pub neighbors: &'a NeighborList,
    pub renorm: &'a Renormalization<V>,
}

impl<V: Vector> Frame<'_, V> {
    /// The renormalized pair vector `A_ij = B_ij ∇ζ^ε(x_i − x_j)` and the minimum-image
    /// displacement `x_i − x_j`; `A_ij = 0` outside the support (pairs kept by a Verlet skin).
    #[inline(always)]
    fn pair(&self, bi: V::Matrix, xi: V, j: usize) -> (V, V) {
        let r = self.domain.displacement(xi, self.positions[j]);
        let g = self.kernel.gradient(r, r.norm());
        (((bi + self.renorm.matrix(j)) * 0.5).mul_vec(g), r)
    }

    /// The pair midpoint `x_ij = x_j + (x_i − x_j)/2`, wrapped into the box.
    #[inline(always)]
    fn midpoint(&self, j: usize, r: V) -> V {
        self.domain.wrap(self.positions[j] + r * 0.5)
    }
}

/// `out_i = −R_i + S_i − B0_i u_i` for every particle (the right-hand side of
/// `d/dt u_i` at fixed weights; `docs/theory.md` §5–6).
pub(crate) fn rhs<V: Vector, M: Model<V, P>, const P: usize>(
    frame: &Frame<'_, V>,
    model: &M,
    t: f64,
    u: &[State<P>],
    out: &mut [State<P>],
) {
    let constant = model.constant_flux();
    out.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each(|(i, o)| {
            let xi = frame.positions[i];
            let bi = frame.renorm.matrix(i);
            let ui = u[i];
            let mut acc = [0.0; P];
            for &j in frame.neighbors.neighbors(i) {
                let j = j as usize;
                let (a, r) = frame.pair(bi, xi, j);
                let len = a.norm();
                if len == 0.0 {
                    continue;
                }
                let n = a * (1.0 / len);
                let x = if constant { xi } else { frame.midpoint(j, r) };
                let uj = u[j];
                let sum: State<P> = std::array::from_fn(|k| ui[k] + uj[k]);
                let jump: State<P> = std::array::from_fn(|k| uj[k] - ui[k]);
                let centred = model.normal_flux(x, t, n, &sum);
                let viscous = model.normal_flux_abs(x, t, n, &jump);
                let s = frame.volumes[j] * len;
                for k in 0..P {
                    acc[k] += s * (centred[k] - viscous[k]);
                }
            }
            *o = finish(model, xi, t, &ui, acc);
        });
}

/// For the CFL condition (Lanson & Vila 2005, eq. (9); `docs/theory.md` §7): per particle
/// `1/Δx_i = Σ_l w_l |A_il|` and the largest `ρ(M_il)` over its pairs. Returns
/// `(min_i Δx_i, max_il ρ(M_il))`; `Δx = ∞` for a particle without interacting neighbours.
pub(crate) fn cfl_quantities<V: Vector, M: Model<V, P>, const P: usize>(
    frame: &Frame<'_, V>,
    model: &M,
    t: f64,
) -> (f64, f64) {
    let constant = model.constant_flux();
    let per: Vec<(f64, f64)> = (0..frame.positions.len())
        .into_par_iter()
        .with_min_len(MIN_LEN)
        .map(|i| {
            let xi = frame.positions[i];
            let bi = frame.renorm.matrix(i);
            let (mut inv_dx, mut speed) = (0.0f64, 0.0f64);
            for &j in frame.neighbors.neighbors(i) {
                let j = j as usize;
                let (a, r) = frame.pair(bi, xi, j);
                let len = a.norm();
                if len == 0.0 {
                    continue;
                }
                inv_dx += frame.volumes[j] * len;
                let x = if constant { xi } else { frame.midpoint(j, r) };
                speed = speed.max(model.max_speed(x, t, a * (1.0 / len)));
            }
            (inv_dx, speed)
        })
        .collect();
    per.iter()
        .fold((f64::INFINITY, 0.0f64), |(dx, sp), &(inv, s)| {
            (if inv > 0.0 { dx.min(1.0 / inv) } else { dx }, sp.max(s))
        })
}

/// Per-pair matrices for models whose `|M|` needs a numerical eigendecomposition (general
/// systems), when the coefficients are constant and the particles fixed: for directed pair `k`
/// = `(i, j)`, `C⁺_k = 2 w_j |A_ij| M⁺(n_ij)` and `C⁻_k = 2 w_j |A_ij| M⁻(n_ij)`, so that
/// `R_i = Σ_j (C⁺_k u_i + C⁻_k u_j)` (the bracket of `docs/theory.md` §6 written as
/// `2 (M⁺ u_i + M⁻ u_j)`). Memory: `16 P²` bytes per directed pair.
pub(crate) struct PairCache<const P: usize> {
    plus: Vec<Mat<P>>,
    minus: Vec<Mat<P>>,
}

impl<const P: usize> PairCache<P> {
    pub(crate) fn build<V: Vector, M: Model<V, P>>(
        frame: &Frame<'_, V>,
        model: &M,
        t: f64,
    ) -> Self {
        let pairs = frame.neighbors.num_pairs();
        let mut plus = vec![[[0.0; P]; P]; pairs];
        let mut minus = vec![[[0.0; P]; P]; pairs];
        let offsets = frame.neighbors.offsets();
        let mut rest_p = plus.as_mut_slice();
        let mut rest_m = minus.as_mut_slice();
        let mut parts = Vec::with_capacity(frame.positions.len());
        for i in 0..frame.positions.len() {
            let len = offsets[i + 1] - offsets[i];
            let (hp, tp) = rest_p.split_at_mut(len);
            let (hm, tm) = rest_m.split_at_mut(len);
            parts.push((i, hp, hm));
            (rest_p, rest_m) = (tp, tm);
        }
        parts
            .into_par_iter()
            .with_min_len(MIN_LEN)
            .for_each(|(i, cp, cm)| {
                let xi = frame.positions[i];
                let bi = frame.renorm.matrix(i);
                for ((p, m), &j) in cp
                    .iter_mut()
                    .zip(cm.iter_mut())
                    .zip(frame.neighbors.neighbors(i))
                {
                    let j = j as usize;
                    let (a, _) = frame.pair(bi, xi, j);
                    let len = a.norm();
                    if len == 0.0 {
                        continue;
                    }
                    let n = a * (1.0 / len);
                    let mm = model.normal_matrix(xi, t, n);
                    let abs = rsph_models::eigen::abs_matrix(&mm);
                    let s = frame.volumes[j] * len;
                    for r in 0..P {
                        for c in 0..P {
                            p[r][c] = s * (mm[r][c] + abs[r][c]);
                            m[r][c] = s * (mm[r][c] - abs[r][c]);
                        }
                    }
                }
            });
        Self { plus, minus }
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        (self.plus.capacity() + self.minus.capacity()) * std::mem::size_of::<Mat<P>>()
    }

    /// `out_i = −Σ_j (C⁺ u_i + C⁻ u_j) + S_i − B0_i u_i`.
    pub(crate) fn rhs<V: Vector, M: Model<V, P>>(
        &self,
        frame: &Frame<'_, V>,
        model: &M,
        t: f64,
        u: &[State<P>],
        out: &mut [State<P>],
    ) {
        out.par_iter_mut()
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(i, o)| {
                let ui = u[i];
                let mut acc = [0.0; P];
                for (k, &j) in frame.neighbors.range(i).zip(frame.neighbors.neighbors(i)) {
                    let uj = u[j as usize];
                    let (p, m) = (&self.plus[k], &self.minus[k]);
                    for r in 0..P {
                        let mut v = 0.0;
                        for c in 0..P {
                            v += p[r][c] * ui[c] + m[r][c] * uj[c];
                        }
                        acc[r] += v;
                    }
                }
                *o = finish(model, frame.positions[i], t, &ui, acc);
            });
    }
}

/// `−acc + S_i − B0_i u_i`.
#[inline]
fn finish<V: Vector, M: Model<V, P>, const P: usize>(
    model: &M,
    xi: V,
    t: f64,
    ui: &State<P>,
    acc: State<P>,
) -> State<P> {
    let mut v: State<P> = std::array::from_fn(|k| -acc[k]);
    if let Some(src) = model.source(xi, t) {
        for k in 0..P {
            v[k] += src[k];
        }
    }
    if let Some(b0u) = model.damping(xi, t, ui) {
        for k in 0..P {
            v[k] -= b0u[k];
        }
    }
    v
}
