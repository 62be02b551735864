//! The mirror images against independent numbers: the discrete divergence theorem on lattices
//! (exact: the images complete the lattice), the continuous face integral (adaptive Simpson
//! here, Gauss–Legendre in the code), and the limit of the image sums as the spacing goes to 0.

use super::*;
use crate::{Pairs, zero_order_defect};
use rsph_geometry::{DVec2, DVec3, Distribution, NeighborList, ParticleSet};
use rsph_kernels::KernelKind;

/// `max_i |Σ_j w_j A_ij + Σ_faces b_i|` and `max_i |Σ_faces b_i|` on `set`.
fn divergence_defect<V: Vector>(domain: &Domain<V>, set: &ParticleSet<V>) -> (f64, f64) {
    let kernel = Kernel::new(KernelKind::WendlandC2, V::DIM, 1.5 * set.spacing()).unwrap();
    let nb = NeighborList::build(domain, set.positions(), kernel.support_radius()).unwrap();
    let p = Particles::new(domain, set.positions(), set.volumes(), &nb, &kernel);
    let mut exterior = Exterior::new(domain);
    exterior.rebuild(&p).unwrap();
    let b =
        Renormalization::compute_with_exterior(&p, Default::default(), Some(&exterior)).unwrap();
    let bv = BoundaryVectors::compute(&p, &b, &exterior);
    let mut d = vec![V::ZERO; set.len()];
    zero_order_defect(&Pairs::new(p, &b), &mut d);
    (0..set.len()).fold((0.0f64, 0.0f64), |(e, s), i| {
        (e.max((d[i] + bv.sum(i)).norm()), s.max(bv.sum(i).norm()))
    })
}

#[test]
fn divergence_theorem_is_exact_on_lattices() {
    // 1D, 2D closed and mixed, 3D closed: the exterior points complete the lattice, so the
    // defect is round-off: |b| is about 1/h, 1e-12 relative to it.
    let d1 = Domain::<f64>::new(0.0, 2.0, [false; 3]).unwrap();
    let s1 = Distribution::Lattice.generate(&d1, &[40]).unwrap();
    let (e, s) = divergence_defect(&d1, &s1);
    assert!(s > 1.0 && e < 1e-12 * s, "1D: defect {e:e}, |b| {s:e}");

    for periodic in [
        [false, false, true],
        [false, true, true],
        [true, false, true],
    ] {
        let d2 = Domain::new(DVec2::new(-1.0, 0.5), DVec2::new(1.0, 1.5), periodic).unwrap();
        let s2 = Distribution::Lattice.generate(&d2, &[20, 30]).unwrap();
        let (e, s) = divergence_defect(&d2, &s2);
        assert!(
            s > 1.0 && e < 1e-12 * s,
            "2D {periodic:?}: defect {e:e}, |b| {s:e}"
        );
    }

    let d3 = Domain::new(DVec3::ZERO, DVec3::splat(1.0), [false; 3]).unwrap();
    let s3 = Distribution::Lattice.generate(&d3, &[10, 10, 10]).unwrap();
    let (e, s) = divergence_defect(&d3, &s3);
    assert!(s > 1.0 && e < 1e-12 * s, "3D: defect {e:e}, |b| {s:e}");
}

#[test]
fn jittered_sets_keep_a_defect_of_the_interior_size() {
    // On a jittered set Σ_j w_j A_ij is O(1/h) in the interior too; next to the faces the
    // mirror images leave a defect of the same size, not a larger one.
    let d = Domain::new(DVec2::ZERO, DVec2::splat(1.0), [false, true, true]).unwrap();
    let set = Distribution::Jittered {
        amplitude: 0.3,
        seed: 3,
    }
    .generate(&d, &[32, 32])
    .unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
    let nb = NeighborList::build(&d, set.positions(), kernel.support_radius()).unwrap();
    let p = Particles::new(&d, set.positions(), set.volumes(), &nb, &kernel);
    let mut exterior = Exterior::new(&d);
    exterior.rebuild(&p).unwrap();
    let b =
        Renormalization::compute_with_exterior(&p, Default::default(), Some(&exterior)).unwrap();
    let bv = BoundaryVectors::compute(&p, &b, &exterior);
    let mut dd = vec![DVec2::ZERO; set.len()];
    zero_order_defect(&Pairs::new(p, &b), &mut dd);
    let radius = kernel.support_radius();
    let (mut near, mut far) = (0.0f64, 0.0f64);
    for (i, x) in set.positions().iter().enumerate() {
        let e = (dd[i] + bv.sum(i)).norm();
        if x.x < radius || x.x > 1.0 - radius {
            near = near.max(e);
        } else {
            far = far.max(e);
        }
    }
    assert!(
        far > 0.0 && near < 1.5 * far,
        "near the faces {near:e}, interior {far:e}"
    );
}

/// `∫_a^b f` by adaptive Simpson to `tol`.
fn simpson(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    #[allow(clippy::too_many_arguments)]
    fn rec(
        f: &dyn Fn(f64) -> f64,
        a: f64,
        b: f64,
        fa: f64,
        fm: f64,
        fb: f64,
        whole: f64,
        tol: f64,
        depth: u32,
    ) -> f64 {
        let m = 0.5 * (a + b);
        let (lm, rm) = (0.5 * (a + m), 0.5 * (m + b));
        let (flm, frm) = (f(lm), f(rm));
        let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
        let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
        if depth > 40 || (left + right - whole).abs() < 15.0 * tol {
            left + right + (left + right - whole) / 15.0
        } else {
            rec(f, a, m, fa, flm, fm, left, 0.5 * tol, depth + 1)
                + rec(f, m, b, fm, frm, fb, right, 0.5 * tol, depth + 1)
        }
    }
    let (fa, fm, fb) = (f(a), f(0.5 * (a + b)), f(b));
    rec(
        f,
        a,
        b,
        fa,
        fm,
        fb,
        (b - a) / 6.0 * (fa + 4.0 * fm + fb),
        tol,
        0,
    )
}

#[test]
fn face_integral_matches_adaptive_simpson() {
    let d2 = Domain::new(DVec2::ZERO, DVec2::new(1.0, 0.5), [false; 3]).unwrap();
    let d3 = Domain::new(DVec3::ZERO, DVec3::new(1.0, 0.5, 0.8), [false; 3]).unwrap();
    for kind in [
        KernelKind::WendlandC2,
        KernelKind::CubicSpline,
        KernelKind::Gaussian,
    ] {
        let k2 = Kernel::new(kind, 2, 0.1).unwrap();
        let k3 = Kernel::new(kind, 3, 0.1).unwrap();
        let r = k2.support_radius();
        // The face y− of the 2D box seen from a point 0.07 above it and 0.05 from the x− edge
        // (the support crosses the edge, so the face is clipped).
        let x = DVec2::new(0.05, 0.07);
        let f = Face::parse("y-", 2).unwrap();
        let exact = simpson(
            &|t: f64| k2.value(((t - 0.05).powi(2) + 0.0049).sqrt()),
            0.0,
            0.05 + r,
            1e-13,
        );
        // 1e-7: the cubic spline joins two polynomials at q = 1 inside the interval, where the
        // fixed panels converge as the panel width cubed (Wendland C2 agrees to 1e-10); in 3D
        // the kink is met along every chord (1e-6).
        let got = face_integral(&k2, 1.0, &d2, f, x);
        assert!(
            (got - exact).abs() < 1e-7 * exact,
            "{kind:?} 2D: {got} vs {exact}"
        );
        // 3D, face z− from (0.04, 0.25, 0.06): clipped by the x− edge only. Not for the
        // truncated Gaussian: its jump of e^{−9} at the support's edge makes the chord integral a
        // square root at the end of the outer interval, where fixed panels give 3e-4.
        if kind == KernelKind::Gaussian {
            continue;
        }
        let x = DVec3::new(0.04, 0.25, 0.06);
        let f = Face::parse("z-", 3).unwrap();
        let inner = |t1: f64| {
            let d1 = (t1 - 0.04).powi(2) + 0.0036;
            let c = (r * r - d1).max(0.0).sqrt();
            simpson(
                &|t2: f64| k3.value((d1 + (t2 - 0.25).powi(2)).sqrt()),
                0.25 - c,
                0.25 + c,
                1e-13,
            )
        };
        let exact = simpson(&inner, 0.0, 0.04 + r, 1e-12);
        let got = face_integral(&k3, 1.0, &d3, f, x);
        assert!(
            (got - exact).abs() < 1e-6 * exact,
            "{kind:?} 3D: {got} vs {exact}"
        );
    }
    // 1D: ζ at the distance; beyond the support, 0.
    let d1 = Domain::<f64>::new(0.0, 1.0, [false; 3]).unwrap();
    let k1 = Kernel::new(KernelKind::WendlandC2, 1, 0.1).unwrap();
    let up = Face::parse("x+", 1).unwrap();
    assert!(
        (face_integral(&k1, 1.0, &d1, up, 0.93) - k1.value(0.07)).abs() < 1e-12 * k1.value(0.07)
    );
    assert_eq!(face_integral(&k1, 1.0, &d1, up, 0.5), 0.0);
}

#[test]
fn image_sums_converge_to_the_face_integral() {
    // At fixed ε the image sum Σ_k w_k ∇ζ(x − y_k) tends to ν ∫_face ζ dS as the lattice
    // spacing goes to 0 (a midpoint rule on the exterior: error O(h²)). The particles fill a
    // slab along the face x− (only those within the support are mirrored), periodic in y.
    let d = Domain::new(DVec2::ZERO, DVec2::new(1.0, 0.25), [false, true, true]).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 0.03).unwrap();
    let mut errors = Vec::new();
    for n in [100usize, 200, 400] {
        let h = 1.0 / n as f64;
        // Cell centres of the slab 0 < x < 0.1, with the particle under test at x ≈ 0.031.
        let x: Vec<DVec2> = (0..n / 10)
            .flat_map(|a| {
                (0..n / 4).map(move |b| DVec2::new((a as f64 + 0.5) * h, (b as f64 + 0.5) * h))
            })
            .collect();
        let w = vec![h * h; x.len()];
        let nb = NeighborList::build(&d, &x, kernel.support_radius()).unwrap();
        let p = Particles::new(&d, &x, &w, &nb, &kernel);
        let i = (0..x.len())
            .min_by(|&a, &b| {
                let f = |k: usize| (x[k] - DVec2::new(0.031, 0.12)).length();
                f(a).total_cmp(&f(b))
            })
            .unwrap();
        let mut exterior = Exterior::new(&d);
        exterior.rebuild(&p).unwrap();
        let g = exterior.gradients(&p, i);
        assert_eq!(g.len(), 1);
        let exact = face_integral(&kernel, 1.0, &d, Face::parse("x-", 2).unwrap(), x[i]);
        errors.push((g[0].1 - DVec2::new(-exact, 0.0)).length() / exact);
    }
    for w in errors.windows(2) {
        assert!(w[1] < 0.3 * w[0], "no O(h²) convergence: {errors:?}");
    }
    // Measured 6.4e-2, 1.2e-2, 2.6e-3 (ε/h = 3, 6, 12).
    assert!(errors[2] < 4e-3, "{errors:?}");
}

/// A jittered 24² set in the closed unit box with its exterior for a reconstruction:
/// the images are neighbours, those of `valued` have states.
fn jittered_with_images(
    valued: u8,
    jitter: f64,
) -> (
    Domain<DVec2>,
    ParticleSet<DVec2>,
    Kernel,
    NeighborList,
    Exterior<DVec2>,
) {
    let d = Domain::new(DVec2::ZERO, DVec2::splat(1.0), [false; 3]).unwrap();
    let set = Distribution::Jittered {
        amplitude: jitter,
        seed: 5,
    }
    .generate(&d, &[24, 24])
    .unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
    let nb = NeighborList::build(&d, set.positions(), kernel.support_radius()).unwrap();
    let exterior = Exterior::new(&d).with_image_neighbours(valued);
    (d, set, kernel, nb, exterior)
}

#[test]
fn image_pairs_are_the_mirrors_of_their_sources_pairs() {
    // The pair (i, image of k) and the pair (k, image of i) are mirror images of each other:
    // A_ki' = −R A_ik', which makes the reflecting faces conservative and dissipative
    // (docs/theory.md §12). On a lattice the image vectors sum to the boundary vectors.
    for (jitter, what) in [(0.3, "jittered"), (0.0, "lattice")] {
        let (d, set, kernel, nb, mut exterior) = jittered_with_images(0b1111, jitter);
        let p = Particles::new(&d, set.positions(), set.volumes(), &nb, &kernel);
        exterior.rebuild(&p).unwrap();
        let b = Renormalization::compute_with_exterior(&p, Default::default(), Some(&exterior))
            .unwrap();
        let bv = BoundaryVectors::compute(&p, &b, &exterior);
        let mut pairs = 0;
        for i in 0..set.len() {
            let mut sum = DVec2::ZERO;
            for m in bv.images_of(i) {
                sum += m.a * set.volumes()[m.source as usize];
                let back = bv
                    .images_of(m.source as usize)
                    .iter()
                    .find(|n| n.source as usize == i && n.faces() == m.faces())
                    .expect("the mirrored pair exists");
                let mirrored = -exterior.mirror(m.a, m.faces());
                assert!(
                    (back.a - mirrored).length() < 1e-12 * m.len.max(1.0),
                    "{what} {i}: {:?} vs {mirrored:?}",
                    back.a
                );
                pairs += 1;
            }
            if jitter == 0.0 {
                let bi = bv.sum(i);
                assert!(
                    (sum - bi).length() < 1e-12 * bi.length().max(1.0),
                    "{i}: {sum:?} vs {bi:?}"
                );
            }
        }
        assert!(
            bv.with_images() && pairs > 1000,
            "{what}: {pairs} image pairs"
        );
    }
}

#[test]
fn gradients_next_to_faces_are_exact_for_linear_data() {
    // x− and y− have states at their images (the linear function there), x+ and y+ have none
    // (open faces): T_i B_i Σ_j w_j (f_j − f_i)∇ζ_ij + U_i Σ_k w_k (f(y_k) − f_i)∇ζ(x_i − y_k)
    // is the gradient of f = 0.3 + g·x to round-off at every particle, corners included.
    let (d, set, kernel, nb, mut exterior) = jittered_with_images(0b0101, 0.3);
    let faces = exterior.faces().to_vec();
    assert_eq!(faces[0].to_string(), "x-");
    assert_eq!(faces[2].to_string(), "y-");
    let p = Particles::new(&d, set.positions(), set.volumes(), &nb, &kernel);
    exterior.rebuild(&p).unwrap();
    let b =
        Renormalization::compute_with_exterior(&p, Default::default(), Some(&exterior)).unwrap();
    let bv = BoundaryVectors::compute(&p, &b, &exterior);
    let g = DVec2::new(1.7, -0.6);
    let f = |x: DVec2| 0.3 + g.dot(x);
    let values: Vec<f64> = set.positions().iter().map(|&x| f(x)).collect();
    let pairs = Pairs::new(p, &b);
    let mut scratch = crate::PairBlock::default();
    let mut open = 0;
    for m in bv.gradients() {
        let i = m.particle as usize;
        let x = set.positions()[i];
        let interior: DVec2 = pairs.gradient_at(i, &values, &mut scratch, |_| {});
        let mut ext = DVec2::ZERO;
        for img in bv.images_of(i) {
            if img.faces().iter().all(|&f| f == 0 || f == 2) {
                let y = x - img.r;
                ext += img.gradient * (set.volumes()[img.source as usize] * (f(y) - values[i]));
            }
        }
        let grad = m.t.mul_vec(interior) + m.u.mul_vec(ext);
        assert!(
            (grad - g).length() < 1e-10,
            "particle {i} at {x:?}: {grad:?}"
        );
        if m.t != <DVec2 as Vector>::Matrix::IDENTITY {
            open += 1;
        }
    }
    assert!(open > 50, "{open} particles next to open faces");
}
