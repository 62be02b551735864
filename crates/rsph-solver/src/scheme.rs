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

use crate::{Limiter, greater, lesser};

/// Particles per rayon task in the particle loops.
pub(crate) const MIN_LEN: usize = 256;

/// Neighbours per block in the pair loops: the pair geometry of a block is computed first, in
/// independent iterations the core can overlap, then its fluxes are summed in neighbour order.
const BLOCK: usize = 8;
// The distances of a block are taken two by two.
const _: () = assert!(BLOCK % 2 == 0);

/// Borrowed geometry of one evaluation of the operator.
#[derive(Clone, Copy)]
pub(crate) struct Frame<'a, V: Vector> {
    pub domain: &'a Domain<V>,
    pub kernel: &'a Kernel,
    pub positions: &'a [V],
    pub volumes: &'a [f64],
    pub neighbors: &'a NeighborList,
    pub renorm: &'a Renormalization<V>,
    /// The consistent pair vectors `Ã_ij` in CSR order (`docs/theory.md` §11), replacing the
    /// paper's `A_ij` when present.
    pub corrected: Option<&'a [V]>,
}

impl<V: Vector> Frame<'_, V> {
    /// The pair vector of directed pair `k = (i, j)` (CSR order) — the renormalized
    /// `A_ij = B_ij ∇ζ^ε(x_i − x_j)`, or `Ã_ij` when corrected — and the minimum-image
    /// displacement `x_i − x_j`; the pair vector is 0 outside the support (pairs kept by a
    /// Verlet skin).
    #[inline(always)]
    fn pair(&self, bi: V::Matrix, xi: V, k: usize, j: usize) -> (V, V) {
        let r = self.domain.displacement(xi, self.positions[j]);
        if let Some(c) = self.corrected {
            return (c[k], r);
        }
        let f = self.kernel.gradient_factor(r.norm());
        ((bi + self.renorm.matrix(j)).mul_vec(r * (0.5 * f)), r)
    }

    /// `x_i − x_j` (minimum image) for a block of neighbours of `i`.
    #[inline(always)]
    fn displacements(&self, xi: V, block: &[u32], r: &mut [V; BLOCK]) {
        // Local copies: the loops keep them in registers.
        let (domain, positions) = (*self.domain, self.positions);
        // Away from the periodic seams the plain difference is the minimum image for every
        // listed pair (no pair is longer than the search radius).
        if domain.is_far_from_seams(xi, self.neighbors.radius()) {
            for (rk, &j) in r.iter_mut().zip(block) {
                *rk = xi - positions[j as usize];
            }
        } else {
            for (rk, &j) in r.iter_mut().zip(block) {
                *rk = domain.displacement(xi, positions[j as usize]);
            }
        }
    }

    /// For a block of at most [`BLOCK`] neighbours of `i`: `r[k] = x_i − x_j` (minimum image)
    /// and `f[k] = F(|r[k]|)`, the kernel factor of `∇ζ^ε(r) = F(|r|) r`, for `j = block[k]`.
    /// Each quantity is computed for the whole block in a loop of its own (displacements,
    /// distances, kernel factors): independent iterations the core overlaps and, for the square
    /// roots and the kernel, vectorises; the kernel family is dispatched once per block.
    #[inline(always)]
    fn kernel_block(&self, xi: V, block: &[u32], r: &mut [V; BLOCK], f: &mut [f64; BLOCK]) {
        let mut dist = [0.0; BLOCK];
        self.displacements(xi, block, r);
        // Two distances at a time, in registers: the square roots then run two per instruction
        // without reading back values just stored one by one.
        for (d, r) in dist.chunks_exact_mut(2).zip(r.chunks_exact(2)) {
            let sq = [r[0].norm_squared(), r[1].norm_squared()];
            d[0] = sq[0].sqrt();
            d[1] = sq[1].sqrt();
        }
        let m = block.len();
        self.kernel.gradient_factors(&dist[..m], &mut f[..m]);
    }

    /// [`Frame::pair`] for a block of neighbours of `i` whose first pair has CSR index
    /// `first`, with the norms `|A_ij|` and `1/|A_ij|`, into `out` (entry `k` for `block[k]`),
    /// computed loop by loop as in [`Frame::kernel_block`]. Bitwise the values of
    /// [`Frame::pair`].
    #[inline(always)]
    fn pairs(&self, bi: V::Matrix, xi: V, first: usize, block: &[u32], out: &mut PairBlock<V>) {
        let PairBlock { a, r, len, inv } = out;
        if let Some(c) = self.corrected {
            self.displacements(xi, block, r);
            for (ak, &ck) in a.iter_mut().zip(&c[first..first + block.len()]) {
                *ak = ck;
            }
        } else {
            // `inv` holds the kernel factors until the last loop.
            self.kernel_block(xi, block, r, inv);
            // One slice length for the positions and the matrices: one index check per
            // neighbour.
            let matrices = &self.renorm.matrices()[..self.positions.len()];
            for (((ak, &rk), &f), &j) in a.iter_mut().zip(r.iter()).zip(inv.iter()).zip(block) {
                // (B_i + B_j)(½ f r): halving is exact, so these are the bits of ½(B_i + B_j) f r.
                *ak = (bi + matrices[j as usize]).mul_vec(rk * (0.5 * f));
            }
        }
        for (l, ak) in len.iter_mut().zip(a.iter()) {
            *l = ak.norm_squared();
        }
        for (l, v) in len.iter_mut().zip(inv.iter_mut()) {
            *l = l.sqrt();
            *v = 1.0 / *l;
        }
    }

    /// The pair midpoint `x_ij = x_j + (x_i − x_j)/2`, wrapped into the box.
    #[inline(always)]
    fn midpoint(&self, j: usize, r: V) -> V {
        self.domain.wrap(self.positions[j] + r * 0.5)
    }
}

/// The geometry of a block of pairs of one particle (stack scratch of [`Frame::pairs`]):
/// `A_ij`, `x_i − x_j`, `|A_ij|` and `1/|A_ij|` (infinite where `A_ij = 0`). Entries past the
/// block's length hold stale values that the norm loops process and the callers never read:
/// loops over the whole fixed-size block vectorise, loops cut to the block's length do not
/// (0.18 against 0.22 s per step in the benchmark of `docs/performance.md`).
struct PairBlock<V: Vector> {
    a: [V; BLOCK],
    r: [V; BLOCK],
    len: [f64; BLOCK],
    inv: [f64; BLOCK],
}

impl<V: Vector> PairBlock<V> {
    #[inline(always)]
    fn new() -> Self {
        Self {
            a: [V::ZERO; BLOCK],
            r: [V::ZERO; BLOCK],
            len: [0.0; BLOCK],
            inv: [0.0; BLOCK],
        }
    }
}

/// `out_i = −R_i + S_i − B0_i u_i` for every particle (the right-hand side of
/// `d/dt u_i` at fixed weights; `docs/theory.md` §5–6).
pub(crate) fn rhs<V: Vector, M: Model<V, P>, S: PairStates<V, P>, const P: usize>(
    frame: &Frame<'_, V>,
    model: &M,
    states: &S,
    t: f64,
    u: &[State<P>],
    out: &mut [State<P>],
) {
    let constant = model.constant_flux();
    // One length for the per-particle slices: one index check per neighbour.
    let n = frame.positions.len();
    let (u, volumes) = (&u[..n], &frame.volumes[..n]);
    out.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        // One scratch block per task: every entry is written before it is read.
        .for_each_init(PairBlock::new, |g, (i, o)| {
            let xi = frame.positions[i];
            let bi = frame.renorm.matrix(i);
            let ui = u[i];
            let mut acc = [0.0; P];
            let first = frame.neighbors.range(i).start;
            for (b, block) in frame.neighbors.neighbors(i).chunks(BLOCK).enumerate() {
                frame.pairs(bi, xi, first + b * BLOCK, block, g);
                let PairBlock { a, r, len, inv } = &*g;
                for ((&a, &r), (&len, (&inv, &j))) in
                    a.iter().zip(r).zip(len.iter().zip(inv.iter().zip(block)))
                {
                    let j = j as usize;
                    if len == 0.0 {
                        continue;
                    }
                    let x = if constant { xi } else { frame.midpoint(j, r) };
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
            for (k, &j) in frame.neighbors.range(i).zip(frame.neighbors.neighbors(i)) {
                let j = j as usize;
                let (a, r) = frame.pair(bi, xi, k, j);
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
                for ((p, m), (k, &j)) in cp
                    .iter_mut()
                    .zip(cm.iter_mut())
                    .zip(frame.neighbors.range(i).zip(frame.neighbors.neighbors(i)))
                {
                    let j = j as usize;
                    let (a, _) = frame.pair(bi, xi, k, j);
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

    /// `out_i = −Σ_j (C⁺ u_i→ij + C⁻ u_j→ij) + S_i − B0_i u_i`, with the states of `states`.
    pub(crate) fn rhs<V: Vector, M: Model<V, P>, S: PairStates<V, P>>(
        &self,
        frame: &Frame<'_, V>,
        model: &M,
        states: &S,
        t: f64,
        u: &[State<P>],
        out: &mut [State<P>],
    ) {
        out.par_iter_mut()
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(i, o)| {
                let ui = u[i];
                let xi = frame.positions[i];
                let mut acc = [0.0; P];
                for (k, &j) in frame.neighbors.range(i).zip(frame.neighbors.neighbors(i)) {
                    let j = j as usize;
                    let r = if S::LINEAR {
                        frame.domain.displacement(xi, frame.positions[j])
                    } else {
                        V::ZERO
                    };
                    let (ul, ur) = states.states(i, j, r, &ui, &u[j]);
                    let (p, m) = (&self.plus[k], &self.minus[k]);
                    for r in 0..P {
                        let mut v = 0.0;
                        for c in 0..P {
                            v += p[r][c] * ul[c] + m[r][c] * ur[c];
                        }
                        acc[r] += v;
                    }
                }
                *o = finish(model, frame.positions[i], t, &ui, acc);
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

/// The MUSCL reconstruction of `docs/theory.md` §10: per particle the renormalized gradient
/// `∇u_i = B_i Σ_j w_j (u_j − u_i) ∇ζ^ε(x_i − x_j)` of every component (Lanson & Vila 2005,
/// eq. (2); exact for linear data) and the room `[u_i − M_i, u_i − m_i]` of the increments,
/// from the smallest and largest value `m_i`, `M_i` among `i` and its neighbours.
pub(crate) struct Slopes<V: Vector, const P: usize> {
    limiter: Limiter,
    bounded: bool,
    /// Per particle, together (one neighbour's data in consecutive bytes).
    slopes: Vec<Slope<V, P>>,
}

/// The reconstruction data of one particle: `∇u_i` per component and the room
/// `[u_i − M_i, u_i − m_i]`, the interval an increment `δ` may take for its reflection
/// `u_i − δ` to stay within `[m_i, M_i]`.
#[derive(Clone, Copy)]
struct Slope<V: Vector, const P: usize> {
    grad: [V; P],
    room: [[f64; 2]; P],
}

impl<V: Vector, const P: usize> Slopes<V, P> {
    pub(crate) fn new(n: usize, limiter: Limiter, bounded: bool) -> Self {
        Self {
            limiter,
            bounded,
            slopes: vec![
                Slope {
                    grad: [V::ZERO; P],
                    room: [[0.0; 2]; P],
                };
                n
            ],
        }
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        self.slopes.capacity() * std::mem::size_of::<Slope<V, P>>()
    }

    /// Gradients and rooms of the states `u` on the geometry of `frame`.
    pub(crate) fn compute(&mut self, frame: &Frame<'_, V>, u: &[State<P>]) {
        self.slopes
            .par_iter_mut()
            .with_min_len(MIN_LEN)
            .enumerate()
            // One scratch block per task: every entry is written before it is read.
            .for_each_init(PairBlock::new, |g, (i, s)| {
                let xi = frame.positions[i];
                let ui = u[i];
                let mut acc = [V::ZERO; P];
                let (mut lo, mut hi) = (ui, ui);
                let volumes = &frame.volumes[..u.len()];
                let neighbors = frame.neighbors.neighbors(i);
                // Neighbour j with the vector `v · f` (without `w_j`), as `v (f w_j)`.
                let mut add = |v: V, f: f64, j: u32| {
                    let j = j as usize;
                    let dz = v * (f * volumes[j]);
                    let uj = u[j];
                    for k in 0..P {
                        acc[k] += dz * (uj[k] - ui[k]);
                        lo[k] = lesser(lo[k], uj[k]);
                        hi[k] = greater(hi[k], uj[k]);
                    }
                };
                if let Some(c) = frame.corrected {
                    // `∇u_i = Σ_j w_j Ã_ij (u_j − u_i)`, exact for linear data by construction.
                    for (&ck, &j) in c[frame.neighbors.range(i)].iter().zip(neighbors) {
                        add(ck, 1.0, j);
                    }
                } else {
                    let PairBlock { r, inv: f, .. } = g;
                    for block in neighbors.chunks(BLOCK) {
                        frame.kernel_block(xi, block, r, f);
                        for ((&rk, &fk), &j) in r.iter().zip(f.iter()).zip(block) {
                            add(rk, fk, j);
                        }
                    }
                }
                let b = frame.renorm.matrix(i);
                for k in 0..P {
                    s.grad[k] = match frame.corrected {
                        Some(_) => acc[k],
                        None => b.mul_vec(acc[k]),
                    };
                    s.room[k] = [ui[k] - hi[k], ui[k] - lo[k]];
                }
            });
    }
}

impl<V: Vector, const P: usize> PairStates<V, P> for Slopes<V, P> {
    const LINEAR: bool = true;
    /// `u_i→ij = u_i + ½ φ((x_j − x_i)·∇u_i, u_j − u_i)` and `u_j→ij` likewise; when bounded,
    /// each increment `δ` is then clipped so that its reflection `u_i − δ` stays within
    /// `[m_i, M_i]` (`docs/theory.md` §10).
    #[inline(always)]
    fn states(
        &self,
        i: usize,
        j: usize,
        r: V,
        ui: &State<P>,
        uj: &State<P>,
    ) -> (State<P>, State<P>) {
        // One predictable branch per pair; the component loop is specialised per limiter.
        match self.limiter {
            Limiter::Unlimited => self.limited(|a, _| 0.5 * a, i, j, r, ui, uj),
            Limiter::Minmod => self.limited(crate::half_minmod, i, j, r, ui, uj),
            Limiter::VanLeer => self.limited(crate::half_van_leer, i, j, r, ui, uj),
            Limiter::Mc => self.limited(crate::half_mc, i, j, r, ui, uj),
        }
    }
}

impl<V: Vector, const P: usize> Slopes<V, P> {
    #[inline(always)]
    fn limited(
        &self,
        half_phi: impl Fn(f64, f64) -> f64,
        i: usize,
        j: usize,
        r: V,
        ui: &State<P>,
        uj: &State<P>,
    ) -> (State<P>, State<P>) {
        let (si, sj) = (&self.slopes[i], &self.slopes[j]);
        let (gi, gj) = (&si.grad, &sj.grad);
        // Side 0 is `i`, side 1 is `j`: φ(slope, jump) for both sides and every component in
        // one flat loop of 2P, which the compiler vectorises (two limiters per instruction).
        let mut slope = [[0.0; P]; 2];
        let mut jump = [[0.0; P]; 2];
        for k in 0..P {
            let d = uj[k] - ui[k];
            slope[0][k] = -gi[k].dot(r);
            slope[1][k] = gj[k].dot(r);
            jump[0][k] = d;
            jump[1][k] = -d;
        }
        let mut delta = [[0.0; P]; 2];
        for ((d, &a), &b) in delta
            .as_flattened_mut()
            .iter_mut()
            .zip(slope.as_flattened())
            .zip(jump.as_flattened())
        {
            *d = half_phi(a, b);
        }
        if self.bounded {
            for (side, room) in [&si.room, &sj.room].into_iter().enumerate() {
                for (d, room) in delta[side].iter_mut().zip(room) {
                    *d = lesser(greater(*d, room[0]), room[1]);
                }
            }
        }
        (
            std::array::from_fn(|k| ui[k] + delta[0][k]),
            std::array::from_fn(|k| uj[k] + delta[1][k]),
        )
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

#[cfg(test)]
mod tests {
    use super::*;
    use rsph_geometry::{DVec2, Distribution};
    use rsph_kernels::KernelKind;
    use rsph_operators::Particles;

    #[test]
    fn linear_data_are_reconstructed_exactly_by_every_limiter() {
        // ∇u_i is exact for linear u (D_h with B_i), so a = (x_j − x_i)·∇u_i equals the jump
        // b = u_j − u_i, every limiter returns a, and both sides reach u(x_ij): the jump the
        // viscosity sees is zero. Closed box, jittered set; pairs of interior particles only
        // (their neighbourhoods surround them, so the local bound is inactive too). Tolerance 1e-12 on
        // values of order 1.
        let domain = Domain::new(DVec2::ZERO, DVec2::ONE, [false, false, false]).unwrap();
        let set = Distribution::Jittered {
            amplitude: 0.3,
            seed: 11,
        }
        .generate(&domain, &[20, 20])
        .unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
        let neighbors =
            NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
        let p = Particles::new(&domain, set.positions(), set.volumes(), &neighbors, &kernel);
        let renorm = Renormalization::compute(&p, Default::default()).unwrap();
        let frame = Frame {
            domain: &domain,
            kernel: &kernel,
            positions: set.positions(),
            volumes: set.volumes(),
            neighbors: &neighbors,
            renorm: &renorm,
            corrected: None,
        };
        let f = |x: DVec2| [0.3 + 2.0 * x.x - 1.5 * x.y, -x.x + 0.25 * x.y];
        let u: Vec<State<2>> = set.positions().iter().map(|&x| f(x)).collect();
        let margin = kernel.support_radius();
        let inside = |x: DVec2| x.min_element() > margin && x.max_element() < 1.0 - margin;
        for limiter in [
            Limiter::Unlimited,
            Limiter::Minmod,
            Limiter::VanLeer,
            Limiter::Mc,
        ] {
            for bounded in [false, true] {
                let mut slopes = Slopes::<DVec2, 2>::new(set.len(), limiter, bounded);
                slopes.compute(&frame, &u);
                let mut pairs = 0;
                for i in (0..set.len()).filter(|&i| inside(set.positions()[i])) {
                    let xi = set.positions()[i];
                    for &j in neighbors.neighbors(i) {
                        let j = j as usize;
                        if !inside(set.positions()[j]) {
                            continue;
                        }
                        let r = domain.displacement(xi, set.positions()[j]);
                        let (ul, ur) = slopes.states(i, j, r, &u[i], &u[j]);
                        let mid = f(set.positions()[j] + r * 0.5);
                        for k in 0..2 {
                            assert!(
                                (ul[k] - mid[k]).abs() < 1e-12 && (ur[k] - mid[k]).abs() < 1e-12,
                                "{limiter}, bounded {bounded}: pair ({i}, {j}) component {k}: \
                                 {} / {} against {}",
                                ul[k],
                                ur[k],
                                mid[k]
                            );
                        }
                        pairs += 1;
                    }
                }
                assert!(pairs > 1000, "{pairs} interior pairs checked");
            }
        }
    }

    #[test]
    fn halved_limiters_are_bitwise_half_the_textbook_formulas() {
        // The hot loops use ½φ directly; compare with φ written as in the literature, on
        // values of both signs and of mixed magnitude, including zeros and a = −b.
        let textbook = |l: Limiter, a: f64, b: f64| -> f64 {
            let minmod = |x: f64, y: f64| {
                if x * y > 0.0 {
                    x.signum() * x.abs().min(y.abs())
                } else {
                    0.0
                }
            };
            match l {
                Limiter::Unlimited => a,
                Limiter::Minmod => minmod(a, b),
                Limiter::VanLeer => {
                    if a * b > 0.0 {
                        2.0 * a * b / (a + b)
                    } else {
                        0.0
                    }
                }
                Limiter::Mc => minmod(minmod(2.0 * a, 2.0 * b), 0.5 * (a + b)),
            }
        };
        let values = [0.0, 1e-9, 0.3, 1.0 / 3.0, 1.0, 2.5, 7.1e3];
        let signed: Vec<f64> = values.iter().flat_map(|&v| [v, -v]).collect();
        for l in [
            Limiter::Unlimited,
            Limiter::Minmod,
            Limiter::VanLeer,
            Limiter::Mc,
        ] {
            let half = |a, b| match l {
                Limiter::Unlimited => 0.5 * a,
                Limiter::Minmod => crate::half_minmod(a, b),
                Limiter::VanLeer => crate::half_van_leer(a, b),
                Limiter::Mc => crate::half_mc(a, b),
            };
            for &a in &signed {
                for &b in &signed {
                    let want = 0.5 * textbook(l, a, b);
                    assert!(
                        half(a, b) == want,
                        "{l}: ({a}, {b}): {} against {want}",
                        half(a, b)
                    );
                    assert!(l.apply(a, b) == 2.0 * want, "{l}: ({a}, {b})");
                }
            }
        }
    }

    #[test]
    fn limiters_match_their_formulas() {
        // Hand values: a = 1, b = 3 (same sign) and a = 1, b = −2 (opposite signs).
        assert_eq!(Limiter::Unlimited.apply(1.0, 3.0), 1.0);
        assert_eq!(Limiter::Minmod.apply(1.0, 3.0), 1.0);
        assert_eq!(Limiter::Minmod.apply(-3.0, -1.0), -1.0);
        assert_eq!(Limiter::VanLeer.apply(1.0, 3.0), 1.5);
        assert_eq!(Limiter::Mc.apply(1.0, 3.0), 2.0);
        assert_eq!(Limiter::Mc.apply(1.0, 1.2), 1.1);
        for l in [Limiter::Minmod, Limiter::VanLeer, Limiter::Mc] {
            assert_eq!(l.apply(1.0, -2.0), 0.0, "{l}");
            assert_eq!(l.apply(0.0, 2.0), 0.0, "{l}");
            // ½ φ never exceeds the jump: the reconstructed state stays between u_i and u_j.
            for (a, b) in [(5.0, 1.0), (0.1, 1.0), (-4.0, -0.5)] {
                assert!(
                    0.5 * l.apply(a, b).abs() <= b.abs() + 1e-15,
                    "{l}: ({a}, {b})"
                );
            }
        }
    }
}
