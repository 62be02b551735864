//! The pair loop: every operator of the scheme is a sum over the neighbours `j` of a particle
//! `i`, and this module is the one place that walks them and computes their geometry —
//! `r_ij = x_i − x_j` (minimum image), the kernel factor `F_ij` of `∇ζ^ε(r_ij) = F_ij r_ij`,
//! the pair vector `A_ij = B_ij ∇ζ^ε(r_ij)` with `B_ij = (B_i + B_j)/2` (Lanson & Vila 2005,
//! eq. (4); `docs/theory.md` §4) or a stored replacement such as the consistent `Ã_ij`
//! (`docs/theory.md` §11), `|A_ij|`, `1/|A_ij|` and the midpoint `x_ij` (eq. (6)).
//!
//! The neighbours are visited in blocks of [`BLOCK`]: the geometry of a block is computed
//! quantity by quantity (displacements, distances, kernel factors, vectors, norms), loops of
//! independent iterations that the core overlaps and, for the square roots and the kernel,
//! vectorises; then the caller sums the block's terms in neighbour order. Every loop over
//! particles is gather form, so results are bitwise the same for any thread count.

use crate::{Field, Particles, Renormalization};
use rayon::prelude::*;
use rsph_geometry::{Matrix, NeighborList, Vector};
use std::ops::Range;

/// Neighbours per block of the pair loop.
pub const BLOCK: usize = 8;
// The distances of a block are taken two by two.
const _: () = assert!(BLOCK % 2 == 0);

/// Particles per rayon task in the loops over particles (scheduling only: the results do not
/// depend on it).
pub const MIN_LEN: usize = 256;

/// The geometry of one block of pairs `(i, j)` of a particle, entry `k` for the `k`-th
/// neighbour of the block: `A_ij`, `r_ij = x_i − x_j`, `|A_ij|` and `1/|A_ij|` (infinite where
/// `A_ij = 0`). Entries past the block's length hold stale values that the loops process and
/// callers never read: loops over the whole fixed-size block vectorise, loops cut to its length
/// do not. A reusable scratch: every entry is written before it is read.
#[derive(Clone, Copy, Debug)]
pub struct PairBlock<V: Vector> {
    /// `A_ij`.
    pub a: [V; BLOCK],
    /// `x_i − x_j`.
    pub r: [V; BLOCK],
    /// `|A_ij|`.
    pub len: [f64; BLOCK],
    /// `1/|A_ij|`; the kernel factors `F_ij` in the kernel-only visits.
    pub inv: [f64; BLOCK],
}

impl<V: Vector> Default for PairBlock<V> {
    #[inline(always)]
    fn default() -> Self {
        Self {
            a: [V::ZERO; BLOCK],
            r: [V::ZERO; BLOCK],
            len: [0.0; BLOCK],
            inv: [0.0; BLOCK],
        }
    }
}

impl<V: Vector> Particles<'_, V> {
    /// `r[k] = x_i − x_j` (minimum image) for the neighbours `j = block[k]` of a particle at
    /// `xi`. Away from the periodic seams the plain difference is the minimum image for every
    /// listed pair (no pair is longer than the search radius).
    #[inline(always)]
    fn displacements(&self, xi: V, block: &[u32], r: &mut [V; BLOCK]) {
        // Local copies: the loops keep them in registers.
        let (domain, positions) = (*self.domain, self.positions);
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

    /// For the neighbours `j = block[k]` of particle `i`: `r[k] = x_i − x_j` and `f[k] = F_ij`,
    /// the kernel factor of `∇ζ^{ε_ij}(r) = F_ij r` (`ε_ij = ε max(s_i, s_j)` with per-particle
    /// widths, `docs/theory.md` §3). Bitwise [`Particles::kernel_gradient`]` = F_ij r`.
    #[inline(always)]
    fn kernel_block(&self, i: usize, block: &[u32], r: &mut [V; BLOCK], f: &mut [f64; BLOCK]) {
        let mut dist = [0.0; BLOCK];
        self.displacements(self.positions[i], block, r);
        // Two distances at a time, in registers: the square roots then run two per instruction
        // without reading back values just stored one by one.
        for (d, r) in dist.chunks_exact_mut(2).zip(r.chunks_exact(2)) {
            let sq = [r[0].norm_squared(), r[1].norm_squared()];
            d[0] = sq[0].sqrt();
            d[1] = sq[1].sqrt();
        }
        let m = block.len();
        match self.widths {
            None => self.kernel.gradient_factors(&dist[..m], &mut f[..m]),
            Some(_) => {
                for ((fk, &d), &j) in f.iter_mut().zip(&dist).zip(block) {
                    *fk = self
                        .kernel
                        .gradient_factor_widened(d, self.pair_width(i, j as usize));
                }
            }
        }
    }

    /// Visits the neighbours of particle `i` block by block: `visit(r, f, js)` with
    /// `r[k] = x_i − x_j`, `f[k] = F_ij` (`∇ζ^{ε_ij}(r_ij) = F_ij r_ij`) for `j = js[k]`.
    #[inline(always)]
    pub fn for_each_kernel_block(
        &self,
        i: usize,
        scratch: &mut PairBlock<V>,
        mut visit: impl FnMut(&[V; BLOCK], &[f64; BLOCK], &[u32]),
    ) {
        let PairBlock { r, inv: f, .. } = scratch;
        for block in self.neighbors.neighbors(i).chunks(BLOCK) {
            self.kernel_block(i, block, r, f);
            visit(r, f, block);
        }
    }
}

/// Where the pair vectors come from.
#[derive(Clone, Copy, Debug)]
enum Source<'a, V: Vector> {
    /// `A_ij = B_ij ∇ζ^ε(x_i − x_j)` from the renormalization.
    Paper(&'a Renormalization<V>),
    /// Stored vectors, one per directed pair in CSR order.
    Stored(&'a [V]),
}

/// The pair vectors of a particle set — the paper's `A_ij = B_ij ∇ζ^ε(x_i − x_j)`, computed on
/// the fly from `B_i`, `B_j` and the kernel, or stored ones (the consistent `Ã_ij`), one per
/// directed pair in the neighbour list's CSR order — and the loops over them.
#[derive(Clone, Copy, Debug)]
pub struct Pairs<'a, V: Vector> {
    /// The particle set.
    pub particles: Particles<'a, V>,
    source: Source<'a, V>,
}

impl<'a, V: Vector> Pairs<'a, V> {
    /// The paper's pair vectors `A_ij = B_ij ∇ζ^ε(x_i − x_j)` (`B = I` for the plain SPH
    /// gradient: [`Renormalization::identity`]).
    ///
    /// # Panics
    /// If `renorm` was computed for another particle count.
    pub fn new(particles: Particles<'a, V>, renorm: &'a Renormalization<V>) -> Self {
        assert_eq!(
            renorm.matrices().len(),
            particles.len(),
            "renormalization computed for another particle set"
        );
        Self {
            particles,
            source: Source::Paper(renorm),
        }
    }

    /// Stored pair vectors, one per directed pair of the neighbour list in CSR order (pair `k`
    /// of `neighbors.range(i)` is `(i, neighbors.indices()[k])`), e.g. the consistent `Ã_ij`.
    ///
    /// # Panics
    /// If `vectors` does not have one entry per directed pair.
    pub fn stored(particles: Particles<'a, V>, vectors: &'a [V]) -> Self {
        assert_eq!(
            vectors.len(),
            particles.neighbors.num_pairs(),
            "pair vectors stored for another neighbour list"
        );
        Self {
            particles,
            source: Source::Stored(vectors),
        }
    }

    /// [`Pairs::stored`] when `vectors` is given, else [`Pairs::new`].
    pub fn with(
        particles: Particles<'a, V>,
        renorm: &'a Renormalization<V>,
        vectors: Option<&'a [V]>,
    ) -> Self {
        match vectors {
            Some(v) => Self::stored(particles, v),
            None => Self::new(particles, renorm),
        }
    }

    /// The renormalization of the paper's vectors `A_ij = B_ij ∇ζ^ε(x_i − x_j)`; `None` when
    /// the vectors are stored ([`Pairs::stored`]).
    pub fn renormalization(&self) -> Option<&'a Renormalization<V>> {
        match self.source {
            Source::Paper(r) => Some(r),
            Source::Stored(_) => None,
        }
    }

    /// For the neighbours `j = block[k]` of particle `i`, whose first pair has CSR index
    /// `first`: the pair vectors of the block's [`PairBlock`], and the displacements unless
    /// `R` is false and the vectors are stored (`len` and `inv` are scratch).
    #[inline(always)]
    fn vector_block<const R: bool>(
        &self,
        i: usize,
        first: usize,
        block: &[u32],
        out: &mut PairBlock<V>,
    ) {
        let p = &self.particles;
        let PairBlock { a, r, inv, .. } = out;
        match self.source {
            Source::Stored(c) => {
                if R {
                    p.displacements(p.positions[i], block, r);
                }
                for (ak, &ck) in a.iter_mut().zip(&c[first..first + block.len()]) {
                    *ak = ck;
                }
            }
            Source::Paper(renorm) => {
                // `inv` holds the kernel factors until the last loop.
                p.kernel_block(i, block, r, inv);
                let bi = renorm.matrix(i);
                // One slice length for the positions and the matrices: one index check per
                // neighbour.
                let matrices = &renorm.matrices()[..p.positions.len()];
                for (((ak, &rk), &f), &j) in a.iter_mut().zip(r.iter()).zip(inv.iter()).zip(block) {
                    // (B_i + B_j)(½ F r): halving is exact, so these are the bits of
                    // ½(B_i + B_j) F r.
                    *ak = (bi + matrices[j as usize]).mul_vec(rk * (0.5 * f));
                }
            }
        }
    }

    /// The neighbour blocks of particle `i`: `(first, js)` with the CSR index `first` of the
    /// pair `(i, js[0])`, for loops that fill each block with [`Pairs::block`] themselves
    /// (the solver's flux loop, whose sums then stay in registers).
    #[inline(always)]
    pub fn blocks(&self, i: usize) -> impl Iterator<Item = (usize, &'a [u32])> + use<'a, V> {
        let neighbors = self.particles.neighbors;
        let first = neighbors.range(i).start;
        neighbors
            .neighbors(i)
            .chunks(BLOCK)
            .enumerate()
            .map(move |(b, js)| (first + b * BLOCK, js))
    }

    /// The [`PairBlock`] of the neighbours `js` of particle `i` whose first pair has the CSR
    /// index `first` (as [`Pairs::blocks`] yields them): [`Pairs::vector_block`] and then
    /// `|A_ij|`, `1/|A_ij|`.
    #[inline(always)]
    pub fn block(&self, i: usize, first: usize, block: &[u32], out: &mut PairBlock<V>) {
        self.vector_block::<true>(i, first, block, out);
        let PairBlock { a, len, inv, .. } = out;
        for (l, ak) in len.iter_mut().zip(a.iter()) {
            *l = ak.norm_squared();
        }
        for (l, v) in len.iter_mut().zip(inv.iter_mut()) {
            *l = l.sqrt();
            *v = 1.0 / *l;
        }
    }

    /// Visits the pairs of particle `i` block by block: `visit(block, js)` with the geometry of
    /// pair `(i, js[k])` in entry `k` of `block` (the pair vector is 0 outside the support, for
    /// pairs kept by a Verlet skin).
    #[inline(always)]
    pub fn for_each_block(
        &self,
        i: usize,
        scratch: &mut PairBlock<V>,
        mut visit: impl FnMut(&PairBlock<V>, &[u32]),
    ) {
        for (first, block) in self.blocks(i) {
            self.block(i, first, block, scratch);
            visit(scratch, block);
        }
    }

    /// As [`Pairs::for_each_block`] for visitors that read only the pair vectors `A_ij` (the
    /// derivatives): `len`, `inv` and, with stored vectors, `r` of the block hold no meaning.
    #[inline(always)]
    pub fn for_each_vector_block(
        &self,
        i: usize,
        scratch: &mut PairBlock<V>,
        mut visit: impl FnMut(&PairBlock<V>, &[u32]),
    ) {
        for (first, block) in self.blocks(i) {
            self.vector_block::<false>(i, first, block, scratch);
            visit(scratch, block);
        }
    }

    /// The renormalized gradient of `f` at particle `i`, exact for linear functions:
    /// `B_i Σ_j w_j (f_j − f_i) ∇ζ^ε(x_i − x_j)` with the paper's vectors (Lanson & Vila 2005,
    /// eq. (2), `B_i` applied to the sum), `Σ_j w_j (f_j − f_i) Ã_ij` with stored consistent
    /// ones (`docs/theory.md` §11). `each(j)` is called for every neighbour, in order, for work
    /// the caller does in the same pass.
    #[inline(always)]
    pub fn gradient_at<F: Field>(
        &self,
        i: usize,
        f: &[F],
        scratch: &mut PairBlock<V>,
        mut each: impl FnMut(usize),
    ) -> F::Grad<V> {
        let p = &self.particles;
        let volumes = &p.volumes[..f.len()];
        let fi = f[i];
        let mut acc = F::zero_grad::<V>();
        // Neighbour j with the vector `v s` (without `w_j`), added as `v (s w_j) (f_j − f_i)`.
        let mut add = |v: V, s: f64, j: u32| {
            let j = j as usize;
            f[j].minus(fi).add_outer(v * (s * volumes[j]), &mut acc);
            each(j);
        };
        match self.source {
            Source::Stored(c) => {
                let range = p.neighbors.range(i);
                for (&ck, &j) in c[range].iter().zip(p.neighbors.neighbors(i)) {
                    add(ck, 1.0, j);
                }
                acc
            }
            Source::Paper(renorm) => {
                p.for_each_kernel_block(i, scratch, |r, s, js| {
                    for ((&rk, &sk), &j) in r.iter().zip(s).zip(js) {
                        add(rk, sk, j);
                    }
                });
                let b = renorm.matrix(i);
                F::map_grad(acc, |g| b.mul_vec(g))
            }
        }
    }

    /// The pair midpoint `x_ij = x_j + (x_i − x_j)/2`, wrapped into the box, for the
    /// displacement `r = x_i − x_j`.
    #[inline(always)]
    pub fn midpoint(&self, j: usize, r: V) -> V {
        let p = &self.particles;
        p.domain.wrap(p.positions[j] + r * 0.5)
    }

    /// Every pair vector, in CSR order (parallel over particles).
    pub fn vectors(&self) -> Vec<V> {
        let neighbors = self.particles.neighbors;
        let mut a = vec![V::ZERO; neighbors.num_pairs()];
        split_by_particle(neighbors, &mut a)
            .into_par_iter()
            .for_each_init(PairBlock::default, |g, (range, a)| {
                let mut k = 0;
                for i in range {
                    self.for_each_vector_block(i, g, |blk, js| {
                        a[k..k + js.len()].copy_from_slice(&blk.a[..js.len()]);
                        k += js.len();
                    });
                }
            });
        a
    }
}

/// Particles per chunk of [`split_by_particle`].
const CHUNK: usize = 1024;

/// Splits an array with one entry per directed pair (CSR order of `neighbors`) into disjoint
/// chunks of whole particles, `(particles of the chunk, their pairs' entries)`, for loops that
/// write per-pair results in parallel.
pub fn split_by_particle<'t, T>(
    neighbors: &NeighborList,
    mut data: &'t mut [T],
) -> Vec<(Range<usize>, &'t mut [T])> {
    assert_eq!(
        data.len(),
        neighbors.num_pairs(),
        "one entry per directed pair"
    );
    let offsets = neighbors.offsets();
    let n = neighbors.len();
    let mut out = Vec::with_capacity(n.div_ceil(CHUNK));
    let mut first = 0;
    while first < n {
        let last = (first + CHUNK).min(n);
        let (head, tail) = data.split_at_mut(offsets[last] - offsets[first]);
        out.push((first..last, head));
        data = tail;
        first = last;
    }
    out
}
