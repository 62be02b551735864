//! rsph: the renormalized weak particle scheme of Lanson & Vila (2005) for Friedrichs systems.
//!
//! This package re-exports the crates of the workspace and holds the application layer: the run
//! configuration ([`config`]), the run itself — setup, stepping, output, summary — ([`run`]) and
//! the `rsph` command line. With the cargo feature `mpi`, [`mpi`] runs it over MPI
//! (`docs/scaling.md`).
//!
//! | crate | re-exported as | job |
//! |---|---|---|
//! | `rsph-geometry` | [`geometry`] | vectors over d = 1, 2, 3, boxes, particle sets, neighbour search |
//! | `rsph-kernels` | [`kernels`] | smoothing kernels |
//! | `rsph-operators` | [`operators`] | `E_i`, `B_i`, the pair loop over `A_ij`, `D_h`, `D*_h` |
//! | `rsph-correction` | [`correction`] | consistent pair coefficients `Ã_ij` |
//! | `rsph-models` | [`models`] | Friedrichs systems and exact solutions |
//! | `rsph-solver` | [`solver`] | the stabilised scheme and its time integration |
//! | `rsph-io` | [`io`] | VTK, CSV, particle files, checkpoints |

pub mod config;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod run;

pub use rsph_correction as correction;
pub use rsph_geometry as geometry;
pub use rsph_io as io;
pub use rsph_kernels as kernels;
pub use rsph_models as models;
pub use rsph_operators as operators;
pub use rsph_solver as solver;
