//! The corrected pairs in use: the centred flux, warm-started rebuilds, refinement rounds,
//! per-particle widths, and bad input.

use super::*;

#[test]
fn centred_flux_is_skew_symmetric_only_with_the_correction() {
    // Σ_i Σ_j |C_ij| u_i (n_ij·c)(u_i + u_j) = Σ_i u_i² (Σ_j C_ij)·c + Σ_ij (C_ij·c) u_i u_j; the
    // second sum vanishes pair by pair (antisymmetric C, symmetric u_i u_j), the first only
    // when Σ_j C_ij = 0. With C̃ it is bounded by the zero-order residual (≤ 1e-13 relative, CG
    // tolerance) times Σ u_i² Σ_j |C_ij| |c|: 1e-12 of Σ |terms| is a safe bound.
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 4,
        },
        16,
        1.5,
    );
    let (pairs, _) = fx.build(&cg(1e-13));
    let plain = fx.plain();
    let w = fx.set.volumes();
    let c = DVec2::new(0.8, -0.6);
    // Random data from a portable hash.
    let u: Vec<f64> = (0..fx.set.len())
        .map(|i| {
            let x = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect();
    let energy = |a: &dyn Fn(usize) -> DVec2| {
        let (mut sum, mut abs) = (0.0, 0.0);
        for i in 0..fx.set.len() {
            for (k, &j) in fx.neighbors.range(i).zip(fx.neighbors.neighbors(i)) {
                let j = j as usize;
                let cij = a(k) * (w[i] * w[j]);
                // |C_ij| (n_ij·c) = C_ij·c.
                let t = u[i] * cij.dot(c) * (u[i] + u[j]);
                sum += t;
                abs += t.abs();
            }
        }
        sum / abs
    };
    let corrected = energy(&|k| pairs.pair_vector(k));
    let uncorrected = energy(&|k| plain.pair_vectors()[k]);
    assert!(corrected.abs() <= 1e-12, "{corrected:e}");
    assert!(uncorrected.abs() >= 1e-3, "{uncorrected:e}");
}

#[test]
fn warm_start_from_the_previous_multipliers() {
    // A moved set (every particle shifted by 0.01h in a smooth pattern) warm-started from the
    // previous multipliers converges in fewer iterations than from zero, to the same result
    // (both at the tolerance 1e-12: the pairs agree to 1e-8 of max |A|, the residual times the
    // conditioning of δ on 144 particles).
    let mut fx = moving_set(12);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let (mut pairs, first) = ConsistentPairs::build(&p, &b, &cg(1e-12)).unwrap();
    let first_lambda = pairs.multipliers().to_vec();
    move_smoothly(&mut fx, 0.01);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let warm = pairs.rebuild(&p, &b, &cg(1e-12)).unwrap();
    let (cold_pairs, cold) = ConsistentPairs::build(&p, &b, &cg(1e-12)).unwrap();
    assert!(
        warm.iterations < cold.iterations,
        "warm {} vs cold {} (first build {})",
        warm.iterations,
        cold.iterations,
        first.iterations
    );
    let from = ConsistentPairs::build_from(&p, &b, &cg(1e-12), &first_lambda)
        .unwrap()
        .1;
    assert!(from.iterations <= cold.iterations);
    let (diff, max_a) = difference(&pairs, &cold_pairs);
    assert!(diff <= 1e-8 * max_a, "{diff:e}");
    let wrong = ConsistentPairs::build_from(&p, &b, &cg(1e-12), &[0.0; 3]).unwrap_err();
    assert!(matches!(wrong, CorrectionError::InvalidOption(_)));
}

#[test]
fn refinement_rounds_reach_the_tolerance_where_one_solve_stalls() {
    // 1D, jittered ±0.3h, N = 100: cond(K) ~ (kh)^-6 ≈ 1e11, the multipliers of a single solve
    // are large and smooth, and their brackets λ_i − λ_j + s·(μ_i + μ_j) lose digits: one
    // conjugate gradient to 1e-12 stalls near 5e-12 (measured: 50 000 iterations without
    // converging). The rounds of docs/theory.md §11 solve for the remaining defect with small
    // multipliers and reach 1e-12 in about 1 500 iterations; 5 000 allowed.
    let fx = Fixture::<f64>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 17,
        },
        100,
        1.5,
    );
    let options = CorrectionOptions {
        solver: CorrectionSolver::ConjugateGradient {
            tolerance: 1e-12,
            max_iterations: 5000,
        },
        warm_start: false,
    };
    let (pairs, report) = fx.build(&options);
    assert!(report.rounds >= 2, "{report:?}");
    assert!(
        report.zero_order_residual <= 1e-12 && report.first_order_residual <= 1e-12,
        "{report:?}"
    );
    // And independently of the report: exact for constants and linear functions.
    let (zero, first) = consistency_errors(&fx, &pairs);
    assert!(zero < 1e-10 && first < 1e-10, "{zero:e} {first:e}");
}

#[test]
fn bad_input_is_reported() {
    // A box closed along y: the error names axis 1.
    let domain = Domain::new(DVec2::ZERO, DVec2::splat(1.0), [true, false, true]).unwrap();
    let fx = Fixture::<DVec2>::new(domain, Distribution::Lattice, 12, 1.5);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let err = ConsistentPairs::build(&p, &b, &Default::default()).unwrap_err();
    assert_eq!(err, CorrectionError::NonPeriodicAxis { axis: 1 });
    assert!(err.to_string().contains("axis 1"), "{err}");

    // Two clusters of 1D particles separated by gaps wider than the support: the groups do
    // not wrap around the box, the constraints contradict each other, and the error says so
    // (and names a particle of the second group) instead of failing to converge.
    let domain = Domain::<f64>::unit_periodic();
    let x: Vec<f64> = (0..20)
        .map(|k| 0.05 + 0.02 * k as f64)
        .chain((0..20).map(|k| 0.55 + 0.02 * k as f64))
        .collect();
    let set = ParticleSet::new(x, vec![0.025; 40]).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 1, 0.03).unwrap();
    let neighbors = NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
    let p = Particles::new(&domain, set.positions(), set.volumes(), &neighbors, &kernel);
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    match ConsistentPairs::build(&p, &b, &Default::default()).unwrap_err() {
        e @ CorrectionError::DisconnectedPairs {
            components,
            particle,
            ..
        } => {
            assert_eq!((components, particle), (2, 20), "{e}");
            assert!(e.to_string().contains("2 disconnected groups"), "{e}");
        }
        e => panic!("unexpected {e}"),
    }

    // One iteration cannot solve the system on a jittered set: the error names the iteration
    // count and the residual reached.
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 1,
        },
        12,
        1.5,
    );
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let options = CorrectionOptions {
        solver: CorrectionSolver::ConjugateGradient {
            tolerance: 1e-12,
            max_iterations: 1,
        },
        ..Default::default()
    };
    match ConsistentPairs::build(&p, &b, &options).unwrap_err() {
        e @ CorrectionError::CorrectionNotConverged {
            iterations,
            residual,
            tolerance,
        } => {
            assert_eq!(iterations, 1);
            assert!(residual > tolerance && residual.is_finite());
            let msg = e.to_string();
            assert!(
                msg.contains("after 1 iteration") && msg.contains("residual"),
                "{msg}"
            );
        }
        e => panic!("unexpected {e}"),
    }
    // A non-positive tolerance.
    let bad = CorrectionOptions {
        solver: CorrectionSolver::ConjugateGradient {
            tolerance: 0.0,
            max_iterations: 10,
        },
        ..Default::default()
    };
    assert!(matches!(
        ConsistentPairs::build(&p, &b, &bad),
        Err(CorrectionError::BadOption {
            option: "tolerance",
            ..
        })
    ));
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn voronoi_widths_connect_sets_with_gaps() {
    // A uniformly random 1D set (gaps wider than the support 3h) and a random 2D set with a
    // stripe 3.6h wide emptied, both with η = 1.5: the fixed kernel splits them (disconnected
    // pairs, or a one-sided E_i), the Voronoi widths of docs/theory.md §3 give corrected pairs
    // exact for constants and linear functions (1e-10, the bound).
    fn check<V: Vector>(fx: Fixture<V>) {
        let p = fx.particles();
        // Either E_i (an operator error) or the correction fails.
        let fixed_fails = match Renormalization::compute(&p, Default::default()) {
            Ok(b) => ConsistentPairs::build(&p, &b, &cholesky()).is_err(),
            Err(_) => true,
        };
        assert!(
            fixed_fails,
            "{}D: the fixed kernel should fail here",
            V::DIM
        );
        let fx = fx.with_voronoi_cells();
        let s = fx.widths.as_deref().unwrap();
        assert!(s.iter().all(|&s| s >= 1.0) && s.iter().any(|&s| s > 1.5));
        let (pairs, report) = fx.build(&cholesky());
        let (zero, first) = consistency_errors(&fx, &pairs);
        assert!(
            zero < 1e-10 && first < 1e-10,
            "{}D: {zero:e} {first:e} {report:?}",
            V::DIM
        );
    }
    check(Fixture::<f64>::new(
        Domain::unit_periodic(),
        Distribution::Random { seed: 3 },
        400,
        1.5,
    ));
    let mut fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Random { seed: 5 },
        24,
        1.5,
    );
    let x: Vec<DVec2> = fx
        .set
        .positions()
        .iter()
        .copied()
        .filter(|x| !(0.45..0.6).contains(&x.x))
        .collect();
    let w = vec![1.0 / x.len() as f64; x.len()];
    fx.neighbors = NeighborList::build(&fx.domain, &x, fx.kernel.support_radius()).unwrap();
    fx.set = ParticleSet::new(x, w).unwrap();
    check(fx);
}

#[test]
fn unit_widths_change_nothing_and_wider_pairs_follow_the_wider_kernel() {
    // s_i = 1 everywhere: bitwise the pair vectors without widths. s_i = 2 everywhere: the pair
    // vectors of a kernel of length 2ε (to a few ulps: the same sums of other roundings).
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 3,
        },
        12,
        1.5,
    );
    let ones = vec![1.0; fx.set.len()];
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let plain = Plain::of(&p, &b);
    let p1 = p.with_widths(Some(&ones));
    let unit = Plain::of(
        &p1,
        &Renormalization::compute(&p1, Default::default()).unwrap(),
    );
    assert!(plain.pair_vectors() == unit.pair_vectors());

    let twos = vec![2.0; fx.set.len()];
    let wide = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 3,
        },
        12,
        3.0,
    );
    let pw = wide.particles();
    let expected = Plain::of(
        &pw,
        &Renormalization::compute(&pw, Default::default()).unwrap(),
    );
    // The lists of the wide kernel hold every pair of the narrow one widened twice.
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * wide.set.spacing()).unwrap();
    let p2 = Particles {
        kernel: &kernel,
        ..pw
    }
    .with_widths(Some(&twos));
    let got = Plain::of(
        &p2,
        &Renormalization::compute(&p2, Default::default()).unwrap(),
    );
    let max = expected.norms().iter().copied().fold(0.0, f64::max);
    for (a, e) in got.pair_vectors().iter().zip(expected.pair_vectors()) {
        assert!((*a - *e).norm() <= 1e-12 * max, "{a:?} vs {e:?}");
    }
}

#[test]
fn iterative_settings_out_of_range_name_their_field() {
    let with = |tolerance: f64, max_iterations: usize| CorrectionOptions {
        solver: CorrectionSolver::ConjugateGradient {
            tolerance,
            max_iterations,
        },
        ..Default::default()
    };
    for (options, field) in [
        (with(0.0, 10), "tolerance"),
        (with(f64::NAN, 10), "tolerance"),
        (with(1e-12, 0), "max_iterations"),
    ] {
        match options.validate() {
            Err(CorrectionError::BadOption { option, .. }) => assert_eq!(option, field),
            other => panic!("{options:?}: {other:?}"),
        }
    }
    assert!(with(1e-12, 1).validate().is_ok());
    // A build checks them before any work.
    let fx = Fixture::<f64>::new(Domain::unit_periodic(), Distribution::Lattice, 20, 1.5);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let err = ConsistentPairs::build(&p, &b, &with(-1.0, 10)).unwrap_err();
    assert!(err.to_string().contains("`tolerance`"), "{err}");
}

#[test]
fn a_subset_reads_the_whole_sets_vectors_of_its_own_pairs() {
    // The particles of a disk and its neighbours, as a rank of a distributed run holds them:
    // their lists, rebuilt on the subset alone, must find in `restrict` the whole set's vector
    // of each pair, found here by searching the whole lists pair by pair.
    let fx = moving_set(12);
    let (pairs, _) = fx.build(&cg(1e-12));
    let x = fx.set.positions();
    let centre = DVec2::new(0.05, 0.5);
    let global: Vec<u32> = (0..fx.set.len() as u32)
        .filter(|&g| fx.domain.displacement(x[g as usize], centre).norm() < 0.3)
        .collect();
    let sub: Vec<DVec2> = global.iter().map(|&g| x[g as usize]).collect();
    let radius = fx.kernel.support_radius();
    let local = NeighborList::build(&fx.domain, &sub, radius).unwrap();
    assert!(local.num_pairs() > 0 && global.len() < fx.set.len());
    let restricted = pairs.restrict(&fx.neighbors, &local, &global).unwrap();
    assert_eq!(restricted.as_slice().len(), local.num_pairs());
    for l in 0..global.len() {
        let g = global[l] as usize;
        for (k, &m) in local.range(l).zip(local.neighbors(l)) {
            let target = global[m as usize];
            let kw = fx
                .neighbors
                .range(g)
                .zip(fx.neighbors.neighbors(g))
                .find(|&(_, &j)| j == target)
                .map(|(kw, _)| kw)
                .unwrap();
            assert!(restricted.pair_vector(k) == pairs.pair_vector(kw));
        }
    }
    let m = 2 * 3;
    for (l, &g) in global.iter().enumerate() {
        let g = g as usize;
        assert!(
            restricted.multipliers()[l * m..(l + 1) * m] == pairs.multipliers()[g * m..(g + 1) * m]
        );
    }
    // Lists of a wider radius hold pairs the whole lists do not: named by global index.
    let wide = NeighborList::build(&fx.domain, &sub, 1.5 * radius).unwrap();
    match pairs.restrict(&fx.neighbors, &wide, &global) {
        Err(CorrectionError::PairNotInSet {
            particle,
            neighbour,
        }) => {
            let r = fx.domain.displacement(x[neighbour], x[particle]).norm();
            assert!(global.contains(&(particle as u32)) && r >= radius && r < 1.5 * radius);
        }
        other => panic!("expected PairNotInSet, got {other:?}"),
    }
    // Index arrays of the wrong length.
    assert!(matches!(
        pairs.restrict(&fx.neighbors, &local, &global[1..]),
        Err(CorrectionError::InvalidOption(_))
    ));
}
