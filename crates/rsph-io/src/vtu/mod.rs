//! VTK XML unstructured-grid (`.vtu`) output and input.
//!
//! A frame is a cloud of points, each carried by one `VTK_VERTEX` cell, with any number of named
//! point-data arrays. Files are written by a streaming writer of this crate (inline data arrays,
//! `UInt64` block headers, little-endian) and read with `vtkio`. A distributed run writes one
//! file per rank and a `.pvtu` index of them per frame.

mod pvtu;
mod read;
mod write;

pub use pvtu::{read_pvtu, write_pvtu};
pub use read::{VtuArray, VtuData, read_vtu};
pub use write::{
    ArrayValues, Encoding, PointArray, PointData, write_vtu, write_vtu_lines, write_vtu_triangles,
};
