//! The pair geometry of fixed particles, computed once and stored per undirected pair, and the
//! pair loop that evaluates each undirected pair's flux once (`docs/performance.md`, "Time to
//! accuracy").
//!
//! For fixed particles and constant coefficients nothing of a pair but the states changes
//! between steps: `r_ij = x_i − x_j`, the kernel factor `F_ij` of `∇ζ^ε(r_ij) = F_ij r_ij`, the
//! pair vector `A_ij = B_ij ∇ζ^ε(r_ij)` (Lanson & Vila 2005, eq. (4); or the consistent `Ã_ij`
//! of `docs/theory.md` §11), `|A_ij|` and `1/|A_ij|`. All of them are antisymmetric or symmetric
//! in `(i, j)`: `r_ji = −r_ij` and `A_ji = −A_ij` (`B_ij` is symmetric, `∇ζ` odd), `F`, `|A|`
//! and `1/|A|` are even. So is the pair flux: with `s`, `d` the sum and the jump of the two
//! states, the pair `(j, i)` has the states of `(i, j)` swapped (`docs/theory.md` §6, §10), the
//! same `s`, the jump `−d`, and `G_ji = |A| [M(−n) s − |M(−n)| (−d)] = −G_ij`. In IEEE
//! arithmetic every one of these sign changes is exact (negation commutes with rounding to
//! nearest), so `G_ji` is bitwise `−G_ij`.
//!
//! The right-hand side is then two passes: the flux `G_ij` of every undirected pair `i < j`,
//! each written by exactly one task, and for every particle the sum `Σ_j w_j (±G_ij)` over its
//! neighbours in the order of its list. Both passes are gather form: the result is bitwise
//! that of the per-particle loop of `scheme::rhs` and independent of the thread count.
//!
//! The sums read per directed pair what they need in the order of the list: the index of the
//! undirected pair, `±w_j`, and with MUSCL the vector of the gradient's term, `r_ij F_ij w_j`
//! (or `Ã_ij w_j`), each formed once by the same operations as the per-pair loop.
//!
//! Memory (2D, `P` components): 8 B of indices, 16 B of `A_ij`, 16 B of `|A_ij|, 1/|A_ij|` and
//! `8P` B of flux per undirected pair, and 12 B per directed pair; with the MUSCL
//! reconstruction 16 B of `r_ij` more per undirected pair and 16 B per directed pair. For 2D
//! acoustics that is 352 B per particle with 8 neighbours (MUSCL: 544 B) and 1188 B with 27.

use crate::muscl::{Slopes, greater, lesser};
use crate::scheme::{PairStates, finish, skipped};
use rayon::prelude::*;
use rsph_geometry::{Matrix, Vector};
use rsph_models::{Model, State};
use rsph_operators::{Field, MIN_LEN, PairBlock, Pairs};

/// The top bit of a directed entry: the pair is `(j, i)` of the stored `(i, j)`, `i < j`.
const SWAPPED: u32 = 1 << 31;

/// Undirected pairs per rayon task of the flux pass.
const PAIR_CHUNK: usize = 2048;

/// Particles per rayon task of the build.
const BUILD_CHUNK: usize = 1024;

/// The stored geometry of every undirected pair of a fixed particle set.
pub(crate) struct FixedPairs<V: Vector, const P: usize> {
    /// Per directed pair, in the CSR order of the neighbour list: the index of its undirected
    /// pair, with [`SWAPPED`] set when it is `(j, i)` of the stored `(i, j)`.
    dir: Vec<u32>,
    /// `(i, j)`, `i < j`, in the CSR order of `i`.
    ij: Vec<[u32; 2]>,
    /// `A_ij`.
    a: Vec<V>,
    /// `|A_ij|`, `1/|A_ij|`.
    len_inv: Vec<[f64; 2]>,
    /// `r_ij = x_i − x_j` (MUSCL only).
    r: Vec<V>,
    /// Per directed pair, in the CSR order: `±w_j`, the sign of its entry of `dir` times the
    /// neighbour's volume (`w_j (±G) = (±w_j) G` bitwise: negation is exact).
    signed_volume: Vec<f64>,
    /// Per directed pair (MUSCL only): the vector `c_ij` of the gradient's term
    /// `(u_j − u_i) ⊗ c_ij`, i.e. `r_ij (F_ij w_j)` with the paper's vectors (the renormalized
    /// gradient, Lanson & Vila 2005, eq. (2), before its matrix `B_i`) or `A_ij (1 w_j)` with
    /// stored ones, as `Slopes::compute` forms it.
    grad_weight: Vec<V>,
    /// The flux `G_ij` of each undirected pair (a scratch of the right-hand side).
    flux: Vec<State<P>>,
}

/// What one task of the build produces.
type Part<V> = (Vec<[u32; 2]>, Vec<V>, Vec<[f64; 2]>, Vec<V>, Vec<f64>);

impl<V: Vector, const P: usize> FixedPairs<V, P> {
    /// The geometry of the pairs of `pairs`, with `r_ij` and `F_ij` when `muscl`. `None` when
    /// the neighbour lists are not symmetric (the loop then stays per directed pair) or hold
    /// 2³¹ undirected pairs or more.
    pub(crate) fn build(pairs: &Pairs<'_, V>, muscl: bool) -> Option<Self> {
        let p = &pairs.particles;
        let nb = p.neighbors;
        let n = nb.len();
        let upper: Vec<usize> = (0..n)
            .into_par_iter()
            .with_min_len(MIN_LEN)
            .map(|i| nb.neighbors(i).iter().filter(|&&j| j as usize > i).count())
            .collect();
        let mut start = Vec::with_capacity(n + 1);
        start.push(0usize);
        for c in &upper {
            start.push(start.last().copied().unwrap_or(0) + c);
        }
        let m = start[n];
        if m >= SWAPPED as usize {
            return None;
        }
        let mut dir = vec![0u32; nb.num_pairs()];
        let symmetric = rsph_operators::split_by_particle(nb, &mut dir)
            .into_par_iter()
            .all(|(range, d)| {
                let mut k = 0;
                for i in range {
                    let mut rank = 0;
                    for &j in nb.neighbors(i) {
                        let j = j as usize;
                        if j > i {
                            d[k] = (start[i] + rank) as u32;
                            rank += 1;
                        } else {
                            // The rank of i among the neighbours of j above j.
                            let mut r = 0;
                            let mut found = false;
                            for &l in nb.neighbors(j) {
                                let l = l as usize;
                                if l == i {
                                    found = true;
                                    break;
                                }
                                r += usize::from(l > j);
                            }
                            if !found {
                                return false;
                            }
                            d[k] = (start[j] + r) as u32 | SWAPPED;
                        }
                        k += 1;
                    }
                }
                true
            });
        if !symmetric {
            return None;
        }
        let paper = pairs.renormalization().is_some();
        let chunks: Vec<usize> = (0..n).step_by(BUILD_CHUNK).collect();
        let parts: Vec<Part<V>> = chunks
            .par_iter()
            .map_init(PairBlock::default, |g, &first| {
                let range = first..(first + BUILD_CHUNK).min(n);
                let cap = start[range.end] - start[range.start];
                let mut part: Part<V> = (
                    Vec::with_capacity(cap),
                    Vec::with_capacity(cap),
                    Vec::with_capacity(cap),
                    Vec::new(),
                    Vec::new(),
                );
                for i in range {
                    // The geometry exactly as the per-directed-pair loop computes it.
                    pairs.for_each_block(i, g, |blk, js| {
                        for b in 0..js.len() {
                            let j = js[b];
                            if j as usize > i {
                                part.0.push([i as u32, j]);
                                part.1.push(blk.a[b]);
                                part.2.push([blk.len[b], blk.inv[b]]);
                                if muscl {
                                    part.3.push(blk.r[b]);
                                }
                            }
                        }
                    });
                    if muscl && paper {
                        p.for_each_kernel_block(i, g, |_, f, js| {
                            for b in 0..js.len() {
                                if js[b] as usize > i {
                                    part.4.push(f[b]);
                                }
                            }
                        });
                    }
                }
                part
            })
            .collect();
        let mut out = Self {
            dir,
            ij: Vec::with_capacity(m),
            a: Vec::with_capacity(m),
            len_inv: Vec::with_capacity(m),
            r: Vec::with_capacity(if muscl { m } else { 0 }),
            signed_volume: Vec::new(),
            grad_weight: Vec::new(),
            flux: vec![[0.0; P]; m],
        };
        let mut f = Vec::with_capacity(if muscl && paper { m } else { 0 });
        for (ij, a, li, r, fp) in parts {
            out.ij.extend(ij);
            out.a.extend(a);
            out.len_inv.extend(li);
            out.r.extend(r);
            f.extend(fp);
        }
        // Each directed entry depends on its own (flag, j) only.
        let (volumes, dir, js) = (p.volumes, &out.dir, nb.indices());
        out.signed_volume = (dir.par_iter().zip(js))
            .map(|(&d, &j)| {
                let w = volumes[j as usize];
                if d & SWAPPED != 0 { -w } else { w }
            })
            .collect();
        if muscl {
            let (r, a) = (&out.r, &out.a);
            out.grad_weight = (dir.par_iter().zip(js))
                .map(|(&d, &j)| {
                    let e = (d & !SWAPPED) as usize;
                    let (v, s) = if paper { (r[e], f[e]) } else { (a[e], 1.0) };
                    let v = if d & SWAPPED != 0 { -v } else { v };
                    v * (s * volumes[j as usize])
                })
                .collect();
        }
        Some(out)
    }

    /// Heap memory in bytes.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.dir.capacity() * 4
            + self.ij.capacity() * 8
            + (self.a.capacity() + self.r.capacity()) * std::mem::size_of::<V>()
            + self.len_inv.capacity() * 16
            + self.signed_volume.capacity() * 8
            + self.grad_weight.capacity() * std::mem::size_of::<V>()
            + self.flux.capacity() * 8 * P
    }

    /// `out_i = −R_i + S_i − B0_i u_i` for every particle `rows` flags (zero for the others),
    /// bitwise `scheme::rhs` (see the module's documentation), for models with constant
    /// coefficients. The pairs between two particles left out are not evaluated.
    pub(crate) fn rhs<M: Model<V, P>, S: PairStates<V, P>>(
        &mut self,
        pairs: &Pairs<'_, V>,
        model: &M,
        states: &S,
        t: f64,
        u: &[State<P>],
        (out, rows): (&mut [State<P>], Option<&[bool]>),
    ) {
        let p = &pairs.particles;
        let n = p.positions.len();
        let (u, positions) = (&u[..n], &p.positions[..n]);
        let (ij, a, len_inv, r) = (&self.ij, &self.a, &self.len_inv, &self.r);
        // Pass 1: G_ij of every undirected pair (the coefficients are constant: x is unused).
        self.flux
            .par_chunks_mut(PAIR_CHUNK)
            .enumerate()
            .for_each(|(c, g)| {
                let base = c * PAIR_CHUNK;
                for (q, gq) in g.iter_mut().enumerate() {
                    let e = base + q;
                    let [len, inv] = len_inv[e];
                    if len == 0.0 {
                        // The per-pair loop skips these pairs; adding w_j · 0 instead leaves
                        // its sums bitwise unchanged (a sum that starts at +0 is never −0, and
                        // s + ±0 = s for every other s).
                        *gq = [0.0; P];
                        continue;
                    }
                    let [i, j] = ij[e];
                    let (i, j) = (i as usize, j as usize);
                    if skipped(rows, i) && skipped(rows, j) {
                        continue;
                    }
                    let rr = if S::LINEAR { r[e] } else { V::ZERO };
                    let (ul, ur) = states.states(i, j, rr, &u[i], &u[j]);
                    let sum: State<P> = std::array::from_fn(|k| ul[k] + ur[k]);
                    let jump: State<P> = std::array::from_fn(|k| ur[k] - ul[k]);
                    *gq = model.pair_flux(positions[i], t, a[e], len, inv, &sum, &jump);
                }
            });
        // Pass 2: Σ_j w_j G_ij in the order of each particle's list (G_ji = −G_ij exactly).
        let (flux, dir, sv, nb) = (&self.flux, &self.dir, &self.signed_volume, p.neighbors);
        out.par_iter_mut()
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(i, o)| {
                if skipped(rows, i) {
                    *o = [0.0; P];
                    return;
                }
                let mut acc = [0.0; P];
                let range = nb.range(i);
                for (&d, &w) in dir[range.clone()].iter().zip(&sv[range]) {
                    let g = &flux[(d & !SWAPPED) as usize];
                    // `(±w_j) g` is bitwise `w_j G_ij` of the per-pair loop.
                    for k in 0..P {
                        acc[k] += w * g[k];
                    }
                }
                *o = finish(model, positions[i], t, &u[i], acc);
            });
    }

    /// The MUSCL gradients and rooms of `u` from the stored geometry: bitwise
    /// `Slopes::compute` (the same terms `(u_j − u_i) ⊗ r_ij (F_ij w_j)`, or
    /// `(u_j − u_i) ⊗ Ã_ij w_j` with stored vectors, summed in the same order).
    /// Only the particles `rows` flags get theirs (all with `None`).
    pub(crate) fn slopes(
        &self,
        pairs: &Pairs<'_, V>,
        (u, rows): (&[State<P>], Option<&[bool]>),
        slopes: &mut Slopes<V, P>,
    ) {
        if slopes.bounded() {
            slopes.fill::<true>((u, rows), |i| self.gradient::<true>(pairs, u, i));
        } else {
            slopes.fill::<false>((u, rows), |i| self.gradient::<false>(pairs, u, i));
        }
    }

    /// `∇u_i` and, when `RANGE`, the smallest and largest values `[m_i, M_i]` of `i` and its
    /// neighbours.
    #[inline(always)]
    fn gradient<const RANGE: bool>(
        &self,
        pairs: &Pairs<'_, V>,
        u: &[State<P>],
        i: usize,
    ) -> ([V; P], [State<P>; 2]) {
        let nb = pairs.particles.neighbors;
        let ui = u[i];
        let (mut lo, mut hi) = (ui, ui);
        let mut acc = <State<P> as Field>::zero_grad::<V>();
        for (&c, &j) in self.grad_weight[nb.range(i)].iter().zip(nb.neighbors(i)) {
            let uj = u[j as usize];
            uj.minus(ui).add_outer(c, &mut acc);
            if RANGE {
                // The compare-and-selects of `Slopes::compute`, in its operand order.
                for k in 0..P {
                    lo[k] = lesser(lo[k], uj[k]);
                    hi[k] = greater(hi[k], uj[k]);
                }
            }
        }
        let grad = match pairs.renormalization() {
            Some(b) => {
                let b = b.matrix(i);
                <State<P> as Field>::map_grad(acc, |g| b.mul_vec(g))
            }
            None => acc,
        };
        (grad, [lo, hi])
    }
}
