//! Fixtures shared by the unit tests: the system of a random set and deterministic
//! pseudo-random vectors.

use crate::system::System;
use rsph_geometry::{DVec2, Distribution, Domain, NeighborList};
use rsph_kernels::{Kernel, KernelKind};
use rsph_operators::{Particles, Renormalization, voronoi_volumes};

/// Runs `f` on the system of a 2D random set (uniform positions, Voronoi volumes, ε = 2h).
pub(crate) fn with_random_system(n: usize, f: impl FnOnce(&System<'_, '_, DVec2>)) {
    let domain = Domain::<DVec2>::unit_periodic();
    let set = Distribution::Random { seed: 5 }
        .generate(&domain, &[n, n])
        .unwrap();
    let x = set.positions().to_vec();
    let w = voronoi_volumes(&domain, &x).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 2.0 * set.spacing()).unwrap();
    let nl = NeighborList::build(&domain, &x, kernel.support_radius()).unwrap();
    let p = Particles::new(&domain, &x, &w, &nl, &kernel);
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let mut a = Vec::new();
    f(&System::with_targets(&p, &b, &mut a, None).unwrap());
}

/// A fixed vector of `len` values in about `[−1.7, 1.7]`, different for each `seed`.
pub(crate) fn pseudo_random(len: usize, seed: usize) -> Vec<f64> {
    (0..len)
        .map(|k| (((k + 7 * seed) * 7919 % 1009) as f64 - 504.0) / 291.0)
        .collect()
}

/// `Σ_k a_k b_k`.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
