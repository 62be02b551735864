//! The boundary of a box whose axes are not all periodic (`docs/theory.md` §12).
//!
//! Near a face the kernel support of particle `i` reaches outside the box. The part outside is
//! represented by the **exterior lattice**: the cell centres `y_k = lower + (m + ½) h`
//! (`m ∈ Z^d`) of the box's lattice of spacing `h` that lie outside the box, with weights
//! `w_k = Π_α h^α`. It gives
//!
//! - the boundary vectors `b_i = B_i Σ_{k ∉ Ω} w_k ∇ζ^{ε_i}(x_i − y_k)`, one per face (a point
//!   outside several faces, beyond an edge or a corner, is shared equally among them), each
//!   carried by the foot of the perpendicular from `x_i` on its face: the discrete counterpart
//!   of `B_i ν ∫_face ζ^ε(x_i − y) dS(y)` ([`face_integral`]) to which it converges as `h/ε → 0`;
//! - the exterior part of the renormalization matrix,
//!   `E_i ← E_i + Σ_{k ∉ Ω} w_k ∇ζ^{ε_i}(x_i − y_k) ⊗ (y_k − x_i)`, so that `B_i` stays the
//!   interior one next to a face.
//!
//! On a lattice of that spacing the exterior points complete the particles into the infinite
//! lattice, and the discrete divergence theorem `Σ_j w_j A_ij + Σ_faces b_i = 0` holds to
//! round-off with the paper's pair vectors; the continuous face integral would leave a defect of
//! 3.5 % of `|b_i|` at ε = 1.5h (24 % with the truncated `E_i`), which does not vanish as
//! `h → 0` at fixed `ε/h` (`docs/theory.md` §12).

use crate::{MIN_LEN, Particles, Renormalization};
use rayon::prelude::*;
use rsph_geometry::{Domain, Face, Matrix, Vector};
use rsph_kernels::Kernel;

/// The boundary vector of one (particle, face) pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundaryVector<V: Vector> {
    /// The index of the face in [`Exterior::faces`].
    pub face: usize,
    /// `b = B_i Σ_k w_k ∇ζ(x_i − y_k)` over the exterior points of this face.
    pub b: V,
    /// `|b|`.
    pub len: f64,
    /// The point that carries `b`: the foot of the perpendicular from `x_i` on the face.
    pub point: V,
}

/// The exterior lattice of a box: its non-periodic faces and the lattice spacing.
#[derive(Clone, Debug, PartialEq)]
pub struct Exterior<V: Vector> {
    domain: Domain<V>,
    faces: Vec<Face>,
    spacing: V,
}

/// At most this many faces meet at a point of a box (a corner of a 3D box).
const MAX_FACES: usize = 3;

impl<V: Vector> Exterior<V> {
    /// The exterior lattice of spacing `spacing` (per axis) outside the faces of `domain`
    /// ([`Domain::faces`]). The spacing should be that of the particles' lattice (for a
    /// lattice of `n_α` points per axis, `L_α/n_α`): the discrete divergence theorem is exact
    /// on that lattice.
    ///
    /// # Panics
    /// If a spacing is not finite and positive.
    pub fn new(domain: &Domain<V>, spacing: V) -> Self {
        for a in 0..V::DIM {
            let h = spacing.get(a);
            assert!(h.is_finite() && h > 0.0, "spacing {h} on axis {a}");
        }
        Self {
            domain: *domain,
            faces: domain.faces(),
            spacing,
        }
    }

    /// The faces, in the order of [`Domain::faces`].
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// Whether the box has no faces (periodic on every axis).
    pub fn is_empty(&self) -> bool {
        self.faces.is_empty()
    }

    /// The lattice spacing.
    pub fn spacing(&self) -> V {
        self.spacing
    }

    /// Visits the exterior points within the support of particle `i`:
    /// `visit(w_k ∇ζ(x_i − y_k), y_k − x_i, faces)`, with the faces (indices into
    /// [`Exterior::faces`]) that `y_k` lies beyond.
    fn for_each_point(
        &self,
        p: &Particles<'_, V>,
        i: usize,
        mut visit: impl FnMut(V, V, &[usize]),
    ) {
        let x = p.positions[i];
        let s = p.widths.map_or(1.0, |w| w[i]);
        let radius = p.kernel.support_radius() * s;
        if !self
            .faces
            .iter()
            .any(|f| f.distance(&self.domain, x) < radius)
        {
            return;
        }
        let (lower, upper) = (self.domain.lower(), self.domain.upper());
        // Lattice indices m with |lower + (m + ½) h − x| < radius, per axis.
        let range = |a: usize| {
            let (h, c) = (self.spacing.get(a), x.get(a) - lower.get(a));
            let lo = ((c - radius) / h - 0.5).ceil() as i64;
            let hi = ((c + radius) / h - 0.5).floor() as i64;
            (lo, hi)
        };
        let ranges: [(i64, i64); 3] =
            std::array::from_fn(|a| if a < V::DIM { range(a) } else { (0, 0) });
        let weight: f64 = (0..V::DIM).map(|a| self.spacing.get(a)).product();
        let mut m: [i64; 3] = std::array::from_fn(|a| ranges[a].0);
        'points: loop {
            let y = V::from_fn(|a| lower.get(a) + (m[a] as f64 + 0.5) * self.spacing.get(a));
            let mut beyond = [0usize; MAX_FACES];
            let mut count = 0;
            for (k, f) in self.faces.iter().enumerate() {
                let outside = if f.upper {
                    y.get(f.axis) > upper.get(f.axis)
                } else {
                    y.get(f.axis) < lower.get(f.axis)
                };
                if outside {
                    beyond[count] = k;
                    count += 1;
                }
            }
            if count > 0 {
                // r = x_i − y_k, with the minimum image on the periodic axes.
                let r = self.domain.displacement(x, y);
                let d = r.norm();
                if d < radius {
                    let g = r * (p.kernel.gradient_factor_widened(d, s) * weight);
                    visit(g, -r, &beyond[..count]);
                }
            }
            // Next lattice index (odometer over the first d axes).
            for a in 0..V::DIM {
                if m[a] < ranges[a].1 {
                    m[a] += 1;
                    continue 'points;
                }
                m[a] = ranges[a].0;
            }
            break;
        }
    }

    /// The exterior part of `E_i`: `Σ_{k ∉ Ω} w_k ∇ζ(x_i − y_k) ⊗ (y_k − x_i)`.
    pub fn moment(&self, p: &Particles<'_, V>, i: usize) -> V::Matrix {
        let mut e = V::Matrix::ZERO;
        self.for_each_point(p, i, |g, d, _| e += g.outer(d));
        e
    }

    /// `Σ_{k ∉ Ω} w_k ∇ζ(x_i − y_k)` per face (before `B_i`), shared equally among the faces a
    /// point lies beyond; faces the support does not reach are absent.
    pub fn gradients(&self, p: &Particles<'_, V>, i: usize) -> Vec<(usize, V)> {
        let mut per = [V::ZERO; 2 * MAX_FACES];
        let mut seen = [false; 2 * MAX_FACES];
        self.for_each_point(p, i, |g, _, faces| {
            let share = g * (1.0 / faces.len() as f64);
            for &f in faces {
                per[f] += share;
                seen[f] = true;
            }
        });
        (0..self.faces.len())
            .filter(|&f| seen[f])
            .map(|f| (f, per[f]))
            .collect()
    }
}

/// The boundary vectors of a particle set, grouped by particle (gather form).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoundaryVectors<V: Vector> {
    offsets: Vec<usize>,
    entries: Vec<BoundaryVector<V>>,
}

impl<V: Vector> BoundaryVectors<V> {
    /// The boundary vectors `b_i = B_i Σ_k w_k ∇ζ(x_i − y_k)` per face, with the
    /// renormalization `b` of the same particles (computed with the same exterior:
    /// [`Renormalization::compute_with_exterior`]).
    pub fn compute(p: &Particles<'_, V>, b: &Renormalization<V>, exterior: &Exterior<V>) -> Self {
        let per: Vec<Vec<BoundaryVector<V>>> = (0..p.len())
            .into_par_iter()
            .with_min_len(MIN_LEN)
            .map(|i| {
                let bi = b.matrix(i);
                let x = p.positions[i];
                exterior
                    .gradients(p, i)
                    .into_iter()
                    .map(|(face, g)| {
                        let v = bi.mul_vec(g);
                        BoundaryVector {
                            face,
                            b: v,
                            len: v.norm(),
                            point: exterior.faces[face].foot(&exterior.domain, x),
                        }
                    })
                    .collect()
            })
            .collect();
        let mut offsets = Vec::with_capacity(per.len() + 1);
        offsets.push(0);
        let mut entries = Vec::with_capacity(per.iter().map(Vec::len).sum());
        for e in per {
            entries.extend(e);
            offsets.push(entries.len());
        }
        Self { offsets, entries }
    }

    /// The boundary vectors of particle `i` (empty away from the faces).
    #[inline]
    pub fn of(&self, i: usize) -> &[BoundaryVector<V>] {
        &self.entries[self.offsets[i]..self.offsets[i + 1]]
    }

    /// `Σ_faces b_i`, the boundary's share of the discrete divergence theorem at `i`.
    pub fn sum(&self, i: usize) -> V {
        self.of(i).iter().fold(V::ZERO, |acc, e| acc + e.b)
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// All (particle, face) entries, in particle order.
    pub fn entries(&self) -> &[BoundaryVector<V>] {
        &self.entries
    }

    /// The particle of each entry, in the order of [`BoundaryVectors::entries`].
    pub fn particles(&self) -> impl Iterator<Item = usize> + '_ {
        self.offsets
            .windows(2)
            .enumerate()
            .flat_map(|(i, w)| std::iter::repeat_n(i, w[1] - w[0]))
    }

    /// Heap memory in bytes.
    pub fn memory_bytes(&self) -> usize {
        self.offsets.capacity() * std::mem::size_of::<usize>()
            + self.entries.capacity() * std::mem::size_of::<BoundaryVector<V>>()
    }
}

/// Nodes and weights of the 4-point Gauss–Legendre rule on `[−1, 1]`.
const GAUSS: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
];

/// Panels of the composite rule per direction of a face.
const PANELS: usize = 16;

/// `∫_a^b f` by the composite 4-point Gauss–Legendre rule on [`PANELS`] panels.
fn gauss(a: f64, b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
    if !(b > a) {
        return 0.0;
    }
    let h = (b - a) / PANELS as f64;
    let mut sum = 0.0;
    for k in 0..PANELS {
        let c = a + (k as f64 + 0.5) * h;
        for (x, w) in GAUSS {
            sum += w * f(c + 0.5 * h * x);
        }
    }
    0.5 * h * sum
}

/// `∫_face ζ^{ε s}(|x − y|) dS(y)` over the part of `face` (a face of `domain`) inside the
/// support of the kernel widened by `s` around `x`: `ζ(δ)` in 1D, a composite Gauss–Legendre
/// rule in 2D and 3D (relative accuracy 1e-7 for the compact kernels; 3e-4 in 3D for the
/// truncated Gaussian, whose jump at the support's edge the fixed panels resolve poorly). `ν`
/// times this is the limit of the exterior gradient sum of
/// [`Exterior`] as the lattice spacing goes to 0 (`docs/theory.md` §12). Tangential axes that
/// are periodic are not clipped.
pub fn face_integral<V: Vector>(
    kernel: &Kernel,
    s: f64,
    domain: &Domain<V>,
    face: Face,
    x: V,
) -> f64 {
    let radius = kernel.support_radius() * s;
    let delta = face.distance(domain, x);
    if !(delta.abs() < radius) {
        return 0.0;
    }
    let zeta = |r2: f64| kernel.value_widened(r2.sqrt(), s);
    let rho = (radius * radius - delta * delta).sqrt();
    let clip = |a: usize, half: f64| {
        let c = x.get(a);
        if domain.is_periodic(a) {
            (c - half, c + half)
        } else {
            let lo = domain.lower().get(a);
            (
                (c - half).max(lo),
                (c + half).min(lo + domain.length().get(a)),
            )
        }
    };
    let tangential: Vec<usize> = (0..V::DIM).filter(|&a| a != face.axis).collect();
    match tangential.as_slice() {
        [] => zeta(delta * delta),
        [t] => {
            let (lo, hi) = clip(*t, rho);
            let c = x.get(*t);
            gauss(lo, hi, |y| zeta(delta * delta + (y - c) * (y - c)))
        }
        [t1, t2] => {
            let (lo, hi) = clip(*t1, rho);
            let (c1, c2) = (x.get(*t1), x.get(*t2));
            gauss(lo, hi, |y1| {
                let d1 = delta * delta + (y1 - c1) * (y1 - c1);
                let chord = (radius * radius - d1).max(0.0).sqrt();
                let (lo2, hi2) = clip(*t2, chord);
                gauss(lo2, hi2, |y2| zeta(d1 + (y2 - c2) * (y2 - c2)))
            })
        }
        _ => unreachable!("dimension {} is not 1, 2 or 3", V::DIM),
    }
}

#[cfg(test)]
mod tests;
