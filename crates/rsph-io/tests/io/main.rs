//! The file formats' integration tests, one binary: checkpoints (bitwise round trips, damaged
//! files), particle-set readers, CSV series, and `.vtu`/`.pvd` output read back by vtkio.

mod checkpoint;
mod particles;
mod series;
mod vtu;
