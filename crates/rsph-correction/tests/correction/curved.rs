//! Regions with a curved boundary (docs/theory.md §13): the constraints with the boundary's
//! terms, assembled here from the returned pair vectors and the boundary vectors.

use super::*;
use rsph_correction::BoundaryTargets;
use rsph_geometry::{Region, Role, Shape, TaggedShape};
use rsph_operators::{CurvedBoundary, voronoi_volumes_in};

/// A set of `region` from `dist` on an `n²` grid of the box, clipped, with clipped Voronoi
/// volumes; the kernel `η h` with `h` the grid spacing.
fn filled(
    region: &Region<DVec2>,
    dist: Distribution,
    n: usize,
    eta: f64,
) -> (Vec<DVec2>, Vec<f64>, Kernel) {
    let set = dist.generate(region.domain(), &[n, n]).unwrap();
    let h = set.spacing();
    let set = region.clip(set, 0.25 * h).unwrap();
    let x = set.positions().to_vec();
    let w = voronoi_volumes_in(region, &x).unwrap();
    (
        x,
        w,
        Kernel::new(KernelKind::WendlandC2, 2, eta * h).unwrap(),
    )
}

fn check_constraints(region: &Region<DVec2>, dist: Distribution, n: usize) {
    let (x, w, kernel) = filled(region, dist, n, 1.5);
    let domain = *region.domain();
    let area: f64 = w.iter().sum();
    assert!(
        (area - region.area()).abs() < 1e-12 * area,
        "Σ w = {area}, |Ω| = {}",
        region.area()
    );
    let neighbors = NeighborList::build(&domain, &x, kernel.support_radius()).unwrap();
    let p = Particles::new(&domain, &x, &w, &neighbors, &kernel);
    let mut curved = CurvedBoundary::new(region, 0.5 * kernel.smoothing_length() / 1.5);
    curved.rebuild(&p).unwrap();
    let entries: Vec<(usize, DVec2, DVec2)> = (0..x.len())
        .flat_map(|i| {
            curved
                .vectors(&p, i)
                .into_iter()
                .map(move |e| (i, e.shared, e.point))
        })
        .collect();
    // Σ_i w_i b_i = ½ Σ_q ω_q ν_q = 0.
    let total = entries
        .iter()
        .fold(DVec2::ZERO, |s, &(i, b, _)| s + b * w[i]);
    assert!(total.norm() < 1e-13, "Σ w b = {total:?}");
    let targets = BoundaryTargets::new(&p, entries.iter().copied());
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let options = CorrectionOptions {
        solver: CorrectionSolver::ConjugateGradient {
            tolerance: 1e-11,
            max_iterations: 20_000,
        },
        ..Default::default()
    };
    let (pairs, report) = ConsistentPairs::build_with_boundary(&p, &b, &options, &targets).unwrap();
    // The constraints, assembled here: Σ_j w_i w_j Ã_ij + w_i b_i = 0 and
    // Σ_j w_i w_j Ã_ij ⊗ (x_j − x_i) + w_i N_i = w_i I, N_i = 2 Σ b ⊗ (p − x_i) (+ its share of
    // the adjustment, which this test takes from the targets).
    let (mut zero, mut first) = (0.0f64, 0.0f64);
    for i in 0..x.len() {
        let mut z = targets.zero(i) * w[i];
        let mut f = targets.first(i) * w[i];
        let mut scale = 0.0;
        for (k, &j) in neighbors.range(i).zip(neighbors.neighbors(i)) {
            let j = j as usize;
            let c = pairs.pair_vector(k) * (w[i] * w[j]);
            scale += c.norm();
            z += c;
            f += c.outer(domain.displacement(x[j], x[i]));
        }
        zero = zero.max(z.norm() / scale);
        let defect = f - rsph_geometry::DMat2::IDENTITY * w[i];
        first = first.max(
            defect
                .to_cols_array()
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()))
                / w[i],
        );
    }
    // The tolerance of the solve (1e-11) with a margin for the assembly's round-off.
    assert!(
        zero < 1e-9 && first < 1e-9,
        "residuals {zero:e} {first:e} ({report:?})"
    );
    // The change of N_i that ties the rows: an O(h²) mismatch, small against the moments.
    assert!(
        targets.adjustment() < 0.05,
        "adjustment {}",
        targets.adjustment()
    );
    // Antisymmetry of the stored vectors.
    for i in 0..x.len() {
        for (k, &j) in neighbors.range(i).zip(neighbors.neighbors(i)) {
            let j = j as usize;
            let back = neighbors
                .range(j)
                .zip(neighbors.neighbors(j))
                .find(|(_, l)| **l as usize == i)
                .unwrap()
                .0;
            assert!(
                (pairs.pair_vector(k) + pairs.pair_vector(back)).norm()
                    < 1e-12 * pairs.pair_vector(k).norm().max(1.0)
            );
        }
    }
}

fn disk(role: Role, r: f64) -> TaggedShape {
    TaggedShape {
        shape: Shape::Disk {
            center: [0.0, 0.0],
            radius: r,
        },
        role,
        tag: "wall".into(),
    }
}

#[test]
fn the_constraints_hold_with_the_boundary_in_a_disk_of_random_points() {
    let domain = Domain::new(DVec2::splat(-1.0), DVec2::splat(2.0), [true, true, true]).unwrap();
    let region = Region::new(domain, vec![disk(Role::Inside, 0.8)]).unwrap();
    check_constraints(
        &region,
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 5,
        },
        20,
    );
}

#[test]
fn the_constraints_hold_around_a_cylinder_in_a_periodic_box() {
    let domain = Domain::new(DVec2::splat(-1.0), DVec2::splat(2.0), [true, true, true]).unwrap();
    let region = Region::new(domain, vec![disk(Role::Outside, 0.4)]).unwrap();
    check_constraints(
        &region,
        Distribution::Jittered {
            amplitude: 0.25,
            seed: 2,
        },
        24,
    );
}
