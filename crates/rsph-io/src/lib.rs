//! File formats of rsph, on plain data (slices of numbers), usable without the solver:
//!
//! * **VTK output** — [`write_vtu`] writes one frame (points as `VTK_VERTEX` cells plus named
//!   point-data arrays, see [`PointData`]) as a VTK XML unstructured grid in one of three
//!   [`Encoding`]s; [`PvdWriter`] keeps a ParaView `.pvd` collection of the frames with their
//!   times and [`read_pvd`] reads one back; [`read_vtu`] reads points and arrays back.
//! * **CSV** — [`CsvSeriesWriter`] writes a diagnostics time series row by row (each row is
//!   flushed), [`write_particles_csv`] writes particle data.
//! * **Particle sets** — [`read_particles`], [`read_particles_csv`] and [`read_particles_vtu`]
//!   read positions and volumes from a CSV file with header `x,volume`, `x,y,volume` or
//!   `x,y,z,volume`, or from a `.vtu` file with a point-data array named `volume`.
//! * **Checkpoints** — [`Checkpoint`] writes and reads the complete state of a run in a binary
//!   format that reads back bit for bit, with a checksum.
//!
//! Points are always given as `[f64; 3]`; in one and two dimensions the unused coordinates are
//! zero. Every failure is an [`IoError`] naming the file and, where it applies, the line or the
//! array; malformed input never panics.
//!
//! The formats, their encodings and measured write speeds are described in `docs/io.md`.
//!
//! # Example
//!
//! ```
//! use rsph_io::{Encoding, PointArray, PointData, PvdWriter, read_particles_vtu, write_vtu};
//!
//! let dir = std::env::temp_dir().join(format!("rsph-io-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//!
//! // Three particles on the x axis, with a volume and a 3-component velocity each.
//! let points = [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]];
//! let volume = [0.25, 0.5, 0.25];
//! let velocity = [[1.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.0]];
//! let frame = PointData::new(&points)
//!     .with(PointArray::scalar("volume", &volume))
//!     .with(PointArray::vector("velocity", &velocity));
//!
//! write_vtu(dir.join("frame_0.vtu"), &frame, Encoding::Binary)?;
//! let mut series = PvdWriter::create(dir.join("run.pvd"))?;
//! series.add(0.0, "frame_0.vtu")?;
//!
//! // The file doubles as a particle set: positions plus the `volume` array.
//! let set = read_particles_vtu(dir.join("frame_0.vtu"), None)?;
//! assert_eq!(set.dim, 1);
//! assert_eq!(set.positions, points);
//! assert_eq!(set.volumes, volume);
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

mod checkpoint;
mod csv;
mod error;
mod particles;
mod polygon;
mod pvd;
mod surface;
mod util;
mod vtu;

pub use checkpoint::{CHECKPOINT_VERSION, Checkpoint};
pub use csv::{CsvSeriesWriter, write_particles_csv};
pub use error::{CheckpointProblem, CsvProblem, IoError, Result, VtuProblem};
pub use particles::{ParticleData, read_particles, read_particles_csv, read_particles_vtu};
pub use polygon::read_polygon;
pub use pvd::{PvdEntry, PvdWriter, read_pvd};
pub use surface::{SurfaceMesh, read_surface};
pub use vtu::{
    ArrayValues, Encoding, PointArray, PointData, VtuArray, VtuData, read_pvtu, read_vtu,
    write_pvtu, write_vtu, write_vtu_lines, write_vtu_triangles,
};
