//! The scheme with consistent pair vectors (`docs/theory.md` §11) against independent
//! expectations: a constant state stays constant, the energy never increases, mass is conserved,
//! and on a lattice (where the paper's pair vectors already satisfy the constraints) the run is
//! bitwise the paper's. Each property is also shown to fail, or to be absent, with the paper's
//! pair vectors on the same disordered sets, so the tests can tell the two apart.

use rsph_geometry::{DVec2, Distribution, Domain};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::Acoustics;
use rsph_solver::{
    CorrectionOptions, Integrator, PairCorrection, Simulation, SolverError, SolverOptions,
};
use std::f64::consts::TAU;

type Sim = Simulation<DVec2, Acoustics, 3>;

fn options(consistent: bool) -> SolverOptions {
    SolverOptions {
        integrator: Integrator::SspRk3,
        pair_correction: if consistent {
            PairCorrection::Consistent(CorrectionOptions::default())
        } else {
            PairCorrection::Paper
        },
        ..SolverOptions::default()
    }
}

/// The disordered sets of the issue, 16 × 16 particles in the periodic unit square: jittered by
/// ±0.2h and ±0.4h, and uniformly random (with a wider kernel, ε = 2h, so that every
/// neighbourhood spans the plane).
fn sets() -> Vec<(&'static str, Distribution, f64)> {
    vec![
        (
            "jittered ±0.2h",
            Distribution::Jittered {
                amplitude: 0.2,
                seed: 3,
            },
            1.5,
        ),
        (
            "jittered ±0.4h",
            Distribution::Jittered {
                amplitude: 0.4,
                seed: 4,
            },
            1.5,
        ),
        ("random", Distribution::Random { seed: 5 }, 2.0),
    ]
}

fn sim(
    set: Distribution,
    eta: f64,
    n: usize,
    u0: impl Fn(DVec2) -> [f64; 3] + Sync,
    consistent: bool,
) -> Sim {
    let domain = Domain::<DVec2>::unit_periodic();
    let s = set.generate(&domain, &[n, n]).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, eta * s.spacing()).unwrap();
    Simulation::new(
        Acoustics::new(1.0).unwrap(),
        domain,
        kernel,
        s,
        u0,
        options(consistent),
    )
    .unwrap()
}

/// `max_i |u_i − c|` after `steps` steps from the constant state `c`.
fn drift_from_constant(set: Distribution, eta: f64, consistent: bool, steps: usize) -> f64 {
    let c = [1.0, 0.5, -0.25];
    let mut s = sim(set, eta, 16, |_| c, consistent);
    let dt = s.stable_time_step();
    for _ in 0..steps {
        s.step(dt).unwrap();
    }
    s.states()
        .iter()
        .flat_map(|u| (0..3).map(move |k| (u[k] - c[k]).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn a_constant_state_stays_constant_with_consistent_pairs() {
    // R_i(c) = 2 M(Σ_j w_j Ã_ij) c: zero up to the constraint residual the solver reached
    // (tolerance 1e-12 relative to Σ_j |C_ij|, i.e. |Σ_j w_j Ã_ij| ≲ 1e-12 · 30/h) times Δt ≈ h/4
    // per stage: ≈ 1e-11 per step at most. 20 steps: bound 1e-10 (values of order 1). The
    // paper's pair vectors move it at order Δt |Σ_j w_j A_ij| = O(1) per unit time.
    for (name, set, eta) in sets() {
        let fixed = drift_from_constant(set, eta, true, 20);
        let paper = drift_from_constant(set, eta, false, 20);
        assert!(fixed < 1e-10, "{name}: consistent pairs drift {fixed:e}");
        assert!(paper > 1e-3, "{name}: paper's pairs drift only {paper:e}");
    }
}

#[test]
fn the_energy_never_increases_with_consistent_pairs() {
    // docs/theory.md §11: with consistent pairs, d/dt Σ w_i |u_i|² = −(upwind viscosity) ≤ 0 for
    // constant coefficients on fixed particles, and SSP-RK3 keeps this step by step at CFL 1/2
    // for this semibounded operator. Checked at every one of 60 steps with a relative slack of
    // 1e-12 for round-off. A slowly varying state (a constant plus a long wave) is the hard
    // case: its jumps, hence its viscosity, are small, while the paper's non-skew term
    // −2 Σ_i u_i·M(Σ_j C_ij) u_i is of the size of the state; it grows the energy by 1.5 % and
    // 7 % per step on the ±0.4h and random sets.
    let wave = |x: DVec2| {
        let g = 1.0 + 0.5 * (TAU * x.x).sin() * (TAU * x.y).cos();
        [g, 0.5 * g, -0.25 * g]
    };
    let mut paper_grew = false;
    for (name, set, eta) in sets() {
        for consistent in [true, false] {
            let mut s = sim(set, eta, 16, wave, consistent);
            let dt = s.stable_time_step();
            let mut e = s.diagnostics().energy;
            let mut growth = 0.0f64;
            for step in 0..60 {
                s.step(dt).unwrap();
                let next = s.diagnostics().energy;
                growth = growth.max(next / e - 1.0);
                if consistent {
                    assert!(
                        next <= e * (1.0 + 1e-12),
                        "{name}: energy grew from {e:e} to {next:e} at step {step}"
                    );
                }
                e = next;
            }
            if !consistent {
                println!("{name}: paper's pairs, largest energy growth per step {growth:e}");
                paper_grew |= growth > 1e-6;
            }
        }
    }
    assert!(paper_grew, "the paper's pairs never increased the energy");
}

#[test]
fn mass_is_conserved_with_consistent_pairs() {
    // Ã_ji = −Ã_ij bitwise, so Σ_i w_i R_i = 0 up to summation round-off: 1e-13 of Σ w |u|.
    let bump = |x: DVec2| {
        let r2 = (x - DVec2::new(0.4, 0.6)).length_squared();
        [(-40.0 * r2).exp(), 0.0, 0.0]
    };
    for (name, set, eta) in sets() {
        let mut s = sim(set, eta, 16, bump, true);
        let m0 = s.diagnostics().mass;
        let dt = s.stable_time_step();
        for _ in 0..30 {
            s.step(dt).unwrap();
        }
        let m = s.diagnostics().mass;
        let scale: f64 = s
            .states()
            .iter()
            .zip(s.volumes())
            .map(|(u, w)| w * u.iter().map(|c| c.abs()).sum::<f64>())
            .sum();
        for k in 0..3 {
            assert!(
                (m[k] - m0[k]).abs() < 1e-13 * scale,
                "{name}: component {k} mass {} → {}",
                m0[k],
                m[k]
            );
        }
    }
}

#[test]
fn on_a_lattice_consistent_pairs_are_the_papers_scheme_bitwise() {
    // On a periodic lattice B_j = B_i and the paper's pair vectors meet both constraints to
    // round-off, so the solver returns δ = 0 without iterating and both runs agree bit for bit.
    let wave = |x: DVec2| [(TAU * x.x).sin(), (TAU * x.y).cos(), 0.0];
    let mut a = sim(Distribution::Lattice, 1.5, 16, wave, true);
    let mut b = sim(Distribution::Lattice, 1.5, 16, wave, false);
    assert_eq!(a.correction_report().unwrap().iterations, 0);
    let dt = b.stable_time_step();
    assert_eq!(a.stable_time_step(), dt);
    for _ in 0..10 {
        a.step(dt).unwrap();
        b.step(dt).unwrap();
    }
    assert_eq!(a.states(), b.states());
}

#[test]
fn a_closed_box_without_conditions_is_refused_with_the_axis_named() {
    // The consistent coefficients of a bounded box need its faces' conditions (the images of
    // docs/theory.md §12): without `with_boundary` the first step is refused.
    let domain = Domain::new(DVec2::ZERO, DVec2::ONE, [true, false, false]).unwrap();
    let s = Distribution::Lattice.generate(&domain, &[8, 8]).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * s.spacing()).unwrap();
    let mut sim = Simulation::new(
        Acoustics::new(1.0).unwrap(),
        domain,
        kernel,
        s,
        |_| [0.0; 3],
        options(true),
    )
    .unwrap();
    let err = sim.step(1e-3).unwrap_err();
    assert!(matches!(err, SolverError::BadOption { .. }), "{err}");
    let e = err.to_string();
    assert!(e.contains("axis 1") && e.contains("with_boundary"), "{e}");
}

#[test]
fn voronoi_widths_keep_the_energy_non_increasing_on_random_1d_sets() {
    // docs/theory.md §3: the widths change the pair vectors, the correction makes them
    // consistent, and the energy argument of §11 holds for any antisymmetric corrected
    // coefficients: checked at every one of 100 steps (slack 1e-12 for round-off) on 300
    // uniformly random points with Voronoi volumes, which the fixed kernel cannot take.
    use rsph_models::{Advection, LagrangianAdvection};
    use rsph_operators::voronoi_volumes;
    use rsph_solver::{CorrectionSolver, KernelWidth};
    let domain = Domain::<f64>::unit_periodic();
    let x = Distribution::Random { seed: 7 }
        .generate(&domain, &[300])
        .unwrap()
        .into_parts()
        .0;
    let w = voronoi_volumes(&domain, &x).unwrap();
    let set = rsph_geometry::ParticleSet::new(x, w).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 1, 1.5 / 300.0).unwrap();
    let solver = |width| SolverOptions {
        integrator: Integrator::SspRk3,
        pair_correction: PairCorrection::Consistent(CorrectionOptions {
            solver: CorrectionSolver::Cholesky,
            ..Default::default()
        }),
        kernel_width: width,
        ..SolverOptions::default()
    };
    let u0 = |x: f64| [1.0 + 0.5 * (TAU * x).sin()];
    let model = Advection::new(1.0).unwrap();
    assert!(
        Simulation::new(
            model,
            domain,
            kernel,
            set.clone(),
            u0,
            solver(KernelWidth::Uniform)
        )
        .is_err(),
        "the fixed kernel should refuse this set"
    );
    let mut s = Simulation::new(
        model,
        domain,
        kernel,
        set.clone(),
        u0,
        solver(KernelWidth::Voronoi),
    )
    .unwrap();
    // In 1D the widest factor is the largest gap over h (the reach of the cell on the gap side
    // is half of it, doubled): from the sorted positions here.
    let mut sorted = set.positions().to_vec();
    sorted.sort_by(f64::total_cmp);
    let gap = sorted
        .windows(2)
        .map(|p| p[1] - p[0])
        .fold(1.0 + sorted[0] - sorted[299], f64::max);
    let widest = s
        .kernel_widths()
        .unwrap()
        .iter()
        .copied()
        .fold(0.0, f64::max);
    assert!(
        (widest - 300.0 * gap).abs() < 1e-12 * widest,
        "{widest} vs {}",
        300.0 * gap
    );
    let dt = s.stable_time_step();
    let mut e = s.diagnostics().energy;
    for step in 0..100 {
        s.step(dt).unwrap();
        let next = s.diagnostics().energy;
        assert!(
            next <= e * (1.0 + 1e-12),
            "energy grew from {e:e} to {next:e} at step {step}"
        );
        e = next;
    }
    assert!(
        e < s.initial_diagnostics().energy,
        "the viscosity should dissipate"
    );
    // Moving particles would need the widths at every stage: a clear error instead.
    let moving = LagrangianAdvection::new(1.0).unwrap();
    let err = Simulation::new(
        moving,
        domain,
        kernel,
        set,
        u0,
        solver(KernelWidth::Voronoi),
    )
    .err()
    .expect("moving particles with Voronoi widths");
    assert!(
        matches!(
            err,
            SolverError::BadOption {
                option: "kernel_width",
                ..
            }
        ) && err.to_string().contains("fixed"),
        "{err}"
    );
}
