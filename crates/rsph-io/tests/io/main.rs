//! The file formats' integration tests, one binary: checkpoints (bitwise round trips, damaged
//! files), particle-set readers, CSV series, `.vtu`/`.pvd` output read back by vtkio, and
//! property-based fuzzing of the readers.

mod checkpoint;
mod fuzz;
mod mutate;
mod particles;
mod series;
mod vtu;
