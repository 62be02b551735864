//! The solvers of the multiplier system agree, with iteration counts that do not grow with N for
//! the two-level one, and bitwise the same for one and two threads.

use super::*;

#[cfg(feature = "sparse-cholesky")]
#[test]
fn cholesky_and_conjugate_gradient_agree() {
    // Both solve the same system; CG stops at the relative residual 1e-13, Cholesky is
    // backward stable. The corrected pairs then differ by the residual times the conditioning
    // seen by δ (≤ 1e3 on 256 particles): 1e-9 of max |A| is a safe bound.
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.4,
            seed: 2,
        },
        16,
        1.5,
    );
    let (a, ra) = fx.build(&cg(1e-13));
    let (b, rb) = fx.build(&cholesky());
    assert!(
        rb.zero_order_residual < 1e-12 && rb.first_order_residual < 1e-12,
        "{rb:?}"
    );
    assert!(rb.factor_nonzeros > 0 && ra.factor_nonzeros == 0);
    let (diff, max_a) = difference(&a, &b);
    assert!(diff <= 1e-9 * max_a, "difference {diff:e} of max {max_a:e}");
}

#[cfg(feature = "sparse-cholesky")]
fn two_level(tolerance: f64) -> CorrectionOptions {
    CorrectionOptions {
        solver: CorrectionSolver::TwoLevel {
            tolerance,
            max_iterations: 50_000,
        },
        ..Default::default()
    }
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn two_level_agrees_with_cholesky_in_iterations_that_do_not_grow_with_n() {
    // The same minimal correction as the direct solve (the bound of
    // cholesky_and_conjugate_gradient_agree), and the coarse level takes the near-null modes:
    // block-Jacobi CG needs about N^{3/2} iterations (measured 674 → 4323 from 16² to 32²),
    // the two-level one about the same count at both sizes (measured 42 and 43; the
    // additive form of the same pieces, without the smoothing steps, took 66 and 70).
    let mut counts = Vec::new();
    for n in [16, 32] {
        let fx = Fixture::<DVec2>::new(
            Domain::unit_periodic(),
            Distribution::Jittered {
                amplitude: 0.4,
                seed: 2,
            },
            n,
            1.5,
        );
        let (a, ra) = fx.build(&two_level(1e-13));
        let (b, _) = fx.build(&cholesky());
        assert!(
            ra.zero_order_residual < 1e-13 && ra.first_order_residual < 1e-13,
            "{ra:?}"
        );
        let (diff, max_a) = difference(&a, &b);
        assert!(
            diff <= 1e-9 * max_a,
            "{n}²: difference {diff:e} of max {max_a:e}"
        );
        let (_, rc) = fx.build(&cg(1e-13));
        counts.push((ra.iterations, rc.iterations));
    }
    let ((t16, c16), (t32, c32)) = (counts[0], counts[1]);
    assert!(c32 > 3 * c16, "block Jacobi: {c16} → {c32}");
    assert!(4 * t32 < 5 * t16 + 20, "two-level: {t16} → {t32}");
    assert!(10 * t32 < c32, "two-level {t32} against block Jacobi {c32}");
    assert!(t16.max(t32) <= 50, "two-level: {t16}, {t32}");
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn two_level_works_in_3d() {
    // The same code on a 3D set (8³ jittered): the Cholesky answer to 1e-9 of max |A|, in
    // well under half the block-Jacobi iterations (measured 36 against 242).
    let fx = Fixture::<DVec3>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 6,
        },
        8,
        1.5,
    );
    let (a, ra) = fx.build(&two_level(1e-12));
    let (b, _) = fx.build(&cholesky());
    let (diff, max_a) = difference(&a, &b);
    assert!(diff <= 1e-9 * max_a, "difference {diff:e} of max {max_a:e}");
    let (_, rc) = fx.build(&cg(1e-12));
    assert!(
        4 * ra.iterations < rc.iterations,
        "two-level {} against block Jacobi {}",
        ra.iterations,
        rc.iterations
    );
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn two_level_is_bitwise_identical_for_one_and_two_threads() {
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 4,
        },
        48,
        1.5,
    );
    same_for_one_and_two_threads(&fx, &two_level(1e-12));
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn two_level_with_a_coarse_hierarchy() {
    // 144² particles: the B-spline grid has 72² = 5184 nodes, more than the 4096 that are
    // factorised, so it is coarsened once (36²) and smoothed by damped Jacobi. The V-cycle
    // must not cost iterations against the exact coarse solve of a 48² set of the same kind
    // (measured 39 against 38), and it stays bitwise independent of the thread count.
    let fixture = |n| {
        Fixture::<DVec2>::new(
            Domain::unit_periodic(),
            Distribution::Jittered {
                amplitude: 0.3,
                seed: 4,
            },
            n,
            1.5,
        )
    };
    let (large, small) = (fixture(144), fixture(48));
    let (_, rl) = large.build(&two_level(1e-12));
    let (_, rs) = small.build(&two_level(1e-12));
    assert_eq!((rl.coarse_levels, rs.coarse_levels), (2, 1));
    assert!(
        rl.zero_order_residual < 1e-12 && rl.first_order_residual < 1e-12,
        "{rl:?}"
    );
    assert!(
        rl.iterations <= rs.iterations + 5 && rl.iterations <= 50,
        "hierarchy {} against one level {}",
        rl.iterations,
        rs.iterations
    );
    same_for_one_and_two_threads(&large, &two_level(1e-12));
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn two_level_rebuilds_reuse_the_coarse_level_of_the_first_build() {
    // Particles moved by 0.1h in a smooth pattern: the rebuild keeps the coarse level built at
    // the old positions (still a valid preconditioner), reaches the tolerance, and gives the
    // correction of a fresh Cholesky build on the moved set (the bound of
    // cholesky_and_conjugate_gradient_agree). A cold build never reuses one.
    let mut fx = moving_set(32);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let (mut pairs, first) = ConsistentPairs::build(&p, &b, &two_level(1e-12)).unwrap();
    assert!(!first.reused_coarse_level);
    move_smoothly(&mut fx, 0.1);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let again = pairs.rebuild(&p, &b, &two_level(1e-12)).unwrap();
    assert!(again.reused_coarse_level, "{again:?}");
    assert!(
        again.zero_order_residual < 1e-12 && again.first_order_residual < 1e-12,
        "{again:?}"
    );
    let (exact, _) = ConsistentPairs::build(&p, &b, &cholesky()).unwrap();
    let (diff, max_a) = difference(&pairs, &exact);
    assert!(diff <= 1e-9 * max_a, "{diff:e} of {max_a:e}");
    let (_, cold) = ConsistentPairs::build(&p, &b, &two_level(1e-12)).unwrap();
    assert!(!cold.reused_coarse_level);
}

#[cfg(not(feature = "sparse-cholesky"))]
#[test]
fn two_level_without_the_feature_is_a_clear_error() {
    let fx = Fixture::<f64>::new(Domain::unit_periodic(), Distribution::Lattice, 20, 1.5);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let err = ConsistentPairs::build(
        &p,
        &b,
        &CorrectionOptions {
            solver: CorrectionSolver::TwoLevel {
                tolerance: 1e-12,
                max_iterations: 100,
            },
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("sparse-cholesky"), "{err}");
}

#[cfg(not(feature = "sparse-cholesky"))]
#[test]
fn cholesky_without_the_feature_is_a_clear_error() {
    let fx = Fixture::<f64>::new(Domain::unit_periodic(), Distribution::Lattice, 20, 1.5);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let err = ConsistentPairs::build(&p, &b, &cholesky()).unwrap_err();
    assert!(matches!(err, CorrectionError::InvalidOption(_)));
    assert!(err.to_string().contains("sparse-cholesky"));
}

#[test]
fn conjugate_gradient_is_bitwise_identical_for_one_and_two_threads() {
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.2,
            seed: 9,
        },
        // Large enough that the fixed chunks of 1024 particles split the work.
        48,
        1.5,
    );
    same_for_one_and_two_threads(&fx, &cg(1e-8));
}
