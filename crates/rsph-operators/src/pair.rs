//! The pair geometry of a particle set: for every directed neighbour pair `(i, j)` the
//! renormalized pair vector `A_ij`, `|A_ij|`, `n_ij = A_ij/|A_ij|` and the midpoint `x_ij`
//! (Lanson & Vila 2005, §2 and eq. (6); `docs/theory.md` §4 and §6).

use crate::{Particles, Renormalization};
use rayon::prelude::*;
use rsph_geometry::{Matrix, Vector};

/// Per directed pair, laid out like the neighbour list's CSR indices (pair `k` of
/// `neighbors.range(i)` is `(i, neighbors.indices()[k])`):
///
/// - `A_ij = B_ij ∇ζ^ε(x_i − x_j)` with `B_ij = (B_i + B_j)/2`, so `A_ji = −A_ij` bitwise;
/// - `|A_ij|` and `n_ij = A_ij/|A_ij|` (`n_ij = 0` when `A_ij = 0`, e.g. a pair at the edge of the
///   support);
/// - the midpoint `x_ij = x_j + (x_i − x_j)/2` along the minimum image, wrapped into the box.
///
/// Memory: `(3d + 1) · 8` bytes per directed pair (56 B in 2D, 80 B in 3D), i.e. about 1.5 kB per
/// particle in 2D with the default support (27 neighbours).
#[derive(Clone, Debug)]
pub struct PairGeometry<V: Vector> {
    a: Vec<V>,
    norm: Vec<f64>,
    normal: Vec<V>,
    midpoint: Vec<V>,
}

impl<V: Vector> PairGeometry<V> {
    /// Computes the pair geometry (parallel over particles).
    pub fn compute(particles: &Particles<'_, V>, renorm: &Renormalization<V>) -> Self {
        let mut g = Self {
            a: Vec::new(),
            norm: Vec::new(),
            normal: Vec::new(),
            midpoint: Vec::new(),
        };
        g.recompute(particles, renorm);
        g
    }

    /// Recomputes in place, reusing the buffers (moving particles).
    pub fn recompute(&mut self, particles: &Particles<'_, V>, renorm: &Renormalization<V>) {
        let pairs = particles.neighbors.num_pairs();
        for v in [&mut self.a, &mut self.normal, &mut self.midpoint] {
            v.resize(pairs, V::ZERO);
        }
        self.norm.resize(pairs, 0.0);
        let offsets = particles.neighbors.offsets();
        let chunks = split_by_particle(
            offsets,
            &mut self.a,
            &mut self.norm,
            &mut self.normal,
            &mut self.midpoint,
        );
        chunks
            .into_par_iter()
            .for_each(|(first, a, norm, normal, mid)| {
                let mut k = 0;
                for i in first..first + CHUNK {
                    if i + 1 >= offsets.len() {
                        break;
                    }
                    let xi = particles.positions[i];
                    for &j in particles.neighbors.neighbors(i) {
                        let j = j as usize;
                        let xj = particles.positions[j];
                        let r = particles.domain.displacement(xi, xj);
                        let v = renorm
                            .pair_matrix(i, j)
                            .mul_vec(particles.kernel_gradient(i, j, r));
                        let len = v.norm();
                        a[k] = v;
                        norm[k] = len;
                        normal[k] = if len > 0.0 { v * (1.0 / len) } else { V::ZERO };
                        mid[k] = particles.domain.wrap(xj + r * 0.5);
                        k += 1;
                    }
                }
            });
    }

    /// `A_ij` for every directed pair.
    pub fn pair_vectors(&self) -> &[V] {
        &self.a
    }
    /// `|A_ij|`.
    pub fn norms(&self) -> &[f64] {
        &self.norm
    }
    /// `n_ij`.
    pub fn normals(&self) -> &[V] {
        &self.normal
    }
    /// `x_ij`.
    pub fn midpoints(&self) -> &[V] {
        &self.midpoint
    }
    /// Heap memory in bytes.
    pub fn memory_bytes(&self) -> usize {
        let v = std::mem::size_of::<V>();
        (self.a.capacity() + self.normal.capacity() + self.midpoint.capacity()) * v
            + self.norm.capacity() * 8
    }
}

/// Particles per parallel chunk.
const CHUNK: usize = 1024;

type Chunk<'a, V> = (usize, &'a mut [V], &'a mut [f64], &'a mut [V], &'a mut [V]);

/// Splits the per-pair arrays into disjoint chunks of [`CHUNK`] particles each.
fn split_by_particle<'a, V>(
    offsets: &[usize],
    mut a: &'a mut [V],
    mut norm: &'a mut [f64],
    mut normal: &'a mut [V],
    mut mid: &'a mut [V],
) -> Vec<Chunk<'a, V>> {
    let n = offsets.len().saturating_sub(1);
    let mut out = Vec::with_capacity(n.div_ceil(CHUNK));
    let mut first = 0;
    while first < n {
        let last = (first + CHUNK).min(n);
        let len = offsets[last] - offsets[first];
        let (a0, a1) = a.split_at_mut(len);
        let (n0, n1) = norm.split_at_mut(len);
        let (m0, m1) = normal.split_at_mut(len);
        let (p0, p1) = mid.split_at_mut(len);
        out.push((first, a0, n0, m0, p0));
        (a, norm, normal, mid) = (a1, n1, m1, p1);
        first = last;
    }
    out
}
