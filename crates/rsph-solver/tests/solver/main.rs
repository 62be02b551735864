//! The solver's integration tests, one binary: the scheme against exact solutions and
//! hand-derived updates (`scheme`), the MUSCL reconstruction (`muscl`), the consistent pair
//! vectors in the scheme (`consistent`), boundary conditions on boxes (`boundary`), distributed runs on
//! threads (`distributed`), the time
//! step of a stiff zero-order term and the growth guard (`stiff`), with test
//! models written from their PDEs (`common`).

mod boundary;
mod common;
mod consistent;
mod curved;
mod distributed;
mod muscl;
mod scheme;
mod stiff;
mod stored;
