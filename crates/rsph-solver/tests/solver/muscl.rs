//! The MUSCL reconstruction (`docs/theory.md` §10) against independent expectations: exact
//! conservation, no new extrema with the bounded limiters on a square wave, second order on a
//! smooth wave (third with the κ = 1/3 blend), thread independence, and the refusal of explicit
//! Euler.

use rsph_geometry::{DVec2, Distribution, Domain};
use rsph_kernels::{Kernel, KernelKind};
use rsph_solver::{Integrator, Limiter, Reconstruction, Simulation, SolverError, SolverOptions};
use std::f64::consts::TAU;

use crate::common::Advection;

fn muscl(limiter: Limiter, bounded: bool, integrator: Integrator) -> SolverOptions {
    SolverOptions {
        integrator,
        reconstruction: Reconstruction::Muscl { limiter, bounded },
        ..SolverOptions::default()
    }
}

/// 1D advection at c = 1 over one period on an n-particle lattice; returns the simulation.
fn run_1d(
    n: usize,
    u0: fn(f64) -> f64,
    options: SolverOptions,
    mut each: impl FnMut(&Simulation<f64, Advection<f64>, 1>),
) -> Simulation<f64, Advection<f64>, 1> {
    let d = Domain::<f64>::unit_periodic();
    let s = Distribution::Lattice.generate(&d, &[n]).unwrap();
    let k = Kernel::new(KernelKind::WendlandC2, 1, 1.5 / n as f64).unwrap();
    let mut sim = Simulation::new(
        Advection {
            c: 1.0,
            lagrangian: false,
        },
        d,
        k,
        s,
        move |x| [u0(x)],
        options,
    )
    .unwrap()
    .with_exact_solution(Box::new(move |x: f64, t| [u0((x - t).rem_euclid(1.0))]));
    sim.advance_to(1.0, |s| each(s)).unwrap();
    sim
}

fn square(x: f64) -> f64 {
    if (0.25..0.75).contains(&x) { 1.0 } else { -1.0 }
}

#[test]
fn bounded_limiters_create_no_new_extrema_on_a_square_wave() {
    // docs/theory.md §10: on a lattice, with a pairwise limiter and the local bound, every SSP
    // stage is a convex combination of values in [−1, 1] at CFL 1/2, so min ≥ −1 and max ≤ 1 up
    // to the round-off of Σ_j w_j A_ij = 0 (≈ 1e-16 per pair): 1e-12 is the bound.
    let cases = [
        (Limiter::Minmod, Integrator::SspRk2),
        (Limiter::Minmod, Integrator::SspRk3),
        (Limiter::Mc, Integrator::SspRk3),
        (Limiter::Koren, Integrator::SspRk3),
    ];
    for (limiter, integrator) in cases {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let sim = run_1d(200, square, muscl(limiter, true, integrator), |s| {
            let d = s.diagnostics();
            lo = lo.min(d.min[0]);
            hi = hi.max(d.max[0]);
        });
        assert!(
            lo >= -1.0 - 1e-12 && hi <= 1.0 + 1e-12,
            "{limiter}, {integrator}: range [{lo:e}, {hi:e}]"
        );
        // And the reconstruction did something: less L1 error than the paper's scheme.
        let paper = run_1d(
            200,
            square,
            SolverOptions {
                integrator,
                ..SolverOptions::default()
            },
            |_| {},
        );
        assert!(sim.l1_error().unwrap() < 0.8 * paper.l1_error().unwrap());
    }
}

#[test]
fn pairwise_limiters_alone_overshoot_on_a_multi_neighbour_stencil() {
    // Without the local bound, a particle upstream of the jump reconstructs towards its
    // downstream neighbours with a non-zero gradient while its upstream differences vanish:
    // a new minimum appears (measured −22 % for minmod, −32 % van Leer). This is why the bound
    // exists; the test fails if the bound is ever applied when `bounded = false`.
    let mut lo = f64::INFINITY;
    run_1d(
        200,
        square,
        muscl(Limiter::Minmod, false, Integrator::SspRk3),
        |s| lo = lo.min(s.diagnostics().min[0]),
    );
    assert!(lo < -1.05, "min {lo}");
}

/// Observed orders of the L2 error of one period of a sine on 100, 200 and 400 particles.
fn smooth_orders(limiter: Limiter) -> (Vec<f64>, Vec<f64>) {
    let errors: Vec<f64> = [100, 200, 400]
        .iter()
        .map(|&n| {
            run_1d(
                n,
                |x| (TAU * x).sin(),
                muscl(limiter, false, Integrator::SspRk3),
                |_| {},
            )
            .diagnostics()
            .l2_error
            .unwrap()
        })
        .collect();
    let orders = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
    (errors, orders)
}

#[test]
fn unlimited_muscl_is_second_order_on_a_smooth_wave() {
    // Measured 2.00 for N = 50 … 3200; band [1.9, 2.1] on N = 100, 200, 400, where the paper's
    // scheme gives 0.9–1.0 (tests/scheme.rs).
    let (errors, orders) = smooth_orders(Limiter::Unlimited);
    assert!(
        orders.iter().all(|o| (1.9..2.1).contains(o)),
        "errors {errors:?}, orders {orders:?}"
    );
}

#[test]
fn the_third_order_blend_is_third_order_on_a_smooth_wave() {
    // docs/theory.md §10: on a lattice the κ = 1/3 blend's midpoint state differs from the
    // exact one by −h²u''/24 + O(h³), the part a conservative difference turns into O(h³), and
    // SSP-RK3 is third order in time: the band [2.8, 3.2] excludes the second order of every
    // other choice (measured 2.998 and 3.000). Its error is also below the unlimited gradient's
    // at every N.
    let (errors, orders) = smooth_orders(Limiter::ThirdOrder);
    assert!(
        orders.iter().all(|o| (2.8..3.2).contains(o)),
        "errors {errors:?}, orders {orders:?}"
    );
    let (second, _) = smooth_orders(Limiter::Unlimited);
    assert!(
        errors.iter().zip(&second).all(|(e, s)| e < s),
        "{errors:?} against {second:?}"
    );
}

fn jittered_2d(n: usize, options: SolverOptions) -> Simulation<DVec2, Advection<DVec2>, 1> {
    let d = Domain::<DVec2>::unit_periodic();
    let s = Distribution::Jittered {
        amplitude: 0.3,
        seed: 3,
    }
    .generate(&d, &[n, n])
    .unwrap();
    let k = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * s.spacing()).unwrap();
    let u0 = |x: DVec2| [1.0 + (TAU * x.x).sin() * (TAU * x.y).cos() + (x.x > 0.5) as u8 as f64];
    Simulation::new(
        Advection {
            c: DVec2::new(1.0, 0.5),
            lagrangian: false,
        },
        d,
        k,
        s,
        u0,
        options,
    )
    .unwrap()
}

#[test]
fn mass_is_conserved_with_reconstruction() {
    // The reconstructed states of pair ji are those of ij swapped, so the pair fluxes cancel:
    // the drift is round-off (bound 1e-13 relative over 300 steps, as for the paper's scheme).
    for limiter in [Limiter::Unlimited, Limiter::VanLeer, Limiter::Minmod] {
        let mut sim = jittered_2d(24, muscl(limiter, true, Integrator::SspRk3));
        let m0 = sim.diagnostics().mass[0];
        let dt = sim.stable_time_step();
        for _ in 0..300 {
            sim.step(dt).unwrap();
        }
        let drift = (sim.diagnostics().mass[0] - m0).abs() / m0.abs();
        assert!(drift < 1e-13, "{limiter}: relative drift {drift:e}");
    }
}

#[test]
fn reconstruction_is_bitwise_independent_of_the_thread_count() {
    let go = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut sim = jittered_2d(20, muscl(Limiter::Mc, true, Integrator::SspRk2));
                let dt = sim.stable_time_step();
                for _ in 0..20 {
                    sim.step(dt).unwrap();
                }
                sim.states()
                    .iter()
                    .map(|u| u[0].to_bits())
                    .collect::<Vec<_>>()
            })
    };
    assert_eq!(go(1), go(2));
}

#[test]
fn explicit_euler_with_reconstruction_is_refused() {
    let d = Domain::<f64>::unit_periodic();
    let s = Distribution::Lattice.generate(&d, &[50]).unwrap();
    let k = Kernel::new(KernelKind::WendlandC2, 1, 1.5 / 50.0).unwrap();
    let err = Simulation::new(
        Advection {
            c: 1.0,
            lagrangian: false,
        },
        d,
        k,
        s,
        |_| [0.0],
        muscl(Limiter::VanLeer, true, Integrator::Euler),
    )
    .err()
    .expect("Euler + MUSCL must be refused");
    assert!(matches!(
        err,
        SolverError::BadOption {
            option: "reconstruction",
            ..
        }
    ));
    let msg = err.to_string();
    assert!(msg.contains("Euler") && msg.contains("ssp-rk"), "{msg}");
}
