//! Boundary conditions on boxes (`docs/theory.md` §12) against the properties a boundary must
//! have: free stream to round-off on lattices, mass accounting to round-off, energy that does
//! not grow with dissipative conditions, convergence to exact solutions of bounded problems
//! (a rigid-box acoustic mode, 1D advection with inflow), and clear errors for bad input.

use rsph_correction::{CorrectionOptions, CorrectionSolver};
use rsph_geometry::{DVec2, Distribution, Domain, Face, Vector};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::{Acoustics, Advection, Condition, Elastodynamics, MaxwellTe, Model, State};
use rsph_solver::{
    Boundary, Integrator, KernelWidth, PairCorrection, Simulation, SolverError, SolverOptions,
};
use std::f64::consts::{PI, TAU};

/// A lattice of `n^d` particles on `domain` with ε = 1.5h.
fn lattice<V: Vector, M: Model<V, P>, const P: usize>(
    model: M,
    domain: Domain<V>,
    n: usize,
    u0: impl Fn(V) -> State<P> + Sync,
    options: SolverOptions,
) -> Simulation<V, M, P> {
    let set = Distribution::Lattice
        .generate(&domain, &vec![n; V::DIM])
        .unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, V::DIM, 1.5 * set.spacing()).unwrap();
    Simulation::new(model, domain, kernel, set, u0, options).unwrap()
}

/// The same condition on every face of `domain`.
fn everywhere<V: Vector, const P: usize>(domain: &Domain<V>, c: Condition) -> Boundary<V, P> {
    domain
        .faces()
        .into_iter()
        .fold(Boundary::new(), |b, f| b.with(f, c, None))
}

fn unit_box() -> Domain<DVec2> {
    Domain::new(DVec2::ZERO, DVec2::ONE, [false; 3]).unwrap()
}

/// The drifts after 200 steps on a 24² set of `dist` in the unit box: of a constant state with
/// itself as characteristic data on every face, and of the resting constant pressure between
/// rigid walls.
fn free_stream_drifts(dist: Distribution, options: SolverOptions) -> (f64, f64) {
    let run = |c: [f64; 3], b: Boundary<DVec2, 3>| {
        let set = dist.generate(&unit_box(), &[24, 24]).unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
        let mut sim = Simulation::new(
            Acoustics::new(1.0).unwrap(),
            unit_box(),
            kernel,
            set,
            |_| c,
            options,
        )
        .unwrap()
        .with_boundary(b)
        .unwrap();
        let dt = sim.stable_time_step();
        for _ in 0..200 {
            sim.step(dt).unwrap();
        }
        sim.states()
            .iter()
            .flat_map(|u| (0..3).map(move |k| (u[k] - c[k]).abs()))
            .fold(0.0, f64::max)
    };
    let c = [0.8, 0.3, -0.5];
    let data = unit_box()
        .faces()
        .into_iter()
        .fold(Boundary::new(), |b, f| {
            b.with(f, Condition::Characteristic, Some(Box::new(move |_, _| c)))
        });
    (
        run(c, data),
        run([1.0, 0.0, 0.0], everywhere(&unit_box(), Condition::Wall)),
    )
}

#[test]
fn free_stream_is_kept_to_round_off_on_lattices() {
    let (data, walls) = free_stream_drifts(Distribution::Lattice, SolverOptions::default());
    assert!(data < 1e-12, "free stream drifts by {data:e}");
    assert!(
        walls < 1e-12,
        "rest state in a rigid box drifts by {walls:e}"
    );
}

#[test]
fn free_stream_is_kept_to_round_off_on_any_set_with_the_consistent_coefficients() {
    // With the consistent coefficients of the bounded box (interior pairs and images exact for
    // constants, docs/theory.md §12) a constant state stays constant on jittered and random
    // sets, with the paper's scheme and with MUSCL, up to the constraint residual the solver
    // reached: tolerance 1e-12 relative to Σ_j |C_ij| (≈ 30/h), times Δt ≈ h/4 per stage, is
    // ≲ 1e-11 per step, 2e-9 over 200 steps at most (measured ≤ 3e-11 with the two-level
    // solver). The paper's vectors on the same jittered set drift by 0.9 (data) and 0.86 (walls).
    let consistent = SolverOptions {
        pair_correction: PairCorrection::Consistent(CorrectionOptions {
            solver: CorrectionSolver::TwoLevel {
                tolerance: 1e-12,
                max_iterations: 1000,
            },
            ..CorrectionOptions::default()
        }),
        ..SolverOptions::default()
    };
    let jittered = Distribution::Jittered {
        amplitude: 0.3,
        seed: 2,
    };
    let (data, walls) = free_stream_drifts(jittered, SolverOptions::default());
    assert!(data > 0.1 && walls > 0.1, "{data:e} {walls:e}");
    for (dist, kernel_width) in [
        (jittered, KernelWidth::Uniform),
        (Distribution::Random { seed: 4 }, KernelWidth::Voronoi),
    ] {
        for base in [SolverOptions::default(), muscl()] {
            let options = SolverOptions {
                kernel_width,
                reconstruction: base.reconstruction,
                integrator: base.integrator,
                ..consistent
            };
            let (data, walls) = free_stream_drifts(dist, options);
            let what = format!("{dist:?} {:?}", options.reconstruction);
            assert!(data < 2e-9, "{what}: free stream drifts by {data:e}");
            assert!(
                walls < 2e-9,
                "{what}: rest between walls drifts by {walls:e}"
            );
        }
    }
}

/// A smooth pulse that reaches the faces.
fn pulse(x: DVec2) -> [f64; 3] {
    let r2 = (x - DVec2::new(0.35, 0.6)).length_squared();
    let g = (-r2 / 0.02).exp();
    [g, 0.4 * g, -0.2 * g]
}

#[test]
fn mass_is_accounted_to_round_off() {
    // Absorbing faces on x, rigid walls on y: Σ w u(t) + (what left) = Σ w u(0), for every
    // integrator and with MUSCL, to round-off of the sums (|Σ w u| ≈ 0.06, 1e-15 absolute).
    let d = unit_box();
    let plain = |integrator| SolverOptions {
        integrator,
        ..SolverOptions::default()
    };
    for options in [
        plain(Integrator::Euler),
        plain(Integrator::SspRk2),
        plain(Integrator::SspRk3),
        muscl(),
    ] {
        let what = format!("{:?} {:?}", options.integrator, options.reconstruction);
        let b = Boundary::new()
            .with(Face::parse("x-", 2).unwrap(), Condition::Absorbing, None)
            .with(Face::parse("x+", 2).unwrap(), Condition::Absorbing, None)
            .with(Face::parse("y-", 2).unwrap(), Condition::Wall, None)
            .with(Face::parse("y+", 2).unwrap(), Condition::Wall, None);
        let mut sim = lattice(Acoustics::new(1.0).unwrap(), d, 32, pulse, options)
            .with_boundary(b)
            .unwrap();
        let m0 = sim.diagnostics().mass;
        sim.advance_to(0.6, |_| {}).unwrap();
        let (m, out) = (sim.diagnostics().mass, sim.boundary_flux().unwrap().mass);
        // Something left, so the test measures a real flux.
        assert!(out[0].abs() > 1e-3, "{out:?}");
        for k in 0..3 {
            let defect = m[k] + out[k] - m0[k];
            assert!(defect.abs() < 1e-15, "{what} component {k}: {defect:e}");
        }
    }
}

#[test]
fn energy_does_not_grow_with_dissipative_conditions() {
    // 1000 steps at the default CFL on lattices; the energy Σ w |u|² never increases (up to
    // 1e-14 relative round-off), and what the faces report as lost is ≥ 0.
    fn check<V: Vector, M: Model<V, P>, const P: usize>(sim: &mut Simulation<V, M, P>, what: &str) {
        let dt = sim.stable_time_step();
        let mut last = sim.diagnostics().energy;
        for step in 0..1000 {
            sim.step(dt).unwrap();
            let e = sim.diagnostics().energy;
            assert!(
                e <= last * (1.0 + 1e-14),
                "{what}: energy grows at step {step}: {last} → {e}"
            );
            last = e;
        }
        let lost = sim.boundary_flux().unwrap().energy;
        assert!(lost >= 0.0, "{what}: {lost}");
    }
    let d = unit_box();
    for c in [
        Condition::Wall,
        Condition::PressureRelease,
        Condition::Absorbing,
    ] {
        let mut sim = lattice(
            Acoustics::new(1.0).unwrap(),
            d,
            24,
            pulse,
            SolverOptions::default(),
        )
        .with_boundary(everywhere(&d, c))
        .unwrap();
        check(&mut sim, c.name());
    }
    for c in [Condition::Pec, Condition::Pmc] {
        let mut sim = lattice(
            MaxwellTe::new(1.0, 1.0).unwrap(),
            d,
            24,
            pulse,
            SolverOptions::default(),
        )
        .with_boundary(everywhere(&d, c))
        .unwrap();
        check(&mut sim, c.name());
    }
    // Elastodynamics: traction free on x, clamped on y.
    let m = Elastodynamics::new(1.0, 2.0, 1.0).unwrap();
    let b = Boundary::new()
        .with(Face::parse("x-", 2).unwrap(), Condition::TractionFree, None)
        .with(Face::parse("x+", 2).unwrap(), Condition::TractionFree, None)
        .with(Face::parse("y-", 2).unwrap(), Condition::Clamped, None)
        .with(Face::parse("y+", 2).unwrap(), Condition::Clamped, None);
    let u0 = |x: DVec2| {
        let p = pulse(x);
        [p[0], p[1], 0.5 * p[0], -p[2], 0.1 * p[0]]
    };
    let mut sim = lattice(m, d, 24, u0, SolverOptions::default())
        .with_boundary(b)
        .unwrap();
    check(&mut sim, "elastodynamics");
}

/// The rigid-box mode `q = cos(πx) cos(πy) cos(ωt)`, `ω = π√2`, `v = −(π/ω) ∇(cos πx cos πy) sin ωt`
/// (from `∂t v = −∇q`, `c = 1`).
fn box_mode(x: DVec2, t: f64) -> [f64; 3] {
    let w = PI * 2f64.sqrt();
    let (cx, cy, sx, sy) = (
        (PI * x.x).cos(),
        (PI * x.y).cos(),
        (PI * x.x).sin(),
        (PI * x.y).sin(),
    );
    let s = (PI / w) * (w * t).sin();
    [cx * cy * (w * t).cos(), s * sx * cy, s * cx * sy]
}

/// Observed orders between successive resolutions.
fn orders(n: &[usize], e: &[f64]) -> Vec<f64> {
    (1..n.len())
        .map(|k| (e[k - 1] / e[k]).ln() / (n[k] as f64 / n[k - 1] as f64).ln())
        .collect()
}

/// L2 errors at T = 0.5 of the rigid-box mode with walls on every face, `n²` lattices.
fn rigid_box_errors(ns: &[usize], options: SolverOptions) -> Vec<f64> {
    ns.iter()
        .map(|&n| {
            let d = unit_box();
            let mut sim = lattice(
                Acoustics::new(1.0).unwrap(),
                d,
                n,
                |x| box_mode(x, 0.0),
                options,
            )
            .with_boundary(everywhere(&d, Condition::Wall))
            .unwrap()
            .with_exact_solution(Box::new(box_mode));
            sim.advance_to(0.5, |_| {}).unwrap();
            sim.diagnostics().l2_error.unwrap()
        })
        .collect()
}

/// `u = sin 2π(x − t)` on [0, 1] with speed 1.
fn advected(x: f64, t: f64) -> [f64; 1] {
    [(TAU * (x - t)).sin()]
}

/// L2 errors at T = 1.5 of 1D advection with inflow data at x = 0 and outflow at x = 1
/// (`bounded`), or on the periodic interval.
fn advection_errors(ns: &[usize], options: SolverOptions, bounded: bool) -> Vec<f64> {
    ns.iter()
        .map(|&n| {
            let d = Domain::<f64>::new(0.0, 1.0, [!bounded; 3]).unwrap();
            let mut sim = lattice(
                Advection::new(1.0).unwrap(),
                d,
                n,
                |x| advected(x, 0.0),
                options,
            );
            if bounded {
                let b = Boundary::new()
                    .with(
                        Face::parse("x-", 1).unwrap(),
                        Condition::Characteristic,
                        Some(Box::new(advected)),
                    )
                    .with(Face::parse("x+", 1).unwrap(), Condition::Outflow, None);
                sim = sim.with_boundary(b).unwrap();
            }
            let mut sim = sim.with_exact_solution(Box::new(advected));
            sim.advance_to(1.5, |_| {}).unwrap();
            sim.diagnostics().l2_error.unwrap()
        })
        .collect()
}

#[test]
fn rigid_box_mode_converges_at_first_order() {
    let ns = [16usize, 32, 64];
    let errors = rigid_box_errors(&ns, SolverOptions::default());
    let p = orders(&ns, &errors);
    assert!(p[1] >= 0.9, "orders {p:?}, errors {errors:?}");
}

#[test]
fn advection_with_inflow_and_outflow_converges_at_first_order() {
    // The periodic problem at the same resolutions, for comparison: the faces must not add an
    // error of lower order (measured: bounded 0.84, 0.92; periodic 0.75, 0.87).
    let ns = [32usize, 64, 128];
    let errors = advection_errors(&ns, SolverOptions::default(), true);
    let periodic = advection_errors(&ns, SolverOptions::default(), false);
    let (p, q) = (orders(&ns, &errors), orders(&ns, &periodic));
    assert!(p[1] >= 0.9, "orders {p:?}, errors {errors:?}");
    assert!(p[1] >= q[1] - 0.05, "bounded {p:?}, periodic {q:?}");
}

#[test]
fn bad_boundaries_are_errors_that_name_the_face() {
    let d = Domain::new(DVec2::ZERO, DVec2::ONE, [false, true, true]).unwrap();
    let sim = || {
        lattice(
            Acoustics::new(1.0).unwrap(),
            d,
            16,
            pulse,
            SolverOptions::default(),
        )
    };
    let x_minus = Face::parse("x-", 2).unwrap();
    let x_plus = Face::parse("x+", 2).unwrap();
    let message = |b: Boundary<DVec2, 3>| match sim().with_boundary(b) {
        Err(SolverError::BadOption { option, message }) => {
            assert_eq!(option, "boundary");
            message
        }
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("accepted"),
    };
    let m = message(Boundary::new().with(x_minus, Condition::Wall, None));
    assert!(m.contains("'x+' has no condition"), "{m}");
    let m = message(
        Boundary::new()
            .with(x_minus, Condition::Wall, None)
            .with(x_plus, Condition::Wall, None)
            .with(Face::parse("y-", 2).unwrap(), Condition::Wall, None),
    );
    assert!(m.contains("'y-' is on a periodic axis"), "{m}");
    let m = message(
        Boundary::new()
            .with(x_minus, Condition::Characteristic, None)
            .with(x_plus, Condition::Wall, None),
    );
    assert!(m.contains("'x-'") && m.contains("needs data"), "{m}");
    let m = message(
        Boundary::new()
            .with(x_minus, Condition::Wall, Some(Box::new(|_, _| [0.0; 3])))
            .with(x_plus, Condition::Wall, None),
    );
    assert!(m.contains("takes no data"), "{m}");
    let m = message(Boundary::new().with(x_minus, Condition::Pec, None).with(
        x_plus,
        Condition::Wall,
        None,
    ));
    assert!(
        m.contains("model 'acoustics' has no condition 'pec'"),
        "{m}"
    );
    let m = message(Boundary::new().with(x_minus, Condition::Wall, None).with(
        x_minus,
        Condition::Wall,
        None,
    ));
    assert!(m.contains("two conditions"), "{m}");
}

#[test]
fn a_pulse_leaves_through_absorbing_faces_at_normal_incidence() {
    // A planar Gaussian pulse moving along x (the +c eigenvector (1, 1, 0)/√2) in a box periodic
    // in y with absorbing faces on x: once it has left, less than 1e-3 of its energy remains
    // (the first-order absorbing condition is exact at normal incidence; 6.5e-6 remains here).
    let d = Domain::new(DVec2::ZERO, DVec2::ONE, [false, true, true]).unwrap();
    let u0 = |x: DVec2| {
        let g = (-(x.x - 0.5).powi(2) / (2.0 * 0.05f64.powi(2))).exp();
        [g, g, 0.0]
    };
    let b = Boundary::new()
        .with(Face::parse("x-", 2).unwrap(), Condition::Absorbing, None)
        .with(Face::parse("x+", 2).unwrap(), Condition::Absorbing, None);
    let mut sim = lattice(
        Acoustics::new(1.0).unwrap(),
        d,
        48,
        u0,
        SolverOptions::default(),
    )
    .with_boundary(b)
    .unwrap();
    let e0 = sim.diagnostics().energy;
    sim.advance_to(1.0, |_| {}).unwrap();
    let left = sim.diagnostics().energy / e0;
    eprintln!("energy left {left:e}");
    assert!(left < 1e-3, "{left:e} of the energy stays");
    let out = sim.boundary_flux().unwrap().energy / e0;
    assert!(out > 0.1 && out <= 1.0, "reported outflow {out}");
}

/// MUSCL (SSP-RK3, MC limiter, unbounded as in the periodic second-order studies).
fn muscl() -> SolverOptions {
    SolverOptions {
        integrator: Integrator::SspRk3,
        reconstruction: rsph_solver::Reconstruction::Muscl {
            limiter: rsph_solver::Limiter::Mc,
            bounded: false,
        },
        ..SolverOptions::default()
    }
}

/// With MUSCL the mirror images of the reflecting faces and of the faces with data are
/// neighbours of their own (`docs/theory.md` §12): on a lattice the rigid box is the periodic
/// problem of the doubled box, and the scheme keeps its second order (measured: rigid box 2.06,
/// 2.17 over 16–64²; advection with inflow and outflow 2.0 over 32–128, as on the periodic
/// interval).
#[test]
fn muscl_in_bounded_boxes_is_second_order() {
    let ns = [16usize, 32, 64];
    let errors = rigid_box_errors(&ns, muscl());
    let p = orders(&ns, &errors);
    let ns1 = [32usize, 64, 128];
    let bounded = advection_errors(&ns1, muscl(), true);
    let periodic = advection_errors(&ns1, muscl(), false);
    let (q, q0) = (orders(&ns1, &bounded), orders(&ns1, &periodic));
    eprintln!("rigid box {p:?}, advection {q:?} (periodic {q0:?})");
    assert!(
        p[1] >= 1.8 && q[1] >= 1.8,
        "rigid box {p:?} ({errors:?}), advection {q:?} ({bounded:?})"
    );
    assert!(q[1] >= q0[1] - 0.1, "bounded {q:?}, periodic {q0:?}");
}

#[test]
fn muscl_keeps_free_stream_and_lets_no_pressure_through_walls() {
    // The properties of the first-order boundary with the images as neighbours: free stream
    // to round-off (free_stream_drifts), no pressure through walls (and mass accounting in
    // mass_is_accounted_to_round_off).
    let (data, walls) = free_stream_drifts(Distribution::Lattice, muscl());
    assert!(data < 1e-12, "free stream drifts by {data:e}");
    assert!(walls < 1e-12, "rest state drifts by {walls:e}");
    let d = unit_box();

    // Walls everywhere: nothing leaves in the pressure component (the images' pairs cancel
    // those of their sources), mass is constant to round-off.
    let mut sim = lattice(Acoustics::new(1.0).unwrap(), d, 32, pulse, muscl())
        .with_boundary(everywhere(&d, Condition::Wall))
        .unwrap();
    let m0 = sim.diagnostics().mass[0];
    sim.advance_to(0.6, |_| {}).unwrap();
    let (m, out) = (
        sim.diagnostics().mass[0],
        sim.boundary_flux().unwrap().mass[0],
    );
    assert!(
        out.abs() < 1e-15 && (m - m0).abs() < 1e-15,
        "{m0} → {m}, out {out:e}"
    );
}

/// `|R|` of the absorbing face `x = 1` for the plane wave `q = cos(k·x − ωt)`, `v = k̂ q`
/// meeting it at incidence `θ`, on `[0, 1] × [0, 1/4]` periodic in `y` with `n × n/4`
/// particles and MUSCL: the incident wave fills the box at `t = 0` and enters through `x = 0`
/// as characteristic data; at `T = 1.1/cos θ` the front reflected at `t = 0` has passed the
/// window `x ∈ [0.4, 0.9]` and the front re-reflected at `x = 0` has not reached it, so the
/// field there is `A₊ e^{iφ₊} (1, k̂) + A₋ e^{iφ₋} (1, k̂')`, `φ± = ±k_x x + k_y y − ωt`, `k̂'` the
/// mirrored direction; the least-squares amplitudes from `q` and `v_x` give
/// `|R| = |A₋|/|A₊|`. `k_y = 8π` (one wave per period), `k = (16π, 0)` at normal incidence.
fn reflection(theta: f64, n: usize) -> f64 {
    let ky = if theta == 0.0 { 0.0 } else { 8.0 * PI };
    let kx = if theta == 0.0 {
        16.0 * PI
    } else {
        ky / theta.tan()
    };
    let k = DVec2::new(kx, ky);
    let (w, dir) = (k.length(), k.normalize());
    let wave = move |x: DVec2, t: f64| {
        let q = (k.dot(x) - w * t).cos();
        [q, q * dir.x, q * dir.y]
    };
    let d = Domain::new(DVec2::ZERO, DVec2::new(1.0, 0.25), [false, true, true]).unwrap();
    let set = Distribution::Lattice.generate(&d, &[n, n / 4]).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
    let b = Boundary::new()
        .with(
            Face::parse("x-", 2).unwrap(),
            Condition::Characteristic,
            Some(Box::new(wave)),
        )
        .with(Face::parse("x+", 2).unwrap(), Condition::Absorbing, None);
    let mut sim = Simulation::new(
        Acoustics::new(1.0).unwrap(),
        d,
        kernel,
        set,
        |x| wave(x, 0.0),
        muscl(),
    )
    .unwrap()
    .with_boundary(b)
    .unwrap();
    let t = 1.1 / theta.cos();
    sim.advance_to(t, |_| {}).unwrap();
    // Normal equations of the four amplitudes over the window, from the pressure and the
    // normal velocity (`v_x = ± cos θ q` for the two waves: at normal incidence a snapshot of
    // `q` alone cannot tell them apart).
    let (mut m, mut r) = ([[0.0f64; 4]; 4], [0.0f64; 4]);
    let c = theta.cos();
    for (x, u) in sim.positions().iter().zip(sim.states()) {
        if !(0.4..=0.9).contains(&x.x) {
            continue;
        }
        let (p, q) = (kx * x.x + ky * x.y - w * t, -kx * x.x + ky * x.y - w * t);
        let rows = [
            ([p.cos(), p.sin(), q.cos(), q.sin()], u[0]),
            ([c * p.cos(), c * p.sin(), -c * q.cos(), -c * q.sin()], u[1]),
        ];
        for (f, v) in rows {
            for a in 0..4 {
                r[a] += f[a] * v;
                for b in 0..4 {
                    m[a][b] += f[a] * f[b];
                }
            }
        }
    }
    let z = solve4(m, r);
    z[2].hypot(z[3]) / z[0].hypot(z[1])
}

/// `m z = r` by Gaussian elimination with partial pivoting.
fn solve4(mut m: [[f64; 4]; 4], mut r: [f64; 4]) -> [f64; 4] {
    for c in 0..4 {
        let p = (c..4)
            .max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))
            .unwrap();
        m.swap(c, p);
        r.swap(c, p);
        for row in c + 1..4 {
            let f = m[row][c] / m[c][c];
            for col in c..4 {
                m[row][col] -= f * m[c][col];
            }
            r[row] -= f * r[c];
        }
    }
    let mut z = [0.0; 4];
    for c in (0..4).rev() {
        z[c] = (r[c] - (c + 1..4).map(|k| m[c][k] * z[k]).sum::<f64>()) / m[c][c];
    }
    z
}

#[test]
fn absorbing_faces_reflect_as_the_first_order_condition_does() {
    // |R(θ)| = (1 − cos θ)/(1 + cos θ): 0, 0.0718, 0.1716, 1/3 at 0°, 30°, 45°, 60°; within
    // 0.02 at 128 particles per unit length (λ/h = 16 at 30°, 28 at 60°; measured 0.0014,
    // 0.0648, 0.1650, 0.3336; at 100: 0.0032, 0.0595, 0.1577, 0.3256; at 160: 0.0009, 0.0685,
    // 0.1684, 0.3367).
    for degrees in [0.0f64, 30.0, 45.0, 60.0] {
        let theta = degrees.to_radians();
        let expected = (1.0 - theta.cos()) / (1.0 + theta.cos());
        let r = reflection(theta, 128);
        eprintln!("θ = {degrees}°: |R| = {r:.4}, expected {expected:.4}");
        assert!(
            (r - expected).abs() < 0.02,
            "θ = {degrees}°: {r} vs {expected}"
        );
    }
}
