//! The solver's integration tests, one binary: the scheme against exact solutions and
//! hand-derived updates (`scheme`), the MUSCL reconstruction (`muscl`), the consistent pair
//! vectors in the scheme (`consistent`), with test models written from their PDEs (`common`).

mod common;
mod consistent;
mod muscl;
mod scheme;
