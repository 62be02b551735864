//! Particle volumes computed from the positions (`docs/theory.md` §8): alternatives to the
//! generator's volumes on disordered sets, where `h^d` volumes are not a partition of the box.

use crate::Particles;
use rayon::prelude::*;
use rsph_geometry::{Domain, Vector};

/// The kernel-sum estimate `w_i = 1 / Σ_j ζ^ε(x_i − x_j)`, the self term `ζ^ε(0)` included:
/// the inverse of the SPH number density. On a lattice it equals `h^d` up to the kernel's
/// quadrature error; it does not need the volumes of `particles`.
pub fn kernel_sum_volumes<V: Vector>(particles: &Particles<'_, V>) -> Vec<f64> {
    (0..particles.len())
        .into_par_iter()
        .with_min_len(512)
        .map(|i| {
            let xi = particles.positions[i];
            let density: f64 = particles.kernel.value(0.0)
                + particles
                    .neighbors
                    .neighbors(i)
                    .iter()
                    .map(|&j| {
                        particles.kernel.value(
                            particles
                                .domain
                                .displacement(xi, particles.positions[j as usize])
                                .norm(),
                        )
                    })
                    .sum::<f64>();
            1.0 / density
        })
        .collect()
}

/// Exact Voronoi cells of a 1D set: `w_i = (x_{i+1} − x_{i−1}) / 2` for the sorted neighbours
/// (minimum image on a periodic axis, so the cells tile the box and `Σ w_i = L`); on a closed
/// interval the end cells reach the walls. `None` when two particles coincide.
pub fn voronoi_volumes_1d(domain: &Domain<f64>, positions: &[f64]) -> Option<Vec<f64>> {
    let n = positions.len();
    if n == 0 {
        return Some(Vec::new());
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| positions[a].total_cmp(&positions[b]));
    let (lo, len) = (domain.lower(), domain.length());
    let periodic = domain.is_periodic(0);
    if order.windows(2).any(|p| positions[p[0]] == positions[p[1]]) {
        return None;
    }
    let mut w = vec![0.0; n];
    for k in 0..n {
        let x = positions[order[k]];
        let left = if k > 0 {
            0.5 * (x + positions[order[k - 1]])
        } else if periodic {
            0.5 * (x + positions[order[n - 1]] - len)
        } else {
            lo
        };
        let right = if k + 1 < n {
            0.5 * (x + positions[order[k + 1]])
        } else if periodic {
            0.5 * (x + positions[order[0]] + len)
        } else {
            lo + len
        };
        if !(right > left) {
            return None;
        }
        w[order[k]] = right - left;
    }
    Some(w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rsph_geometry::{Distribution, NeighborList};
    use rsph_kernels::{Kernel, KernelKind};

    #[test]
    fn voronoi_cells_tile_the_interval() {
        let d = Domain::<f64>::unit_periodic();
        // Hand-computed: points 0.1, 0.3, 0.9 on the unit circle: midpoints 0.2, 0.6, 1.0 (≡ 0).
        let w = voronoi_volumes_1d(&d, &[0.3, 0.9, 0.1]).unwrap();
        for (a, b) in w.iter().zip([0.4, 0.4, 0.2]) {
            assert!((a - b).abs() < 1e-15);
        }
        let closed = Domain::new(0.0, 1.0, [false; 3]).unwrap();
        let w = voronoi_volumes_1d(&closed, &[0.3, 0.9, 0.1]).unwrap();
        for (a, b) in w.iter().zip([0.4, 0.4, 0.2]) {
            assert!((a - b).abs() < 1e-15, "{w:?}");
        }
        let set = Distribution::Jittered {
            amplitude: 0.4,
            seed: 2,
        }
        .generate(&d, &[100])
        .unwrap();
        let w = voronoi_volumes_1d(&d, set.positions()).unwrap();
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-13);
        assert!(voronoi_volumes_1d(&d, &[0.5, 0.5]).is_none());
    }

    #[test]
    fn kernel_sum_volumes_are_the_spacing_on_a_lattice() {
        // On a lattice Σ_j ζ(x_i − x_j) h^d is a quadrature of ∫ζ = 1; for Wendland C2 with
        // ε = 1.5h in 2D it is 1.0051 (the aliasing of ζ's Fourier transform at 2π/h), so the
        // volumes are h²/1.0051: the band is 1 %.
        let d = Domain::<rsph_geometry::DVec2>::unit_periodic();
        let set = Distribution::Lattice.generate(&d, &[32, 32]).unwrap();
        let k = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
        let nl = NeighborList::build(&d, set.positions(), k.support_radius()).unwrap();
        let p = Particles::new(&d, set.positions(), set.volumes(), &nl, &k);
        let w = kernel_sum_volumes(&p);
        let h2 = set.volumes()[0];
        assert!(
            w.iter().all(|&wi| (wi / h2 - 1.0).abs() < 1e-2),
            "{} vs {h2}",
            w[0]
        );
        // All equal on a lattice (translation invariance), to round-off.
        assert!(w.iter().all(|&wi| (wi - w[0]).abs() < 1e-15 * w[0] * 100.0));
    }
}
