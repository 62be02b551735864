//! What a configuration asks of the machine, checked before anything is allocated: the memory
//! of the particle set and its neighbour lists against the memory available, and the number of
//! threads against the cores.

use anyhow::{Result, bail};
use std::fmt;

/// The memory a run of `particles` particles will hold, from the sizes of its arrays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MemoryEstimate {
    /// Number of particles.
    pub particles: f64,
    /// Estimated neighbours per particle (the kernel's support in spacings).
    pub neighbors: f64,
    /// Estimated bytes per particle.
    pub bytes_per_particle: f64,
}

/// What shapes the memory of a run besides its particle count.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Shape {
    /// Space dimension.
    pub dim: usize,
    /// Unknowns per particle.
    pub components: usize,
    /// Support radius of the kernel in particle spacings (`support · eta`).
    pub support: f64,
    /// Particles move (Verlet skin, reference positions).
    pub moving: bool,
    /// Verlet skin, fraction of the support.
    pub skin: f64,
    /// Two stage buffers (Runge–Kutta) instead of one.
    pub two_stages: bool,
    /// The pair matrices of a general constant-coefficient model are cached (two `p × p`
    /// matrices per pair).
    pub pair_matrices: bool,
    /// MUSCL slopes (a gradient and a range per unknown and particle).
    pub slopes: bool,
    /// Consistent pair vectors (one vector per pair, multipliers and solver work per particle).
    pub consistent: bool,
    /// The stored pair geometry of fixed particles (`scheme.store_pairs`, closed-form models
    /// with constant coefficients).
    pub stored_pairs: bool,
}

impl MemoryEstimate {
    /// The estimate for `particles` particles of the run `shape`: the arrays the simulation
    /// keeps (positions, volumes and states of the state and its stage buffers, right-hand
    /// side, renormalization matrices, neighbour lists, and what the options add), the same
    /// arrays `Simulation::memory_bytes` measures after the build, plus the particle set and
    /// the neighbour search of the setup, which exist at the same time while it is built.
    pub(crate) fn new(particles: f64, s: Shape) -> Self {
        let (d, p) = (s.dim as f64, s.components as f64);
        let ball = match s.dim {
            1 => 2.0,
            2 => std::f64::consts::PI,
            _ => 4.0 / 3.0 * std::f64::consts::PI,
        };
        let reach = s.support * if s.moving { 1.0 + s.skin } else { 1.0 };
        let neighbors = ball * reach.powi(s.dim as i32) + 1.0;
        let vector = 8.0 * d;
        let stage = vector + 8.0 + 8.0 * p;
        let mut bytes = stage * if s.two_stages { 3.0 } else { 2.0 }
            + 8.0 * p // right-hand side
            + 8.0 * d * d // renormalization matrices
            + 8.0 + 4.0 * neighbors // neighbour lists
            + vector + 8.0; // reference positions, kernel widths
        if s.pair_matrices {
            bytes += neighbors * 2.0 * 8.0 * p * p;
        }
        if s.slopes {
            // The gradients, and the rooms (kept only when bounded: an upper bound).
            bytes += 8.0 * p * (d + 2.0);
        }
        if s.consistent {
            bytes += neighbors * (vector + 24.0) + 8.0 * (d + 1.0) * 6.0;
        }
        if s.stored_pairs {
            // Per undirected pair (half the neighbours): indices, A_ij, |A_ij| and 1/|A_ij|,
            // the flux, and r_ij with MUSCL; per directed pair the entry and ±w_j, and the
            // gradient's vector with MUSCL.
            let muscl = if s.slopes { vector } else { 0.0 };
            let per_pair = 8.0 + vector + 16.0 + 8.0 * p + muscl;
            bytes += 0.5 * neighbors * per_pair + (12.0 + muscl) * neighbors;
        }
        // While the set is built: the generated set, the search's sorted copy of it and the
        // neighbours found before they are packed into the lists.
        bytes += 2.0 * (vector + 8.0) + 16.0 + 4.0 * neighbors;
        Self {
            particles,
            neighbors,
            bytes_per_particle: bytes,
        }
    }

    /// The estimated total in bytes.
    pub fn bytes(&self) -> f64 {
        self.particles * self.bytes_per_particle
    }

    /// Refuses the run when the estimate exceeds `available` bytes; `key` names the
    /// configuration key that sets the particle count.
    ///
    /// # Errors
    /// The estimate exceeds what is available.
    pub(crate) fn check(&self, available: Option<f64>, key: &str) -> Result<()> {
        if let Some(available) = available
            && self.bytes() > available
        {
            bail!(
                "key `{key}`: {:.4e} particles need an estimated {} ({:.0} bytes per particle, \
                 {:.0} neighbours each), more than the {} of memory available",
                self.particles,
                Bytes(self.bytes()),
                self.bytes_per_particle,
                self.neighbors,
                Bytes(available)
            );
        }
        Ok(())
    }
}

/// A byte count in B, kB, MB, GB or TB.
pub(crate) struct Bytes(pub f64);

impl fmt::Display for Bytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut v = self.0;
        for unit in ["B", "kB", "MB", "GB", "TB"] {
            if v < 1000.0 || unit == "TB" {
                return if unit == "B" {
                    write!(f, "{v:.0} {unit}")
                } else {
                    write!(f, "{v:.1} {unit}")
                };
            }
            v /= 1000.0;
        }
        unreachable!("the loop returns at TB")
    }
}

/// The memory this process may still allocate, in bytes: `MemAvailable` of `/proc/meminfo`,
/// and under a cgroup (v2) memory limit what is left of it, whichever is smaller. `None` where
/// neither can be read (other systems): then the estimate is printed but not enforced.
pub fn available_memory() -> Option<f64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find_map(|l| l.strip_prefix("MemAvailable:"))
                .and_then(|v| v.trim().strip_suffix("kB"))
                .and_then(|v| v.trim().parse::<f64>().ok())
                .map(|kb| kb * 1024.0)
        });
    let read = |name: &str| -> Option<f64> {
        std::fs::read_to_string(format!("/sys/fs/cgroup/{name}"))
            .ok()?
            .trim()
            .parse()
            .ok()
    };
    let cgroup =
        read("memory.max").map(|max| (max - read("memory.current").unwrap_or(0.0)).max(0.0));
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Most threads per core `--threads` accepts.
pub const THREADS_PER_CORE: usize = 4;

/// Checks a `--threads` value against the `cores` of the machine: at least 1, at most
/// [`THREADS_PER_CORE`] per core (more only add overhead: they share the cores).
///
/// # Errors
/// 0, or more than `THREADS_PER_CORE × cores`.
pub fn check_threads(n: usize, cores: usize) -> Result<usize> {
    let max = THREADS_PER_CORE * cores.max(1);
    if n == 0 {
        bail!(
            "--threads 0: give at least 1 thread, or leave the option out to use all {cores} \
             cores"
        );
    }
    if n > max {
        bail!(
            "--threads {n}: at most {max} ({THREADS_PER_CORE} per core on this machine's \
             {cores}); more threads only share the same cores"
        );
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(dim: usize) -> Shape {
        Shape {
            dim,
            components: dim + 1,
            support: 3.0,
            moving: false,
            skin: 0.2,
            two_stages: false,
            pair_matrices: false,
            slopes: false,
            consistent: false,
            stored_pairs: false,
        }
    }

    #[test]
    fn the_estimate_grows_with_the_arrays_a_run_keeps() {
        let base = MemoryEstimate::new(1e6, shape(2));
        assert_eq!(base.bytes(), 1e6 * base.bytes_per_particle);
        // π (3 spacings)² + the particle itself.
        assert!((base.neighbors - (9.0 * std::f64::consts::PI + 1.0)).abs() < 1e-12);
        for more in [
            Shape {
                two_stages: true,
                ..shape(2)
            },
            Shape {
                pair_matrices: true,
                ..shape(2)
            },
            Shape {
                moving: true,
                ..shape(2)
            },
            Shape {
                consistent: true,
                ..shape(2)
            },
            Shape {
                slopes: true,
                ..shape(2)
            },
            Shape {
                stored_pairs: true,
                ..shape(2)
            },
            shape(3),
        ] {
            assert!(
                MemoryEstimate::new(1e6, more).bytes_per_particle > base.bytes_per_particle,
                "{more:?}"
            );
        }
    }

    #[test]
    fn a_run_larger_than_the_memory_is_refused_with_the_estimate() {
        let e = MemoryEstimate::new(1e9, shape(1));
        let msg = e
            .check(Some(16e9), "particles.per_side")
            .unwrap_err()
            .to_string();
        assert!(
            msg.starts_with("key `particles.per_side`: 1.0000e9 particles need an estimated")
                && msg.contains("GB")
                && msg.contains("16.0 GB of memory available"),
            "{msg}"
        );
        assert!(e.check(Some(1e12), "particles.per_side").is_ok());
        // Where the available memory is unknown nothing is refused.
        assert!(e.check(None, "particles.per_side").is_ok());
    }

    #[test]
    fn available_memory_is_read_where_the_system_says() {
        if cfg!(target_os = "linux") {
            let m = available_memory().expect("/proc/meminfo");
            assert!(m > 1e6 && m < 1e15, "{m}");
        }
        assert_eq!(Bytes(512.0).to_string(), "512 B");
        assert_eq!(Bytes(1.5e9).to_string(), "1.5 GB");
        assert_eq!(Bytes(3e16).to_string(), "30000.0 TB");
    }

    #[test]
    fn threads_are_bounded_by_the_cores() {
        assert_eq!(check_threads(1, 2).unwrap(), 1);
        assert_eq!(check_threads(8, 2).unwrap(), 8);
        let e = check_threads(9, 2).unwrap_err().to_string();
        assert!(e.contains("--threads 9") && e.contains("at most 8"), "{e}");
        let e = check_threads(0, 2).unwrap_err().to_string();
        assert!(e.contains("--threads 0") && e.contains("at least 1"), "{e}");
        assert!(check_threads(100_000_000, 64).is_err());
    }
}
