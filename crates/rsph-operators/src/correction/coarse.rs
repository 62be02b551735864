//! The coarse level of the two-level preconditioner (`docs/theory.md` §11, "Solvers"): the
//! multipliers of a smooth field `φ = Σ_K c_K B_K` in periodic cubic B-splines on a grid of
//! spacing `H`, `λ_i = φ(x_i)`, `μ_i = ∇φ(x_i)/2` — the near-null modes of `K`, whose pair
//! brackets are the trapezoidal-rule errors of `φ`. The coarse matrix `Pᵀ K P` is assembled by
//! probing `K` with colour classes of nodes far enough apart not to interact, and factorised by
//! sparse Cholesky in nested-dissection order.

use super::{CHUNK, Factor, System, dissect, factorize};
use crate::{OperatorError, Particles};
use rayon::prelude::*;
use rsph_geometry::Vector;

/// The uniform cubic B-spline weights of the four nodes `c − 1 … c + 2` at fraction `f` of cell
/// `c`, and their derivatives with respect to the cell coordinate.
#[inline]
fn cubic(f: f64) -> [f64; 8] {
    let g = 1.0 - f;
    [
        g * g * g / 6.0,
        (3.0 * f * f * f - 6.0 * f * f + 4.0) / 6.0,
        (-3.0 * f * f * f + 3.0 * f * f + 3.0 * f + 1.0) / 6.0,
        f * f * f / 6.0,
        -0.5 * g * g,
        0.5 * (3.0 * f * f - 4.0 * f),
        0.5 * (-3.0 * f * f + 2.0 * f + 1.0),
        0.5 * f * f,
    ]
}

/// Nodes `K` and `L` interact when some pair joins the supports of `B_K` and `B_L`: at most
/// `3 + ⌈R/H⌉` nodes apart per axis, for pairs shorter than `R`.
fn reach(radius: f64, h: f64) -> usize {
    3 + (radius / h).ceil() as usize
}

/// The mixed-radix digits of `index` (first axis fastest), `d` of them.
#[inline]
fn digits(mut index: usize, radix: [usize; 3], d: usize) -> [usize; 3] {
    let mut out = [0usize; 3];
    for a in 0..d {
        out[a] = index % radix[a];
        index /= radix[a];
    }
    out
}

/// `B_K(x_i)` and `∇B_K(x_i)` from the per-axis weights `w` at node offsets `o`.
#[inline]
fn tensor(w: &[[f64; 8]; 3], o: [usize; 3], d: usize) -> (f64, [f64; 3]) {
    let mut value = 1.0;
    let mut grad = [1.0; 3];
    for a in 0..d {
        value *= w[a][o[a]];
        for (b, g) in grad.iter_mut().enumerate().take(d) {
            *g *= if a == b { w[a][4 + o[a]] } else { w[a][o[a]] };
        }
    }
    (value, grad)
}

/// The coarse level: the B-spline space and the factor of its matrix.
pub(super) struct Coarse {
    space: Splines,
    factor: Factor,
}

/// Periodic cubic B-splines on a grid, evaluated at the particles.
struct Splines {
    d: usize,
    /// Cells (= nodes) per axis.
    cells: [usize; 3],
    nodes: usize,
    /// Per particle and axis: its cell.
    cell: Vec<[u32; 3]>,
    /// Per particle and axis: the four weights, then the four derivatives divided by `H`.
    weight: Vec<[[f64; 8]; 3]>,
    /// Particles bucketed by cell (CSR).
    bucket_start: Vec<usize>,
    bucket: Vec<u32>,
    /// Cell widths.
    h: [f64; 3],
}

/// Work arrays of one coarse correction.
pub(super) struct Scratch {
    y: Vec<f64>,
    local: Vec<f64>,
    rhs: faer::Mat<f64>,
}

impl Coarse {
    /// Builds the B-spline space with cells about `ratio` mean spacings wide and factorises
    /// `Pᵀ K P`. `None` when the grid would have fewer than 4 cells on an axis.
    pub(super) fn build<V: Vector>(
        sys: &System<'_, '_, V>,
        ratio: f64,
    ) -> Result<Option<Self>, OperatorError> {
        let Some(space) = Splines::new(sys.p, ratio) else {
            return Ok(None);
        };
        let factor = space.assemble(sys)?;
        Ok(Some(Self { space, factor }))
    }

    /// Work arrays for [`Coarse::correct`].
    pub(super) fn scratch(&self) -> Scratch {
        Scratch {
            y: vec![0.0; self.space.nodes * self.space.d],
            local: vec![0.0; self.space.nodes * 4usize.pow(self.space.d as u32) * self.space.d],
            rhs: faer::Mat::zeros(self.space.nodes, self.space.d),
        }
    }

    /// `z += P (Pᵀ K P)⁻¹ Pᵀ r`.
    pub(super) fn correct(
        &self,
        r: &[f64],
        z: &mut [f64],
        s: &mut Scratch,
    ) -> Result<(), OperatorError> {
        let (d, nodes) = (self.space.d, self.space.nodes);
        self.space.restrict(r, &mut s.y, &mut s.local);
        for k in 0..nodes {
            for al in 0..d {
                s.rhs[(k, al)] = if k == 0 { 0.0 } else { s.y[k * d + al] };
            }
        }
        self.factor.solve_in_place(s.rhs.as_mut())?;
        for k in 0..nodes {
            for al in 0..d {
                s.y[k * d + al] = s.rhs[(k, al)];
            }
        }
        self.space.prolong_add(&s.y, z);
        Ok(())
    }

    /// Stored entries of the coarse factor.
    pub(super) fn factor_entries(&self) -> usize {
        self.factor.symbolic.len_val()
    }

    /// Heap bytes of the coarse level.
    pub(super) fn memory_bytes(&self) -> usize {
        let s = &self.space;
        s.cell.capacity() * 12
            + s.weight.capacity() * 192
            + (s.bucket_start.capacity() + s.bucket.capacity() / 2) * 8
            + self.factor.bytes()
    }
}

impl Splines {
    /// The grid with cells about `ratio` mean spacings wide (a multiple of the probing
    /// stride when that is close), evaluated at the particles; `None` below 4 cells per axis.
    fn new<V: Vector>(p: &Particles<'_, V>, ratio: f64) -> Option<Self> {
        let d = V::DIM;
        let n = p.len();
        let spacing = (p.domain.volume() / n as f64).powf(1.0 / d as f64);
        let mut cells = [1usize; 3];
        let mut h = [1.0f64; 3];
        let radius = p.neighbors.radius();
        for a in 0..d {
            let l = p.domain.length().get(a);
            let mut m = (l / (ratio * spacing)).round() as usize;
            if m < 4 {
                return None;
            }
            // Rounded up to a multiple of the colour stride 2 reach + 1 (see `assemble`), so
            // that the probing needs the fewest colours, unless that refines the grid by
            // more than a quarter.
            let stride = 2 * reach(radius, l / m as f64) + 1;
            let up = m.div_ceil(stride) * stride;
            if 4 * up <= 5 * m {
                m = up;
            }
            cells[a] = m;
            h[a] = l / m as f64;
        }
        let nodes: usize = cells[..d].iter().product();
        let lower = p.domain.lower();
        let mut cell = vec![[0u32; 3]; n];
        let mut weight = vec![[[0.0; 8]; 3]; n];
        cell.par_iter_mut()
            .zip(weight.par_iter_mut())
            .enumerate()
            .with_min_len(CHUNK)
            .for_each(|(i, (c, w))| {
                let x = p.domain.wrap(p.positions[i]);
                for a in 0..d {
                    let t = (x.get(a) - lower.get(a)) / h[a];
                    let k = (t.floor().max(0.0) as usize).min(cells[a] - 1);
                    c[a] = k as u32;
                    w[a] = cubic(t - k as f64);
                    for v in &mut w[a][4..] {
                        *v /= h[a];
                    }
                }
            });
        let mut space = Splines {
            d,
            cells,
            nodes,
            cell,
            weight,
            bucket_start: Vec::new(),
            bucket: Vec::new(),
            h,
        };
        space.bucket_particles();
        Some(space)
    }

    /// Counting sort of the particles by cell, for the gather form of the restriction.
    fn bucket_particles(&mut self) {
        let mut count = vec![0usize; self.nodes + 1];
        for c in &self.cell {
            count[self.index(*c) + 1] += 1;
        }
        for k in 0..self.nodes {
            count[k + 1] += count[k];
        }
        let mut next = count.clone();
        let mut bucket = vec![0u32; self.cell.len()];
        for (i, c) in self.cell.iter().enumerate() {
            let k = self.index(*c);
            bucket[next[k]] = i as u32;
            next[k] += 1;
        }
        self.bucket_start = count;
        self.bucket = bucket;
    }

    /// Linear index of a node or cell.
    #[inline]
    fn index(&self, k: [u32; 3]) -> usize {
        let mut idx = 0;
        for a in (0..self.d).rev() {
            idx = idx * self.cells[a] + k[a] as usize;
        }
        idx
    }

    /// The node of particle `i` at offsets `o ∈ {0..3}^d` (node `cell − 1 + o`), with its
    /// weight `B_K(x_i)` and gradient `∇B_K(x_i)`.
    #[inline]
    fn node(&self, i: usize, o: [usize; 3]) -> (usize, f64, [f64; 3]) {
        let mut k = [0u32; 3];
        for a in 0..self.d {
            let m = self.cells[a];
            k[a] = ((self.cell[i][a] as usize + m - 1 + o[a]) % m) as u32;
        }
        let (value, grad) = tensor(&self.weight[i], o, self.d);
        (self.index(k), value, grad)
    }

    /// The `4^d` offsets of a particle's nodes.
    fn offsets(&self) -> impl Iterator<Item = [usize; 3]> + '_ {
        (0..4usize.pow(self.d as u32)).map(|f| {
            let mut o = [0; 3];
            for (a, v) in o.iter_mut().enumerate().take(self.d) {
                *v = (f >> (2 * a)) & 3;
            }
            o
        })
    }

    /// `z += P c` (fine layout `i (1 + d) d`, coarse layout `K d`).
    fn prolong_add(&self, c: &[f64], z: &mut [f64]) {
        let d = self.d;
        let bs = 1 + d;
        let m = d * bs;
        z.par_chunks_mut(m)
            .enumerate()
            .with_min_len(CHUNK)
            .for_each(|(i, zi)| {
                for o in self.offsets() {
                    let (k, v, g) = self.node(i, o);
                    for al in 0..d {
                        let ck = c[k * d + al];
                        zi[al * bs] += v * ck;
                        for b in 0..d {
                            zi[al * bs + 1 + b] += 0.5 * g[b] * ck;
                        }
                    }
                }
            });
    }

    /// `y = Pᵀ r`: each cell sums its particles' contributions to its `4^d` nodes, then each
    /// node gathers from the `4^d` cells around it (fixed orders: bitwise independent of the
    /// thread count). `local` holds `4^d d` values per cell.
    fn restrict(&self, r: &[f64], y: &mut [f64], local: &mut [f64]) {
        let d = self.d;
        let bs = 1 + d;
        let m = d * bs;
        let per_cell = 4usize.pow(d as u32) * d;
        local
            .par_chunks_mut(per_cell)
            .enumerate()
            .with_min_len(64)
            .for_each(|(cell, acc)| {
                acc.fill(0.0);
                for &i in &self.bucket[self.bucket_start[cell]..self.bucket_start[cell + 1]] {
                    let i = i as usize;
                    let w = &self.weight[i];
                    let ri = &r[i * m..(i + 1) * m];
                    for (f, o) in self.offsets().enumerate() {
                        let (v, g) = tensor(w, o, d);
                        for al in 0..d {
                            let mut s = v * ri[al * bs];
                            for b in 0..d {
                                s += 0.5 * g[b] * ri[al * bs + 1 + b];
                            }
                            acc[f * d + al] += s;
                        }
                    }
                }
            });
        y.par_chunks_mut(d)
            .enumerate()
            .with_min_len(256)
            .for_each(|(node, yk)| {
                yk.fill(0.0);
                let kk = self.coords(node);
                for (f, o) in self.offsets().enumerate() {
                    // Cell c sees node c − 1 + o.
                    let mut c = [0u32; 3];
                    for a in 0..d {
                        let m = self.cells[a];
                        c[a] = ((kk[a] + 2 * m + 1 - o[a]) % m) as u32;
                    }
                    let src = &local[self.index(c) * per_cell + f * d..][..d];
                    for al in 0..d {
                        yk[al] += src[al];
                    }
                }
            });
    }

    /// Grid coordinates of a node or cell.
    #[inline]
    fn coords(&self, node: usize) -> [usize; 3] {
        digits(node, self.cells, self.d)
    }

    /// Probes `Pᵀ K P` column by column, `d` colour classes per application of `K`, and
    /// factorises it (lower triangle, node 0 pinned: the constants are its null space).
    fn assemble<V: Vector>(&self, sys: &System<'_, '_, V>) -> Result<Factor, OperatorError> {
        let d = self.d;
        let h = self.h;
        let n = self.cell.len();
        let m = d * (1 + d);
        let radius = sys.p.neighbors.radius();
        // Same-colour nodes are at least 2 reach + 1 apart.
        let mut reach = [0usize; 3];
        let mut stride = [1usize; 3];
        for a in 0..d {
            reach[a] = self::reach(radius, h[a]);
            let mc = self.cells[a];
            stride[a] = (2 * reach[a] + 1..=mc).find(|s| mc % s == 0).unwrap_or(mc);
        }
        let colours: usize = stride[..d].iter().product();
        let mut c = vec![0.0; self.nodes * d];
        let mut x = vec![0.0; n * m];
        let mut q = vec![0.0; n * m];
        let mut y = vec![0.0; self.nodes * d];
        let mut local = vec![0.0; self.nodes * 4usize.pow(d as u32) * d];
        let mut triplets: Vec<(usize, usize, f64)> = Vec::new();
        for first in (0..colours).step_by(d) {
            c.fill(0.0);
            let batch: Vec<[usize; 3]> = (first..(first + d).min(colours))
                .map(|col| digits(col, stride, d))
                .collect();
            for node in 0..self.nodes {
                let kk = self.coords(node);
                for (slot, cc) in batch.iter().enumerate() {
                    if (0..d).all(|a| kk[a] % stride[a] == cc[a]) {
                        c[node * d + slot] = 1.0;
                    }
                }
            }
            x.fill(0.0);
            self.prolong_add(&c, &mut x);
            sys.apply(&x, &mut q);
            self.restrict(&q, &mut y, &mut local);
            for row in 0..self.nodes {
                let ll = self.coords(row);
                for (slot, cc) in batch.iter().enumerate() {
                    // The unique node of colour cc within reach of row, per axis.
                    let mut col = [0u32; 3];
                    let mut within = true;
                    for a in 0..d {
                        let (s, mc) = (stride[a] as isize, self.cells[a] as isize);
                        let mut delta = (cc[a] as isize - ll[a] as isize).rem_euclid(s);
                        if 2 * delta > s {
                            delta -= s;
                        }
                        within &= delta.unsigned_abs() <= reach[a] || stride[a] == self.cells[a];
                        col[a] = (ll[a] as isize + delta).rem_euclid(mc) as u32;
                    }
                    let col = self.index(col);
                    let v = y[row * d + slot];
                    if within && row >= col && v != 0.0 {
                        triplets.push((col, row, v));
                    }
                }
            }
        }
        // Pin node 0.
        triplets.retain(|&(col, row, _)| col != 0 && row != 0);
        triplets.push((0, 0, 1.0));
        triplets.sort_unstable_by_key(|&(col, row, _)| (col, row));
        let mut col_ptr = vec![0usize; self.nodes + 1];
        for &(col, _, _) in &triplets {
            col_ptr[col + 1] += 1;
        }
        for k in 0..self.nodes {
            col_ptr[k + 1] += col_ptr[k];
        }
        let row_idx: Vec<usize> = triplets.iter().map(|t| t.1).collect();
        let values: Vec<f64> = triplets.iter().map(|t| t.2).collect();
        // Nested dissection on the node grid: couplings span at most `reach` nodes.
        let u: Vec<[f64; 3]> = (0..self.nodes)
            .map(|node| {
                let kk = self.coords(node);
                let mut p = [0.0; 3];
                for a in 0..d {
                    p[a] = kk[a] as f64 * h[a];
                }
                p
            })
            .collect();
        let r = (0..d)
            .map(|a| (reach[a] as f64 + 0.5) * h[a])
            .fold(0.0, f64::max);
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        let mut wraps = [false; 3];
        for a in 0..d {
            (lo[a], hi[a], wraps[a]) = (0.0, self.cells[a] as f64 * h[a], true);
        }
        let mut idx: Vec<usize> = (0..self.nodes).collect();
        let mut order = Vec::with_capacity(self.nodes);
        dissect(&u, d, r, &mut idx, lo, hi, wraps, &mut order);
        factorize(self.nodes, col_ptr, row_idx, values, order)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rsph_geometry::{DVec2, Distribution, Domain, NeighborList};
    use rsph_kernels::{Kernel, KernelKind};

    fn splines(n: usize) -> (Vec<DVec2>, Splines) {
        let domain = Domain::<DVec2>::unit_periodic();
        let set = Distribution::Jittered {
            amplitude: 0.4,
            seed: 8,
        }
        .generate(&domain, &[n, n])
        .unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
        let nl = NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
        let p = Particles::new(&domain, set.positions(), set.volumes(), &nl, &kernel);
        let s = Splines::new(&p, 2.0).unwrap();
        (set.positions().to_vec(), s)
    }

    #[test]
    fn cubic_b_splines_reproduce_quadratics() {
        // Hand-derived moments of the uniform cubic B-spline with node k at t = k:
        // Σ_k N_k(t) = 1, Σ_k k N_k(t) = t, Σ_k k² N_k(t) = t² + 1/3 (and the derivatives).
        for f in [0.0, 0.13, 0.5, 0.77, 0.999] {
            let w = cubic(f);
            let k: [f64; 4] = [-1.0, 0.0, 1.0, 2.0];
            let moment =
                |p: i32, off: usize| (0..4).map(|o| k[o].powi(p) * w[off + o]).sum::<f64>();
            assert!((moment(0, 0) - 1.0).abs() < 1e-15);
            assert!((moment(1, 0) - f).abs() < 1e-15);
            assert!((moment(2, 0) - (f * f + 1.0 / 3.0)).abs() < 1e-15);
            assert!(moment(0, 4).abs() < 1e-15);
            assert!((moment(1, 4) - 1.0).abs() < 1e-15);
            assert!((moment(2, 4) - 2.0 * f).abs() < 1e-15);
        }
    }

    #[test]
    fn prolongation_carries_the_near_null_modes() {
        // c_K = (x_K)² with node K at x_K = K H: away from the seam P c gives λ_i = x² + H²/3
        // and μ_i = ∇(x²)/2 = (x, 0), the mode (φ, ∇φ/2) of φ = x² + H²/3.
        let (x, s) = splines(40);
        let h = s.h[0];
        let mut c = vec![0.0; s.nodes * 2];
        for node in 0..s.nodes {
            let kk = s.coords(node);
            c[node * 2] = (kk[0] as f64 * h).powi(2);
        }
        let mut z = vec![0.0; x.len() * 6];
        s.prolong_add(&c, &mut z);
        let mut checked = 0;
        for (i, xi) in x.iter().enumerate() {
            if xi.x > 0.25 && xi.x < 0.75 {
                assert!((z[i * 6] - (xi.x * xi.x + h * h / 3.0)).abs() < 1e-13);
                assert!((z[i * 6 + 1] - xi.x).abs() < 1e-13);
                assert!(z[i * 6 + 2].abs() < 1e-13);
                assert!(z[i * 6 + 3..i * 6 + 6].iter().all(|v| *v == 0.0));
                checked += 1;
            }
        }
        assert!(checked > 500);
    }

    #[test]
    fn restriction_is_the_transpose_of_the_prolongation() {
        // ⟨P c, r⟩ = ⟨c, Pᵀ r⟩ for arbitrary c and r.
        let (x, s) = splines(24);
        let n = x.len();
        let c: Vec<f64> = (0..s.nodes * 2)
            .map(|k| ((k * 37 % 101) as f64 - 50.0) / 17.0)
            .collect();
        let r: Vec<f64> = (0..n * 6)
            .map(|k| ((k * 53 % 97) as f64 - 48.0) / 13.0)
            .collect();
        let mut pc = vec![0.0; n * 6];
        s.prolong_add(&c, &mut pc);
        let mut ptr = vec![0.0; s.nodes * 2];
        let mut local = vec![0.0; s.nodes * 16 * 2];
        s.restrict(&r, &mut ptr, &mut local);
        let lhs: f64 = pc.iter().zip(&r).map(|(a, b)| a * b).sum();
        let rhs: f64 = c.iter().zip(&ptr).map(|(a, b)| a * b).sum();
        assert!(
            (lhs - rhs).abs() < 1e-11 * lhs.abs().max(1.0),
            "{lhs} vs {rhs}"
        );
    }
}
