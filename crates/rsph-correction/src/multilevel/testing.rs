//! The fixture of the tests of the coarse space and of its matrix.

use crate::system::System;
use rsph_geometry::{Distribution, Domain, NeighborList, Vector};
use rsph_kernels::{Kernel, KernelKind};
use rsph_operators::{Particles, Renormalization};

/// The system of a jittered set of `n` particles per axis (ε = 1.5h), passed to `f`.
pub(crate) fn with_jittered_system<V: Vector>(n: usize, f: impl FnOnce(&System<'_, '_, V>)) {
    let domain = Domain::<V>::unit_periodic();
    let set = Distribution::Jittered {
        amplitude: 0.4,
        seed: 11,
    }
    .generate(&domain, &vec![n; V::DIM])
    .unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, V::DIM, 1.5 * set.spacing()).unwrap();
    let nl = NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
    let p = Particles::new(&domain, set.positions(), set.volumes(), &nl, &kernel);
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let mut a = Vec::new();
    f(&System::with_targets(&p, &b, &mut a, None).unwrap());
}
