//! The stored pair geometry of fixed particles (`SolverOptions::store_pairs`, one flux per
//! undirected pair) against the per-directed-pair loop that recomputes the geometry: bitwise
//! the same states for every reconstruction and pair correction, for one and two threads; the
//! lists of a lattice hold exactly the lattice points strictly inside the support; the CFL range
//! per integrator.

use rsph_correction::{CorrectionOptions, CorrectionSolver};
use rsph_geometry::{DVec2, Distribution, Domain};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::Acoustics;
use rsph_solver::{
    Integrator, Limiter, PairCorrection, Reconstruction, Simulation, SolverError, SolverOptions,
};
use std::f64::consts::TAU;

fn plane_wave(x: DVec2) -> [f64; 3] {
    let s = (TAU * (x.x + 2.0 * x.y)).sin() / 2f64.sqrt();
    [s, s / 5f64.sqrt(), 2.0 * s / 5f64.sqrt()]
}

/// The bits of the states after `steps` steps of 2D acoustics on an `n²` set.
fn run(
    set: Distribution,
    n: usize,
    eta: f64,
    options: SolverOptions,
    steps: usize,
    threads: usize,
) -> Vec<u64> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| {
            let d = Domain::<DVec2>::unit_periodic();
            let s = set.generate(&d, &[n, n]).unwrap();
            let k = Kernel::new(KernelKind::WendlandC2, 2, eta * s.spacing()).unwrap();
            let mut sim =
                Simulation::new(Acoustics::new(1.0).unwrap(), d, k, s, plane_wave, options)
                    .unwrap();
            let dt = sim.stable_time_step();
            for _ in 0..steps {
                sim.step(dt).unwrap();
            }
            sim.states()
                .iter()
                .flat_map(|u| u.iter().map(|c| c.to_bits()))
                .collect()
        })
}

#[test]
fn stored_pairs_give_the_bits_of_the_recomputed_loop_for_any_thread_count() {
    let jittered = Distribution::Jittered {
        amplitude: 0.2,
        seed: 3,
    };
    let muscl = |limiter, bounded| Reconstruction::Muscl { limiter, bounded };
    let consistent = PairCorrection::Consistent(CorrectionOptions {
        solver: CorrectionSolver::ConjugateGradient {
            tolerance: 1e-12,
            max_iterations: 20_000,
        },
        warm_start: true,
    });
    let cases = [
        (
            Distribution::Lattice,
            1.0,
            Reconstruction::Constant,
            Integrator::Euler,
            PairCorrection::Paper,
            1.5,
        ),
        (
            jittered,
            1.5,
            Reconstruction::Constant,
            Integrator::SspRk2,
            PairCorrection::Paper,
            1.0,
        ),
        (
            Distribution::Lattice,
            1.0,
            muscl(Limiter::Mc, false),
            Integrator::SspRk3,
            PairCorrection::Paper,
            2.0,
        ),
        (
            jittered,
            1.5,
            muscl(Limiter::VanLeer, true),
            Integrator::SspRk3,
            PairCorrection::Paper,
            0.5,
        ),
        (
            jittered,
            1.5,
            muscl(Limiter::Mc, false),
            Integrator::SspRk3,
            consistent,
            1.5,
        ),
        (
            jittered,
            1.5,
            Reconstruction::Constant,
            Integrator::Euler,
            consistent,
            0.5,
        ),
    ];
    for (set, eta, reconstruction, integrator, pair_correction, cfl) in cases {
        let options = |store_pairs| SolverOptions {
            cfl,
            integrator,
            reconstruction,
            pair_correction,
            store_pairs,
            ..SolverOptions::default()
        };
        let reference = run(set, 24, eta, options(false), 12, 1);
        for threads in [1, 2] {
            let stored = run(set, 24, eta, options(true), 12, threads);
            assert!(
                stored == reference,
                "{set:?}, {reconstruction:?}, {pair_correction:?}, {threads} threads: the stored \
                 pairs change the states"
            );
        }
    }
}

#[test]
fn lattice_lists_hold_the_lattice_points_strictly_inside_the_support() {
    // On a lattice of spacing h the pairs of a particle are the offsets (a, b)h ≠ 0 with
    // a² + b² < (κη)²: 8 for η = 1 (radius 2h; the four at distance exactly 2h lie on the edge)
    // and 24 for η = 1.5 (radius 3h; (±3, 0), (0, ±3) on the edge), at every resolution —
    // the points on the edge are not kept by the round-off of some resolutions.
    for (eta, expected) in [(0.75, 8), (1.0, 8), (1.5, 24)] {
        for n in [64, 100, 128, 144, 160, 200] {
            let d = Domain::<DVec2>::unit_periodic();
            let s = Distribution::Lattice.generate(&d, &[n, n]).unwrap();
            let k = Kernel::new(KernelKind::WendlandC2, 2, eta * s.spacing()).unwrap();
            let sim = Simulation::new(
                Acoustics::new(1.0).unwrap(),
                d,
                k,
                s,
                plane_wave,
                SolverOptions::default(),
            )
            .unwrap();
            let nb = sim.neighbors();
            for i in 0..nb.len() {
                assert_eq!(
                    nb.neighbors(i).len(),
                    expected,
                    "η {eta}, {n}², particle {i}"
                );
            }
        }
    }
}

#[test]
fn the_cfl_number_is_checked_against_the_integrators_measured_range() {
    for (integrator, max) in [
        (Integrator::Euler, 1.5),
        (Integrator::SspRk2, 1.5),
        (Integrator::SspRk3, 2.0),
    ] {
        assert_eq!(integrator.max_cfl(), max);
        let at = |cfl| SolverOptions {
            cfl,
            integrator,
            ..SolverOptions::default()
        };
        assert!(at(max).validate().is_ok(), "{integrator} at {max}");
        match at(max * 1.01).validate() {
            Err(e @ SolverError::BadOption { option: "cfl", .. }) => {
                let msg = e.to_string();
                assert!(msg.contains(&format!("(0, {max}]")), "{msg}");
                assert!(msg.contains(integrator.name()), "{msg}");
            }
            other => panic!("{integrator} at {}: {other:?}", max * 1.01),
        }
    }
}
