//! The coarse levels as banded matrices on periodic node grids (`docs/theory.md` §11, "The
//! coarse hierarchy"): the banded product, the Galerkin coarsening of a level by the two-scale
//! relation of the cubic B-splines, the transfers between levels, the diagonal and eigenvalue
//! estimates behind the damping of the Jacobi smoother, and the factor of the coarsest level.

use crate::CorrectionError;
use crate::cholesky::{Factor, dissect, factorize};
use rayon::prelude::*;

/// The two-scale mask of the uniform cubic B-spline, `B(t/2) = Σ_b MASK[b + 2] B(t − b)` for
/// `b = −2 … 2`: the spline of node `K` on the grid of spacing `2H` is
/// `Σ_b MASK[b + 2] B^H_{2K + b}`.
const MASK: [f64; 5] = [0.125, 0.5, 0.75, 0.5, 0.125];

/// Coarse rows per parallel task.
const ROWS: usize = 64;

/// The mixed-radix digits of `index` (first axis fastest), `d` of them.
#[inline]
pub(crate) fn digits(mut index: usize, radix: [usize; 3], d: usize) -> [usize; 3] {
    let mut out = [0usize; 3];
    for a in 0..d {
        out[a] = index % radix[a];
        index /= radix[a];
    }
    out
}

/// A periodic grid of nodes, first axis fastest.
#[derive(Clone, Copy)]
pub(crate) struct Nodes {
    pub(crate) d: usize,
    pub(crate) cells: [usize; 3],
}

impl Nodes {
    /// Number of nodes.
    pub(crate) fn count(&self) -> usize {
        self.cells[..self.d].iter().product()
    }

    /// Linear index of the node at grid coordinates `k`, wrapped.
    #[inline]
    fn wrapped(&self, k: [isize; 3]) -> usize {
        let mut idx = 0;
        for a in (0..self.d).rev() {
            let m = self.cells[a] as isize;
            idx = idx * self.cells[a] + k[a].rem_euclid(m) as usize;
        }
        idx
    }

    /// `y = Sᵀ r` onto the grid `coarse` of [`Grid::coarsen`] (`self` the finer), `cols` columns.
    pub(crate) fn restrict(&self, coarse: &Nodes, r: &[f64], y: &mut [f64], cols: usize) {
        let d = self.d;
        let masks = 5usize.pow(d as u32);
        y.par_chunks_mut(cols)
            .enumerate()
            .with_min_len(ROWS)
            .for_each(|(kc, yk)| {
                let kk = digits(kc, coarse.cells, d);
                let mut acc = [0.0; 3];
                for bf in 0..masks {
                    let b = digits(bf, [5; 3], d);
                    let mut w = 1.0;
                    let fine: [isize; 3] = std::array::from_fn(|a| {
                        if a < d {
                            w *= MASK[b[a]];
                            2 * kk[a] as isize + b[a] as isize - 2
                        } else {
                            0
                        }
                    });
                    let k = self.wrapped(fine);
                    for q in 0..cols {
                        acc[q] += w * r[k * cols + q];
                    }
                }
                yk.copy_from_slice(&acc[..cols]);
            });
    }

    /// `x += S e` from the grid `coarse` of [`Grid::coarsen`] (`self` the finer), `cols` columns: fine node `k`
    /// gathers from the coarse nodes `K` with `|k − 2K| ≤ 2` per axis.
    pub(crate) fn prolong_add(&self, coarse: &Nodes, e: &[f64], x: &mut [f64], cols: usize) {
        let d = self.d;
        x.par_chunks_mut(cols)
            .enumerate()
            .with_min_len(ROWS)
            .for_each(|(k, xk)| {
                let kk = digits(k, self.cells, d);
                // Per axis: the (at most three) coarse nodes and their weights.
                let mut near = [[(0isize, 0.0f64); 3]; 3];
                let mut count = [1usize; 3];
                for a in 0..d {
                    let f = kk[a] as isize;
                    let mut c = 0;
                    for kc in (f - 2).div_euclid(2)..=(f + 2).div_euclid(2) {
                        let b = f - 2 * kc;
                        if b.abs() <= 2 {
                            near[a][c] = (kc, MASK[(b + 2) as usize]);
                            c += 1;
                        }
                    }
                    count[a] = c;
                }
                let total: usize = count[..d].iter().product();
                for f in 0..total {
                    let o = digits(f, count, d);
                    let mut w = 1.0;
                    let at: [isize; 3] = std::array::from_fn(|a| {
                        if a < d {
                            w *= near[a][o[a]].1;
                            near[a][o[a]].0
                        } else {
                            0
                        }
                    });
                    let kc = coarse.wrapped(at);
                    for q in 0..cols {
                        xk[q] += w * e[kc * cols + q];
                    }
                }
            });
    }
}

/// A symmetric matrix on a periodic grid of nodes, stored by rows over the node offsets:
/// row `K` holds `A[K, K + e]` for every `e ∈ [−reach, reach]^d`, offsets first axis fastest.
/// On an axis of at most `2 reach` nodes several offsets land on one node; the matrix is the
/// sum of their entries.
pub(crate) struct Grid {
    pub(crate) d: usize,
    /// Nodes per axis.
    pub(crate) cells: [usize; 3],
    pub(crate) nodes: usize,
    /// Half-width of the band per axis.
    pub(crate) reach: [usize; 3],
    /// Node spacing per axis.
    pub(crate) h: [f64; 3],
    /// `nodes × band` entries.
    pub(crate) values: Vec<f64>,
}

impl Grid {
    /// Offsets per row, `Π (2 reach + 1)`.
    pub(crate) fn band(&self) -> usize {
        (0..self.d).map(|a| 2 * self.reach[a] + 1).product()
    }

    fn width(&self) -> [usize; 3] {
        std::array::from_fn(|a| if a < self.d { 2 * self.reach[a] + 1 } else { 1 })
    }

    /// The node grid.
    pub(crate) fn grid(&self) -> Nodes {
        Nodes {
            d: self.d,
            cells: self.cells,
        }
    }

    #[inline]
    fn wrapped(&self, k: [isize; 3]) -> usize {
        self.grid().wrapped(k)
    }

    /// Heap bytes.
    pub(crate) fn bytes(&self) -> usize {
        self.values.capacity() * 8
    }

    /// `y = A x` for `cols ≤ 3` columns stored node by node.
    pub(crate) fn apply(&self, x: &[f64], y: &mut [f64], cols: usize) {
        match cols {
            1 => self.apply_columns::<1>(x, y),
            2 => self.apply_columns::<2>(x, y),
            _ => self.apply_columns::<3>(x, y),
        }
    }

    fn apply_columns<const C: usize>(&self, x: &[f64], y: &mut [f64]) {
        let d = self.d;
        let band = self.band();
        let width = self.width();
        let (m0, r0, w0) = (self.cells[0], self.reach[0], width[0]);
        // Per axis, the node of coordinate c − reach for c ∈ [0, cells + 2 reach).
        let wrap: Vec<Vec<usize>> = (0..d)
            .map(|a| {
                let (m, r) = (self.cells[a] as isize, self.reach[a] as isize);
                (0..m + 2 * r)
                    .map(|c| (c - r).rem_euclid(m) as usize)
                    .collect()
            })
            .collect();
        let stride: [usize; 3] = [1, m0, m0 * self.cells[1]];
        // The offsets of the first entry of each run of `width₀` entries along the first axis.
        let runs: Vec<[usize; 3]> = (0..band / w0).map(|r| digits(r * w0, width, d)).collect();
        y.par_chunks_mut(C * ROWS).enumerate().for_each(|(c, out)| {
            for (lk, yk) in out.chunks_exact_mut(C).enumerate() {
                let k = c * ROWS + lk;
                let kk = digits(k, self.cells, d);
                let row = &self.values[k * band..(k + 1) * band];
                let inside = kk[0] >= r0 && kk[0] + r0 < m0;
                // One partial sum per run: short dependency chains that overlap.
                let mut acc = [0.0; C];
                for (a, off) in row.chunks_exact(w0).zip(&runs) {
                    let mut base = 0;
                    for ax in 1..d {
                        base += wrap[ax][kk[ax] + off[ax]] * stride[ax];
                    }
                    let mut part = [0.0; C];
                    if inside {
                        let xs = &x[(base + kk[0] - r0) * C..][..w0 * C];
                        for (v, xv) in a.iter().zip(xs.chunks_exact(C)) {
                            for q in 0..C {
                                part[q] += v * xv[q];
                            }
                        }
                    } else {
                        for (t, v) in a.iter().enumerate() {
                            let node = base + wrap[0][kk[0] + t];
                            for q in 0..C {
                                part[q] += v * x[node * C + q];
                            }
                        }
                    }
                    for q in 0..C {
                        acc[q] += part[q];
                    }
                }
                yk.copy_from_slice(&acc);
            }
        });
    }

    /// The generalised Rayleigh quotient `vᵀ A v / vᵀ D v ≤ λ_max(D⁻¹ A)` of the power iterate
    /// `v = (D⁻¹ A)^steps v₀` from a fixed rough start `v₀`: a lower estimate of `λ_max`.
    pub(crate) fn largest_eigenvalue(&self, diag: &[f64], steps: usize) -> f64 {
        let mut v: Vec<f64> = (0..self.nodes)
            .map(|k| ((k * 7919 % 1009) as f64 - 504.0) / 291.0)
            .collect();
        let mut av = vec![0.0; self.nodes];
        let mut quotient = 0.0;
        for _ in 0..=steps {
            self.apply(&v, &mut av, 1);
            let (mut vav, mut vdv) = (0.0, 0.0);
            for ((v, a), d) in v.iter().zip(&av).zip(diag) {
                vav += v * a;
                vdv += v * d * v;
            }
            quotient = vav / vdv;
            let mut norm = 0.0;
            for (a, d) in av.iter_mut().zip(diag) {
                *a /= d;
                norm += *a * *a;
            }
            let scale = 1.0 / norm.sqrt();
            v.iter_mut().zip(&av).for_each(|(v, a)| *v = a * scale);
        }
        quotient
    }

    /// Makes the coarse matrix positive definite: a node no particle reaches (an all-zero row,
    /// inside a hole of a region) gets a unit diagonal, which decouples it, and every other
    /// diagonal entry grows by `tau` times itself — `tau > 0` for a bounded set, whose system
    /// has more null vectors than the constant (`docs/theory.md` §13). A preconditioner only
    /// needs to be positive definite; the null vectors are projected out of the iteration.
    pub(crate) fn regularize(&mut self, tau: f64) {
        let d = self.d;
        let band = self.band();
        let width = self.width();
        let Some(centre) = (0..band).find(|&e| {
            let off = digits(e, width, d);
            (0..d).all(|a| off[a] == self.reach[a])
        }) else {
            return;
        };
        for row in self.values.chunks_mut(band) {
            if row.iter().all(|&v| v == 0.0) {
                row[centre] = 1.0;
            } else if tau > 0.0 {
                row[centre] *= 1.0 + tau;
            }
        }
    }

    /// The diagonal `A[K, K]` (the offsets that land on `K`) and the Gershgorin bound
    /// `max_K Σ_L |A[K, L]| / A[K, K] ≥ λ_max(D⁻¹ A)`; `None` if a diagonal entry is not
    /// positive.
    pub(crate) fn diagonal(&self) -> Option<(Vec<f64>, f64)> {
        let d = self.d;
        let band = self.band();
        let width = self.width();
        // The offsets that land on the row's own node.
        let own: Vec<bool> = (0..band)
            .map(|e| {
                let off = digits(e, width, d);
                (0..d).all(|a| {
                    (off[a] as isize - self.reach[a] as isize).rem_euclid(self.cells[a] as isize)
                        == 0
                })
            })
            .collect();
        let rows: Vec<(f64, f64)> = self
            .values
            .par_chunks(band)
            .with_min_len(ROWS)
            .map(|row| {
                let (mut diag, mut off) = (0.0, 0.0);
                for (v, own) in row.iter().zip(&own) {
                    if *own {
                        diag += v;
                    } else {
                        off += v.abs();
                    }
                }
                (diag, off)
            })
            .collect();
        let mut bound = 0.0f64;
        let mut diag = Vec::with_capacity(self.nodes);
        for (a, off) in rows {
            if !(a > 0.0) {
                return None;
            }
            bound = bound.max(1.0 + off / a);
            diag.push(a);
        }
        Some((diag, bound))
    }

    /// The Galerkin matrix `Sᵀ A S` on the grid of half as many nodes per axis, `S` the
    /// subdivision by [`MASK`]; `None` when an axis has an odd number of nodes or fewer than 8.
    /// Each coarse row is summed in a fixed order (bitwise the same for any thread count).
    pub(crate) fn coarsen(&self) -> Option<Grid> {
        let d = self.d;
        if (0..d).any(|a| self.cells[a] % 2 != 0 || self.cells[a] < 8) {
            return None;
        }
        let band = self.band();
        let width = self.width();
        let cells: [usize; 3] = std::array::from_fn(|a| if a < d { self.cells[a] / 2 } else { 1 });
        let reach: [usize; 3] =
            std::array::from_fn(|a| if a < d { (self.reach[a] + 4) / 2 } else { 0 });
        let coarse_width: [usize; 3] =
            std::array::from_fn(|a| if a < d { 2 * reach[a] + 1 } else { 1 });
        let coarse_band: usize = coarse_width[..d].iter().product();
        // Per axis and combined offset t = b + e ∈ [−2 − reach, 2 + reach] (b the mask offset
        // of the row, e the band offset): the coarse offsets δ with |t − 2δ| ≤ 2 and weights.
        let span: [usize; 3] =
            std::array::from_fn(|a| if a < d { 2 * self.reach[a] + 5 } else { 1 });
        let axis: Vec<Vec<Vec<(usize, f64)>>> = (0..d)
            .map(|a| {
                let (r, rc) = (self.reach[a] as isize, reach[a] as isize);
                (0..span[a] as isize)
                    .map(|ti| {
                        let t = ti - 2 - r;
                        (-rc..=rc)
                            .filter(|dl| (t - 2 * dl).abs() <= 2)
                            .map(|dl| ((dl + rc) as usize, MASK[(t - 2 * dl + 2) as usize]))
                            .collect()
                    })
                    .collect()
            })
            .collect();
        // Tensor products, per flattened t: (coarse band position, weight).
        let flat: usize = span[..d].iter().product();
        let mut t_start = vec![0usize; flat + 1];
        let mut t_entries: Vec<(usize, f64)> = Vec::new();
        for tf in 0..flat {
            let t = digits(tf, span, d);
            let mut partial: Vec<(usize, f64)> = vec![(0, 1.0)];
            let mut stride = 1;
            for a in 0..d {
                partial = partial
                    .iter()
                    .flat_map(|&(at, w)| {
                        axis[a][t[a]]
                            .iter()
                            .map(move |&(dl, wa)| (at + dl * stride, w * wa))
                    })
                    .collect();
                stride *= coarse_width[a];
            }
            t_entries.extend(partial);
            t_start[tf + 1] = t_entries.len();
        }
        // Per mask offset b ∈ {0..4}^d and band offset e: the flattened t = b + e.
        let masks = 5usize.pow(d as u32);
        let t_of: Vec<usize> = (0..masks * band)
            .map(|be| {
                let (b, e) = (digits(be / band, [5; 3], d), digits(be % band, width, d));
                let mut tf = 0;
                for a in (0..d).rev() {
                    tf = tf * span[a] + b[a] + e[a];
                }
                tf
            })
            .collect();
        let mask_weight: Vec<f64> = (0..masks)
            .map(|b| {
                let b = digits(b, [5; 3], d);
                (0..d).map(|a| MASK[b[a]]).product()
            })
            .collect();
        let nodes: usize = cells[..d].iter().product();
        let mut values = vec![0.0; nodes * coarse_band];
        values
            .par_chunks_mut(coarse_band)
            .enumerate()
            .with_min_len(ROWS)
            .for_each(|(kc, out)| {
                let kk = digits(kc, cells, d);
                for (bf, &sb) in mask_weight.iter().enumerate() {
                    let b = digits(bf, [5; 3], d);
                    let fine: [isize; 3] = std::array::from_fn(|a| {
                        if a < d {
                            2 * kk[a] as isize + b[a] as isize - 2
                        } else {
                            0
                        }
                    });
                    let k = self.wrapped(fine);
                    let row = &self.values[k * band..(k + 1) * band];
                    let ts = &t_of[bf * band..(bf + 1) * band];
                    for (&v, &tf) in row.iter().zip(ts) {
                        if v == 0.0 {
                            continue;
                        }
                        let v = sb * v;
                        for &(at, w) in &t_entries[t_start[tf]..t_start[tf + 1]] {
                            out[at] += v * w;
                        }
                    }
                }
            });
        Some(Grid {
            d,
            cells,
            nodes,
            reach,
            h: std::array::from_fn(|a| 2.0 * self.h[a]),
            values,
        })
    }

    /// The lower triangle in compressed columns with node 0 pinned (the constants are the null
    /// space): column `K` from row `K`, the entries of nodes `L ≥ K`, offsets that land on one
    /// node summed in band order.
    pub(crate) fn lower_triangle(&self) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let d = self.d;
        let band = self.band();
        let width = self.width();
        let columns: Vec<Vec<(usize, f64)>> = self
            .values
            .par_chunks(band)
            .enumerate()
            .with_min_len(256)
            .map(|(k, row)| {
                if k == 0 {
                    return vec![(0, 1.0)];
                }
                let kk = digits(k, self.cells, d);
                let mut col: Vec<(usize, f64)> = Vec::new();
                for (at, &v) in row.iter().enumerate() {
                    if v == 0.0 {
                        continue;
                    }
                    let off = digits(at, width, d);
                    let l = self.wrapped(std::array::from_fn(|a| {
                        if a < d {
                            kk[a] as isize + off[a] as isize - self.reach[a] as isize
                        } else {
                            0
                        }
                    }));
                    if l >= k {
                        col.push((l, v));
                    }
                }
                col.sort_by_key(|e| e.0);
                col.dedup_by(|b, a| {
                    if a.0 == b.0 {
                        a.1 += b.1;
                        true
                    } else {
                        false
                    }
                });
                col
            })
            .collect();
        let mut col_ptr = Vec::with_capacity(self.nodes + 1);
        col_ptr.push(0);
        let total: usize = columns.iter().map(Vec::len).sum();
        let mut row_idx = Vec::with_capacity(total);
        let mut vals = Vec::with_capacity(total);
        for col in columns {
            for (r, v) in col {
                row_idx.push(r);
                vals.push(v);
            }
            col_ptr.push(row_idx.len());
        }
        (col_ptr, row_idx, vals)
    }

    /// Sparse Cholesky of the pinned matrix ([`Grid::lower_triangle`]) in nested-dissection
    /// order on the node grid.
    pub(crate) fn factor(&self) -> Result<Factor, CorrectionError> {
        let d = self.d;
        let (col_ptr, row_idx, values) = self.lower_triangle();
        let u: Vec<[f64; 3]> = (0..self.nodes)
            .map(|node| {
                let kk = digits(node, self.cells, d);
                std::array::from_fn(|a| if a < d { kk[a] as f64 * self.h[a] } else { 0.0 })
            })
            .collect();
        // Couplings span at most `reach` nodes.
        let r = (0..d)
            .map(|a| (self.reach[a] as f64 + 0.5) * self.h[a])
            .fold(0.0, f64::max);
        let mut hi = [0.0; 3];
        let mut wraps = [false; 3];
        for a in 0..d {
            (hi[a], wraps[a]) = (self.cells[a] as f64 * self.h[a], true);
        }
        let mut idx: Vec<usize> = (0..self.nodes).collect();
        let mut order = Vec::with_capacity(self.nodes);
        dissect(&u, d, r, &mut idx, [0.0; 3], hi, wraps, &mut order);
        factorize(self.nodes, col_ptr, row_idx, values, order)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{dot, pseudo_random};

    #[test]
    fn grid_transfers_are_transposes() {
        // ⟨S e, r⟩ = ⟨e, Sᵀ r⟩ on a 2D grid of 12 × 8 nodes and a 3D one, 2 columns.
        for (d, cells) in [(2, [12, 8, 1]), (3, [8, 4, 6])] {
            let fine = Nodes { d, cells };
            let coarse = Nodes {
                d,
                cells: std::array::from_fn(|a| if a < d { cells[a] / 2 } else { 1 }),
            };
            let e = pseudo_random(coarse.count() * 2, 1);
            let r = pseudo_random(fine.count() * 2, 2);
            let mut se = vec![0.0; fine.count() * 2];
            fine.prolong_add(&coarse, &e, &mut se, 2);
            let mut str = vec![0.0; coarse.count() * 2];
            fine.restrict(&coarse, &r, &mut str, 2);
            let (lhs, rhs) = (dot(&se, &r), dot(&e, &str));
            assert!(
                (lhs - rhs).abs() < 1e-12 * lhs.abs().max(1.0),
                "{lhs} vs {rhs}"
            );
            // The mask weights of each fine node sum to 1 (1 + 6 + 1 or 4 + 4 eighths): S
            // keeps the constants, the null space of every level.
            let ones = vec![1.0; coarse.count() * 2];
            let mut s1 = vec![0.0; fine.count() * 2];
            fine.prolong_add(&coarse, &ones, &mut s1, 2);
            assert!(s1.iter().all(|v| (v - 1.0).abs() < 1e-15));
        }
    }
}
