//! The boundary of a box whose axes are not all periodic (`docs/theory.md` §12).
//!
//! Near a face the kernel support of particle `i` reaches outside the box. The part outside is
//! represented by the **mirror images** of the particles: the reflection `y_k` of particle `k`
//! across a face within the support radius of it, with its weight `w_k` (and, beyond an edge or
//! a corner, the reflections across two or three faces). It gives
//!
//! - the boundary vectors `b_i = B_i Σ_{images} w_k ∇ζ^{ε_ik}(x_i − y_k)`, one per face (an image
//!   beyond several faces is shared equally among them), each carried by the foot of the
//!   perpendicular from `x_i` on its face: the discrete counterpart of
//!   `B_i ν ∫_face ζ^ε(x_i − y) dS(y)` ([`face_integral`]), to which it converges as
//!   `h/ε → 0`;
//! - the exterior part of the renormalization matrix,
//!   `E_i ← E_i + Σ_{images} w_k ∇ζ^{ε_ik}(x_i − y_k) ⊗ (y_k − x_i)`, so that `B_i` stays the
//!   interior one next to a face.
//!
//! On a lattice the images are the lattice's cells outside the box: they complete the particles
//! into the infinite lattice, and the discrete divergence theorem `Σ_j w_j A_ij + Σ_faces b_i = 0`
//! holds to round-off with the paper's pair vectors. On a smoothly mapped lattice they continue
//! the map by reflection, on a disordered set they are as disordered as the set. The continuous
//! face integral alone would leave a defect of 3.5 % of `|b_i|` at ε = 1.5h (24 % with the
//! truncated `E_i`), which does not vanish as `h → 0` at fixed `ε/h` (`docs/theory.md` §12).

use crate::{MIN_LEN, Particles, Renormalization};
use rayon::prelude::*;
use rsph_geometry::{Domain, Face, Matrix, NeighborList, Vector};
use rsph_kernels::Kernel;

/// The boundary vector of one (particle, face) pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundaryVector<V: Vector> {
    /// The index of the face in [`Exterior::faces`].
    pub face: usize,
    /// `b = B_i Σ_k w_k ∇ζ(x_i − y_k)` over the images beyond this face.
    pub b: V,
    /// `|b|`.
    pub len: f64,
    /// The point that carries `b`: the foot of the perpendicular from `x_i` on the face.
    pub point: V,
}

/// At most this many faces meet at a point of a box (a corner of a 3D box).
const MAX_FACES: usize = 3;

/// One mirror image: its position, weight, the particle it reflects and the faces it lies beyond
/// (indices into [`Exterior::faces`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Image<V: Vector> {
    y: V,
    w: f64,
    source: u32,
    faces: [u8; MAX_FACES],
    count: u8,
}

/// A mirror image seen from particle `i` as a neighbour of its own (the boundary of the MUSCL
/// scheme, `docs/theory.md` §12): the image `y_k` of particle `k` with the pair vector
/// `A_ik = ½(B_i + R B_k R) ∇ζ(x_i − y_k)`, `R` the reflection across the image's faces — the
/// vector the pair would have in the box reflected across the face, so that the pair seen from
/// `k` (towards the image of `i`) is `−R A_ik`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageVector<V: Vector> {
    /// The particle `k` the image reflects.
    pub source: u32,
    /// `x_i − y_k`.
    pub r: V,
    /// `∇ζ^{ε_ik}(x_i − y_k)` (without `B` and without `w_k`), for gradients.
    pub gradient: V,
    /// `A_ik` (without `w_k`).
    pub a: V,
    /// `|A_ik|`.
    pub len: f64,
    /// The faces the image lies beyond (indices into [`Exterior::faces`]), `count` of them.
    pub faces: [u8; MAX_FACES],
    /// The number of faces in `faces`.
    pub count: u8,
}

impl<V: Vector> Image<V> {
    /// The faces it lies beyond as a mask (bit `f` for face `f`).
    fn mask(&self) -> u8 {
        self.faces[..self.count as usize]
            .iter()
            .fold(0, |m, &f| m | (1 << f))
    }
}

impl<V: Vector> ImageVector<V> {
    /// The faces the image lies beyond.
    pub fn faces(&self) -> &[u8] {
        &self.faces[..self.count as usize]
    }
}

/// The matrices that turn the gradient `B_i Σ_j w_j (f_j − f_i) ∇ζ_ij` of the interior
/// neighbours into the gradient with the images of the faces that have values there:
/// `∇f_i = T_i B_i Σ_j … + U_i Σ_k w_k (f̂_k − f_i) ∇ζ(x_i − y_k)`. Without images of the
/// other faces `T_i = I`, `U_i = B_i`; with them `U_i = (E_i − E_i^open)^{-1}`,
/// `T_i = U_i E_i`, the renormalization without those images, so the gradient stays exact for
/// linear data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GradientMatrices<V: Vector> {
    /// The particle.
    pub particle: u32,
    /// `T_i`.
    pub t: V::Matrix,
    /// `U_i`.
    pub u: V::Matrix,
}

/// The exterior of a box: its non-periodic faces and, once [`Exterior::rebuild`] has seen the
/// particles, their mirror images near every particle.
#[derive(Clone, Debug, PartialEq)]
pub struct Exterior<V: Vector> {
    domain: Domain<V>,
    faces: Vec<Face>,
    /// With MUSCL (images as neighbours of their own), the faces (bit `f` for face `f`) whose
    /// images have states for gradients.
    valued_faces: Option<u8>,
    images: Vec<Image<V>>,
    /// Per particle, the images within its search radius (CSR).
    offsets: Vec<usize>,
    near: Vec<u32>,
}

impl<V: Vector> Exterior<V> {
    /// The exterior of the faces of `domain` ([`Domain::faces`]), without images yet.
    pub fn new(domain: &Domain<V>) -> Self {
        Self {
            domain: *domain,
            faces: domain.faces(),
            valued_faces: None,
            images: Vec::new(),
            offsets: Vec::new(),
            near: Vec::new(),
        }
    }

    /// The faces, in the order of [`Domain::faces`].
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// For a reconstruction (MUSCL, `docs/theory.md` §12): every image becomes a neighbour of
    /// its own ([`BoundaryVectors::images_of`]); the images beyond faces of `valued` only (bit
    /// `f` for face `f`) have states that gradients use, and [`BoundaryVectors::gradients`]
    /// lists the matrices of the gradients next to the faces.
    pub fn with_image_neighbours(mut self, valued: u8) -> Self {
        self.valued_faces = Some(valued);
        self
    }

    /// The vector `v` reflected across `faces` (its components along their axes negated).
    pub fn mirror(&self, mut v: V, faces: &[u8]) -> V {
        for &f in faces {
            let a = self.faces[f as usize].axis;
            v.set(a, -v.get(a));
        }
        v
    }

    /// `x` reflected across `faces` (indices into [`Exterior::faces`]).
    pub fn reflect(&self, mut x: V, faces: &[u8]) -> V {
        for &f in faces {
            let face = self.faces[f as usize];
            x.set(
                face.axis,
                2.0 * face.offset(&self.domain) - x.get(face.axis),
            );
        }
        x
    }

    /// Whether the box has no faces (periodic on every axis).
    pub fn is_empty(&self) -> bool {
        self.faces.is_empty()
    }

    /// Number of mirror images.
    pub fn num_images(&self) -> usize {
        self.images.len()
    }

    /// Reflects the particles of `p` within the widest support of a face across it (and across
    /// every set of faces on distinct axes they are all within reach of), and lists for every
    /// particle the images within that radius (one neighbour search over the particles near the
    /// faces and their images).
    ///
    /// # Errors
    /// The neighbour search's (a support of half a periodic box or more).
    pub fn rebuild(&mut self, p: &Particles<'_, V>) -> Result<(), rsph_geometry::GeometryError> {
        let widest = p
            .widths
            .map_or(1.0, |w| w.iter().copied().fold(1.0, f64::max));
        let radius = p.kernel.support_radius() * widest;
        let n = p.len();
        self.images.clear();
        let mut layer: Vec<usize> = Vec::new();
        for (j, &x) in p.positions.iter().enumerate() {
            let close: Vec<usize> = (0..self.faces.len())
                .filter(|&f| self.faces[f].distance(&self.domain, x) < radius)
                .collect();
            if close.is_empty() {
                continue;
            }
            layer.push(j);
            // Every non-empty subset of the close faces with distinct axes.
            for mask in 1u32..(1 << close.len()) {
                let chosen: Vec<usize> = (0..close.len())
                    .filter(|b| mask & (1 << b) != 0)
                    .map(|b| close[b])
                    .collect();
                let mut axes: Vec<usize> = chosen.iter().map(|&f| self.faces[f].axis).collect();
                axes.sort_unstable();
                axes.dedup();
                if axes.len() != chosen.len() {
                    continue;
                }
                let mut y = x;
                let mut faces = [0u8; MAX_FACES];
                for (k, &f) in chosen.iter().enumerate() {
                    let face = self.faces[f];
                    let c = face.offset(&self.domain);
                    y.set(face.axis, 2.0 * c - y.get(face.axis));
                    faces[k] = f as u8;
                }
                self.images.push(Image {
                    y,
                    w: p.volumes[j],
                    source: j as u32,
                    faces,
                    count: chosen.len() as u8,
                });
            }
        }
        // One search over the layer and the images, in a box grown by the radius on the
        // bounded axes.
        let lower = self.domain.lower();
        let length = self.domain.length();
        let grow = |a: usize| {
            if self.domain.is_periodic(a) {
                0.0
            } else {
                radius
            }
        };
        let outer = Domain::new(
            V::from_fn(|a| lower.get(a) - grow(a)),
            V::from_fn(|a| length.get(a) + 2.0 * grow(a)),
            self.domain.periodicity(),
        )?;
        let points: Vec<V> = layer
            .iter()
            .map(|&j| p.positions[j])
            .chain(self.images.iter().map(|m| m.y))
            .collect();
        let list = NeighborList::build(&outer, &points, radius)?;
        let mut near: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (k, &i) in layer.iter().enumerate() {
            near[i] = list
                .neighbors(k)
                .iter()
                .filter(|&&q| q as usize >= layer.len())
                .map(|&q| q - layer.len() as u32)
                .collect();
        }
        // In image order (ascending, as the neighbour lists are): the same for a subset of the
        // particles, whose search sees fewer images.
        self.offsets.clear();
        self.offsets.push(0);
        self.near.clear();
        for v in near {
            self.near.extend(v);
            self.offsets.push(self.near.len());
        }
        Ok(())
    }

    /// Visits the images within the support of particle `i`: `visit(w_k ∇ζ(x_i − y_k),
    /// y_k − x_i, image)`.
    fn for_each_point(
        &self,
        p: &Particles<'_, V>,
        i: usize,
        mut visit: impl FnMut(V, V, &Image<V>),
    ) {
        if self.offsets.len() != p.len() + 1 {
            return;
        }
        let x = p.positions[i];
        for &k in &self.near[self.offsets[i]..self.offsets[i + 1]] {
            let m = &self.images[k as usize];
            // The pair's width, max(s_i, s_k), as for the particle k itself.
            let s = p.pair_width(i, m.source as usize);
            // r = x_i − y_k, with the minimum image on the periodic axes.
            let r = self.domain.displacement(x, m.y);
            let d = r.norm();
            if d < p.kernel.support_radius() * s {
                let g = r * (p.kernel.gradient_factor_widened(d, s) * m.w);
                visit(g, -r, m);
            }
        }
    }

    /// `Σ_k ζ^{ε_ik}(|x_i − y_k|)` over the images in the support of `i` (without weights): the
    /// exterior part of the kernel-sum density.
    pub fn kernel_sum(&self, p: &Particles<'_, V>, i: usize) -> f64 {
        if self.offsets.len() != p.len() + 1 {
            return 0.0;
        }
        let x = p.positions[i];
        self.near[self.offsets[i]..self.offsets[i + 1]]
            .iter()
            .map(|&k| {
                let m = &self.images[k as usize];
                let s = p.pair_width(i, m.source as usize);
                let d = self.domain.displacement(x, m.y).norm();
                if d < p.kernel.support_radius() * s {
                    p.kernel.value_widened(d, s)
                } else {
                    0.0
                }
            })
            .sum()
    }

    /// The exterior part of `E_i`: `Σ_k w_k ∇ζ(x_i − y_k) ⊗ (y_k − x_i)` over the images.
    pub fn moment(&self, p: &Particles<'_, V>, i: usize) -> V::Matrix {
        let mut e = V::Matrix::ZERO;
        self.for_each_point(p, i, |g, d, _| e += g.outer(d));
        e
    }

    /// `Σ_k w_k ∇ζ(x_i − y_k)` per face (before `B_i`), shared equally among the faces an image
    /// lies beyond; faces the support does not reach are absent.
    pub fn gradients(&self, p: &Particles<'_, V>, i: usize) -> Vec<(usize, V)> {
        self.per_face(p, i, |g, _| g)
    }

    /// `Σ_k v(w_k ∇ζ(x_i − y_k), image)` per face over the images in the support of `i`,
    /// shared equally among the faces an image lies beyond.
    fn per_face(
        &self,
        p: &Particles<'_, V>,
        i: usize,
        mut v: impl FnMut(V, &Image<V>) -> V,
    ) -> Vec<(usize, V)> {
        let mut per = [V::ZERO; 2 * MAX_FACES];
        let mut seen = [false; 2 * MAX_FACES];
        self.for_each_point(p, i, |g, _, m| {
            let faces = &m.faces[..m.count as usize];
            let share = v(g, m) * (1.0 / faces.len() as f64);
            for &f in faces {
                per[f as usize] += share;
                seen[f as usize] = true;
            }
        });
        (0..self.faces.len())
            .filter(|&f| seen[f])
            .map(|f| (f, per[f]))
            .collect()
    }
}

/// The boundary vectors of a particle set, grouped by particle (gather form); with a
/// reconstruction ([`Exterior::with_image_neighbours`]) also the images as neighbours of their
/// own and the gradient matrices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoundaryVectors<V: Vector> {
    offsets: Vec<usize>,
    entries: Vec<BoundaryVector<V>>,
    /// With a reconstruction: per particle (CSR) the images as neighbours.
    image_offsets: Vec<usize>,
    images: Vec<ImageVector<V>>,
    gradients: Vec<GradientMatrices<V>>,
    /// With a curved boundary ([`BoundaryVectors::with_curved`]): the index of its first tag
    /// among the entries' faces (the number of box faces).
    first_curved: Option<usize>,
}

/// What [`BoundaryVectors::compute`] finds at one particle.
struct AtParticle<V: Vector> {
    entries: Vec<BoundaryVector<V>>,
    images: Vec<ImageVector<V>>,
    gradients: Option<GradientMatrices<V>>,
}

/// `R B R` for the reflection `R` across the axes of `faces`.
fn reflected<V: Vector>(b: &V::Matrix, exterior: &Exterior<V>, faces: &[u8]) -> V::Matrix {
    let mut sign = [1.0; 3];
    for &f in faces {
        sign[exterior.faces[f as usize].axis] = -1.0;
    }
    V::Matrix::from_fn(|r, c| sign[r] * sign[c] * b.get(r, c))
}

impl<V: Vector> BoundaryVectors<V> {
    /// The boundary vectors `b_i = B_i Σ_k w_k ∇ζ(x_i − y_k)` per face, with the
    /// renormalization `b` of the same particles (computed with the same exterior:
    /// [`Renormalization::compute_with_exterior`]); with a reconstruction also the image
    /// neighbours and the gradient matrices ([`Exterior::with_image_neighbours`]).
    pub fn compute(p: &Particles<'_, V>, b: &Renormalization<V>, exterior: &Exterior<V>) -> Self {
        Self::compute_with_pairs(p, b, exterior, None)
    }

    /// As [`BoundaryVectors::compute`], with the pair vectors of the images given by `pairs`:
    /// `pairs(i, k, faces)` is `Ã_ik` for the image of particle `k` beyond the faces of the
    /// mask `faces` (bit `f` for face `f`) seen from particle `i` — the consistent pair vectors
    /// of a bounded box (`docs/theory.md` §12, "Consistent pair coefficients"). Then
    /// `b_i = Σ_k w_k Ã_ik` per face (shared as in [`BoundaryVectors::compute`]) and the image
    /// neighbours carry `Ã_ik`; `None` gives the paper's vectors.
    pub fn compute_with_pairs(
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        exterior: &Exterior<V>,
        pairs: Option<&(dyn Fn(usize, u32, u8) -> V + Sync)>,
    ) -> Self {
        let to_vectors = |i: usize, list: Vec<(usize, V)>| -> Vec<BoundaryVector<V>> {
            let bi = b.matrix(i);
            let x = p.positions[i];
            list.into_iter()
                .map(|(face, g)| {
                    let v = if pairs.is_some() { g } else { bi.mul_vec(g) };
                    BoundaryVector {
                        face,
                        b: v,
                        len: v.norm(),
                        point: exterior.faces[face].foot(&exterior.domain, x),
                    }
                })
                .collect()
        };
        let per: Vec<AtParticle<V>> = (0..p.len())
            .into_par_iter()
            .with_min_len(MIN_LEN)
            .map(|i| {
                let per_face = match pairs {
                    None => exterior.gradients(p, i),
                    Some(a) => exterior.per_face(p, i, |_, m| a(i, m.source, m.mask()) * m.w),
                };
                let entries = to_vectors(i, per_face);
                let Some(valued) = exterior.valued_faces else {
                    return AtParticle {
                        entries,
                        images: Vec::new(),
                        gradients: None,
                    };
                };
                let bi = b.matrix(i);
                let mut images = Vec::new();
                let mut open = V::Matrix::ZERO;
                let (mut any, mut any_open) = (false, false);
                exterior.for_each_point(p, i, |g, d, m| {
                    any = true;
                    let faces = &m.faces[..m.count as usize];
                    if !faces.iter().all(|&f| valued & (1 << f) != 0) {
                        any_open = true;
                        open += g.outer(d);
                    }
                    let k = m.source as usize;
                    let grad = g * (1.0 / m.w);
                    let a = match pairs {
                        None => {
                            let bk = reflected(&b.matrix(k), exterior, faces);
                            (bi + bk).mul_vec(grad) * 0.5
                        }
                        Some(a) => a(i, m.source, m.mask()),
                    };
                    images.push(ImageVector {
                        source: m.source,
                        r: -d,
                        gradient: grad,
                        a,
                        len: a.norm(),
                        faces: m.faces,
                        count: m.count,
                    });
                });
                let gradients = any.then(|| {
                    if any_open {
                        let e = bi.inverse();
                        let u = (e + open * -1.0).inverse();
                        let t = V::Matrix::from_fn(|r, c| {
                            (0..V::DIM).map(|k| u.get(r, k) * e.get(k, c)).sum()
                        });
                        GradientMatrices {
                            particle: i as u32,
                            t,
                            u,
                        }
                    } else {
                        GradientMatrices {
                            particle: i as u32,
                            t: V::Matrix::IDENTITY,
                            u: bi,
                        }
                    }
                });
                AtParticle {
                    entries,
                    images,
                    gradients,
                }
            })
            .collect();
        let mut out = Self::default();
        let with_images = exterior.valued_faces.is_some();
        out.offsets.push(0);
        if with_images {
            out.image_offsets.push(0);
        }
        for a in per {
            out.entries.extend(a.entries);
            out.offsets.push(out.entries.len());
            if with_images {
                out.images.extend(a.images);
                out.image_offsets.push(out.images.len());
                out.gradients.extend(a.gradients);
            }
        }
        out
    }

    /// Adds the entries of a curved boundary (`docs/theory.md` §13): `vectors(i)` lists
    /// `(tag, b_i, p_i)` for particle `i` (of [`CurvedVector`](crate::CurvedVector)s), which
    /// become entries whose `face` is `first + tag`, `first` the number of box faces; entries
    /// with `b_i = 0` are dropped. Curved entries always have brackets, with or without a
    /// reconstruction ([`BoundaryVectors::is_curved`]).
    pub fn with_curved(
        mut self,
        particles: usize,
        first: usize,
        vectors: impl Fn(usize) -> Vec<(u16, V, V)> + Sync,
    ) -> Self {
        let added: Vec<Vec<BoundaryVector<V>>> = (0..particles)
            .into_par_iter()
            .with_min_len(MIN_LEN)
            .map(|i| {
                vectors(i)
                    .into_iter()
                    .filter_map(|(tag, b, point)| {
                        let len = b.norm();
                        (len > 0.0).then_some(BoundaryVector {
                            face: first + tag as usize,
                            b,
                            len,
                            point,
                        })
                    })
                    .collect()
            })
            .collect();
        let mut entries =
            Vec::with_capacity(self.entries.len() + added.iter().map(Vec::len).sum::<usize>());
        let mut offsets = Vec::with_capacity(particles + 1);
        offsets.push(0);
        for (i, extra) in added.into_iter().enumerate() {
            if self.offsets.len() == particles + 1 {
                entries.extend_from_slice(&self.entries[self.offsets[i]..self.offsets[i + 1]]);
            }
            entries.extend(extra);
            offsets.push(entries.len());
        }
        self.entries = entries;
        self.offsets = offsets;
        self.first_curved = Some(first);
        self
    }

    /// Whether entry `e` belongs to a curved boundary ([`BoundaryVectors::with_curved`]).
    #[inline]
    pub fn is_curved(&self, e: &BoundaryVector<V>) -> bool {
        self.first_curved.is_some_and(|f| e.face >= f)
    }

    /// Whether the images are neighbours of their own (a reconstruction,
    /// [`Exterior::with_image_neighbours`]): then the faces have no brackets.
    pub fn with_images(&self) -> bool {
        !self.image_offsets.is_empty()
    }

    /// With a reconstruction, the images that are neighbours of particle `i` (empty without).
    #[inline]
    pub fn images_of(&self, i: usize) -> &[ImageVector<V>] {
        if self.image_offsets.is_empty() {
            &[]
        } else {
            &self.images[self.image_offsets[i]..self.image_offsets[i + 1]]
        }
    }

    /// With a reconstruction, the gradient matrices of every particle with images in its
    /// support, in particle order (empty without).
    pub fn gradients(&self) -> &[GradientMatrices<V>] {
        &self.gradients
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
        (self.offsets.capacity() + self.image_offsets.capacity()) * std::mem::size_of::<usize>()
            + self.entries.capacity() * std::mem::size_of::<BoundaryVector<V>>()
            + self.images.capacity() * std::mem::size_of::<ImageVector<V>>()
            + self.gradients.capacity() * std::mem::size_of::<GradientMatrices<V>>()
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

mod curved;
pub use curved::{CurvedBoundary, CurvedVector};

#[cfg(test)]
mod tests;
