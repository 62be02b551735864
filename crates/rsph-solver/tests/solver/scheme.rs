//! The solver against independent expectations: first-order upwind on a 1D lattice, exact
//! Lagrangian transport, the characteristic ODE of the weights, conservation, energy, thread
//! independence, the exact final time and the NaN guard.

use rsph_geometry::{DVec2, Distribution, Domain, ParticleSet, Vector};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::{Mat, Model, State, Variable, VariableKind};
use rsph_solver::{Integrator, Simulation, SolverError, SolverOptions};
use std::f64::consts::{PI, TAU};

use crate::common::Advection;

/// 1D: particles carried by `a(x) = A sin(2πx)` (div a = 2πA cos 2πx), nothing propagates.
struct Compressive {
    amplitude: f64,
}

impl Model<f64, 1> for Compressive {
    fn name(&self) -> &'static str {
        "test-compressive"
    }
    fn variables(&self) -> Vec<Variable> {
        vec![Variable {
            name: "u",
            offset: 0,
            len: 1,
            kind: VariableKind::Scalar,
        }]
    }
    fn flux_matrix(&self, _axis: usize, _x: f64, _t: f64) -> Mat<1> {
        [[0.0]]
    }
    fn normal_flux_abs(&self, _x: f64, _t: f64, _n: f64, _u: &State<1>) -> State<1> {
        [0.0]
    }
    fn max_speed(&self, _x: f64, _t: f64, _n: f64) -> f64 {
        0.0
    }
    fn has_transport(&self) -> bool {
        true
    }
    fn transport(&self, x: f64, _t: f64) -> Option<(f64, f64)> {
        Some((
            self.amplitude * (TAU * x).sin(),
            TAU * self.amplitude * (TAU * x).cos(),
        ))
    }
}

fn lattice_1d(n: usize) -> (Domain<f64>, ParticleSet<f64>) {
    let d = Domain::<f64>::unit_periodic();
    let s = Distribution::Lattice.generate(&d, &[n]).unwrap();
    (d, s)
}

fn opts(cfl: f64, integrator: Integrator) -> SolverOptions {
    SolverOptions {
        cfl,
        integrator,
        ..SolverOptions::default()
    }
}

#[test]
fn one_step_on_a_1d_lattice_with_nearest_neighbours_is_first_order_upwind() {
    // η = 0.75: support 2ε = 1.5h holds exactly the two nearest neighbours. Spec §6: the
    // bracket must reduce to u_i − cΔt/h (u_i − u_{i−1}) — with the paper's printed weights it
    // would advect at half the speed, with its printed viscosity sign it would be centred.
    // n = 64: the lattice points (k + ½)/64 are exact binary numbers, so both neighbour distances
    // are exactly h and the only error left is the round-off of the update itself (~1e-16 each
    // on O(1) values), hence the 1e-14 bound.
    let n = 64;
    let h = 1.0 / n as f64;
    for c in [1.0, -0.7] {
        let (d, s) = lattice_1d(n);
        let kernel = Kernel::new(KernelKind::WendlandC2, 1, 0.75 * h).unwrap();
        let u0 = |x: f64| [(TAU * x).sin() + 0.3 * (3.0 * TAU * x).cos()];
        let mut sim = Simulation::new(
            Advection {
                c,
                lagrangian: false,
            },
            d,
            kernel,
            s,
            u0,
            opts(0.8, Integrator::Euler),
        )
        .unwrap();
        assert!(
            sim.neighbors().indices().len() == 2 * n,
            "exactly two neighbours each"
        );
        // Δx_i = 1/Σ w_l |A_il| = h on this lattice (spec §7), so Δt_cfl = CFL h / |c|.
        let dt = sim.stable_time_step();
        assert!((dt - 0.8 * h / c.abs()).abs() < 1e-15, "Δt_cfl = {dt}");
        let before: Vec<f64> = sim.states().iter().map(|u| u[0]).collect();
        sim.step(dt).unwrap();
        let nu = c * dt / h;
        for i in 0..n {
            let upwind = if c > 0.0 {
                before[i] - nu * (before[i] - before[(i + n - 1) % n])
            } else {
                before[i] - nu * (before[(i + 1) % n] - before[i])
            };
            // Round-off of a few operations on O(1) values.
            let diff = (sim.states()[i][0] - upwind).abs();
            assert!(
                diff < 1e-14,
                "c = {c}, particle {i}: {} vs {upwind} ({diff:e})",
                sim.states()[i][0]
            );
        }
    }
}

#[test]
fn lagrangian_advection_transports_exactly() {
    // a = c, F̃ = 0: particles move with the flow and keep their values, so the error against
    // u0(x − c t) is round-off only, on any particle set.
    let d = Domain::<DVec2>::unit_periodic();
    let s = Distribution::Jittered {
        amplitude: 0.3,
        seed: 2,
    }
    .generate(&d, &[20, 20])
    .unwrap();
    let c = DVec2::new(0.3, -0.7);
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * s.spacing()).unwrap();
    let w0 = s.volumes().to_vec();
    let u0 = move |x: DVec2| [(TAU * x.x).sin() * (TAU * x.y).cos()];
    let options = SolverOptions {
        max_dt: 0.01,
        ..SolverOptions::default()
    };
    let mut sim = Simulation::new(
        Advection {
            c,
            lagrangian: true,
        },
        d,
        kernel,
        s,
        u0,
        options,
    )
    .unwrap()
    .with_exact_solution(Box::new(move |x, t| u0(x - c * t)));
    sim.advance_to(1.0, |_| {}).unwrap();
    assert_eq!(sim.steps(), 100);
    assert_eq!(sim.time(), 1.0);
    let e = sim.diagnostics().l2_error.unwrap();
    assert!(e < 1e-13, "L2 error {e:e}");
    assert_eq!(
        sim.volumes(),
        &w0[..],
        "div a = 0 leaves the weights unchanged"
    );
}

#[test]
fn weights_follow_the_characteristic_ode() {
    // dx/dt = A sin 2πx has the exact flow tan(πx) = tan(πx0) e^{2πA t}, and dw/dt = w div a gives
    // w(t) = w0 a(x(t)) / a(x0). Explicit Euler is first order in Δt: halving Δt halves the error.
    let amplitude = 0.1;
    let t_end = 0.5;
    let err = |dt: f64| {
        let (d, s) = lattice_1d(64);
        let kernel = Kernel::new(KernelKind::WendlandC2, 1, 1.5 / 64.0).unwrap();
        let x0: Vec<f64> = s.positions().to_vec();
        let w0 = s.volumes()[0];
        let options = SolverOptions {
            max_dt: dt,
            ..SolverOptions::default()
        };
        let mut sim =
            Simulation::new(Compressive { amplitude }, d, kernel, s, |_| [1.0], options).unwrap();
        sim.advance_to(t_end, |_| {}).unwrap();
        let mut worst: f64 = 0.0;
        for (i, &xi0) in x0.iter().enumerate() {
            // Skip the two fixed points x = 0 and x = ½, where a(x0) = 0.
            if (TAU * xi0).sin().abs() < 1e-3 {
                continue;
            }
            let x = ((PI * xi0).tan() * (TAU * amplitude * t_end).exp()).atan() / PI;
            let x = x.rem_euclid(1.0);
            let w = w0 * (TAU * x).sin() / (TAU * xi0).sin();
            worst = worst.max((sim.volumes()[i] - w).abs() / w);
            worst = worst.max(d.displacement(sim.positions()[i], x).abs());
        }
        (worst, sim.volumes().iter().sum::<f64>())
    };
    let (e1, v1) = err(0.01);
    let (e2, _) = err(0.005);
    let (e3, _) = err(0.0025);
    let (o1, o2) = ((e1 / e2).log2(), (e2 / e3).log2());
    assert!(
        e1 < 0.05 && (0.8..1.2).contains(&o1) && (0.8..1.2).contains(&o2),
        "errors {e1:e} {e2:e} {e3:e}"
    );
    // Σ w_i stays the box volume to O(Δt) (the exact flow preserves it).
    assert!((v1 - 1.0).abs() < 0.01, "total volume {v1}");
}

fn mass_drift<V: Vector>(
    domain: Domain<V>,
    dist: Distribution,
    n: usize,
    c: V,
    integrator: Integrator,
) -> f64 {
    let s = dist.generate(&domain, &vec![n; V::DIM]).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, V::DIM, 1.5 * s.spacing()).unwrap();
    let u0 = |x: V| [1.0 + (TAU * x.get(0)).sin() * (TAU * x.get(V::DIM - 1)).cos()];
    let mut sim = Simulation::new(
        Advection {
            c,
            lagrangian: false,
        },
        domain,
        kernel,
        s,
        u0,
        opts(0.5, integrator),
    )
    .unwrap();
    let m0 = sim.diagnostics().mass[0];
    let scale: f64 = sim
        .volumes()
        .iter()
        .zip(sim.states())
        .map(|(w, u)| w * u[0].abs())
        .sum();
    let dt = sim.stable_time_step();
    for _ in 0..1000 {
        sim.step(dt).unwrap();
    }
    (sim.diagnostics().mass[0] - m0).abs() / scale
}

#[test]
fn mass_is_conserved_over_1000_steps() {
    // Pair ij and pair ji cancel exactly in exact arithmetic; in floating point the drift is a
    // random walk of round-off, far below the 1e-13 bound.
    let jit = Distribution::Jittered {
        amplitude: 0.3,
        seed: 4,
    };
    for dist in [Distribution::Lattice, jit] {
        let m1 = mass_drift(
            Domain::<f64>::unit_periodic(),
            dist,
            100,
            1.0,
            Integrator::Euler,
        );
        let m2 = mass_drift(
            Domain::<DVec2>::unit_periodic(),
            dist,
            16,
            DVec2::new(1.0, 0.5),
            Integrator::Euler,
        );
        let m3 = mass_drift(
            Domain::<DVec2>::unit_periodic(),
            dist,
            16,
            DVec2::new(1.0, 0.5),
            Integrator::SspRk3,
        );
        assert!(
            m1 < 1e-13 && m2 < 1e-13 && m3 < 1e-13,
            "{dist:?}: drifts {m1:e} {m2:e} {m3:e}"
        );
    }
}

#[test]
fn energy_decreases_on_a_lattice_and_stays_bounded_on_disordered_sets() {
    let run = |dist: Distribution, steps: usize| {
        let d = Domain::<DVec2>::unit_periodic();
        let s = dist.generate(&d, &[16, 16]).unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * s.spacing()).unwrap();
        let u0 = |x: DVec2| [(TAU * x.x).sin() + (2.0 * TAU * x.y).cos()];
        let mut sim = Simulation::new(
            Advection {
                c: DVec2::new(1.0, 0.4),
                lagrangian: false,
            },
            d,
            kernel,
            s,
            u0,
            SolverOptions::default(),
        )
        .unwrap();
        let e0 = sim.diagnostics().energy;
        let dt = sim.stable_time_step();
        let mut energies = vec![e0];
        for _ in 0..steps {
            sim.step(dt).unwrap();
            energies.push(sim.diagnostics().energy);
        }
        energies
    };
    // Lattice, default CFL: the scheme is L2-stable and the energy never grows (up to round-off).
    let e = run(Distribution::Lattice, 2000);
    for w in e.windows(2) {
        assert!(
            w[1] <= w[0] * (1.0 + 1e-14),
            "energy grew: {} → {}",
            w[0],
            w[1]
        );
    }
    // Disordered set, 10^4 steps: single steps may raise the energy (spec §10) but it stays
    // bounded, here by its initial value.
    let e = run(
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 1,
        },
        10_000,
    );
    let max = e.iter().cloned().fold(0.0, f64::max);
    assert!(max <= e[0] * 1.0001, "max energy {max} vs initial {}", e[0]);
    assert!(e.last().unwrap().is_finite());
}

#[test]
fn results_are_bitwise_identical_for_one_and_two_threads() {
    let run = |threads: usize, integrator: Integrator, lagrangian: bool| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let d = Domain::<DVec2>::unit_periodic();
                let s = Distribution::Random { seed: 3 }
                    .generate(&d, &[900, 1])
                    .unwrap();
                let kernel = Kernel::new(KernelKind::WendlandC4, 2, 2.0 * s.spacing()).unwrap();
                let u0 = |x: DVec2| [(TAU * x.x).sin()];
                let options = SolverOptions {
                    integrator,
                    max_dt: 0.01,
                    ..SolverOptions::default()
                };
                let model = Advection {
                    c: DVec2::new(0.5, 1.0),
                    lagrangian,
                };
                let mut sim = Simulation::new(model, d, kernel, s, u0, options).unwrap();
                sim.advance_to(0.1, |_| {}).unwrap();
                (
                    sim.states().to_vec(),
                    sim.positions().to_vec(),
                    sim.diagnostics().clone(),
                )
            })
    };
    for integrator in [Integrator::Euler, Integrator::SspRk3] {
        for lagrangian in [false, true] {
            assert_eq!(
                run(1, integrator, lagrangian),
                run(2, integrator, lagrangian)
            );
        }
    }
}

#[test]
fn advance_lands_on_the_final_time_with_ceil_steps() {
    let (d, s) = lattice_1d(100);
    let kernel = Kernel::new(KernelKind::WendlandC2, 1, 0.015).unwrap();
    let mut sim = Simulation::new(
        Advection {
            c: 1.0,
            lagrangian: false,
        },
        d,
        kernel,
        s,
        |x| [x.sin()],
        opts(0.5, Integrator::SspRk2),
    )
    .unwrap();
    let dt_cfl = sim.stable_time_step();
    let mut times = Vec::new();
    sim.advance_to(0.37, |s| times.push(s.time())).unwrap();
    assert_eq!(sim.steps(), (0.37 / dt_cfl).ceil() as usize);
    assert_eq!(*times.last().unwrap(), 0.37);
    assert!(times.windows(2).all(|w| w[1] > w[0]));
    assert!(
        sim.advance_to(0.1, |_| {}).is_err(),
        "going back in time is refused"
    );
}

/// Advection with a source that becomes NaN after t = 0.05 at particles right of x = 0.5.
struct Poisoned;
impl Model<f64, 1> for Poisoned {
    fn name(&self) -> &'static str {
        "test-poisoned"
    }
    fn variables(&self) -> Vec<Variable> {
        vec![Variable {
            name: "u",
            offset: 0,
            len: 1,
            kind: VariableKind::Scalar,
        }]
    }
    fn flux_matrix(&self, _axis: usize, _x: f64, _t: f64) -> Mat<1> {
        [[1.0]]
    }
    fn normal_flux_abs(&self, _x: f64, _t: f64, n: f64, u: &State<1>) -> State<1> {
        [n.abs() * u[0]]
    }
    fn max_speed(&self, _x: f64, _t: f64, n: f64) -> f64 {
        n.abs()
    }
    fn source(&self, x: f64, t: f64) -> Option<State<1>> {
        Some([if t > 0.05 && x > 0.5 { f64::NAN } else { 0.0 }])
    }
}

#[test]
fn a_nan_stops_the_run_naming_step_time_and_particle_and_keeps_the_last_good_state() {
    let (d, s) = lattice_1d(100);
    let kernel = Kernel::new(KernelKind::WendlandC2, 1, 0.015).unwrap();
    let mut sim =
        Simulation::new(Poisoned, d, kernel, s, |x| [x], SolverOptions::default()).unwrap();
    let err = sim.advance_to(1.0, |_| {}).unwrap_err();
    let good_steps = sim.steps();
    match &err {
        SolverError::NonFinite {
            step,
            time,
            particle,
            ..
        } => {
            assert_eq!(*step, good_steps + 1);
            assert!(*time > 0.05 && (*time - sim.time()).abs() == 0.0);
            assert_eq!(*particle, 50, "first particle right of x = 0.5");
        }
        e => panic!("unexpected {e}"),
    }
    assert!(sim.states().iter().all(|u| u[0].is_finite()));
    assert!(err.to_string().contains("particle 50"), "{err}");
}

#[test]
fn bad_options_and_initial_data_are_rejected() {
    let (d, s) = lattice_1d(10);
    let k = Kernel::new(KernelKind::WendlandC2, 1, 0.15).unwrap();
    let m = Advection {
        c: 1.0,
        lagrangian: false,
    };
    // Explicit Euler is measured stable up to CFL 1.5 (`Integrator::max_cfl`).
    let e = Simulation::new(m, d, k, s.clone(), |_| [0.0], opts(1.6, Integrator::Euler))
        .err()
        .unwrap();
    assert!(e.to_string().contains("cfl"), "{e}");
    let e = Simulation::new(
        m,
        d,
        k,
        s.clone(),
        |x| [if x > 0.5 { f64::NAN } else { 0.0 }],
        SolverOptions::default(),
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("particle 5"), "{e}");
    let k2 = Kernel::new(KernelKind::WendlandC2, 2, 0.15).unwrap();
    assert!(Simulation::new(m, d, k2, s.clone(), |_| [0.0], SolverOptions::default()).is_err());
    let big = Kernel::new(KernelKind::WendlandC2, 1, 0.3).unwrap();
    assert!(matches!(
        Simulation::new(m, d, big, s, |_| [0.0], SolverOptions::default()),
        Err(SolverError::Geometry(_))
    ));
}

#[test]
fn advection_of_a_sine_converges_at_first_order_on_a_lattice() {
    // Spec §8: first order is the natural expectation for this upwind scheme on a lattice.
    // Band [0.85, 1.1] for N = 100 … 800 (Wendland C2, η = 1.5, CFL 0.5, T = 1).
    let errors: Vec<f64> = [100, 200, 400, 800]
        .iter()
        .map(|&n| {
            let (d, s) = lattice_1d(n);
            let k = Kernel::new(KernelKind::WendlandC2, 1, 1.5 / n as f64).unwrap();
            let mut sim = Simulation::new(
                Advection {
                    c: 1.0,
                    lagrangian: false,
                },
                d,
                k,
                s,
                |x| [(TAU * x).sin()],
                SolverOptions::default(),
            )
            .unwrap()
            .with_exact_solution(Box::new(|x, t| [(TAU * (x - t)).sin()]));
            sim.advance_to(1.0, |_| {}).unwrap();
            sim.diagnostics().l2_error.unwrap()
        })
        .collect();
    let orders: Vec<f64> = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
    eprintln!("1D advection, lattice: errors {errors:?}, orders {orders:?}");
    assert!(
        orders.iter().all(|o| (0.85..1.1).contains(o)),
        "orders {orders:?}"
    );
}

/// L2 error at T = 0.5 of the 2D acoustic plane wave with wave vector 2π(1, 2) on an n² lattice.
fn acoustic_plane_wave_error(n: usize) -> f64 {
    use rsph_models::Acoustics;
    let d = Domain::<DVec2>::unit_periodic();
    let s = Distribution::Lattice.generate(&d, &[n, n]).unwrap();
    let k = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * s.spacing()).unwrap();
    // The exact solution written here from the PDE: (q, v) = (1, k̂) sin(k·x − c0|k|t)/√2 with
    // k = 2π(1, 2), c0 = 1 (an eigenvector of M(k̂) for the eigenvalue +c0).
    let kv = DVec2::new(TAU, 2.0 * TAU);
    let kn = kv.length();
    let khat = kv / kn;
    let exact = move |x: DVec2, t: f64| {
        let s = (kv.dot(x) - kn * t).sin() / 2f64.sqrt();
        [s, khat.x * s, khat.y * s]
    };
    let mut sim = Simulation::new(
        Acoustics::new(1.0).unwrap(),
        d,
        k,
        s,
        move |x| exact(x, 0.0),
        SolverOptions::default(),
    )
    .unwrap()
    .with_exact_solution(Box::new(exact));
    sim.advance_to(0.5, |_| {}).unwrap();
    sim.diagnostics().l2_error.unwrap()
}

#[test]
fn acoustic_plane_wave_converges_towards_first_order_on_a_lattice() {
    // With ε = 1.5h the viscosity acts over the whole support (spec §10): at these resolutions
    // the error is leaving the saturated regime (|k|h ≈ 0.9 at 16²), so the observed order rises
    // towards 1. Measured: errors 0.682, 0.556, 0.378, 0.224 for 16² … 128², orders 0.30, 0.56,
    // 0.75. Asserted: errors decrease, orders increase, and the last lies in [0.65, 0.95].
    let errors: Vec<f64> = [16, 32, 64, 128]
        .iter()
        .map(|&n| acoustic_plane_wave_error(n))
        .collect();
    let orders: Vec<f64> = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
    eprintln!("2D acoustics, lattice: errors {errors:?}, orders {orders:?}");
    assert!(
        errors.iter().all(|&e| e < 0.71),
        "errors must stay below the wave's own norm 1/√2"
    );
    assert!(errors.windows(2).all(|e| e[1] < e[0]), "errors {errors:?}");
    assert!(orders.windows(2).all(|o| o[1] > o[0]), "orders {orders:?}");
    assert!((0.65..0.95).contains(&orders[2]), "orders {orders:?}");
}

#[test]
fn a_general_system_with_cached_pair_matrices_matches_the_closed_form_model() {
    // Acoustics entered as a general system takes the per-pair cache of M⁺, M⁻ from the Jacobi
    // eigensolver; the built-in model uses its closed form. Same scheme, so the states agree to
    // round-off (1e-12 after 30 steps on O(1) values).
    use rsph_models::{Acoustics, General};
    let d = Domain::<DVec2>::unit_periodic();
    let s = Distribution::Jittered {
        amplitude: 0.3,
        seed: 6,
    }
    .generate(&d, &[20, 20])
    .unwrap();
    let k = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * s.spacing()).unwrap();
    let u0 = |x: DVec2| {
        [
            (TAU * x.x).sin(),
            (TAU * x.y).cos(),
            0.5 * (TAU * (x.x + x.y)).sin(),
        ]
    };
    let fx = vec![
        vec![0.0, 1.0, 0.0],
        vec![1.0, 0.0, 0.0],
        vec![0.0, 0.0, 0.0],
    ];
    let fy = vec![
        vec![0.0, 0.0, 1.0],
        vec![0.0, 0.0, 0.0],
        vec![1.0, 0.0, 0.0],
    ];
    let general = General::<DVec2, 3>::new(&[fx, fy], None).unwrap();
    let mut a = Simulation::new(
        Acoustics::new(1.0).unwrap(),
        d,
        k,
        s.clone(),
        u0,
        SolverOptions::default(),
    )
    .unwrap();
    let mut b = Simulation::new(general, d, k, s, u0, SolverOptions::default()).unwrap();
    // ρ(M) from Jacobi and from the closed form agree to a few ulps.
    assert!((a.stable_time_step() - b.stable_time_step()).abs() < 1e-14 * a.stable_time_step());
    let dt = a.stable_time_step();
    for _ in 0..30 {
        a.step(dt).unwrap();
        b.step(dt).unwrap();
    }
    let diff = a
        .states()
        .iter()
        .zip(b.states())
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
        .fold(0.0, f64::max);
    assert!(diff < 1e-12, "max difference {diff:e}");
    assert!(
        b.memory_bytes() > a.memory_bytes(),
        "the general system holds its pair matrices"
    );
}

#[test]
fn a_snapshot_restored_into_another_set_continues_the_run_bitwise() {
    // Fixed particles, SSP-RK3 (two stage buffers) and a general system (per-pair matrices
    // cached at setup): the snapshot of run `a` at step 10 is restored into `b`, built on another
    // jittered set of the same size. Everything `b` computed from its own set — neighbours,
    // B_i, the pair cache, the positions and weights of its stage buffers — must be replaced, so
    // the next 10 steps equal `a`'s bit for bit.
    use rsph_models::General;
    let d = Domain::<DVec2>::unit_periodic();
    let set = |seed| {
        Distribution::Jittered {
            amplitude: 0.3,
            seed,
        }
        .generate(&d, &[16, 16])
        .unwrap()
    };
    let (sa, sb) = (set(1), set(2));
    let k = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * sa.spacing()).unwrap();
    let u0 = |x: DVec2| [(TAU * x.x).sin(), (TAU * x.y).cos(), 0.0];
    let flux = [
        vec![vec![0.0, 1.0, 0.0], vec![1.0, 0.0, 0.0], vec![0.0; 3]],
        vec![vec![0.0, 0.0, 1.0], vec![0.0; 3], vec![1.0, 0.0, 0.0]],
    ];
    let general = || General::<DVec2, 3>::new(&flux, None).unwrap();
    let options = opts(0.5, Integrator::SspRk3);
    let mut a = Simulation::new(general(), d, k, sa, u0, options).unwrap();
    let mut b = Simulation::new(general(), d, k, sb, u0, options).unwrap();
    let dt = a.stable_time_step();
    for _ in 0..10 {
        a.step(dt).unwrap();
    }
    b.restore(a.snapshot()).unwrap();
    for _ in 0..10 {
        a.step(dt).unwrap();
        b.step(dt).unwrap();
    }
    assert_eq!(a.states(), b.states());
    assert_eq!(a.positions(), b.positions());
}
