//! Checkpoint files: the complete state of a run in a compact binary format that reads back
//! bit for bit.
//!
//! # Layout (version 3)
//!
//! All integers are little-endian; every `f64` is stored as its raw IEEE-754 bit pattern
//! (little-endian `u64`), so values such as `-0.0`, subnormals and NaN payloads survive exactly.
//!
//! | offset | size | content |
//! |---|---|---|
//! | 0 | 8 | signature `RSPHCKPT` |
//! | 8 | 4 | format version (`u32`, 3) |
//! | 12 | 4 | dimension d (`u32`, 1..=3) |
//! | 16 | 4 | components p per particle (`u32`, ≥ 1) |
//! | 20 | 4 | number B of boundary flux values (`u32`: 0, or p + 1 with boundaries) |
//! | 24 | 8 | step (`u64`) |
//! | 32 | 8 | time (`f64`) |
//! | 40 | 8 | number of particles N (`u64`) |
//! | 48 | 8 | running space–time error `Σ_n Δt_n Σ_i w_i |u_i^n − u(x_i^n, t^n)|²` (`f64`) |
//! | 56 | 8 | configuration length M in bytes (`u64`) |
//! | 64 | 8·N·d | positions, particle after particle |
//! | … | 8·N | volumes |
//! | … | 8·N·p | states, particle after particle |
//! | … | 8·N·d | reference positions (those of the last neighbour-list build) |
//! | … | 8·B | what has left through the faces of the box: p masses, then the energy |
//! | … | M | the run configuration, UTF-8 text (TOML) |
//! | end − 8 | 8 | FNV-1a 64-bit hash of every preceding byte (`u64`) |
//!
//! Version 2 is version 3 without boundary fluxes (its field at offset 20 was reserved, 0) and
//! is read as such. Version 1 (until rsph 0.1.0's typed checkpoints) had no error or
//! reference-position fields and kept them as text in its metadata; it is refused with a
//! message saying so.

use std::io::Write;
use std::path::Path;

use crate::error::{CheckpointProblem, IoError, Result};
use crate::util::write_atomically;

/// The file signature.
const MAGIC: [u8; 8] = *b"RSPHCKPT";
/// Size of the fixed header in bytes.
const HEADER_LEN: usize = 64;
/// Size of the trailing checksum in bytes.
const CHECKSUM_LEN: usize = 8;

/// The checkpoint format version written and read by this library.
pub const CHECKPOINT_VERSION: u32 = 3;

/// The oldest format version this library still reads.
const OLDEST_READ: u32 = 2;

/// FNV-1a 64-bit offset basis.
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
/// FNV-1a 64-bit prime.
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

/// Incremental FNV-1a 64-bit hash.
#[derive(Clone, Copy, Debug)]
struct Fnv1a(u64);

impl Fnv1a {
    fn new() -> Self {
        Fnv1a(FNV_OFFSET)
    }

    fn update(&mut self, bytes: &[u8]) {
        let mut h = self.0;
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(FNV_PRIME);
        }
        self.0 = h;
    }
}

/// FNV-1a 64-bit hash of `bytes`.
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h = Fnv1a::new();
    h.update(bytes);
    h.0
}

/// A writer that hashes everything passing through it.
struct HashingWriter<'w, W: Write> {
    inner: &'w mut W,
    hash: Fnv1a,
}

impl<W: Write> Write for HashingWriter<'_, W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hash.update(&buf[..n]);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// The state of a run at one step, everything a bitwise restart needs.
///
/// `positions` and `reference_positions` hold `N × dim` coordinates and `states` holds
/// `N × components` unknowns, particle after particle, where `N = volumes.len()`.
/// `configuration` is the text of the run configuration, stored verbatim.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Checkpoint {
    /// Space dimension, 1, 2 or 3.
    pub dim: usize,
    /// Number of unknowns per particle (≥ 1).
    pub components: usize,
    /// Step number.
    pub step: u64,
    /// Simulated time.
    pub time: f64,
    /// Particle positions, `N × dim` values.
    pub positions: Vec<f64>,
    /// Particle volumes, `N` values.
    pub volumes: Vec<f64>,
    /// Particle states, `N × components` values.
    pub states: Vec<f64>,
    /// Positions at the last neighbour-list build, `N × dim` values (the neighbour order of a
    /// moving set depends on them).
    pub reference_positions: Vec<f64>,
    /// The space–time error accumulated so far (0 without exact solution).
    pub spacetime_error_squared: f64,
    /// What has left through the faces of the box since `t = 0`: `components` masses, then
    /// the energy; empty for a periodic box.
    pub boundary_flux: Vec<f64>,
    /// The run configuration (TOML text).
    pub configuration: String,
}

fn bad_header(reason: impl Into<String>) -> CheckpointProblem {
    CheckpointProblem::BadHeader {
        reason: reason.into(),
    }
}

impl Checkpoint {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.volumes.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.volumes.is_empty()
    }

    /// Checks the shapes: `dim` in 1..=3, `components` ≥ 1, `positions` and `states` of lengths
    /// `N × dim` and `N × components`.
    ///
    /// # Errors
    /// [`IoError::InvalidInput`] describing the first inconsistency.
    pub fn validate(&self) -> Result<()> {
        let what = "checkpoint";
        if !(1..=3).contains(&self.dim) {
            return Err(IoError::invalid(
                what,
                format!("dimension {} (expected 1, 2 or 3)", self.dim),
            ));
        }
        if self.components == 0 || u32::try_from(self.components).is_err() {
            return Err(IoError::invalid(
                what,
                format!("{} components per particle", self.components),
            ));
        }
        let n = self.len();
        for (name, xs) in [
            ("position", &self.positions),
            ("reference position", &self.reference_positions),
        ] {
            if Some(xs.len()) != n.checked_mul(self.dim) {
                return Err(IoError::invalid(
                    what,
                    format!(
                        "{} {name} coordinates for {n} particles in {} dimensions",
                        xs.len(),
                        self.dim
                    ),
                ));
            }
        }
        if !(self.boundary_flux.is_empty() || self.boundary_flux.len() == self.components + 1) {
            return Err(IoError::invalid(
                what,
                format!(
                    "{} boundary flux values for {} components (need 0 or {})",
                    self.boundary_flux.len(),
                    self.components,
                    self.components + 1
                ),
            ));
        }
        if Some(self.states.len()) != n.checked_mul(self.components) {
            return Err(IoError::invalid(
                what,
                format!(
                    "{} state values for {n} particles × {} components",
                    self.states.len(),
                    self.components
                ),
            ));
        }
        Ok(())
    }

    /// Writes the checkpoint to `path`: to `path.tmp` first, then flushed, synced and renamed
    /// onto `path`, so an interrupted write never leaves a damaged checkpoint in place of a good
    /// one.
    ///
    /// # Errors
    /// [`IoError::InvalidInput`] if [`validate`](Self::validate) fails (nothing is written);
    /// [`IoError::Io`] if the file cannot be written.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        self.validate()?;
        write_atomically(path.as_ref(), true, |w| {
            let mut hw = HashingWriter {
                inner: w,
                hash: Fnv1a::new(),
            };
            hw.write_all(&MAGIC)?;
            hw.write_all(&CHECKPOINT_VERSION.to_le_bytes())?;
            hw.write_all(&(self.dim as u32).to_le_bytes())?;
            hw.write_all(&(self.components as u32).to_le_bytes())?;
            hw.write_all(&(self.boundary_flux.len() as u32).to_le_bytes())?;
            hw.write_all(&self.step.to_le_bytes())?;
            hw.write_all(&self.time.to_bits().to_le_bytes())?;
            hw.write_all(&(self.len() as u64).to_le_bytes())?;
            hw.write_all(&self.spacetime_error_squared.to_bits().to_le_bytes())?;
            hw.write_all(&(self.configuration.len() as u64).to_le_bytes())?;
            let mut buf = Vec::with_capacity(1 << 16);
            for values in [
                &self.positions,
                &self.volumes,
                &self.states,
                &self.reference_positions,
                &self.boundary_flux,
            ] {
                for chunk in values.chunks(8192) {
                    buf.clear();
                    chunk
                        .iter()
                        .for_each(|x| buf.extend_from_slice(&x.to_bits().to_le_bytes()));
                    hw.write_all(&buf)?;
                }
            }
            hw.write_all(self.configuration.as_bytes())?;
            let checksum = hw.hash.0;
            w.write_all(&checksum.to_le_bytes())
        })
    }

    /// Reads a checkpoint written by [`write`](Self::write); every number comes back with
    /// exactly the bits it was written with.
    ///
    /// # Errors
    /// [`IoError::NotFound`] / [`IoError::Io`] if the file cannot be read;
    /// [`IoError::Checkpoint`] with [`CheckpointProblem::BadMagic`] (not a checkpoint),
    /// [`CheckpointProblem::UnsupportedVersion`], [`CheckpointProblem::Truncated`],
    /// [`CheckpointProblem::TrailingBytes`], [`CheckpointProblem::ChecksumMismatch`] (corrupt
    /// content), [`CheckpointProblem::BadHeader`] or [`CheckpointProblem::BadConfiguration`].
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| IoError::io(path, "open", e))?;
        decode(&bytes).map_err(|problem| IoError::checkpoint(path, problem))
    }
}

/// Little-endian `u32` at `at` (the caller has checked the length).
fn u32_at(bytes: &[u8], at: usize) -> u32 {
    let mut b = [0; 4];
    b.copy_from_slice(&bytes[at..at + 4]);
    u32::from_le_bytes(b)
}

/// Little-endian `u64` at `at` (the caller has checked the length).
fn u64_at(bytes: &[u8], at: usize) -> u64 {
    let mut b = [0; 8];
    b.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(b)
}

fn f64s(bytes: &[u8]) -> Vec<f64> {
    bytes
        .chunks_exact(8)
        .map(|c| {
            let mut b = [0; 8];
            b.copy_from_slice(c);
            f64::from_bits(u64::from_le_bytes(b))
        })
        .collect()
}

fn decode(bytes: &[u8]) -> std::result::Result<Checkpoint, CheckpointProblem> {
    let found = bytes.len() as u64;
    let minimum = (HEADER_LEN + CHECKSUM_LEN) as u64;
    let prefix = bytes.len().min(MAGIC.len());
    if bytes[..prefix] != MAGIC[..prefix] {
        return Err(CheckpointProblem::BadMagic);
    }
    if bytes.len() < 12 {
        return Err(CheckpointProblem::Truncated {
            expected: minimum,
            found,
        });
    }
    let version = u32_at(bytes, 8);
    if !(OLDEST_READ..=CHECKPOINT_VERSION).contains(&version) {
        return Err(CheckpointProblem::UnsupportedVersion {
            found: version,
            supported: CHECKPOINT_VERSION,
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(CheckpointProblem::Truncated {
            expected: minimum,
            found,
        });
    }
    let dim = u32_at(bytes, 12) as usize;
    let components = u32_at(bytes, 16) as usize;
    let flux_len = u32_at(bytes, 20);
    let step = u64_at(bytes, 24);
    let time = f64::from_bits(u64_at(bytes, 32));
    let n = u64_at(bytes, 40);
    let spacetime_error_squared = f64::from_bits(u64_at(bytes, 48));
    let meta_len = u64_at(bytes, 56);

    // Total size announced by the header, with overflow checks (a corrupt count must not wrap).
    let values = (dim as u64)
        .checked_mul(2)
        .and_then(|per| per.checked_add(1))
        .and_then(|per| per.checked_add(components as u64))
        .and_then(|per| per.checked_mul(n))
        .and_then(|v| v.checked_add(u64::from(flux_len)));
    let expected = values
        .and_then(|v| v.checked_mul(8))
        .and_then(|v| v.checked_add(meta_len))
        .and_then(|v| v.checked_add(minimum))
        .ok_or_else(|| {
            bad_header(format!(
                "{n} particles and {meta_len} configuration bytes overflow"
            ))
        })?;
    if found < expected {
        return Err(CheckpointProblem::Truncated { expected, found });
    }
    if found > expected {
        return Err(CheckpointProblem::TrailingBytes { expected, found });
    }
    let body_end = bytes.len() - CHECKSUM_LEN;
    let stored = u64_at(bytes, body_end);
    let computed = fnv1a64(&bytes[..body_end]);
    if stored != computed {
        return Err(CheckpointProblem::ChecksumMismatch { stored, computed });
    }
    if !(1..=3).contains(&dim) {
        return Err(bad_header(format!("dimension {dim} (expected 1, 2 or 3)")));
    }
    if components == 0 {
        return Err(bad_header("zero components per particle"));
    }
    if flux_len != 0 && (version < 3 || flux_len as usize != components + 1) {
        return Err(bad_header(format!(
            "{flux_len} boundary flux values (expected 0 or {} in version 3, 0 in version 2)",
            components + 1
        )));
    }
    // The total fits in the file, hence in memory: these conversions cannot truncate.
    let n = n as usize;
    let mut at = HEADER_LEN;
    let mut take = |count: usize| {
        let slice = &bytes[at..at + count];
        at += count;
        slice
    };
    let positions = f64s(take(8 * n * dim));
    let volumes = f64s(take(8 * n));
    let states = f64s(take(8 * n * components));
    let reference_positions = f64s(take(8 * n * dim));
    let boundary_flux = f64s(take(8 * flux_len as usize));
    let configuration = std::str::from_utf8(take(meta_len as usize))
        .map_err(|_| CheckpointProblem::BadConfiguration)?
        .to_owned();
    Ok(Checkpoint {
        dim,
        components,
        step,
        time,
        positions,
        volumes,
        states,
        reference_positions,
        spacetime_error_squared,
        boundary_flux,
        configuration,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Published FNV-1a 64-bit test vectors.
    #[test]
    fn fnv1a_known_values() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn incremental_hash_equals_one_shot() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i * 7 % 251) as u8).collect();
        let mut h = Fnv1a::new();
        h.update(&data[..123]);
        h.update(&data[123..]);
        assert_eq!(h.0, fnv1a64(&data));
    }
}
