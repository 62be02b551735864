//! rsph: the renormalized weak particle scheme of Lanson & Vila (2005) for Friedrichs systems.
pub use rsph_geometry as geometry;
pub use rsph_kernels as kernels;
