//! Consistent pair coefficients of boxes with faces (docs/theory.md §12): the interior pairs and
//! the mirror images are exact for constants and linear functions at every particle, the images
//! are all those in the support (brute force over every particle and face set), they are the
//! mirrors of each other's, and on a lattice nothing needs correcting.

use super::*;
use rsph_correction::ImagePairs;
use rsph_geometry::Face;
use rsph_operators::{BoundaryVectors, Exterior};

/// The renormalization with the exterior of the box, as the solver computes it.
fn renormalized<V: Vector>(p: &Particles<'_, V>) -> Renormalization<V> {
    let mut exterior = Exterior::new(p.domain);
    exterior.rebuild(p).unwrap();
    Renormalization::compute_with_exterior(p, Default::default(), Some(&exterior)).unwrap()
}

/// `x` reflected across the faces of `mask` (bit `f` for face `f` of `Domain::faces`):
/// `x^a ↦ 2 l^a − x^a` across a lower face, `2 (l^a + L^a) − x^a` across an upper one.
fn reflect<V: Vector>(domain: &Domain<V>, mut x: V, mask: u8) -> V {
    for (f, face) in domain.faces().iter().enumerate() {
        if mask & (1 << f) != 0 {
            let a = face.axis;
            let plane = domain.lower().get(a)
                + if face.upper {
                    domain.length().get(a)
                } else {
                    0.0
                };
            x.set(a, 2.0 * plane - x.get(a));
        }
    }
    x
}

/// Every mask of faces on distinct axes (the images of a box: beyond a face, an edge, a corner).
fn face_sets<V: Vector>(domain: &Domain<V>) -> Vec<u8> {
    let faces: Vec<Face> = domain.faces();
    (1u8..(1 << faces.len()))
        .filter(|m| {
            let axes: Vec<usize> = (0..faces.len())
                .filter(|f| m & (1 << f) != 0)
                .map(|f| faces[f].axis)
                .collect();
            let mut unique = axes.clone();
            unique.dedup();
            unique.len() == axes.len()
        })
        .collect()
}

/// Max over particles of the relative zero-order and first-order defects of the interior pairs
/// and the images, assembled here from positions reflected independently of the library.
fn defects<V: Vector>(
    fx: &Fixture<V>,
    pairs: &ConsistentPairs<V>,
    images: &ImagePairs<V>,
) -> (f64, f64) {
    let x = fx.set.positions();
    let w = fx.set.volumes();
    let (mut zero, mut first) = (0.0f64, 0.0f64);
    for i in 0..fx.set.len() {
        let mut sum = V::ZERO;
        let mut abs = 0.0;
        let mut moment = [[0.0; 3]; 3];
        let mut add = |a: V, wk: f64, s: V| {
            sum += a * wk;
            abs += a.norm() * wk;
            for r in 0..V::DIM {
                for c in 0..V::DIM {
                    moment[r][c] += wk * a.get(r) * s.get(c);
                }
            }
        };
        for (k, &j) in fx.neighbors.range(i).zip(fx.neighbors.neighbors(i)) {
            let j = j as usize;
            add(pairs.pair_vector(k), w[j], fx.s(i, j));
        }
        for e in images.of(i) {
            let y = reflect(&fx.domain, x[e.source as usize], e.faces);
            add(e.a, w[e.source as usize], fx.domain.displacement(y, x[i]));
        }
        zero = zero.max(sum.norm() / abs);
        for r in 0..V::DIM {
            for c in 0..V::DIM {
                let target = if r == c { 1.0 } else { 0.0 };
                first = first.max((moment[r][c] - target).abs());
            }
        }
    }
    (zero, first)
}

/// Checks that the images of every particle are exactly the reflections within the pair's
/// support (brute force over all particles and face sets), and that the image of `k` seen from
/// `i` is the mirror of the image of `i` seen from `k`: `Ã_ik = −R Ã_ki` (to `tol` of max |Ã|).
fn check_images<V: Vector>(fx: &Fixture<V>, images: &ImagePairs<V>, tol: f64) {
    let x = fx.set.positions();
    let sets = face_sets(&fx.domain);
    let support = fx.kernel.support_radius();
    let width = |i: usize, k: usize| fx.widths.as_ref().map_or(1.0, |s| s[i].max(s[k]));
    let mut largest = 0.0f64;
    for i in 0..fx.set.len() {
        let mut expected: Vec<(u32, u8)> = Vec::new();
        for k in 0..fx.set.len() {
            for &m in &sets {
                let y = reflect(&fx.domain, x[k], m);
                if fx.domain.displacement(x[i], y).norm() < support * width(i, k) {
                    expected.push((k as u32, m));
                }
            }
        }
        expected.sort_unstable();
        let found: Vec<(u32, u8)> = images.of(i).iter().map(|e| (e.source, e.faces)).collect();
        assert_eq!(found, expected, "images of particle {i}");
        largest = images.of(i).iter().fold(largest, |l, e| l.max(e.a.norm()));
    }
    for i in 0..fx.set.len() {
        for e in images.of(i) {
            let back = images.get(e.source as usize, i as u32, e.faces).unwrap();
            let mut expect = back * -1.0;
            for (f, face) in fx.domain.faces().iter().enumerate() {
                if e.faces & (1 << f) != 0 {
                    expect.set(face.axis, -expect.get(face.axis));
                }
            }
            assert!(
                (e.a - expect).norm() <= tol * largest,
                "particle {i}, image of {} beyond {:b}: {:?} vs {:?}",
                e.source,
                e.faces,
                e.a,
                expect
            );
        }
    }
}

/// Builds the consistent pairs of `fx` with its images and checks them: the constraints with the
/// images to 1e-10 (CG tolerance 1e-12 on the unfolded system; sums of ~30 terms of size
/// ~|C|), the images complete and mirror symmetric to 1e-9 of max |Ã| (the solver's round-off
/// breaks the symmetry at ~1e-12). Returns the build.
fn exact_with_images<V: Vector>(
    fx: &Fixture<V>,
    what: &str,
) -> (ConsistentPairs<V>, ImagePairs<V>, CorrectionReport) {
    let p = fx.particles();
    let b = renormalized(&p);
    let (pairs, images, report) = ConsistentPairs::build_bounded(&p, &b, &cg(1e-12)).unwrap();
    let (zero, first) = defects(fx, &pairs, &images);
    assert!(zero < 1e-10 && first < 1e-10, "{what}: {zero:e} {first:e}");
    check_images(fx, &images, 1e-9);
    (pairs, images, report)
}

fn closed<V: Vector>(periodic: [bool; 3]) -> Domain<V> {
    Domain::new(V::ZERO, V::from_fn(|_| 1.0), periodic).unwrap()
}

#[test]
fn bounded_boxes_are_exact_for_constants_and_linear_functions_with_their_images() {
    // Jittered ±0.3h in a closed square, in a square closed along x only, and in a closed 1D
    // interval.
    for periodic in [[false; 3], [false, true, true]] {
        let fx = Fixture::<DVec2>::new(
            closed(periodic),
            Distribution::Jittered {
                amplitude: 0.3,
                seed: 3,
            },
            14,
            1.5,
        );
        let (pairs, _, report) = exact_with_images(&fx, &format!("{periodic:?}"));
        assert!(report.initial_residual > 1e-3, "{report:?}");
        // Interior pairs stay antisymmetric bitwise.
        let rev = reverse_pairs(&fx.neighbors);
        for (k, &r) in rev.iter().enumerate() {
            assert!(pairs.pair_vector(k) == pairs.pair_vector(r) * -1.0);
        }
    }
    let fx = Fixture::<f64>::new(
        closed([false; 3]),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 5,
        },
        40,
        1.5,
    );
    exact_with_images(&fx, "1D");
}

#[test]
fn three_dimensional_boxes_with_one_closed_axis() {
    // 8³ jittered, closed along z: 1024 particles on the unfolded torus.
    let fx = Fixture::<DVec3>::new(
        closed([true, true, false]),
        Distribution::Jittered {
            amplitude: 0.2,
            seed: 2,
        },
        8,
        1.5,
    );
    exact_with_images(&fx, "3D");
}

#[test]
fn a_lattice_in_a_closed_box_needs_no_correction() {
    // The images complete the lattice into the infinite one: every B_i is the same, the
    // constraints hold with the paper's vectors, the correction is zero (to the round-off of
    // the right-hand side, 1e-13 of max |A|), and Σ_k w_k Ã_ik is the paper's boundary vector
    // B_i Σ_k w_k ∇ζ(x_i − y_k) of rsph-operators.
    let fx = Fixture::<DVec2>::new(closed([false; 3]), Distribution::Lattice, 12, 1.5);
    let p = fx.particles();
    let b = renormalized(&p);
    let (pairs, images, _) = ConsistentPairs::build_bounded(&p, &b, &cg(1e-12)).unwrap();
    let plain = Plain::of(&p, &b);
    let largest = plain.norms().iter().copied().fold(0.0, f64::max);
    for (k, a) in plain.pair_vectors().iter().enumerate() {
        assert!(
            (pairs.pair_vector(k) - *a).norm() <= 1e-13 * largest,
            "pair {k}"
        );
    }
    let mut exterior = Exterior::new(&fx.domain);
    exterior.rebuild(&p).unwrap();
    let paper = BoundaryVectors::compute(&p, &b, &exterior);
    let consistent = BoundaryVectors::compute_with_pairs(
        &p,
        &b,
        &exterior,
        Some(&|i: usize, k: u32, f: u8| images.get(i, k, f).unwrap_or(DVec2::ZERO)),
    );
    assert_eq!(paper.entries().len(), consistent.entries().len());
    for (e, c) in paper.entries().iter().zip(consistent.entries()) {
        assert_eq!(e.face, c.face);
        assert!(
            (e.b - c.b).norm() <= 1e-12 * e.len,
            "{:?} vs {:?}",
            e.b,
            c.b
        );
    }
    // And the discrete divergence theorem holds with them.
    let w = fx.set.volumes();
    for i in 0..fx.set.len() {
        let mut sum = consistent.sum(i);
        for (k, &j) in fx.neighbors.range(i).zip(fx.neighbors.neighbors(i)) {
            sum += pairs.pair_vector(k) * w[j as usize];
        }
        assert!(sum.norm() <= 1e-12 * largest, "particle {i}: {sum:?}");
    }
}

#[test]
fn random_sets_with_voronoi_cells_in_a_closed_box() {
    // Uniformly random points, Voronoi volumes and widths (the recipe of docs/theory.md §3 for
    // random sets), closed square: exact with the images, which follow the pair widths.
    let domain = closed::<DVec2>([false; 3]);
    let set = Distribution::Random { seed: 7 }
        .generate(&domain, &[14, 14])
        .unwrap();
    let x = set.positions().to_vec();
    let w = rsph_operators::voronoi_volumes(&domain, &x).unwrap();
    let s = rsph_operators::voronoi_widths(&domain, &x).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
    let widest = s.iter().copied().fold(1.0, f64::max);
    let mut neighbors = NeighborList::build(&domain, &x, kernel.support_radius() * widest).unwrap();
    rsph_operators::retain_widened_pairs(&mut neighbors, &domain, &x, &kernel, &s);
    let fx = Fixture {
        domain,
        set: ParticleSet::new(x, w).unwrap(),
        kernel,
        neighbors,
        widths: Some(s),
    };
    exact_with_images(&fx, "random");
}

#[test]
fn a_subset_keeps_the_images_of_its_own_sources() {
    // A corner of a closed square, as a rank of a distributed run holds it: each of its
    // particles keeps exactly the images whose source is in the subset, renumbered, with the
    // whole set's vectors bitwise; checked against the whole set's lists entry by entry.
    let fx = Fixture::<DVec2>::new(
        closed([false; 3]),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 6,
        },
        12,
        1.5,
    );
    let p = fx.particles();
    let b = renormalized(&p);
    let (_, images, _) = ConsistentPairs::build_bounded(&p, &b, &cg(1e-12)).unwrap();
    let x = fx.set.positions();
    let global: Vec<u32> = (0..fx.set.len() as u32)
        .filter(|&g| x[g as usize].x < 0.4 && x[g as usize].y < 0.6)
        .collect();
    let sub = images.restrict(&global);
    let (mut kept, mut dropped) = (0, 0);
    for (l, &g) in global.iter().enumerate() {
        let mut want = Vec::new();
        for e in images.of(g as usize) {
            match global.iter().position(|&s| s == e.source) {
                Some(s) => want.push((s as u32, e.faces, e.a)),
                None => dropped += 1,
            }
        }
        let got: Vec<_> = sub.of(l).iter().map(|e| (e.source, e.faces, e.a)).collect();
        assert!(got == want, "particle {g}: {got:?} against {want:?}");
        kept += got.len();
    }
    // Both cases occur: images of the subset's own particles, and of others near the corner.
    assert!(kept > 0 && dropped > 0, "{kept} kept, {dropped} dropped");
}
