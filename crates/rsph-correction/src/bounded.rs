//! Consistent pair coefficients on a box with faces (`docs/theory.md` §12, "Consistent pair
//! coefficients"). The box and its mirror images across the non-periodic axes tile a torus
//! twice as long on each of them, the *unfolded box*: a particle `x` has the copies
//! `S_c x` (`c` a set of non-periodic axes, `S_c` the reflection `x^a ↦ 2(l^a + L^a) − x^a`
//! on them, which on the torus is also the reflection across the face `x^a = l^a`), with the
//! volume `w`, the width `s` and the matrix `R_c B R_c`. On the torus the two constraints of
//! §11 are compatible; the set, the weights and the right-hand sides are invariant under every
//! `S_c`, so the minimal correction is too, and the pairs of a particle with the copies of the
//! others are its pairs with their mirror images across the faces: `Ã_ik` for the image `y_k`
//! makes the boundary of §12 exact for constants and linear functions,
//!
//! ```text
//! Σ_j w_j Ã_ij + Σ_k w_k Ã_ik = 0,    Σ_j w_j Ã_ij ⊗ (x_j − x_i) + Σ_k w_k Ã_ik ⊗ (y_k − x_i) = I.
//! ```
//!
//! The system has `2^b N` particles for `b` non-periodic axes.

use crate::{ConsistentPairs, CorrectionError, CorrectionOptions, CorrectionReport};
use rsph_geometry::{Domain, Face, Matrix, NeighborList, Vector};
use rsph_operators::{Particles, Renormalization, retain_widened_pairs};

/// The consistent pair vectors `Ã_ik` of the mirror images seen from every particle of a box
/// with faces ([`ConsistentPairs::build_bounded`]): per particle `i`, the images `y_k` of the
/// particles `k` beyond a set of faces (a mask, bit `f` for face `f` of
/// [`Domain::faces`]) within the pair's support, each with `Ã_ik` (`docs/theory.md` §12).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ImagePairs<V: Vector> {
    offsets: Vec<usize>,
    entries: Vec<ImagePair<V>>,
}

/// One image of [`ImagePairs`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImagePair<V: Vector> {
    /// The particle `k` the image reflects.
    pub source: u32,
    /// The faces it lies beyond (bit `f` for face `f` of [`Domain::faces`]).
    pub faces: u8,
    /// `Ã_ik`.
    pub a: V,
}

impl<V: Vector> ImagePairs<V> {
    /// The images in the support of particle `i`, ordered by source and faces.
    pub fn of(&self, i: usize) -> &[ImagePair<V>] {
        if self.offsets.len() <= i + 1 {
            return &[];
        }
        &self.entries[self.offsets[i]..self.offsets[i + 1]]
    }

    /// `Ã_ik` of the image of `source` beyond `faces` seen from `i`, if it lies in the support.
    pub fn get(&self, i: usize, source: u32, faces: u8) -> Option<V> {
        let list = self.of(i);
        list.binary_search_by(|e| (e.source, e.faces).cmp(&(source, faces)))
            .ok()
            .map(|k| list[k].a)
    }

    /// Heap memory in bytes.
    pub fn memory_bytes(&self) -> usize {
        self.offsets.capacity() * std::mem::size_of::<usize>()
            + self.entries.capacity() * std::mem::size_of::<ImagePair<V>>()
    }

    /// The images of a subset of the particles: particle `l` of the subset is particle
    /// `global[l]` of the set these were built on (`global` ascending); each keeps the images
    /// whose source is in the subset, renumbered, in the same order (a distributed run's share,
    /// [`crate::ConsistentPairs::restrict`]). The vectors are copied bitwise.
    pub fn restrict(&self, global: &[u32]) -> Self {
        let mut offsets = Vec::with_capacity(global.len() + 1);
        let mut entries = Vec::new();
        offsets.push(0);
        for &g in global {
            entries.extend(self.of(g as usize).iter().filter_map(|e| {
                let source = global.binary_search(&e.source).ok()? as u32;
                Some(ImagePair { source, ..*e })
            }));
            offsets.push(entries.len());
        }
        Self { offsets, entries }
    }
}

/// The unfolded box of a particle set: the torus, the copies and their neighbour lists.
struct Unfolded<V: Vector> {
    domain: Domain<V>,
    x: Vec<V>,
    w: Vec<f64>,
    widths: Option<Vec<f64>>,
    b: Renormalization<V>,
    neighbors: NeighborList,
}

/// The non-periodic axes of `domain`.
fn bounded_axes<V: Vector>(domain: &Domain<V>) -> Vec<usize> {
    (0..V::DIM).filter(|&a| !domain.is_periodic(a)).collect()
}

impl<V: Vector> Unfolded<V> {
    /// Copy `c` (bit `q` for the axis `axes[q]`) of particle `k` has index `c N + k`.
    fn new(
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        axes: &[usize],
    ) -> Result<Self, CorrectionError> {
        let lower = p.domain.lower();
        let length = p.domain.length();
        let radius = p.neighbors.radius();
        if let Some(&a) = axes.iter().find(|&&a| radius >= length.get(a)) {
            return Err(CorrectionError::InvalidOption(format!(
                "consistent pair coefficients on a bounded box need the neighbour radius \
                 ({radius:e}) below the box length on every bounded axis, but axis {a} has \
                 length {:e}",
                length.get(a)
            )));
        }
        let doubled = V::from_fn(|a| {
            if axes.contains(&a) {
                2.0 * length.get(a)
            } else {
                length.get(a)
            }
        });
        let domain = Domain::new(lower, doubled, [true; 3])
            .map_err(|e| CorrectionError::InvalidOption(e.to_string()))?;
        let n = p.len();
        let copies = 1usize << axes.len();
        let mut x = Vec::with_capacity(copies * n);
        let mut bm = Vec::with_capacity(copies * n);
        for c in 0..copies {
            let mut sign = [1.0; 3];
            for (q, &a) in axes.iter().enumerate() {
                if c & (1 << q) != 0 {
                    sign[a] = -1.0;
                }
            }
            for k in 0..n {
                let mut y = p.positions[k];
                for a in 0..V::DIM {
                    if sign[a] < 0.0 {
                        y.set(a, 2.0 * (lower.get(a) + length.get(a)) - y.get(a));
                    }
                }
                x.push(domain.wrap(y));
                let bk = b.matrix(k);
                bm.push(V::Matrix::from_fn(|r, s| sign[r] * sign[s] * bk.get(r, s)));
            }
        }
        let w: Vec<f64> = (0..copies)
            .flat_map(|_| p.volumes.iter().copied())
            .collect();
        let widths = p.widths.map(|s| {
            (0..copies)
                .flat_map(|_| s.iter().copied())
                .collect::<Vec<f64>>()
        });
        let mut neighbors = NeighborList::build(&domain, &x, radius)
            .map_err(|e| CorrectionError::InvalidOption(e.to_string()))?;
        if let Some(s) = &widths {
            retain_widened_pairs(&mut neighbors, &domain, &x, p.kernel, s);
        }
        Ok(Self {
            domain,
            x,
            w,
            widths,
            b: Renormalization::from_matrices(bm),
            neighbors,
        })
    }

    fn particles<'a>(&'a self, p: &Particles<'a, V>) -> Particles<'a, V> {
        Particles::new(&self.domain, &self.x, &self.w, &self.neighbors, p.kernel)
            .with_widths(self.widths.as_deref())
    }
}

/// An error of the unfolded set names the particle of the box that the copy reflects.
fn in_the_box<V: Vector>(e: CorrectionError, p: &Particles<'_, V>) -> CorrectionError {
    let n = p.len();
    let name = |i: usize| (i % n, format!("{:?}", p.positions[i % n]));
    match e {
        CorrectionError::DegenerateNeighbourhood {
            particle,
            neighbors,
            ..
        } => {
            let (particle, position) = name(particle);
            CorrectionError::DegenerateNeighbourhood {
                particle,
                position,
                neighbors,
            }
        }
        CorrectionError::DisconnectedPairs {
            components,
            particle,
            ..
        } => {
            let (particle, position) = name(particle);
            CorrectionError::DisconnectedPairs {
                components,
                particle,
                position,
            }
        }
        e => e,
    }
}

impl<V: Vector> ConsistentPairs<V> {
    /// The consistent pair vectors of a box with faces (non-periodic axes), for the boundary of
    /// `docs/theory.md` §12: the interior `Ã_ij` in the CSR order of `p`'s neighbour lists and
    /// the images' `Ã_ik`, such that at every particle the interior pairs and the images are
    /// exact for constants and linear functions (module docs). `b` is the renormalization of
    /// `p` with its exterior (`Renormalization::compute_with_exterior`); the images get
    /// `R B_k R`. On a periodic box this is [`ConsistentPairs::build`] with no images.
    ///
    /// The multipliers ([`ConsistentPairs::multipliers`]) are those of the `2^b N` particles
    /// of the unfolded box (`b` non-periodic axes), copy `c` of particle `k` at index `c N + k`.
    ///
    /// # Errors
    /// As [`ConsistentPairs::build`] (the particle named is the one of the box), and
    /// [`CorrectionError::InvalidOption`] when the neighbour radius is not below the box
    /// length on a non-periodic axis.
    pub fn build_bounded(
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        options: &CorrectionOptions,
    ) -> Result<(Self, ImagePairs<V>, CorrectionReport), CorrectionError> {
        let mut s = Self {
            a: Vec::new(),
            multipliers: Vec::new(),
            kept: Default::default(),
        };
        let (images, report) = s.solve_bounded(p, b, options, false)?;
        Ok((s, images, report))
    }

    /// [`ConsistentPairs::build_bounded`] for a moved set, warm started as
    /// [`ConsistentPairs::rebuild`].
    ///
    /// # Errors
    /// As [`ConsistentPairs::build_bounded`].
    pub fn rebuild_bounded(
        &mut self,
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        options: &CorrectionOptions,
    ) -> Result<(ImagePairs<V>, CorrectionReport), CorrectionError> {
        self.solve_bounded(p, b, options, true)
    }

    fn solve_bounded(
        &mut self,
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        options: &CorrectionOptions,
        warm: bool,
    ) -> Result<(ImagePairs<V>, CorrectionReport), CorrectionError> {
        let axes = bounded_axes(p.domain);
        if axes.is_empty() {
            let report = if warm {
                self.rebuild(p, b, options)?
            } else {
                self.solve(p, b, options, None, None)?
            };
            return Ok((ImagePairs::default(), report));
        }
        assert_eq!(
            b.matrices().len(),
            p.len(),
            "renormalization computed for another particle set"
        );
        let unfolded = Unfolded::new(p, b, &axes)?;
        let pu = unfolded.particles(p);
        let report = if warm {
            self.rebuild(&pu, &unfolded.b, options)
        } else {
            self.solve(&pu, &unfolded.b, options, None, None)
        }
        .map_err(|e| in_the_box(e, p))?;
        let images = self.fold(p, &pu, &axes)?;
        Ok((images, report))
    }

    /// Splits the vectors of the unfolded set `pu` into the interior pairs of `p` (in its CSR
    /// order) and the images.
    fn fold(
        &mut self,
        p: &Particles<'_, V>,
        pu: &Particles<'_, V>,
        axes: &[usize],
    ) -> Result<ImagePairs<V>, CorrectionError> {
        let n = p.len();
        let faces = p.domain.faces();
        let face_bit = |axis: usize, upper: bool| {
            faces
                .iter()
                .position(|&f| f == Face { axis, upper })
                .map_or(0, |f| 1u8 << f)
        };
        let lower = p.domain.lower();
        let length = p.domain.length();
        let mut interior = Vec::with_capacity(p.neighbors.num_pairs());
        let mut images = ImagePairs {
            offsets: vec![0],
            entries: Vec::new(),
        };
        let mut inside: Vec<(u32, V)> = Vec::new();
        for i in 0..n {
            inside.clear();
            let first = images.entries.len();
            for (k, &j) in pu.neighbors.range(i).zip(pu.neighbors.neighbors(i)) {
                let (c, source) = (j as usize / n, (j as usize % n) as u32);
                let a = self.a[k];
                if c == 0 {
                    inside.push((source, a));
                    continue;
                }
                // The image lies beyond the lower or the upper face of each reflected axis.
                let y = p.positions[i]
                    + pu.domain
                        .displacement(pu.positions[j as usize], p.positions[i]);
                let mut mask = 0u8;
                for (q, &axis) in axes.iter().enumerate() {
                    if c & (1 << q) != 0 {
                        let upper = y.get(axis) > lower.get(axis) + 0.5 * length.get(axis);
                        mask |= face_bit(axis, upper);
                    }
                }
                images.entries.push(ImagePair {
                    source,
                    faces: mask,
                    a,
                });
            }
            images.entries[first..].sort_by_key(|e| (e.source, e.faces));
            images.offsets.push(images.entries.len());
            inside.sort_by_key(|e| e.0);
            for &j in p.neighbors.neighbors(i) {
                let k = inside.binary_search_by_key(&j, |e| e.0).map_err(|_| {
                    CorrectionError::InvalidOption(format!(
                        "pair ({i}, {j}) of the box is not a pair of its unfolded set"
                    ))
                })?;
                interior.push(inside[k].1);
            }
        }
        self.a = interior;
        Ok(images)
    }
}
