//! The stabilised spatial operator of the scheme (Lanson & Vila 2005, eq. (8) with the sign and
//! normalisation of `docs/theory.md` §6): for particle `i`,
//!
//! `R_i = Σ_j w_j |A_ij| [ M_ij (u_i + u_j) − |M_ij| (u_j − u_i) ]`,
//!
//! with `A_ij = B_ij ∇ζ^ε(x_i − x_j)`, `n_ij = A_ij/|A_ij|` and `M_ij = Σα F̃^α(x_ij, t) n_ij^α`.
//! The first term is the centred `D*_h` flux, the second the upwind numerical viscosity. The
//! semi-discrete scheme is `d/dt (w_i u_i) = w_i (−R_i + S_i − B0_i u_i)`.
//!
//! The pair geometry comes from the pair loop of `rsph_operators::Pairs`, recomputed on the fly
//! from `B_i`, `B_j` and the kernel, which keeps the memory at a few hundred bytes per particle
//! and costs less than streaming stored pair vectors (`docs/performance.md`). The loops are
//! gather-form and parallel over particles: each particle sums its own neighbours in a fixed
//! order, so the result does not depend on the thread count.

use rayon::prelude::*;
use rsph_geometry::Vector;
use rsph_models::{Mat, Model, State};
use rsph_operators::{MIN_LEN, PairBlock, Pairs, split_by_particle};

/// `out_i = −R_i + S_i − B0_i u_i` for every particle that `rows` flags, zero for the others
/// (all with `None`; the right-hand side of `d/dt u_i` at fixed weights; `docs/theory.md`
/// §5–6).
pub(crate) fn rhs<V: Vector, M: Model<V, P>, S: PairStates<V, P>, const P: usize>(
    pairs: &Pairs<'_, V>,
    model: &M,
    states: &S,
    t: f64,
    u: &[State<P>],
    (out, rows): (&mut [State<P>], Option<&[bool]>),
) {
    let constant = model.constant_flux();
    let p = &pairs.particles;
    // One length for the per-particle slices: one index check per neighbour.
    let n = p.positions.len();
    let (u, volumes) = (&u[..n], &p.volumes[..n]);
    out.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        // One scratch block per task: every entry is written before it is read.
        .for_each_init(PairBlock::default, |g, (i, o)| {
            if skipped(rows, i) {
                *o = [0.0; P];
                return;
            }
            let xi = p.positions[i];
            let ui = u[i];
            let mut acc = [0.0; P];
            for (first, js) in pairs.blocks(i) {
                pairs.block(i, first, js, g);
                let PairBlock { a, r, len, inv } = &*g;
                for ((&a, &r), (&len, (&inv, &j))) in
                    a.iter().zip(r).zip(len.iter().zip(inv.iter().zip(js)))
                {
                    let j = j as usize;
                    if len == 0.0 {
                        continue;
                    }
                    let x = if constant { xi } else { pairs.midpoint(j, r) };
                    let (ul, ur) = states.states(i, j, r, &ui, &u[j]);
                    let sum: State<P> = std::array::from_fn(|k| ul[k] + ur[k]);
                    let jump: State<P> = std::array::from_fn(|k| ur[k] - ul[k]);
                    let flux = model.pair_flux(x, t, a, len, inv, &sum, &jump);
                    let w = volumes[j];
                    for k in 0..P {
                        acc[k] += w * flux[k];
                    }
                }
            }
            *o = finish(model, xi, t, &ui, acc);
        });
}

/// Whether particle `i` is left out of a pass over the particles `rows` flags (none with
/// `None`).
#[inline]
pub(crate) fn skipped(rows: Option<&[bool]>, i: usize) -> bool {
    rows.is_some_and(|r| !r[i])
}

/// For the CFL condition (Lanson & Vila 2005, eq. (9); `docs/theory.md` §7): per particle
/// `1/Δx_i = Σ_l w_l |A_il|` and the largest `ρ(M_il)` over its pairs, plus `extra(i)` (the
/// boundary's share, `docs/theory.md` §12). Returns
/// `(min_i Δx_i, max_il ρ(M_il))` over the particles `rows` flags (all with `None`);
/// `Δx = ∞` for a particle without interacting neighbours.
pub(crate) fn cfl_quantities<V: Vector, M: Model<V, P>, const P: usize>(
    pairs: &Pairs<'_, V>,
    model: &M,
    t: f64,
    rows: Option<&[bool]>,
    extra: impl Fn(usize) -> (f64, f64) + Sync,
) -> (f64, f64) {
    let constant = model.constant_flux();
    let p = &pairs.particles;
    let per: Vec<(f64, f64)> = (0..p.positions.len())
        .into_par_iter()
        .with_min_len(MIN_LEN)
        .map_init(PairBlock::default, |g, i| {
            let xi = p.positions[i];
            let (mut inv_dx, mut speed) = (0.0f64, 0.0f64);
            pairs.for_each_block(i, g, |blk, js| {
                for k in 0..js.len() {
                    let (len, j) = (blk.len[k], js[k] as usize);
                    if len == 0.0 {
                        continue;
                    }
                    inv_dx += p.volumes[j] * len;
                    let x = if constant {
                        xi
                    } else {
                        pairs.midpoint(j, blk.r[k])
                    };
                    speed = speed.max(model.max_speed(x, t, blk.a[k] * blk.inv[k]));
                }
            });
            let (more, fastest) = extra(i);
            (inv_dx + more, speed.max(fastest))
        })
        .collect();
    per.iter()
        .enumerate()
        .filter(|&(i, _)| rows.is_none_or(|r| r[i]))
        .fold((f64::INFINITY, 0.0f64), |(dx, sp), (_, &(inv, s))| {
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
        pairs: &Pairs<'_, V>,
        model: &M,
        t: f64,
    ) -> Self {
        let p = &pairs.particles;
        let n = p.neighbors.num_pairs();
        let mut plus = vec![[[0.0; P]; P]; n];
        let mut minus = vec![[[0.0; P]; P]; n];
        split_by_particle(p.neighbors, &mut plus)
            .into_par_iter()
            .zip(split_by_particle(p.neighbors, &mut minus))
            .for_each_init(PairBlock::default, |g, ((range, cp), (_, cm))| {
                let mut k = 0;
                for i in range {
                    let xi = p.positions[i];
                    pairs.for_each_block(i, g, |blk, js| {
                        for b in 0..js.len() {
                            let (len, j) = (blk.len[b], js[b] as usize);
                            if len != 0.0 {
                                let mm = model.normal_matrix(xi, t, blk.a[b] * blk.inv[b]);
                                let abs = rsph_models::eigen::abs_matrix(&mm);
                                let s = p.volumes[j] * len;
                                for r in 0..P {
                                    for c in 0..P {
                                        cp[k][r][c] = s * (mm[r][c] + abs[r][c]);
                                        cm[k][r][c] = s * (mm[r][c] - abs[r][c]);
                                    }
                                }
                            }
                            k += 1;
                        }
                    });
                }
            });
        Self { plus, minus }
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        (self.plus.capacity() + self.minus.capacity()) * std::mem::size_of::<Mat<P>>()
    }

    /// `out_i = −Σ_j (C⁺ u_i→ij + C⁻ u_j→ij) + S_i − B0_i u_i`, with the states of `states`,
    /// for the particles `rows` flags (zero for the others).
    pub(crate) fn rhs<V: Vector, M: Model<V, P>, S: PairStates<V, P>>(
        &self,
        pairs: &Pairs<'_, V>,
        model: &M,
        states: &S,
        t: f64,
        u: &[State<P>],
        (out, rows): (&mut [State<P>], Option<&[bool]>),
    ) {
        let p = &pairs.particles;
        out.par_iter_mut()
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(i, o)| {
                if skipped(rows, i) {
                    *o = [0.0; P];
                    return;
                }
                let ui = u[i];
                let xi = p.positions[i];
                let mut acc = [0.0; P];
                for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                    let j = j as usize;
                    let r = if S::LINEAR {
                        p.domain.displacement(xi, p.positions[j])
                    } else {
                        V::ZERO
                    };
                    let (ul, ur) = states.states(i, j, r, &ui, &u[j]);
                    let (cp, cm) = (&self.plus[k], &self.minus[k]);
                    for r in 0..P {
                        let mut v = 0.0;
                        for c in 0..P {
                            v += cp[r][c] * ul[c] + cm[r][c] * ur[c];
                        }
                        acc[r] += v;
                    }
                }
                *o = finish(model, xi, t, &ui, acc);
            });
    }
}

/// The two states a pair flux is evaluated on: `u_i→ij` on the side of `i` and `u_j→ij` on the
/// side of `j`, for the pair `(i, j)` with minimum-image displacement `r = x_i − x_j`
/// (`docs/theory.md` §6 and §10). The pair flux stays antisymmetric because the states of
/// `(j, i)` are those of `(i, j)` swapped.
pub(crate) trait PairStates<V: Vector, const P: usize>: Sync {
    /// Whether the states depend on `r` (otherwise callers may pass `V::ZERO`).
    const LINEAR: bool;
    /// `(u_i→ij, u_j→ij)`.
    fn states(
        &self,
        i: usize,
        j: usize,
        r: V,
        ui: &State<P>,
        uj: &State<P>,
    ) -> (State<P>, State<P>);
}

/// The paper's states: `u_i→ij = u_i`, `u_j→ij = u_j`.
pub(crate) struct Constant;

impl<V: Vector, const P: usize> PairStates<V, P> for Constant {
    const LINEAR: bool = false;
    #[inline(always)]
    fn states(
        &self,
        _i: usize,
        _j: usize,
        _r: V,
        ui: &State<P>,
        uj: &State<P>,
    ) -> (State<P>, State<P>) {
        (*ui, *uj)
    }
}

/// `−acc + S_i − B0_i u_i`.
#[inline]
pub(crate) fn finish<V: Vector, M: Model<V, P>, const P: usize>(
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
