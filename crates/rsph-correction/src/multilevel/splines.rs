//! The coarse space of the two-level solver (`docs/theory.md` §11, "The two-level solver"):
//! periodic tensor-product cubic B-splines `B_K` on a grid of spacing `H`, evaluated at the
//! particles, the prolongation `P c = (Σ_K c_K B_K(x_i), ½ Σ_K c_K ∇B_K(x_i))` onto the
//! multipliers and its transpose, the restriction `Pᵀ r`.

use crate::multilevel::grid::digits;
use crate::system::CHUNK;
use rayon::prelude::*;
use rsph_geometry::Vector;
use rsph_operators::Particles;

/// The uniform cubic B-spline weights of the four nodes `c − 1 … c + 2` at fraction `f` of cell
/// `c`, and their derivatives with respect to the cell coordinate.
#[inline]
pub(crate) fn cubic(f: f64) -> [f64; 8] {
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

/// `B_K(x_i)` and `∇B_K(x_i)` from the per-axis weights `w` at node offsets `o`.
#[inline]
pub(crate) fn tensor(w: &[[f64; 8]; 3], o: [usize; 3], d: usize) -> (f64, [f64; 3]) {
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

/// [`tensor`] with the dimension as a constant.
#[inline]
fn tensor_of<const D: usize>(w: &[[f64; 8]; 3], o: [usize; D]) -> (f64, [f64; D]) {
    let mut value = 1.0;
    let mut grad = [1.0; D];
    for a in 0..D {
        value *= w[a][o[a]];
        for (b, g) in grad.iter_mut().enumerate() {
            *g *= if a == b { w[a][4 + o[a]] } else { w[a][o[a]] };
        }
    }
    (value, grad)
}

/// Periodic cubic B-splines on a grid, evaluated at the particles.
pub(crate) struct Splines {
    /// The dimension.
    pub(crate) d: usize,
    /// Cells (= nodes) per axis.
    pub(crate) cells: [usize; 3],
    /// Number of nodes.
    pub(crate) nodes: usize,
    /// Per particle and axis: its cell.
    pub(crate) cell: Vec<[u32; 3]>,
    /// Per particle and axis: its fraction of its cell, in [0, 1] (the weights are evaluated
    /// from it on the fly: cheaper than streaming them from memory).
    pub(crate) fraction: Vec<[f64; 3]>,
    /// Particles bucketed by cell (CSR).
    pub(crate) bucket_start: Vec<usize>,
    pub(crate) bucket: Vec<u32>,
    /// Cell widths.
    pub(crate) h: [f64; 3],
}

impl Splines {
    /// The grid with cells about `ratio` mean spacings wide, evaluated at the particles; `None` below 4 cells per axis.
    pub(crate) fn new<V: Vector>(p: &Particles<'_, V>, ratio: f64) -> Option<Self> {
        let d = V::DIM;
        let n = p.len();
        let spacing = (p.domain.volume() / n as f64).powf(1.0 / d as f64);
        let mut cells = [1usize; 3];
        let mut h = [1.0f64; 3];
        for a in 0..d {
            let l = p.domain.length().get(a);
            let mut m = (l / (ratio * spacing)).round() as usize;
            if m < 4 {
                return None;
            }
            // A multiple of 2^k with 16 ≤ m / 2^k < 32, so that the grid halves k times: the
            // cells change by at most 1/32.
            if m >= 32 {
                let k = (m / 16).ilog2();
                m = (m + (1 << (k - 1))) >> k << k;
            }
            cells[a] = m;
            h[a] = l / m as f64;
        }
        let nodes: usize = cells[..d].iter().product();
        let lower = p.domain.lower();
        let mut cell = vec![[0u32; 3]; n];
        let mut fraction = vec![[0.0; 3]; n];
        cell.par_iter_mut()
            .zip(fraction.par_iter_mut())
            .enumerate()
            .with_min_len(CHUNK)
            .for_each(|(i, (c, w))| {
                let x = p.domain.wrap(p.positions[i]);
                for a in 0..d {
                    let t = (x.get(a) - lower.get(a)) / h[a];
                    let k = (t.floor().max(0.0) as usize).min(cells[a] - 1);
                    c[a] = k as u32;
                    // The fraction lies in [0, 1] (1 only for a position rounded onto the
                    // upper face, where the spline values equal those at 0 in the next cell).
                    w[a] = (t - k as f64).clamp(0.0, 1.0);
                }
            });
        let mut space = Splines {
            d,
            cells,
            nodes,
            cell,
            fraction,
            bucket_start: Vec::new(),
            bucket: Vec::new(),
            h,
        };
        space.bucket_particles();
        Some(space)
    }

    /// The per-axis weights of particle `i`: the four spline values of its nodes, then their
    /// derivatives divided by `H`.
    #[inline]
    pub(crate) fn weights(&self, i: usize) -> [[f64; 8]; 3] {
        let mut w = [[0.0; 8]; 3];
        for (a, w) in w.iter_mut().enumerate().take(self.d) {
            *w = cubic(self.fraction[i][a]);
            for v in &mut w[4..] {
                *v /= self.h[a];
            }
        }
        w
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

    /// The `4^d` offsets of a particle's nodes.
    pub(crate) fn offsets(&self) -> impl Iterator<Item = [usize; 3]> + '_ {
        (0..4usize.pow(self.d as u32)).map(|f| {
            let mut o = [0; 3];
            for (a, v) in o.iter_mut().enumerate().take(self.d) {
                *v = (f >> (2 * a)) & 3;
            }
            o
        })
    }

    /// Per axis, the contributions to the linear index of the nodes `cell − 1 + o`,
    /// `o = 0 … 3`, of particle `i`.
    #[inline]
    fn node_indices<const D: usize>(&self, i: usize) -> [[usize; 4]; D] {
        let mut stride = 1;
        std::array::from_fn(|a| {
            let m = self.cells[a];
            let out = std::array::from_fn(|o| {
                // cell − 1 + o + m < 3m since m ≥ 4.
                let mut k = self.cell[i][a] as usize + m - 1 + o;
                while k >= m {
                    k -= m;
                }
                k * stride
            });
            stride *= m;
            out
        })
    }

    /// `z += P c` (fine layout `i (1 + d) d`, coarse layout `K d`).
    pub(crate) fn prolong_add(&self, c: &[f64], z: &mut [f64]) {
        match self.d {
            1 => self.prolong_add_in::<1, 2>(c, z),
            2 => self.prolong_add_in::<2, 6>(c, z),
            _ => self.prolong_add_in::<3, 12>(c, z),
        }
    }

    fn prolong_add_in<const D: usize, const M: usize>(&self, c: &[f64], z: &mut [f64]) {
        let bs = 1 + D;
        z.par_chunks_mut(M)
            .enumerate()
            .with_min_len(CHUNK)
            .for_each(|(i, zi)| {
                let nodes = self.node_indices::<D>(i);
                let w = &self.weights(i);
                for f in 0..1usize << (2 * D) {
                    let o: [usize; D] = std::array::from_fn(|a| (f >> (2 * a)) & 3);
                    let k: usize = (0..D).map(|a| nodes[a][o[a]]).sum();
                    let (v, g) = tensor_of::<D>(w, o);
                    for al in 0..D {
                        let ck = c[k * D + al];
                        zi[al * bs] += v * ck;
                        for b in 0..D {
                            zi[al * bs + 1 + b] += 0.5 * g[b] * ck;
                        }
                    }
                }
            });
    }

    /// `y = Pᵀ r`: each cell sums its particles' contributions to its `4^d` nodes, then each
    /// node gathers from the `4^d` cells around it (fixed orders: bitwise independent of the
    /// thread count). `local` holds `4^d d` values per cell.
    pub(crate) fn restrict(&self, r: &[f64], y: &mut [f64], local: &mut [f64]) {
        match self.d {
            1 => self.restrict_in::<1, 2>(r, y, local),
            2 => self.restrict_in::<2, 6>(r, y, local),
            _ => self.restrict_in::<3, 12>(r, y, local),
        }
    }

    fn restrict_in<const D: usize, const M: usize>(
        &self,
        r: &[f64],
        y: &mut [f64],
        local: &mut [f64],
    ) {
        let bs = 1 + D;
        let per_cell = (1usize << (2 * D)) * D;
        local
            .par_chunks_mut(per_cell)
            .enumerate()
            .with_min_len(64)
            .for_each(|(cell, acc)| {
                acc.fill(0.0);
                for &i in &self.bucket[self.bucket_start[cell]..self.bucket_start[cell + 1]] {
                    let i = i as usize;
                    let w = &self.weights(i);
                    let ri: &[f64; M] = r[i * M..(i + 1) * M].try_into().expect("a block");
                    for (f, acc) in acc.chunks_exact_mut(D).enumerate() {
                        let o: [usize; D] = std::array::from_fn(|a| (f >> (2 * a)) & 3);
                        let (v, g) = tensor_of::<D>(w, o);
                        for al in 0..D {
                            let mut s = v * ri[al * bs];
                            for b in 0..D {
                                s += 0.5 * g[b] * ri[al * bs + 1 + b];
                            }
                            acc[al] += s;
                        }
                    }
                }
            });
        y.par_chunks_mut(D)
            .enumerate()
            .with_min_len(256)
            .for_each(|(node, yk)| {
                let kk = self.coords(node);
                // Cell c sees node c − 1 + o: per axis, the index contributions of the cells
                // node + 1 − o.
                let mut stride = 1;
                let cells: [[usize; 4]; D] = std::array::from_fn(|a| {
                    let m = self.cells[a];
                    let out = std::array::from_fn(|o| {
                        let mut c = kk[a] + m + 1 - o;
                        while c >= m {
                            c -= m;
                        }
                        c * stride
                    });
                    stride *= m;
                    out
                });
                let mut sum = [0.0; D];
                for f in 0..1usize << (2 * D) {
                    let cell: usize = (0..D).map(|a| cells[a][(f >> (2 * a)) & 3]).sum();
                    let src = &local[cell * per_cell + f * D..][..D];
                    for al in 0..D {
                        sum[al] += src[al];
                    }
                }
                yk.copy_from_slice(&sum);
            });
    }

    /// Grid coordinates of a node or cell.
    #[inline]
    pub(crate) fn coords(&self, node: usize) -> [usize; 3] {
        digits(node, self.cells, self.d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::multilevel::grid::Nodes;
    use crate::multilevel::testing::with_jittered_system;
    use crate::testing::pseudo_random;
    use rsph_geometry::{DVec2, DVec3, Distribution, Domain, NeighborList};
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

    /// The grid of `Splines::new(p, ratio)` as a node grid.
    fn nodes_of(s: &Splines) -> Nodes {
        Nodes {
            d: s.d,
            cells: s.cells,
        }
    }

    fn two_scale_relation<V: Vector>(n: usize) {
        with_jittered_system::<V>(n, |sys| {
            let (fine, coarse) = (
                Splines::new(sys.p, 2.0).unwrap(),
                Splines::new(sys.p, 4.0).unwrap(),
            );
            let d = V::DIM;
            assert!((0..d).all(|a| fine.cells[a] == 2 * coarse.cells[a]));
            let c = pseudo_random(coarse.nodes * d, 4);
            let mut direct = vec![0.0; sys.p.len() * d * (1 + d)];
            coarse.prolong_add(&c, &mut direct);
            let mut refined = vec![0.0; fine.nodes * d];
            nodes_of(&fine).prolong_add(&nodes_of(&coarse), &c, &mut refined, d);
            let mut nested = vec![0.0; direct.len()];
            fine.prolong_add(&refined, &mut nested);
            let scale = direct.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let worst = direct
                .iter()
                .zip(&nested)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(
                worst <= 1e-13 * scale,
                "{}D: {worst:e} of {scale:e}",
                V::DIM
            );
        });
    }

    #[test]
    fn the_spline_grids_are_nested_by_the_two_scale_relation() {
        // The B-splines of spacing 2H are those of spacing H combined by the mask
        // [1, 4, 6, 4, 1]/8 per axis: P_{2H} c = P_H (S c) at every particle, values and
        // gradients (sums of a few products of O(1) numbers: 1e-13 is a few hundred round-offs).
        two_scale_relation::<f64>(64);
        two_scale_relation::<DVec2>(32);
        two_scale_relation::<DVec2>(16);
        two_scale_relation::<DVec3>(16);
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
