//! Dimension-generic geometry for rsph: the [`Vector`]/[`Matrix`] abstraction over d = 1, 2, 3,
//! the periodic [`Domain`], [`ParticleSet`]s and their generators ([`Distribution`]), and the
//! fixed-radius neighbour search ([`NeighborList`], [`CellGrid`]) of the hot loop.
//!
//! Spec reference: `docs/theory.md` §2 (particles) and §3 (kernel support and neighbours).
//!
//! ```
//! use rsph_geometry::{Distribution, Domain, NeighborList};
//! use glam::DVec2;
//!
//! // A 32 × 32 lattice on the periodic unit square, neighbours within 3h.
//! let domain = Domain::<DVec2>::unit_periodic();
//! let set = Distribution::Lattice.generate(&domain, &[32, 32])?;
//! let h = set.spacing();
//! let list = NeighborList::build(&domain, set.positions(), 3.0 * h * (1.0 - 1e-12))?;
//! assert_eq!(list.neighbors(0).len(), 24); // lattice points strictly inside radius 3h
//! assert!((set.total_volume() - 1.0).abs() < 1e-12);
//! # Ok::<(), rsph_geometry::GeometryError>(())
//! ```
//!
//! A [`Region`] cuts the box by shapes (`docs/theory.md` §13): disks, annuli, rectangles and
//! polygons in 2D; balls and the solids of closed triangulated surfaces ([`Mesh`], checked
//! watertight and oriented) in 3D, with the quadrature of their boundary:
//!
//! ```
//! use rsph_geometry::{DVec3, Domain, GeometryError, Mesh, Region, Role, Shape, TaggedShape};
//! use std::sync::Arc;
//!
//! let domain = Domain::new(DVec3::splat(-1.0), DVec3::splat(2.0), [true; 3])?;
//! let part = Mesh::sphere([0.0; 3], 0.5, 2).map_err(GeometryError::InvalidRegion)?;
//! let volume = part.volume();
//! let region = Region::new(
//!     domain,
//!     vec![TaggedShape {
//!         shape: Shape::Solid { mesh: Arc::new(part) },
//!         role: Role::Outside,
//!         tag: "part".into(),
//!     }],
//! )?;
//! assert!(!region.contains(DVec3::ZERO) && region.contains(DVec3::splat(0.9)));
//! assert!((region.area() - (8.0 - volume)).abs() < 1e-13);
//! // The quadrature closes the surface: Σ ω ν = 0.
//! let flux = region
//!     .surface(0.05)
//!     .iter()
//!     .fold(DVec3::ZERO, |s, q| s + q.normal * q.weight);
//! assert!(flux.length() < 1e-13);
//! # Ok::<(), GeometryError>(())
//! ```

mod domain;
mod face;
mod locate;
mod neighbors;
mod particles;
mod partition;
mod region;
mod vector;

pub use domain::Domain;
pub use face::Face;
pub use glam::{DMat2, DMat3, DVec2, DVec3};
pub use locate::PointLocator;
pub use neighbors::{CellGrid, NeighborList};
pub use particles::{Distribution, ParticleSet, coincident_particles};
pub use partition::{Decomposition, LocalSet, morton_key};
pub use region::{
    Closest, Curve, Mesh, MeshPoint, Region, Role, Shape, Surface, SurfaceNode, TaggedShape,
    polygon_area,
};
pub use vector::{Matrix, Vector};

/// Errors of the geometry layer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A box with a non-finite corner or a non-positive edge.
    #[error("invalid domain: {0}")]
    InvalidDomain(String),
    /// Bad particle data (the message names the particle).
    #[error("invalid particle set: {0}")]
    InvalidParticles(String),
    /// Two particles at the same position (after wrapping into the periodic box).
    #[error(
        "invalid particle set: particles {first} and {second} are at the same position {position}"
    )]
    CoincidentParticles {
        /// The smaller index.
        first: usize,
        /// The larger index.
        second: usize,
        /// Their position.
        position: String,
    },
    /// A region whose shapes are invalid or do not fit together (the message names the shape).
    #[error("invalid region: {0}")]
    InvalidRegion(String),
    /// A decomposition over ranks that cannot be made (the message says why).
    #[error("domain decomposition: {0}")]
    Decomposition(String),
    /// Bad generator parameters.
    #[error("invalid particle distribution: {0}")]
    InvalidDistribution(String),
    /// A search radius of half the periodic box or more: the minimum image is not unique.
    #[error(
        "search radius {radius} is at least half the periodic box length {length} on axis {axis}: \
         use more particles, a smaller kernel, or a larger box"
    )]
    RadiusTooLarge {
        /// The axis at fault.
        axis: usize,
        /// The requested radius.
        radius: f64,
        /// The box length on that axis.
        length: f64,
    },
}
