//! The coarse matrix `Pᵀ K P` of the two-level solver assembled in one sweep over the pairs
//! (`docs/theory.md` §11, "The two-level solver"), row by row over the node offsets into the
//! banded storage of [`Grid`].

use crate::multilevel::grid::{Grid, digits};
use crate::multilevel::splines::{Splines, cubic, tensor};
use crate::system::{System, unit_and};
use rayon::prelude::*;
use rsph_geometry::Vector;

/// Nodes `K` and `L` interact when some pair joins the supports of `B_K` and `B_L`: at most
/// `3 + ⌈R/H⌉` nodes apart per axis, for pairs shorter than `R`.
fn reach(radius: f64, h: f64) -> usize {
    3 + (radius / h).ceil() as usize
}

impl Splines {
    /// `Pᵀ K P` assembled from the pairs, by rows over the node offsets (`docs/theory.md` §11,
    /// "The two-level solver"; the constants are its null space). With `Q_i = (B_K(x_i), ½∇B_K(x_i))_K`, the pair bracket of `P c` is
    /// `(u_i − w_j)·c` with `u_i = Q_i (1, s_ij)` and `w_j(s)_L = B_L(x_j) − ½ s·∇B_L(x_j)`, so
    ///
    /// `Pᵀ K P = Σ_i Q_i Y_i`,   `Y_i = D_i Q_iᵀ − Σ_j ω_ij (1, s_ij) w_j(s_ij)ᵀ`,
    ///
    /// with `D_i = Σ_j ω_ij (1, s_ij)(1, s_ij)ᵀ`. `Y_i` lives on the `(4 + 2g)^d` nodes within
    /// `g = ⌈R/H⌉` cells of the cell of `x_i` (no pair is longer than `R`); the B-splines of
    /// `x_j` are evaluated at `x_i + s_ij`, in the cell frame of `x_i`. Each row is stored
    /// densely over the offsets `L − K`, at most `reach` nodes per axis. The cells are swept
    /// in slabs along the last axis: a slab writes only the rows of the four node layers its
    /// cells touch, so slabs four apart run in parallel, and every entry is summed in the
    /// same order for any thread count.
    pub(crate) fn matrix<V: Vector>(&self, sys: &System<'_, '_, V>) -> Grid {
        let d = V::DIM;
        let p = sys.p;
        let radius = p.neighbors.radius();
        let lower = p.domain.lower();
        let last = d - 1;
        // Per axis: cells a pair can span (g), the window of Y_i (4 + 2g nodes) and the band
        // of a row (offsets within ±reach = ±(3 + g)).
        let (mut g, mut win, mut width) = ([0isize; 3], [1usize; 3], [1usize; 3]);
        for a in 0..d {
            let rho = reach(radius, self.h[a]);
            g[a] = rho as isize - 3;
            win[a] = 2 * rho - 2;
            width[a] = 2 * rho + 1;
        }
        let band: usize = width[..d].iter().product();
        let window: usize = win[..d].iter().product();
        let rows_of_window = window / win[0];
        let layer: usize = self.cells[..last].iter().product();
        let m_last = self.cells[last];
        let nb = 4usize.pow(d as u32);
        // The 4^d node offsets of a particle, first axis fastest.
        let offsets: Vec<[usize; 3]> = self.offsets().collect();
        // Constant positions, first axis fastest: of node o in the window (`node_at`), of the
        // run of four nodes o = (0, r) in the window (`run_at`), and of window row r in the
        // band of the row of node o (`band_at[o · rows + r]`; window position P lies at band
        // position P + 3 − o per axis).
        let position = |digit: &dyn Fn(usize) -> usize, radix: &[usize; 3]| {
            let (mut at, mut stride) = (0, 1);
            for a in 0..d {
                at += digit(a) * stride;
                stride *= radix[a];
            }
            at
        };
        let node_at: Vec<usize> = offsets.iter().map(|o| position(&|a| o[a], &win)).collect();
        let run_at: Vec<usize> = (0..nb / 4).map(|r| node_at[4 * r]).collect();
        let band_at: Vec<usize> = offsets
            .iter()
            .flat_map(|o| {
                (0..rows_of_window).map(move |r| {
                    let row = digits(r * win[0], win, d);
                    position(&|a| row[a] + 3 - o[a], &width)
                })
            })
            .collect();
        let mut values = vec![0.0f64; self.nodes * band];
        let mut layers: Vec<Option<&mut [f64]>> =
            values.chunks_mut(layer * band).map(Some).collect();
        // Slab colours: residues modulo 4, and the (at most three) slabs past the last multiple
        // of 4 on their own, so that same-colour slabs are at least 4 layers apart.
        let full = m_last / 4 * 4;
        let mut colours: Vec<Vec<usize>> = (0..4).map(|r| (r..full).step_by(4).collect()).collect();
        colours.extend((full..m_last).map(|y| vec![y]));
        for colour in colours {
            let tasks: Vec<(usize, [&mut [f64]; 4])> = colour
                .iter()
                .map(|&y| {
                    let rows = std::array::from_fn(|q| {
                        layers[(y + m_last - 1 + q) % m_last]
                            .take()
                            .expect("slabs of one colour touch disjoint layers")
                    });
                    (y, rows)
                })
                .collect();
            let done: Vec<(usize, [&mut [f64]; 4])> = tasks
                .into_par_iter()
                .map(|(y, rows)| {
                    let mut yw = vec![0.0; (1 + d) * window];
                    let mut w = vec![0.0; nb];
                    let mut q = vec![[0.0; 4]; nb];
                    for slab_cell in 0..layer {
                        let cell = y * layer + slab_cell;
                        for &i in &self.bucket[self.bucket_start[cell]..self.bucket_start[cell + 1]]
                        {
                            let i = i as usize;
                            let xi = p.positions[i];
                            let ci = self.cell[i];
                            let xw = p.domain.wrap(xi);
                            let fi: [f64; 3] = std::array::from_fn(|a| {
                                if a < d {
                                    (xw.get(a) - lower.get(a)) / self.h[a] - ci[a] as f64
                                } else {
                                    0.0
                                }
                            });
                            yw.fill(0.0);
                            let mut diag = [0.0; 16];
                            for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                                let om = sys.omega[k];
                                if om == 0.0 {
                                    continue;
                                }
                                let s = p.domain.displacement(p.positions[j as usize], xi);
                                let v = unit_and(s);
                                for x in 0..=d {
                                    for z in 0..=d {
                                        diag[x * 4 + z] += om * v[x] * v[z];
                                    }
                                }
                                // w_j per node, as P − S over the axes, with P the product of
                                // the weights and S the ½ s·∇ terms; and the window start.
                                let mut at0 = 0;
                                let mut axis = [[0.0; 8]; 3];
                                for a in (0..d).rev() {
                                    // x_j's cell relative to x_i's: |dc| ≤ g since |s| ≤ R
                                    // and the fraction is below 1; the clamp only catches a
                                    // sum rounded onto the next integer, where the cubic
                                    // pieces of the two cells agree to round-off (C²).
                                    let t = fi[a] + s.get(a) / self.h[a];
                                    let dc = (t.floor() as isize).clamp(-g[a], g[a]);
                                    let c = cubic(t - dc as f64);
                                    for o in 0..4 {
                                        axis[a][o] = c[o];
                                        axis[a][4 + o] = 0.5 * s.get(a) * c[4 + o] / self.h[a];
                                    }
                                    at0 = at0 * win[a] + (dc + g[a]) as usize;
                                }
                                for (f, o) in offsets.iter().enumerate() {
                                    let (mut pp, mut ss) = (1.0, 0.0);
                                    for a in 0..d {
                                        ss = ss * axis[a][o[a]] + pp * axis[a][4 + o[a]];
                                        pp *= axis[a][o[a]];
                                    }
                                    w[f] = om * (pp - ss);
                                }
                                // Y_i −= ω (1, s) w_jᵀ, node rows of four along the first axis.
                                for x in 0..=d {
                                    let yx = &mut yw[x * window..(x + 1) * window];
                                    for (r, wr) in w.chunks_exact(4).enumerate() {
                                        let at = at0 + run_at[r];
                                        for (yv, wv) in yx[at..at + 4].iter_mut().zip(wr) {
                                            *yv -= v[x] * wv;
                                        }
                                    }
                                }
                            }
                            // Q_i, and Y_i += D_i Q_iᵀ on the nodes of x_i (cell offset 0).
                            let mut at0 = 0;
                            for a in (0..d).rev() {
                                at0 = at0 * win[a] + g[a] as usize;
                            }
                            let weights = self.weights(i);
                            for (f, o) in offsets.iter().enumerate() {
                                let (b, grad) = tensor(&weights, *o, d);
                                let mut col = [0.0; 4];
                                col[0] = b;
                                for a in 0..d {
                                    col[1 + a] = 0.5 * grad[a];
                                }
                                q[f] = col;
                                let at = at0 + node_at[f];
                                for x in 0..=d {
                                    yw[x * window + at] +=
                                        (0..=d).map(|z| diag[x * 4 + z] * col[z]).sum::<f64>();
                                }
                            }
                            // Rows K = cell − 1 + o_i: += Q_i[o_i] · Y_i, one window row (along
                            // the first axis) at a time.
                            for (f, oi) in offsets.iter().enumerate() {
                                let row = &mut rows[oi[last]][self.row_in_layer(ci, *oi) * band..]
                                    [..band];
                                let qf = q[f];
                                for r in 0..rows_of_window {
                                    let at = band_at[f * rows_of_window + r];
                                    let dst = &mut row[at..at + win[0]];
                                    let src = r * win[0];
                                    for x in 0..=d {
                                        let yx = &yw[x * window + src..x * window + src + win[0]];
                                        for (o, yv) in dst.iter_mut().zip(yx) {
                                            *o += qf[x] * yv;
                                        }
                                    }
                                }
                            }
                        }
                    }
                    (y, rows)
                })
                .collect();
            for (y, rows) in done {
                for (q, r) in rows.into_iter().enumerate() {
                    layers[(y + m_last - 1 + q) % m_last] = Some(r);
                }
            }
        }
        drop(layers);
        Grid {
            d,
            cells: self.cells,
            nodes: self.nodes,
            reach: std::array::from_fn(|a| if a < d { 3 + g[a] as usize } else { 0 }),
            h: self.h,
            values,
        }
    }

    /// The position of node `cell − 1 + o` of a particle in its layer of the last axis.
    #[inline]
    fn row_in_layer(&self, cell: [u32; 3], o: [usize; 3]) -> usize {
        let mut idx = 0;
        for a in (0..self.d - 1).rev() {
            let m = self.cells[a];
            idx = idx * m + (cell[a] as usize + m - 1 + o[a]) % m;
        }
        idx
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::multilevel::testing::with_jittered_system;
    use crate::testing::pseudo_random;
    use rsph_geometry::{DVec2, DVec3, Distribution, Domain, NeighborList};
    use rsph_kernels::{Kernel, KernelKind};
    use rsph_operators::{Particles, Renormalization};

    /// `Pᵀ K P` column by column: `Pᵀ (K (P e_L))` for every node `L`, with the matrix-free
    /// `K` (dense, node 0 pinned, lower triangle).
    fn probed<V: Vector>(sys: &System<'_, '_, V>, s: &Splines) -> Vec<f64> {
        let (n, d, nodes) = (sys.p.len(), s.d, s.nodes);
        let m = d * (1 + d);
        let mut dense = vec![0.0; nodes * nodes];
        let mut c = vec![0.0; nodes * d];
        let (mut x, mut q) = (vec![0.0; n * m], vec![0.0; n * m]);
        let mut y = vec![0.0; nodes * d];
        let mut local = vec![0.0; nodes * 4usize.pow(d as u32) * d];
        for col in 0..nodes {
            c.fill(0.0);
            c[col * d] = 1.0;
            x.fill(0.0);
            s.prolong_add(&c, &mut x);
            sys.apply(&x, &mut q);
            s.restrict(&q, &mut y, &mut local);
            for row in col..nodes {
                dense[row * nodes + col] = if col == 0 {
                    if row == 0 { 1.0 } else { 0.0 }
                } else {
                    y[row * d]
                };
            }
        }
        dense
    }

    /// The assembled lower triangle, dense.
    fn assembled<V: Vector>(sys: &System<'_, '_, V>, s: &Splines) -> Vec<f64> {
        let nodes = s.nodes;
        lower_dense(&s.matrix(sys), nodes)
    }

    /// The pinned lower triangle of a grid matrix, dense.
    fn lower_dense(grid: &Grid, nodes: usize) -> Vec<f64> {
        let (col_ptr, row_idx, values) = grid.lower_triangle();
        let mut dense = vec![0.0; nodes * nodes];
        for col in 0..nodes {
            for k in col_ptr[col]..col_ptr[col + 1] {
                assert!(row_idx[k] >= col, "an entry above the diagonal");
                dense[row_idx[k] * nodes + col] = values[k];
            }
        }
        dense
    }

    /// The largest difference of two dense pinned matrices, and the largest entry of the first
    /// apart from the pinned (0, 0).
    fn difference(want: &[f64], got: &[f64]) -> (f64, f64) {
        let scale = want[1..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let worst = want
            .iter()
            .zip(got)
            .fold(0.0f64, |m, (w, g)| m.max((w - g).abs()));
        (worst, scale)
    }

    fn direct_assembly_matches_probing<V: Vector>(n: usize, eta: f64, ratio: f64) {
        let domain = Domain::<V>::unit_periodic();
        let set = Distribution::Jittered {
            amplitude: 0.4,
            seed: 3,
        }
        .generate(&domain, &vec![n; V::DIM])
        .unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, V::DIM, eta * set.spacing()).unwrap();
        let nl = NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
        let p = Particles::new(&domain, set.positions(), set.volumes(), &nl, &kernel);
        let b = Renormalization::compute(&p, Default::default()).unwrap();
        let mut a = Vec::new();
        let sys = System::with_targets(&p, &b, &mut a, None).unwrap();
        let s = Splines::new(&p, ratio).unwrap();
        let (want, got) = (probed(&sys, &s), assembled(&sys, &s));
        // Both sum the same ~10² products per entry in different orders: 1e-12 of the
        // largest entry is a few hundred round-offs.
        let (worst, scale) = difference(&want, &got);
        assert!(
            worst <= 1e-12 * scale,
            "{}D, {n} per axis, {} cells: off by {worst:e} of {scale:e}",
            V::DIM,
            s.cells[0]
        );
        // A coupling beyond the diagonal that the probing sees, so the test has content.
        assert!(want.iter().filter(|v| v.abs() > 1e-6 * scale).count() > 2 * s.nodes);
    }

    #[test]
    fn direct_assembly_of_the_coarse_matrix_matches_column_probing() {
        // Grids of 12, 4 and 5 cells per axis: on the short ones the couplings (up to 5 nodes
        // away) wrap around onto the same node, and their entries must be summed.
        direct_assembly_matches_probing::<f64>(48, 1.5, 2.0);
        direct_assembly_matches_probing::<DVec2>(24, 1.5, 2.0);
        direct_assembly_matches_probing::<DVec2>(8, 1.5, 2.0);
        direct_assembly_matches_probing::<DVec2>(15, 2.0, 3.0);
        direct_assembly_matches_probing::<DVec3>(8, 1.5, 2.0);
    }

    fn galerkin_matches_assembly<V: Vector>(n: usize) {
        with_jittered_system::<V>(n, |sys| {
            let (fine, coarse) = (
                Splines::new(sys.p, 2.0).unwrap(),
                Splines::new(sys.p, 4.0).unwrap(),
            );
            let galerkin = fine.matrix(sys).coarsen().expect("an even grid");
            assert_eq!(galerkin.nodes, coarse.nodes);
            let want = lower_dense(&coarse.matrix(sys), coarse.nodes);
            let got = lower_dense(&galerkin, coarse.nodes);
            // Both sum ~10³ products per entry in different orders.
            let (worst, scale) = difference(&want, &got);
            assert!(
                worst <= 1e-12 * scale,
                "{}D, {} cells: {worst:e} of {scale:e}",
                V::DIM,
                coarse.cells[0]
            );
        });
    }

    #[test]
    fn galerkin_coarsening_matches_the_direct_assembly_on_the_coarser_grid() {
        // The spaces are nested, so Sᵀ (P_Hᵀ K P_H) S = P_{2H}ᵀ K P_{2H} exactly: the coarsened
        // matrix of the grid of spacing H against the one assembled from the pairs on the
        // grid of spacing 2H. Coarse grids of 16, 8 and 4 nodes per axis (on the short ones
        // the band wraps around several times).
        galerkin_matches_assembly::<f64>(64);
        galerkin_matches_assembly::<DVec2>(32);
        galerkin_matches_assembly::<DVec2>(16);
        galerkin_matches_assembly::<DVec3>(16);
    }

    #[test]
    fn the_banded_product_matches_the_assembled_matrix() {
        // Grid::apply against the dense symmetric matrix of the lower triangle (node 0, which
        // the triangle pins, held at zero), on grids of 12 and 4 nodes per axis.
        for n in [24, 8] {
            with_jittered_system::<DVec2>(n, |sys| {
                let grid = Splines::new(sys.p, 2.0).unwrap().matrix(sys);
                let nodes = grid.nodes;
                let lower = lower_dense(&grid, nodes);
                let mut x = pseudo_random(nodes * 2, 3);
                x[0] = 0.0;
                x[1] = 0.0;
                let mut y = vec![0.0; nodes * 2];
                grid.apply(&x, &mut y, 2);
                let scale = lower.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                for k in 1..nodes {
                    for q in 0..2 {
                        let want: f64 = (1..nodes)
                            .map(|l| lower[k.max(l) * nodes + k.min(l)] * x[l * 2 + q])
                            .sum();
                        let got = y[k * 2 + q];
                        assert!((want - got).abs() <= 1e-11 * scale, "{n}: row {k}");
                    }
                }
            });
        }
    }
}
