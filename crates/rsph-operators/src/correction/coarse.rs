//! The coarse level of the two-level preconditioner (`docs/theory.md` §11, "Solvers"): the
//! multipliers of a smooth field `φ = Σ_K c_K B_K` in periodic cubic B-splines on a grid of
//! spacing `H`, `λ_i = φ(x_i)`, `μ_i = ∇φ(x_i)/2` — the near-null modes of `K`, whose pair
//! brackets are the trapezoidal-rule errors of `φ`. The coarse matrix `Pᵀ K P` is assembled in
//! one sweep over the pairs, coarsened on grids of spacing `2H`, `4H`, … by the two-scale
//! relation of the B-splines, and the coarsest is factorised by sparse Cholesky in
//! nested-dissection order; the levels between are smoothed by damped Jacobi.

mod grid;

use super::{CHUNK, Factor, System, unit_and};
use crate::{OperatorError, Particles};
use grid::{Grid, Nodes};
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

/// The coarse levels: the B-spline space, the hierarchy of its grids with their matrices, and
/// the factor of the coarsest.
pub(super) struct Coarse {
    space: Splines,
    /// From the grid of `space` down, each on half as many nodes per axis as the one before;
    /// the coarsest is `coarsest`.
    levels: Vec<Level>,
    coarsest: Nodes,
    factor: Factor,
}

/// One coarse level above the coarsest: its matrix and its damped Jacobi smoother.
struct Level {
    matrix: Grid,
    /// `ω / A[K, K]`.
    smoother: Vec<f64>,
    /// Jacobi steps before and after the correction from the next level.
    steps: usize,
}

/// Jacobi steps and damping `ω λ̂` on the B-spline grid, whose products are the costliest
/// (their time is that of streaming its band from memory), and on the levels below it
/// (`docs/theory.md` §11, "The coarse hierarchy").
const FIRST_LEVEL_SMOOTHING: (usize, f64) = (1, 1.6);
const LEVEL_SMOOTHING: (usize, f64) = (2, 4.0 / 3.0);

/// Power iterations behind the damping of a level's smoother.
const POWER_STEPS: usize = 10;

/// Most nodes of a coarsest level (factorised): `4096` in 1D and 2D, `512` in 3D, where the
/// band of a row is `9³` nodes wide.
fn coarsest_nodes(d: usize) -> usize {
    if d == 3 { 512 } else { 4096 }
}

/// Periodic cubic B-splines on a grid, evaluated at the particles.
struct Splines {
    d: usize,
    /// Cells (= nodes) per axis.
    cells: [usize; 3],
    nodes: usize,
    /// Per particle and axis: its cell.
    cell: Vec<[u32; 3]>,
    /// Per particle and axis: its fraction of its cell, in [0, 1] (the weights are evaluated
    /// from it on the fly: cheaper than streaming them from memory).
    fraction: Vec<[f64; 3]>,
    /// Particles bucketed by cell (CSR).
    bucket_start: Vec<usize>,
    bucket: Vec<u32>,
    /// Cell widths.
    h: [f64; 3],
}

/// Work arrays of one coarse correction.
pub(super) struct Scratch {
    local: Vec<f64>,
    /// Per level: right-hand side, solution, residual (`nodes × d`).
    b: Vec<Vec<f64>>,
    x: Vec<Vec<f64>>,
    r: Vec<Vec<f64>>,
    rhs: faer::Mat<f64>,
}

impl Coarse {
    /// Builds the B-spline space with cells about `ratio` mean spacings wide, assembles
    /// `Pᵀ K P`, coarsens it by subdivision while the grid has more than
    /// [`coarsest_nodes`] nodes and an even number of nodes per axis, and factorises the
    /// coarsest matrix. `None` when the grid would have fewer than 4 cells on an axis.
    pub(super) fn build<V: Vector>(
        sys: &System<'_, '_, V>,
        ratio: f64,
    ) -> Result<Option<Self>, OperatorError> {
        Self::build_to(sys, ratio, coarsest_nodes(V::DIM))
    }

    /// [`Coarse::build`] with the coarsest level at most `coarsest` nodes (where the grid
    /// halves).
    pub(super) fn build_to<V: Vector>(
        sys: &System<'_, '_, V>,
        ratio: f64,
        coarsest: usize,
    ) -> Result<Option<Self>, OperatorError> {
        let Some(space) = Splines::new(sys.p, ratio) else {
            return Ok(None);
        };
        let mut grid = space.matrix(sys);
        let mut levels = Vec::new();
        while grid.nodes > coarsest {
            let Some(next) = grid.coarsen() else {
                break;
            };
            let (diag, bound) = grid.diagonal().ok_or_else(|| {
                OperatorError::CholeskyFailed(format!(
                    "coarse level {} of the two-level solver ({} B-spline nodes): a diagonal \
                     entry is not positive",
                    levels.len() + 1,
                    grid.nodes
                ))
            })?;
            // Damping c/λ̂ with λ̂ = min(Gershgorin bound, 1.25 × Rayleigh-quotient estimate)
            // and c = 1.6 or 4/3: ω λ_max < 2 unless λ_max exceeds the estimate 1.56-fold
            // (`docs/theory.md` §11, "The coarse hierarchy").
            let (steps, c) = if levels.is_empty() {
                FIRST_LEVEL_SMOOTHING
            } else {
                LEVEL_SMOOTHING
            };
            let estimate = grid.largest_eigenvalue(&diag, POWER_STEPS);
            let omega = c / bound.min(1.25 * estimate);
            let smoother = diag.iter().map(|a| omega / a).collect();
            levels.push(Level {
                matrix: std::mem::replace(&mut grid, next),
                smoother,
                steps,
            });
        }
        let factor = grid.factor().map_err(|e| match e {
            OperatorError::CholeskyFailed(what) => OperatorError::CholeskyFailed(format!(
                "coarsest level of the two-level solver ({} B-spline nodes): {what}",
                grid.nodes
            )),
            other => other,
        })?;
        Ok(Some(Self {
            space,
            levels,
            coarsest: grid.grid(),
            factor,
        }))
    }

    /// Work arrays for [`Coarse::correct`].
    pub(super) fn scratch(&self) -> Scratch {
        let d = self.space.d;
        let per_level = || {
            self.levels
                .iter()
                .map(|l| l.matrix.nodes)
                .chain([self.coarsest.count()])
                .map(|n| vec![0.0; n * d])
                .collect::<Vec<_>>()
        };
        Scratch {
            local: vec![0.0; self.space.nodes * 4usize.pow(d as u32) * d],
            b: per_level(),
            x: per_level(),
            r: per_level(),
            rhs: faer::Mat::zeros(self.coarsest.count(), d),
        }
    }

    /// The node grid of level `l` (`levels.len()` is the coarsest).
    fn grid(&self, l: usize) -> Nodes {
        self.levels
            .get(l)
            .map_or(self.coarsest, |level| level.matrix.grid())
    }

    /// `z += P B Pᵀ r`, with `B` the symmetric V-cycle of the coarse levels: on each level
    /// damped Jacobi steps (one on the B-spline grid, two below), the correction from the next
    /// level, as many steps again; on the coarsest the exact solve (`docs/theory.md` §11, "The coarse hierarchy"). With a single
    /// level, `B = (Pᵀ K P)⁻¹`.
    pub(super) fn correct(
        &self,
        r: &[f64],
        z: &mut [f64],
        s: &mut Scratch,
    ) -> Result<(), OperatorError> {
        self.space.restrict(r, &mut s.b[0], &mut s.local);
        self.cycle(s)?;
        self.space.prolong_add(&s.x[0], z);
        Ok(())
    }

    /// `x₀ = B b₀` on the B-spline grid (`s.b[0]`, `s.x[0]`), by the V-cycle of
    /// [`Coarse::correct`].
    fn cycle(&self, s: &mut Scratch) -> Result<(), OperatorError> {
        let d = self.space.d;
        let last = self.levels.len();
        // Down: smooth from zero, restrict the residual.
        for (l, level) in self.levels.iter().enumerate() {
            let (b, x, res) = (&s.b[l], &mut s.x[l], &mut s.r[l]);
            x.par_chunks_mut(d)
                .zip(b.par_chunks(d))
                .zip(level.smoother.par_iter())
                .with_min_len(CHUNK)
                .for_each(|((x, b), w)| {
                    for q in 0..d {
                        x[q] = w * b[q];
                    }
                });
            for _ in 1..level.steps {
                level.smooth(b, x, res, d);
            }
            level.matrix.apply(x, res, d);
            res.par_iter_mut()
                .zip(b.par_iter())
                .with_min_len(CHUNK)
                .for_each(|(q, b)| *q = b - *q);
            self.grid(l)
                .restrict(&self.grid(l + 1), &s.r[l], &mut s.b[l + 1], d);
        }
        // The coarsest level, exactly (node 0 pinned).
        let nodes = self.coarsest.count();
        for k in 0..nodes {
            for al in 0..d {
                s.rhs[(k, al)] = if k == 0 { 0.0 } else { s.b[last][k * d + al] };
            }
        }
        self.factor.solve_in_place(s.rhs.as_mut())?;
        for k in 0..nodes {
            for al in 0..d {
                s.x[last][k * d + al] = s.rhs[(k, al)];
            }
        }
        // Up: add the correction from below, smooth.
        for (l, level) in self.levels.iter().enumerate().rev() {
            let (upper, lower) = s.x.split_at_mut(l + 1);
            self.grid(l)
                .prolong_add(&self.grid(l + 1), &lower[0], &mut upper[l], d);
            for _ in 0..level.steps {
                level.smooth(&s.b[l], &mut s.x[l], &mut s.r[l], d);
            }
        }
        Ok(())
    }

    /// Coarse levels, the B-spline grid and the coarsest included.
    pub(super) fn levels(&self) -> usize {
        self.levels.len() + 1
    }

    /// Stored entries of the coarsest factor.
    pub(super) fn factor_entries(&self) -> usize {
        self.factor.symbolic.len_val()
    }

    /// Heap bytes of the coarse levels.
    pub(super) fn memory_bytes(&self) -> usize {
        let s = &self.space;
        s.cell.capacity() * 12
            + s.fraction.capacity() * 24
            + (s.bucket_start.capacity() + s.bucket.capacity() / 2) * 8
            + self
                .levels
                .iter()
                .map(|l| l.matrix.bytes() + l.smoother.capacity() * 8)
                .sum::<usize>()
            + self.factor.bytes()
    }
}

impl Level {
    /// One damped Jacobi step `x += ω D⁻¹ (b − A x)`, with `r` as work.
    fn smooth(&self, b: &[f64], x: &mut [f64], r: &mut [f64], d: usize) {
        self.matrix.apply(x, r, d);
        x.par_chunks_mut(d)
            .zip(r.par_chunks(d))
            .zip(b.par_chunks(d))
            .zip(self.smoother.par_iter())
            .with_min_len(CHUNK)
            .for_each(|(((x, r), b), w)| {
                for q in 0..d {
                    x[q] += w * (b[q] - r[q]);
                }
            });
    }
}

impl Splines {
    /// The grid with cells about `ratio` mean spacings wide, evaluated at the particles; `None` below 4 cells per axis.
    fn new<V: Vector>(p: &Particles<'_, V>, ratio: f64) -> Option<Self> {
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
    fn weights(&self, i: usize) -> [[f64; 8]; 3] {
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
    fn offsets(&self) -> impl Iterator<Item = [usize; 3]> + '_ {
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
    fn prolong_add(&self, c: &[f64], z: &mut [f64]) {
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
    fn restrict(&self, r: &[f64], y: &mut [f64], local: &mut [f64]) {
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
    fn coords(&self, node: usize) -> [usize; 3] {
        digits(node, self.cells, self.d)
    }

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
    fn matrix<V: Vector>(&self, sys: &System<'_, '_, V>) -> Grid {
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
        let b = crate::Renormalization::compute(&p, Default::default()).unwrap();
        let mut a = Vec::new();
        let sys = System::new(&p, &b, &mut a).unwrap();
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

    /// The system of a jittered set of `n` particles per axis (ε = 1.5h), passed to `f`.
    fn with_jittered_system<V: Vector>(n: usize, f: impl FnOnce(&System<'_, '_, V>)) {
        let domain = Domain::<V>::unit_periodic();
        let set = Distribution::Jittered {
            amplitude: 0.4,
            seed: 11,
        }
        .generate(&domain, &vec![n; V::DIM])
        .unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, V::DIM, 1.5 * set.spacing()).unwrap();
        let nl = NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
        let p = Particles::new(&domain, set.positions(), set.volumes(), &nl, &kernel);
        let b = crate::Renormalization::compute(&p, Default::default()).unwrap();
        let mut a = Vec::new();
        f(&System::new(&p, &b, &mut a).unwrap());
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

    /// Runs `f` on the system of a 2D random set (uniform positions, Voronoi volumes, ε = 2h).
    fn with_random_system(n: usize, f: impl FnOnce(&System<'_, '_, DVec2>)) {
        let domain = Domain::<DVec2>::unit_periodic();
        let set = Distribution::Random { seed: 5 }
            .generate(&domain, &[n, n])
            .unwrap();
        let x = set.positions().to_vec();
        let w = crate::voronoi_volumes(&domain, &x).unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, 2, 2.0 * set.spacing()).unwrap();
        let nl = NeighborList::build(&domain, &x, kernel.support_radius()).unwrap();
        let p = Particles::new(&domain, &x, &w, &nl, &kernel);
        let b = crate::Renormalization::compute(&p, Default::default()).unwrap();
        let mut a = Vec::new();
        f(&System::new(&p, &b, &mut a).unwrap());
    }

    fn pseudo_random(len: usize, seed: usize) -> Vec<f64> {
        (0..len)
            .map(|k| (((k + 7 * seed) * 7919 % 1009) as f64 - 504.0) / 291.0)
            .collect()
    }

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    #[test]
    fn the_system_is_at_most_twice_its_block_diagonal() {
        // xᵀ K x ≤ 2 xᵀ D x, the bound behind the smoother's damping: with x = D⁻¹ y,
        // xᵀ D x = yᵀ x. Also not loose by much: some vector gets above 1.
        with_random_system(20, |sys| {
            let len = sys.p.len() * 6;
            let (mut z, mut kz) = (vec![0.0; len], vec![0.0; len]);
            let mut largest = 0.0f64;
            for seed in 0..20 {
                let y = pseudo_random(len, seed);
                sys.precondition(&y, &mut z);
                sys.apply(&z, &mut kz);
                let ratio = dot(&z, &kz) / dot(&y, &z);
                assert!(ratio <= 2.0 * (1.0 + 1e-12), "seed {seed}: {ratio}");
                largest = largest.max(ratio);
            }
            // A random vector is rough, so it sees the top of the spectrum.
            assert!(largest > 1.0, "{largest}");
        });
    }

    #[test]
    fn the_two_level_cycle_is_symmetric_positive_definite() {
        // ⟨B r, s⟩ = ⟨r, B s⟩ to round-off and ⟨B r, r⟩ > 0, for the cycle of the solver on a
        // random set: with the coarse matrix factorised (one coarse level), and with the
        // V-cycle down to a grid of 16 nodes (three levels: 16², 8², 4²).
        cycle_is_spd(24, 4096, 1);
        cycle_is_spd(32, 16, 3);
    }

    fn cycle_is_spd(n: usize, coarsest: usize, levels: usize) {
        with_random_system(n, |sys| {
            let coarse = Coarse::build_to(sys, super::super::COARSE_RATIO, coarsest)
                .unwrap()
                .unwrap();
            assert_eq!(coarse.levels(), levels);
            let mut scratch = coarse.scratch();
            let len = sys.p.len() * 6;
            let mut cycle = super::super::Cycle::new(len);
            let mut apply = |r: &[f64]| {
                let mut z = vec![0.0; len];
                sys.precondition(r, &mut z);
                cycle.apply(sys, &coarse, &mut scratch, r, &mut z).unwrap();
                z
            };
            // The roughest mode, by power iteration on D⁻¹ K: with a damping past 2/λ_max the
            // smoother amplifies it and ⟨B r, r⟩ turns negative on r = K v.
            let mut v = pseudo_random(len, 99);
            let (mut kv, mut next) = (vec![0.0; len], vec![0.0; len]);
            for _ in 0..40 {
                sys.apply(&v, &mut kv);
                sys.precondition(&kv, &mut next);
                let norm = dot(&next, &next).sqrt();
                v.iter_mut().zip(&next).for_each(|(v, n)| *v = n / norm);
            }
            sys.apply(&v, &mut kv);
            assert!(dot(&apply(&kv), &kv) > 0.0);
            for seed in 0..6 {
                let r = pseudo_random(len, 2 * seed);
                let q = pseudo_random(len, 2 * seed + 1);
                let (br, bq) = (apply(&r), apply(&q));
                let (x1, x2) = (dot(&br, &q), dot(&r, &bq));
                let size = dot(&br, &br).sqrt() * dot(&q, &q).sqrt();
                assert!((x1 - x2).abs() <= 1e-10 * size, "seed {seed}: {x1} vs {x2}");
                assert!(dot(&br, &r) > 0.0, "seed {seed}");
            }
        });
    }

    #[test]
    fn the_v_cycle_contracts_the_error_in_energy() {
        // On the B-spline grid of a random set with three levels (16², 8², 4² nodes): the
        // V-cycle B is symmetric and its error propagation E = I − B A contracts in the energy
        // norm, ‖E x‖_A < ‖x‖_A, on random vectors and on the roughest mode of D⁻¹ A (found by
        // power iteration), which a smoother damped past 2/λ_max amplifies.
        with_random_system(32, |sys| {
            let coarse = Coarse::build_to(sys, super::super::COARSE_RATIO, 16)
                .unwrap()
                .unwrap();
            assert_eq!(coarse.levels(), 3);
            let a = &coarse.levels[0].matrix;
            let len = a.nodes * 2;
            let mut s = coarse.scratch();
            let mut apply_b = |b: &[f64]| {
                s.b[0].copy_from_slice(b);
                coarse.cycle(&mut s).unwrap();
                s.x[0].clone()
            };
            let product = |x: &[f64]| {
                let mut y = vec![0.0; len];
                a.apply(x, &mut y, 2);
                y
            };
            let energy = |x: &[f64]| dot(x, &product(x));
            let (diag, _) = a.diagonal().unwrap();
            let mut rough = pseudo_random(len, 7);
            for _ in 0..200 {
                let mut y = product(&rough);
                y.iter_mut()
                    .enumerate()
                    .for_each(|(k, v)| *v /= diag[k / 2]);
                let norm = dot(&y, &y).sqrt();
                rough = y.iter().map(|v| v / norm).collect();
            }
            let mut vectors: Vec<Vec<f64>> = (0..4).map(|k| pseudo_random(len, 20 + k)).collect();
            vectors.push(rough);
            for (k, x) in vectors.iter().enumerate() {
                let bax = apply_b(&product(x));
                let ex: Vec<f64> = x.iter().zip(&bax).map(|(x, b)| x - b).collect();
                let (before, after) = (energy(x), energy(&ex));
                assert!(after < before, "vector {k}: {after:e} ≥ {before:e}");
            }
            let (r, q) = (pseudo_random(len, 40), pseudo_random(len, 41));
            let (br, bq) = (apply_b(&r), apply_b(&q));
            let (x1, x2) = (dot(&br, &q), dot(&r, &bq));
            assert!((x1 - x2).abs() <= 1e-10 * dot(&br, &br).sqrt() * dot(&q, &q).sqrt());
        });
    }

    #[test]
    fn the_conjugate_gradient_ends_where_its_true_residual_stalls() {
        // Asked for 1e-15, below what round-off lets the true residual reach from a cold start
        // on this set (measured: it ends at 42 iterations), the recursive residual still gets
        // there; the true one, checked at each restart, does not. The solve must end (flagged
        // as stalled, for the refinement rounds to go on) instead of restarting until the
        // iteration limit.
        with_random_system(24, |sys| {
            let coarse = Coarse::build(sys, super::super::COARSE_RATIO)
                .unwrap()
                .unwrap();
            let mut scratch = coarse.scratch();
            let mut cycle = super::super::Cycle::new(sys.rhs.len());
            let mut lambda = vec![0.0; sys.rhs.len()];
            let iterations = sys
                .conjugate_gradient(&mut lambda, 1e-15, 5000, &mut |r, z| {
                    cycle.apply(sys, &coarse, &mut scratch, r, z)
                })
                .unwrap();
            assert!(sys.stalled.load(std::sync::atomic::Ordering::Relaxed));
            assert!(iterations < 1000, "{iterations} iterations");
            let mut r = vec![0.0; lambda.len()];
            sys.true_residual(&lambda, &mut r);
            let res = sys.residual_norm(&r);
            assert!(res[0].max(res[1]) < 1e-12, "{res:?}");
        });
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
