//! The closed sets of choices of a configuration that have no enum of their own in a library
//! (those that do — the kernel, the integrator, the limiter, the kernel width — are read
//! directly). serde reads them from their kebab-case names and lists the accepted names in its
//! error.

use serde::{Deserialize, Serialize};

/// Particle generators (`particles.distribution`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DistributionName {
    /// Cell-centred lattice.
    Lattice,
    /// Lattice with a uniform jitter of `particles.jitter` h.
    Jittered,
    /// Uniformly random points.
    Random,
    /// Hexagonal lattice (2D).
    Hexagonal,
    /// Smoothly mapped lattice with Jacobian volumes (`particles.amplitude`).
    Mapped,
    /// Read from `particles.file` (`.csv`, `.vtu` or `.vtp`).
    File,
}

/// `particles.volumes`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VolumesChoice {
    /// The generator's or the file's volumes.
    #[default]
    Given,
    /// `w_i = 1/Σ_j ζ(x_i − x_j)`.
    KernelSum,
    /// The Voronoi cells, a partition of the box or region: exact in 1D and 2D, measured on a
    /// grid of [`VOLUME_SAMPLES`] points per spacing in 3D (`docs/theory.md` §13).
    Voronoi,
}

/// `scheme.singular`: what to do with a singular `E_i`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SingularChoice {
    /// Refuse the set, naming the particle.
    #[default]
    Error,
    /// `B_i = I` for the particle.
    Identity,
    /// `B_i = (E_i + λ I)^{-1}` with `scheme.lambda`.
    Regularize,
}

/// `scheme.reconstruction`: the states of the pair flux.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReconstructionChoice {
    /// `u_i` and `u_j`: the paper's scheme.
    #[default]
    None,
    /// Linear reconstruction to the pair midpoint, limited by `scheme.limiter` (second order;
    /// needs `ssp-rk2` or `ssp-rk3`).
    Muscl,
}

/// `scheme.pair_correction`: the pair vectors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PairCorrectionChoice {
    /// The paper's `A_ij`.
    #[default]
    None,
    /// The minimal antisymmetric correction exact for constants and linear functions
    /// (`docs/theory.md` §11; periodic boxes).
    Consistent,
}

/// `scheme.correction_solver`: the solver of the consistent pair vectors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CorrectionSolverChoice {
    /// Block-Jacobi conjugate gradient.
    #[default]
    Cg,
    /// Sparse Cholesky (the `sparse-cholesky` feature, on in the command line).
    Cholesky,
    /// Conjugate gradient with a B-spline coarse level (the `sparse-cholesky` feature).
    TwoLevel,
}

/// `output.compression` of the `.vtu` arrays.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Compression {
    /// Raw binary.
    #[default]
    None,
    /// zlib.
    Zlib,
}

/// `initial.solution`: the family of the initial condition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolutionChoice {
    /// A plane wave of the model (`initial.modes`, `initial.eigen`, …).
    PlaneWave,
    /// A Gaussian pulse along an axis.
    GaussianPulse,
    /// The model's manufactured solution (its source is then part of the model).
    Manufactured,
    /// `initial.formula`, one expression per component.
    Formula,
}

impl SolutionChoice {
    /// The configuration name, as the model descriptions list their families.
    pub fn name(self) -> &'static str {
        match self {
            Self::PlaneWave => "plane-wave",
            Self::GaussianPulse => "gaussian-pulse",
            Self::Manufactured => "manufactured",
            Self::Formula => "formula",
        }
    }
}

/// Sample points per spacing along each axis for the 3D Voronoi volumes
/// (`rsph_operators::sampled_voronoi_volumes_in`): 64 per lattice cell, uncut lattice cells
/// exact, cut cells to a few per cent (`docs/theory.md` §13).
pub const VOLUME_SAMPLES: usize = 4;
