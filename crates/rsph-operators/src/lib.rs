//! The renormalized particle operators of Lanson & Vila (2005): the correction matrices
//! `E_i`, `B_i = E_i^{-1}` and `B_ij = (B_i + B_j)/2`, the antisymmetric pair vectors `A_ij` and
//! the one pair loop every operator is written on ([`Pairs`]), the plain SPH derivative
//! `D^{h,ε}`, the renormalized derivative `D_h` and its adjoint `D*_h` (`docs/theory.md` §3–4),
//! and the particle volumes and per-particle kernel
//! widths computed from the positions (kernel sums, Voronoi cells; `docs/theory.md` §2–3).
//! The consistent pair coefficients, corrected to be exact for constants and linear functions
//! (`docs/theory.md` §11), are the crate `rsph-correction`, built on this one.
//!
//! Everything is dimension-generic (d = 1, 2, 3 through [`rsph_geometry::Vector`]), works on
//! scalar and p-component fields ([`Field`]), runs in parallel in gather form (bitwise identical
//! results for any thread count) and writes into caller-provided buffers.
//!
//! ```
//! use rsph_geometry::{DVec2, Distribution, Domain, NeighborList};
//! use rsph_kernels::{Kernel, KernelKind};
//! use rsph_operators::{Pairs, Particles, Renormalization, derivative};
//!
//! // A jittered 24 × 24 set on the periodic unit square, ε = 1.5 h, Wendland C2.
//! let domain = Domain::<DVec2>::unit_periodic();
//! let set = Distribution::Jittered { amplitude: 0.3, seed: 1 }.generate(&domain, &[24, 24])?;
//! let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing())?;
//! let neighbors = NeighborList::build(&domain, set.positions(), kernel.support_radius())?;
//! let p = Particles::new(&domain, set.positions(), set.volumes(), &neighbors, &kernel);
//! let b = Renormalization::compute(&p, Default::default())?;
//!
//! // D_h with B_i differentiates f(x, y) = 3x − 2y exactly, even on a jittered set
//! // (away from the periodic seam where the linear function jumps).
//! let f: Vec<f64> = set.positions().iter().map(|x| 3.0 * x.x - 2.0 * x.y).collect();
//! let mut grad = vec![DVec2::ZERO; set.len()];
//! derivative(&Pairs::new(p, &b), &f, &mut grad);
//! let centre = set.positions().iter().position(|x| (x.x - 0.5).abs() < 0.05 && (x.y - 0.5).abs() < 0.05).unwrap();
//! assert!((grad[centre] - DVec2::new(3.0, -2.0)).length() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod boundary;
mod derivative;
mod field;
mod pair;
mod renormalization;
mod volumes;

pub use boundary::{
    BoundaryVector, BoundaryVectors, CurvedBoundary, CurvedVector, Exterior, GradientMatrices,
    ImageVector, face_integral,
};
pub use derivative::{adjoint, derivative, pair_derivative, sph_derivative, zero_order_defect};
pub use field::Field;
pub use pair::{BLOCK, MIN_LEN, PairBlock, Pairs, split_by_particle};
pub use renormalization::{
    Renormalization, RenormalizationOptions, RenormalizationReport, SingularPolicy,
    correction_matrix,
};
pub use volumes::{
    kernel_sum_volumes, kernel_sum_volumes_with_exterior, retain_widened_pairs,
    sampled_voronoi_volumes_in, voronoi_volumes, voronoi_volumes_1d, voronoi_volumes_in,
    voronoi_widths, voronoi_widths_in,
};

use rsph_geometry::{Domain, NeighborList, Vector};
use rsph_kernels::Kernel;

/// Everything the operators read about a particle set, borrowed: the box, positions `x_i`,
/// volumes `w_i`, the neighbour lists (radius ≥ the kernel support) and the kernel `ζ^ε`.
#[derive(Clone, Copy, Debug)]
pub struct Particles<'a, V: Vector> {
    /// The box (minimum image on periodic axes).
    pub domain: &'a Domain<V>,
    /// Positions.
    pub positions: &'a [V],
    /// Volumes (weights).
    pub volumes: &'a [f64],
    /// Neighbour lists.
    pub neighbors: &'a NeighborList,
    /// The kernel.
    pub kernel: &'a Kernel,
    /// Per-particle width factors `s_i`: pair `(i, j)` uses the smoothing length
    /// `ε max(s_i, s_j)` (`docs/theory.md` §3, [`voronoi_widths`]); `None` for `ε` everywhere.
    pub widths: Option<&'a [f64]>,
}

impl<'a, V: Vector> Particles<'a, V> {
    /// Bundles the borrowed parts.
    ///
    /// # Panics
    /// If the slices and the neighbour list disagree on the particle count, or the neighbour
    /// radius is smaller than the kernel support (pairs inside the support would be missed).
    pub fn new(
        domain: &'a Domain<V>,
        positions: &'a [V],
        volumes: &'a [f64],
        neighbors: &'a NeighborList,
        kernel: &'a Kernel,
    ) -> Self {
        assert!(
            positions.len() == volumes.len() && positions.len() == neighbors.len(),
            "{} positions, {} volumes, neighbour lists for {} particles",
            positions.len(),
            volumes.len(),
            neighbors.len()
        );
        assert!(
            neighbors.radius() >= kernel.support_radius() * (1.0 - 1e-12) || positions.len() <= 1,
            "neighbour radius {} below the kernel support {}",
            neighbors.radius(),
            kernel.support_radius()
        );
        Self {
            domain,
            positions,
            volumes,
            neighbors,
            kernel,
            widths: None,
        }
    }

    /// The same particles with per-particle width factors `s_i ≥ 1` (`None` leaves `ε`
    /// everywhere).
    ///
    /// # Panics
    /// If `widths` has another length than the positions, or the neighbour radius is smaller
    /// than the widest support `κ ε max_i s_i`.
    pub fn with_widths(self, widths: Option<&'a [f64]>) -> Self {
        if let Some(s) = widths {
            assert_eq!(s.len(), self.len(), "one width per particle");
            let widest = s.iter().copied().fold(1.0, f64::max);
            assert!(
                self.neighbors.radius() >= self.kernel.support_radius() * widest * (1.0 - 1e-12)
                    || self.len() <= 1,
                "neighbour radius {} below the widest kernel support {}",
                self.neighbors.radius(),
                self.kernel.support_radius() * widest
            );
        }
        Self { widths, ..self }
    }

    /// The width factor of pair `(i, j)`: `max(s_i, s_j)`, or 1 without widths.
    #[inline]
    pub fn pair_width(&self, i: usize, j: usize) -> f64 {
        self.widths.map_or(1.0, |s| s[i].max(s[j]))
    }

    /// `∇ζ^{ε_ij}(r)` for `r = x_i − x_j`, with `ε_ij = ε max(s_i, s_j)` (`docs/theory.md` §3);
    /// bitwise `∇ζ^ε(r)` without widths.
    #[inline]
    pub fn kernel_gradient(&self, i: usize, j: usize, r: V) -> V {
        match self.widths {
            None => self.kernel.gradient(r, r.norm()),
            Some(_) => {
                r * self
                    .kernel
                    .gradient_factor_widened(r.norm(), self.pair_width(i, j))
            }
        }
    }

    /// `ζ^{ε_ij}(|r|)` as [`Particles::kernel_gradient`].
    #[inline]
    pub fn kernel_value(&self, i: usize, j: usize, r: f64) -> f64 {
        match self.widths {
            None => self.kernel.value(r),
            Some(_) => self.kernel.value_widened(r, self.pair_width(i, j)),
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.positions.len()
    }
    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

/// Errors of the operator layer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OperatorError {
    /// `E_i` singular or ill-conditioned under [`SingularPolicy::Error`].
    #[error(
        "renormalization matrix E_i of particle {particle} at {position} ({neighbors} neighbours) is singular or \
         ill-conditioned: rcond = {rcond:e} < {threshold:e} ({count} particle(s) in all); use more neighbours \
         (a larger eta), or choose the 'identity' or 'regularize' policy"
    )]
    SingularRenormalization {
        /// The first particle at fault.
        particle: usize,
        /// Its position.
        position: String,
        /// Its neighbour count.
        neighbors: usize,
        /// Its reciprocal condition number.
        rcond: f64,
        /// The threshold.
        threshold: f64,
        /// How many particles fail.
        count: usize,
    },
    /// An out-of-range option.
    #[error("invalid operator option: {0}")]
    InvalidOption(String),
    /// A field of [`RenormalizationOptions`] out of range.
    #[error("renormalization option `{option}`: {message}")]
    BadOption {
        /// The field at fault.
        option: &'static str,
        /// What is wrong.
        message: String,
    },
    /// Two particles share a position: their Voronoi cells are not defined.
    #[error("particles {first} and {second} share a position: no Voronoi cells")]
    CoincidentParticles {
        /// The smaller index.
        first: usize,
        /// The larger index.
        second: usize,
    },
    /// A Voronoi cell reaches so far from its particle that no admissible search radius
    /// certifies it: the set has a hole of about half the periodic box.
    #[error(
        "the Voronoi cell of particle {particle} at {position} reaches {reach} from it, more than half \
         the largest search radius {radius} the periodic box allows: the set has a hole too large \
         for Voronoi volumes"
    )]
    VoronoiCell {
        /// The particle.
        particle: usize,
        /// Its position.
        position: String,
        /// The distance to its cell's farthest vertex.
        reach: f64,
        /// The search radius used.
        radius: f64,
    },
}
