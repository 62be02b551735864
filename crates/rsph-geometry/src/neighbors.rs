//! Fixed-radius neighbour search: a cell-linked list built by counting sort, with the neighbour
//! lists of all particles stored compactly (CSR offsets + indices).
//!
//! Cost: O(N) to bin the particles, O(N · 3^d · n_cell) distance tests to list the neighbours,
//! where n_cell is the mean number of particles per cell (cells are at least `radius` wide).
//! The listing is parallel over blocks of particles (rayon) and its result does not depend on the
//! number of threads.

use crate::{Domain, GeometryError, Vector};
use rayon::prelude::*;

/// Particles per parallel block when listing neighbours.
const BLOCK: usize = 2048;

/// Cells are `radius / REACH` wide and the search spans `±REACH` cells: with 2, a 2D search
/// tests `(2.5 r)²` of area instead of `(3 r)²` (31 % fewer candidates; 42 % fewer in 3D).
const REACH: usize = 2;

/// The neighbours of every particle: for particle `i`, `indices[offsets[i]..offsets[i + 1]]`
/// are the `j ≠ i` with `|x_i − x_j| < radius` (minimum image on periodic axes), in ascending
/// index — an order that does not depend on the cell grid of the search.
///
/// Memory: `8 (N + 1) + 4 · (number of directed pairs)` bytes.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NeighborList {
    offsets: Vec<usize>,
    indices: Vec<u32>,
    radius_bits: u64,
}

impl NeighborList {
    /// Lists all neighbours within `radius` (brute force is never used: see [`CellGrid`]).
    ///
    /// # Errors
    /// See [`CellGrid::build`].
    pub fn build<V: Vector>(
        domain: &Domain<V>,
        positions: &[V],
        radius: f64,
    ) -> Result<Self, GeometryError> {
        let mut list = NeighborList::default();
        CellGrid::default().build(domain, positions, radius, &mut list)?;
        Ok(list)
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
    /// Whether the list has no particles.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The neighbours of particle `i`.
    #[inline]
    pub fn neighbors(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }
    /// The CSR range of particle `i` (index into per-pair arrays laid out like [`Self::indices`]).
    #[inline]
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i]..self.offsets[i + 1]
    }
    /// CSR offsets, length N + 1.
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }
    /// All neighbour indices, particle after particle.
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }
    /// Number of directed pairs `(i, j)`, i.e. `Σ_i |neighbours(i)|`.
    pub fn num_pairs(&self) -> usize {
        self.indices.len()
    }
    /// The radius the list was built with.
    pub fn radius(&self) -> f64 {
        f64::from_bits(self.radius_bits)
    }
    /// Heap memory in bytes.
    pub fn memory_bytes(&self) -> usize {
        self.offsets.capacity() * 8 + self.indices.capacity() * 4
    }

    /// Keeps the pairs `(i, j)` with `keep(i, j)`, in their order (for pair-dependent supports
    /// inside [`Self::radius`]). `keep` should be symmetric so that the lists stay symmetric.
    pub fn retain(&mut self, mut keep: impl FnMut(usize, usize) -> bool) {
        let mut write = 0;
        let mut start = 0;
        for i in 0..self.len() {
            let end = self.offsets[i + 1];
            for k in start..end {
                let j = self.indices[k];
                if keep(i, j as usize) {
                    self.indices[write] = j;
                    write += 1;
                }
            }
            start = end;
            self.offsets[i + 1] = write;
        }
        self.indices.truncate(write);
    }
}

/// A reusable cell-linked list. Keeping it between rebuilds (moving particles) reuses its buffers.
#[derive(Clone, Debug, Default)]
pub struct CellGrid {
    cell_start: Vec<usize>,
    /// Particle indices in cell order.
    sorted: Vec<u32>,
    /// Their positions, in the same order (contiguous reads in the candidate loop).
    sorted_x: Vec<[f64; 3]>,
    cell_of: Vec<u32>,
    /// Per parallel block: neighbour counts and indices before they are gathered into the list.
    blocks: Vec<(Vec<usize>, Vec<u32>)>,
}

/// Per-axis cell layout.
#[derive(Clone, Copy, Debug)]
struct Axis {
    cells: usize,
    size: f64,
    lower: f64,
    length: f64,
    periodic: bool,
}

impl CellGrid {
    /// Bins `positions` into cells at least `radius` wide and lists every particle's neighbours
    /// into `out` (whose buffers are reused).
    ///
    /// Periodic axes need `radius < L/2`, so that the minimum image is the only image within
    /// reach: rsph refuses larger radii rather than listing a pair several times.
    ///
    /// # Errors
    /// - [`GeometryError::RadiusTooLarge`] when `radius ≥ L/2` on a periodic axis;
    /// - [`GeometryError::InvalidParticles`] when the radius is not finite and positive, there are
    ///   more than `u32::MAX` particles, or a particle lies outside the box on a non-periodic axis
    ///   (the message names it).
    pub fn build<V: Vector>(
        &mut self,
        domain: &Domain<V>,
        positions: &[V],
        radius: f64,
        out: &mut NeighborList,
    ) -> Result<(), GeometryError> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(GeometryError::InvalidParticles(format!(
                "search radius {radius} is not finite and positive"
            )));
        }
        let n = positions.len();
        if n > u32::MAX as usize {
            return Err(GeometryError::InvalidParticles(format!(
                "{n} particles exceed the 2^32 − 1 limit"
            )));
        }
        let mut axes = [Axis {
            cells: 1,
            size: 1.0,
            lower: 0.0,
            length: 1.0,
            periodic: false,
        }; 3];
        for (a, ax) in axes.iter_mut().enumerate().take(V::DIM) {
            let length = domain.length().get(a);
            let periodic = domain.is_periodic(a);
            if periodic && radius >= 0.5 * length {
                return Err(GeometryError::RadiusTooLarge {
                    axis: a,
                    radius,
                    length,
                });
            }
            let cells = ((REACH as f64 * length / radius).floor() as usize).max(1);
            *ax = Axis {
                cells,
                size: length / cells as f64,
                lower: domain.lower().get(a),
                length,
                periodic,
            };
        }
        // Keep the cell count O(N) when the radius is tiny against the box.
        let max_cells = 4 * n.max(1) + 64;
        while axes.iter().map(|a| a.cells).product::<usize>() > max_cells {
            for ax in axes.iter_mut().take(V::DIM) {
                ax.cells = (ax.cells / 2).max(1);
                ax.size = ax.length / ax.cells as f64;
            }
        }
        let total: usize = axes.iter().map(|a| a.cells).product();
        // Cells are at least radius / REACH wide, so neighbours lie within ±REACH cells.

        // Bin by counting sort (stable: ascending particle index inside a cell).
        let cell_id = |i: usize, x: V| -> Result<u32, GeometryError> {
            let mut id = 0usize;
            for a in (0..V::DIM).rev() {
                let ax = &axes[a];
                let c = x.get(a);
                let s = (c - ax.lower) / ax.size;
                if !(ax.periodic || c >= ax.lower && c <= ax.lower + ax.length) || !s.is_finite() {
                    return Err(GeometryError::InvalidParticles(format!(
                        "particle {i} at {x:?} lies outside the box on non-periodic axis {a}"
                    )));
                }
                let k = if ax.periodic {
                    (s.floor() as i64).rem_euclid(ax.cells as i64) as usize
                } else {
                    (s.floor().max(0.0) as usize).min(ax.cells - 1)
                };
                id = id * ax.cells + k;
            }
            Ok(id as u32)
        };
        self.cell_of.clear();
        self.cell_of.resize(n, 0);
        self.cell_of
            .par_iter_mut()
            .with_min_len(BLOCK)
            .enumerate()
            .try_for_each(|(i, c)| cell_id(i, positions[i]).map(|id| *c = id))
            .map_err(|_| {
                // Report the first particle at fault, whichever thread saw one.
                let i = (0..n)
                    .find(|&i| cell_id(i, positions[i]).is_err())
                    .unwrap_or(0);
                cell_id(i, positions[i]).err().unwrap_or_else(|| {
                    GeometryError::InvalidParticles(format!("particle {i} lies outside the box"))
                })
            })?;
        self.cell_start.clear();
        self.cell_start.resize(total + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..total {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.sorted.clear();
        self.sorted.resize(n, 0);
        self.sorted_x.clear();
        self.sorted_x.resize(n, [0.0; 3]);
        {
            let mut next = self.cell_start.clone();
            for (i, &c) in self.cell_of.iter().enumerate() {
                let k = next[c as usize];
                self.sorted[k] = i as u32;
                self.sorted_x[k] = positions[i].to_array3();
                next[c as usize] += 1;
            }
        }

        // Per axis, the distinct neighbouring cells of each cell coordinate and the image shift
        // that brings their particles next to it (ambiguous when fewer than 3 cells: then the
        // minimum image decides).
        let exact_shift = (0..V::DIM).all(|a| !axes[a].periodic || axes[a].cells > 2 * REACH);
        let r2 = radius * radius;
        // Per-block buffers are kept between builds (moving particles rebuild often).
        let mut blocks = std::mem::take(&mut self.blocks);
        blocks.resize_with(n.div_ceil(BLOCK), Default::default);
        let grid = &*self;
        blocks
            .par_iter_mut()
            .enumerate()
            .for_each(|(b, (counts, idx))| {
                let range = b * BLOCK..((b + 1) * BLOCK).min(n);
                counts.clear();
                idx.clear();
                let mut scratch = [0u32; 512];
                for i in range {
                    let before = idx.len();
                    let xi = positions[i];
                    let mut coord = [0usize; 3];
                    let mut id = grid.cell_of[i] as usize;
                    for a in 0..V::DIM {
                        coord[a] = id % axes[a].cells;
                        id /= axes[a].cells;
                    }
                    let mut cand = [[(0usize, 0.0f64); 2 * REACH + 1]; 3];
                    let mut ncand = [1usize; 3];
                    for a in 0..V::DIM {
                        ncand[a] = neighbor_cells(&axes[a], coord[a], &mut cand[a]);
                    }
                    // Along axis 0 consecutive cells are consecutive in memory: merge them into
                    // runs (split only where the periodic image shift changes).
                    let mut runs = [(0usize, 0usize, 0.0f64); 2 * REACH + 1];
                    let mut nruns = 0;
                    for &(cx, sx) in &cand[0][..ncand[0]] {
                        if nruns > 0 && runs[nruns - 1].1 == cx && runs[nruns - 1].2 == sx {
                            runs[nruns - 1].1 = cx + 1;
                        } else {
                            runs[nruns] = (cx, cx + 1, sx);
                            nruns += 1;
                        }
                    }
                    // Room for every candidate, then a branch-free write: the test is
                    // unpredictable (about a third of the candidates are neighbours).
                    let mut total = 0;
                    for &(cz, _) in &cand[2][..ncand[2]] {
                        for &(cy, _) in &cand[1][..ncand[1]] {
                            let row = axes[0].cells * (cy + axes[1].cells * cz);
                            for &(x0, x1, _) in &runs[..nruns] {
                                total += grid.cell_start[row + x1] - grid.cell_start[row + x0];
                            }
                        }
                    }
                    let mut heap = Vec::new();
                    let buf: &mut [u32] = if total <= scratch.len() {
                        &mut scratch[..total]
                    } else {
                        heap.resize(total, 0);
                        &mut heap
                    };
                    let mut w = 0;
                    for &(cz, sz) in &cand[2][..ncand[2]] {
                        for &(cy, sy) in &cand[1][..ncand[1]] {
                            let row = axes[0].cells * (cy + axes[1].cells * cz);
                            for &(x0, x1, sx) in &runs[..nruns] {
                                let shift = V::from_fn(|a| [sx, sy, sz][a]);
                                let span = grid.cell_start[row + x0]..grid.cell_start[row + x1];
                                let ids = &grid.sorted[span.clone()];
                                for (&j, xj) in ids.iter().zip(&grid.sorted_x[span]) {
                                    let xj = V::from_fn(|a| xj[a]);
                                    let r = if exact_shift {
                                        xi - xj - shift
                                    } else {
                                        domain.displacement(xi, xj)
                                    };
                                    buf[w] = j;
                                    w += usize::from(r.norm_squared() < r2 && j as usize != i);
                                }
                            }
                        }
                    }
                    // Ascending index: the order does not depend on the cells, so a subset
                    // of the particles (a rank's share) lists the neighbours they keep in
                    // the same order whatever grid its search uses.
                    buf[..w].sort_unstable();
                    idx.extend_from_slice(&buf[..w]);
                    counts.push(idx.len() - before);
                }
            });

        out.radius_bits = radius.to_bits();
        out.offsets.clear();
        out.offsets.reserve(n + 1);
        out.offsets.push(0);
        let mut acc = 0usize;
        for (counts, _) in &blocks {
            for &c in counts {
                acc += c;
                out.offsets.push(acc);
            }
        }
        out.indices.clear();
        out.indices.resize(acc, 0);
        let mut rest = out.indices.as_mut_slice();
        let mut parts = Vec::with_capacity(blocks.len());
        for (_, idx) in &blocks {
            let (head, tail) = rest.split_at_mut(idx.len());
            parts.push((head, idx));
            rest = tail;
        }
        parts
            .into_par_iter()
            .for_each(|(dst, src)| dst.copy_from_slice(src));
        self.blocks = blocks;
        Ok(())
    }
}

/// The distinct cells next to `c` (itself included) along one axis, with the shift to add to a
/// neighbour's coordinate so that it sits next to cell `c`. Returns how many were written.
fn neighbor_cells(ax: &Axis, c: usize, out: &mut [(usize, f64); 2 * REACH + 1]) -> usize {
    let mut k = 0;
    for off in -(REACH as i64)..=REACH as i64 {
        let raw = c as i64 + off;
        let (cell, shift) = if raw < 0 {
            if !ax.periodic {
                continue;
            }
            (raw + ax.cells as i64, -ax.length)
        } else if raw >= ax.cells as i64 {
            if !ax.periodic {
                continue;
            }
            (raw - ax.cells as i64, ax.length)
        } else {
            (raw, 0.0)
        };
        let cell = cell as usize;
        if out[..k].iter().any(|&(o, _)| o == cell) {
            continue;
        }
        out[k] = (cell, shift);
        k += 1;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Distribution;
    use glam::{DVec2, DVec3};

    /// O(N²) reference: all j ≠ i within the radius, minimum image.
    fn brute_force<V: Vector>(domain: &Domain<V>, x: &[V], radius: f64) -> Vec<Vec<u32>> {
        (0..x.len())
            .map(|i| {
                (0..x.len())
                    .filter(|&j| j != i && domain.displacement(x[i], x[j]).norm() < radius)
                    .map(|j| j as u32)
                    .collect()
            })
            .collect()
    }

    fn check<V: Vector>(domain: &Domain<V>, x: &[V], radius: f64) {
        let list = NeighborList::build(domain, x, radius).unwrap();
        let expected = brute_force(domain, x, radius);
        assert_eq!(list.len(), x.len());
        for (i, exp) in expected.iter().enumerate() {
            let mut got = list.neighbors(i).to_vec();
            got.sort_unstable();
            assert_eq!(
                &got, exp,
                "particle {i}, radius {radius}, domain {domain:?}"
            );
        }
    }

    fn random_set<V: Vector>(domain: &Domain<V>, n: usize, seed: u64) -> Vec<V> {
        let per_axis = vec![1; V::DIM];
        let mut per_axis = per_axis;
        per_axis[0] = n;
        Distribution::Random { seed }
            .generate(domain, &per_axis)
            .unwrap()
            .into_parts()
            .0
    }

    #[test]
    fn matches_brute_force_all_dimensions_periodic_or_not() {
        for periodic in [[true; 3], [false; 3], [true, false, true]] {
            let d1 = Domain::new(0.0, 1.0, periodic).unwrap();
            let d2 = Domain::new(DVec2::new(-0.5, 1.0), DVec2::new(1.0, 0.7), periodic).unwrap();
            let d3 = Domain::new(DVec3::ZERO, DVec3::new(1.0, 0.8, 0.6), periodic).unwrap();
            // Radii from a few hundredths of the box to just under half of it: boxes 1, 2, 3 and
            // many cells wide.
            // (fractions of half the smallest edge, 0.7/2 in 2D and 0.6/2 in 3D).
            for &f in &[0.1, 0.34, 0.52, 0.68, 0.998] {
                check(&d1, &random_set(&d1, 60, 1), f * 0.5);
                check(&d2, &random_set(&d2, 200, 2), f * 0.35);
                check(&d3, &random_set(&d3, 300, 3), f * 0.3);
            }
        }
    }

    #[test]
    fn retain_keeps_the_pairs_of_a_pair_dependent_radius() {
        // Radii r_ij = max(r_i, r_j) from a list built with the largest: the same pairs as the
        // O(N²) filter, in the order of the full list.
        let d = Domain::<DVec2>::unit_periodic();
        let x = random_set(&d, 300, 4);
        let r: Vec<f64> = (0..x.len())
            .map(|i| 0.05 + 0.001 * (i % 50) as f64)
            .collect();
        let mut list = NeighborList::build(&d, &x, 0.1).unwrap();
        let full = list.clone();
        let near = |i: usize, j: usize| d.displacement(x[i], x[j]).norm() < r[i].max(r[j]);
        list.retain(near);
        assert!(list.num_pairs() < full.num_pairs());
        for i in 0..x.len() {
            let expected: Vec<u32> = full
                .neighbors(i)
                .iter()
                .copied()
                .filter(|&j| near(i, j as usize))
                .collect();
            assert_eq!(list.neighbors(i), &expected[..], "particle {i}");
            let brute = (0..x.len()).filter(|&j| j != i && near(i, j)).count();
            assert_eq!(list.neighbors(i).len(), brute, "particle {i}");
        }
    }

    #[test]
    fn lattice_neighbour_counts() {
        // Spec §3: with ε = 1.5h and support 2ε = 3h, a lattice has 4 / 24 / 92 neighbours in 1D / 2D / 3D
        // (lattice points strictly inside a ball of radius 3h, the centre excluded).
        let d1 = Domain::<f64>::unit_periodic();
        let d2 = Domain::<DVec2>::unit_periodic();
        let d3 = Domain::<DVec3>::unit_periodic();
        let l1 = NeighborList::build(
            &d1,
            Distribution::Lattice
                .generate(&d1, &[40])
                .unwrap()
                .positions(),
            3.0 / 40.0 * (1.0 - 1e-12),
        )
        .unwrap();
        assert!((0..40).all(|i| l1.neighbors(i).len() == 4));
        let s2 = Distribution::Lattice.generate(&d2, &[20, 20]).unwrap();
        let l2 = NeighborList::build(&d2, s2.positions(), 3.0 / 20.0 * (1.0 - 1e-12)).unwrap();
        assert!((0..400).all(|i| l2.neighbors(i).len() == 24));
        let s3 = Distribution::Lattice.generate(&d3, &[10, 10, 10]).unwrap();
        let l3 = NeighborList::build(&d3, s3.positions(), 0.3 * (1.0 - 1e-12)).unwrap();
        assert!((0..1000).all(|i| l3.neighbors(i).len() == 92));
    }

    #[test]
    fn empty_and_single_particle() {
        let d = Domain::<DVec2>::unit_periodic();
        let l = NeighborList::build(&d, &[], 0.1).unwrap();
        assert!(l.is_empty() && l.num_pairs() == 0);
        let l = NeighborList::build(&d, &[DVec2::new(0.5, 0.5)], 0.1).unwrap();
        assert_eq!(l.len(), 1);
        assert!(l.neighbors(0).is_empty());
    }

    #[test]
    fn refuses_radius_of_half_the_box_and_points_outside() {
        let d = Domain::<DVec2>::unit_periodic();
        let err = NeighborList::build(&d, &[DVec2::ZERO], 0.5).unwrap_err();
        assert!(
            matches!(err, GeometryError::RadiusTooLarge { axis: 0, .. }),
            "{err}"
        );
        let closed = Domain::new(DVec2::ZERO, DVec2::ONE, [false; 3]).unwrap();
        let err =
            NeighborList::build(&closed, &[DVec2::ZERO, DVec2::new(0.5, 1.5)], 0.2).unwrap_err();
        assert!(err.to_string().contains("particle 1"), "{err}");
        // A closed box accepts radii larger than the box.
        assert_eq!(
            NeighborList::build(&closed, &[DVec2::ZERO, DVec2::ONE], 2.0)
                .unwrap()
                .num_pairs(),
            2
        );
        assert!(NeighborList::build(&d, &[DVec2::ZERO], f64::NAN).is_err());
    }

    #[test]
    fn result_independent_of_thread_count() {
        let d = Domain::<DVec2>::unit_periodic();
        let x = random_set(&d, 20_000, 9);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let a = one.install(|| NeighborList::build(&d, &x, 0.02).unwrap());
        let b = two.install(|| NeighborList::build(&d, &x, 0.02).unwrap());
        assert_eq!(a, b);
    }
}
