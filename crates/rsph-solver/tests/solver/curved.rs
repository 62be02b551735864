//! Regions with curved boundaries (docs/theory.md §13) against independent expectations: a
//! constant state with itself as data stays constant, mass is accounted for through the
//! curves, the energy does not grow with walls, the rigid disk's standing mode (a Bessel
//! function computed here from its series) converges, and bad conditions are refused.

use rsph_geometry::{DVec2, Distribution, Domain, ParticleSet, Region, Role, Shape, TaggedShape};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::{Acoustics, Condition};
use rsph_operators::voronoi_volumes_in;
use rsph_solver::{
    Boundary, CorrectionOptions, CorrectionSolver, Integrator, Limiter, PairCorrection,
    Reconstruction, Simulation, SolverOptions,
};

type Sim = Simulation<DVec2, Acoustics, 3>;

/// The periodic box [−1, 1]² with a disk of radius `a` kept (`Role::Inside`) or removed.
pub(crate) fn disk_region(role: Role, a: f64) -> Region<DVec2> {
    let domain = Domain::new(DVec2::splat(-1.0), DVec2::splat(2.0), [true; 3]).unwrap();
    Region::new(
        domain,
        vec![TaggedShape {
            shape: Shape::Disk {
                center: [0.0, 0.0],
                radius: a,
            },
            role,
            tag: "wall".into(),
        }],
    )
    .unwrap()
}

/// `dist` on an `n²` grid of the box, clipped to the region 0.25 h from its boundary, with
/// the clipped Voronoi volumes; the kernel ε = η h.
fn filled(
    region: &Region<DVec2>,
    dist: Distribution,
    n: usize,
    eta: f64,
) -> (ParticleSet<DVec2>, Kernel) {
    let set = dist.generate(region.domain(), &[n, n]).unwrap();
    let h = set.spacing();
    let set = region.clip(set, 0.25 * h).unwrap();
    let w = voronoi_volumes_in(region, set.positions()).unwrap();
    let set = ParticleSet::new(set.positions().to_vec(), w).unwrap();
    (
        set,
        Kernel::new(KernelKind::WendlandC2, 2, eta * h).unwrap(),
    )
}

fn run(
    region: &Region<DVec2>,
    dist: Distribution,
    n: usize,
    u0: impl Fn(DVec2) -> [f64; 3] + Sync,
    options: SolverOptions,
    condition: Condition,
    data: Option<rsph_solver::BoundaryData<DVec2, 3>>,
) -> Sim {
    let (set, kernel) = filled(region, dist, n, 1.5);
    Simulation::new(
        Acoustics::new(1.0).unwrap(),
        *region.domain(),
        kernel,
        set,
        u0,
        options,
    )
    .unwrap()
    .with_boundary(
        Boundary::new()
            .in_region(region.clone())
            .with_tag("wall", condition, data),
    )
    .unwrap()
}

fn consistent(base: SolverOptions) -> SolverOptions {
    SolverOptions {
        pair_correction: PairCorrection::Consistent(CorrectionOptions {
            solver: CorrectionSolver::TwoLevel {
                tolerance: 1e-12,
                max_iterations: 2000,
            },
            ..CorrectionOptions::default()
        }),
        ..base
    }
}

fn muscl() -> SolverOptions {
    SolverOptions {
        integrator: Integrator::SspRk3,
        reconstruction: Reconstruction::Muscl {
            limiter: Limiter::Mc,
            bounded: false,
        },
        ..SolverOptions::default()
    }
}

/// `max_i |u_i − c|` after 100 steps from the constant state `c` with `c` as data.
fn drift(region: &Region<DVec2>, dist: Distribution, options: SolverOptions) -> f64 {
    let c = [1.0, 0.5, -0.25];
    let mut sim = run(
        region,
        dist,
        24,
        |_| c,
        options,
        Condition::Characteristic,
        Some(Box::new(move |_, _| c)),
    );
    let dt = sim.stable_time_step();
    for _ in 0..100 {
        sim.step(dt).unwrap();
    }
    sim.states()
        .iter()
        .flat_map(|u| (0..3).map(move |k| (u[k] - c[k]).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn free_stream_is_exact_in_a_disk_of_random_points_with_the_consistent_coefficients() {
    // The constraints with the boundary's terms make the scheme exact for constants on any set
    // (docs/theory.md §13): the drift is the solver's residual (1e-12 relative to Σ_j |C_ij|,
    // times Δt Σ_j |C_ij| / w_i ≈ 1 per step: ≲ 1e-10 over 100 steps). With the paper's
    // vectors the same set drifts by O(1).
    let jittered = Distribution::Jittered {
        amplitude: 0.3,
        seed: 2,
    };
    let random = Distribution::Random { seed: 8 };
    for role in [Role::Inside, Role::Outside] {
        let region = disk_region(role, if role == Role::Inside { 0.8 } else { 0.4 });
        let paper = drift(&region, jittered, SolverOptions::default());
        assert!(
            paper > 1e-2,
            "{role:?}: the paper's vectors drift by only {paper:e}"
        );
        for dist in [jittered, random] {
            for base in [SolverOptions::default(), muscl()] {
                let d = drift(&region, dist, consistent(base));
                assert!(
                    d < 1e-9,
                    "{role:?} {dist:?} {:?}: drift {d:e}",
                    base.reconstruction
                );
            }
        }
    }
}

/// A smooth pulse inside the disk of radius 0.8.
fn pulse(x: DVec2) -> [f64; 3] {
    let g = (-(x - DVec2::new(0.3, 0.1)).length_squared() / 0.05).exp();
    [g, 0.3 * g, -0.2 * g]
}

#[test]
fn mass_is_accounted_and_walls_keep_the_energy_from_growing() {
    // Σ w u(t) + (what left through the curve) = Σ w u(0) to round-off (|Σ w u| ≈ 0.15); with
    // an absorbing curve something leaves; with a rigid wall the pressure's mass stays and the
    // energy of the paper's scheme does not grow (lattice, default CFL). MUSCL's reconstructed
    // brackets are not dissipative step by step (as its pairs are not): its energy may rise by
    // round-off-sized amounts and is bounded here by 1e-3 of the initial one (measured 1e-4).
    let region = disk_region(Role::Inside, 0.8);
    for options in [SolverOptions::default(), muscl()] {
        for condition in [Condition::Absorbing, Condition::Wall] {
            let what = format!("{condition} {:?}", options.reconstruction);
            let mut sim = run(
                &region,
                Distribution::Lattice,
                40,
                pulse,
                options,
                condition,
                None,
            );
            let m0 = sim.diagnostics().mass;
            let mut energy = sim.diagnostics().energy;
            let e0 = energy;
            let dt = sim.stable_time_step();
            for _ in 0..150 {
                sim.step(dt).unwrap();
                let e = sim.diagnostics().energy;
                if condition == Condition::Wall
                    && options.reconstruction == Reconstruction::Constant
                {
                    assert!(
                        e <= energy * (1.0 + 1e-13),
                        "{what}: energy grew from {energy} to {e}"
                    );
                }
                assert!(
                    e <= e0 * (1.0 + 1e-3),
                    "{what}: energy grew from {e0} to {e}"
                );
                energy = e;
            }
            let (m, out) = (sim.diagnostics().mass, sim.boundary_flux().unwrap().mass);
            for k in 0..3 {
                assert!(
                    (m[k] + out[k] - m0[k]).abs() < 1e-14,
                    "{what} component {k}"
                );
            }
            if condition == Condition::Absorbing {
                assert!(out[0].abs() > 1e-3, "{what}: nothing left ({out:?})");
            } else {
                assert!(
                    out[0].abs() < 1e-14,
                    "{what}: pressure went through the wall"
                );
            }
        }
    }
}

/// `J_n(x)` from its power series `Σ_k (−1)^k (x/2)^{2k+n} / (k! (k+n)!)` (enough terms for
/// `x ≤ 10` to reach double precision).
fn bessel_j(n: u32, x: f64) -> f64 {
    let mut term = (0.5 * x).powi(n as i32) / (1..=n).map(f64::from).product::<f64>();
    let mut sum = term;
    for k in 1..60 {
        term *= -(0.25 * x * x) / (f64::from(k) * f64::from(k + n));
        sum += term;
    }
    sum
}

/// The first zero of `J_1`: `J_0'(ka) = 0` for the rigid disk's m = 0 mode.
const J1_ZERO: f64 = 3.831_705_970_207_512;

/// The L2 error at t = 0.25 of the rigid disk's m = 0 mode, radius 0.8, on a lattice of `n²`
/// over the box: `q = J_0(kr) cos ωt`, `v = J_1(kr) sin ωt r̂`, `ω = k`.
fn disk_mode_error(n: usize, options: SolverOptions) -> f64 {
    let a = 0.8;
    let k = J1_ZERO / a;
    let exact = move |x: DVec2, t: f64| {
        let r = x.length();
        let q = bessel_j(0, k * r) * (k * t).cos();
        let v = bessel_j(1, k * r) * (k * t).sin();
        let e = if r > 0.0 { x / r } else { DVec2::ZERO };
        [q, v * e.x, v * e.y]
    };
    let region = disk_region(Role::Inside, a);
    let mut sim = run(
        &region,
        Distribution::Lattice,
        n,
        |x| exact(x, 0.0),
        options,
        Condition::Wall,
        None,
    )
    .with_exact_solution(Box::new(exact));
    sim.advance_to(0.25, |_| {}).unwrap();
    sim.diagnostics().l2_error.unwrap()
}

#[test]
fn the_rigid_disk_mode_converges() {
    // The series is checked against tabulated values first (Abramowitz & Stegun, Table 9.1):
    // J_0(1) = 0.7651976866, J_1(1) = 0.4400505857, and J_1 vanishes at its first zero.
    assert!((bessel_j(0, 1.0) - 0.765_197_686_6).abs() < 1e-10);
    assert!((bessel_j(1, 1.0) - 0.440_050_585_7).abs() < 1e-10);
    assert!(bessel_j(1, J1_ZERO).abs() < 1e-14);
    // Lattice clipped to the disk (measured L2 at 32², 64², 128²): the paper's vectors
    // 0.132, 0.080, 0.048 (order 0.73: the discrete divergence theorem holds only to O(1) at
    // fixed η on a curve, docs/theory.md §13); MUSCL with the consistent coefficients 0.025,
    // 0.0089, 0.0028 (order 1.5, 1.7). The bound on the paper's order leaves 0.1 of margin.
    let (e32, e64) = (
        disk_mode_error(32, SolverOptions::default()),
        disk_mode_error(64, SolverOptions::default()),
    );
    let order = (e32 / e64).log2();
    let m64 = disk_mode_error(64, consistent(muscl()));
    eprintln!("paper {e32:e} {e64:e} (order {order:.2}); MUSCL consistent {m64:e}");
    assert!(order > 0.63, "order {order} ({e32:e}, {e64:e})");
    assert!(m64 < 0.2 * e64, "MUSCL consistent {m64:e} against {e64:e}");
}

#[test]
fn conditions_must_match_the_tags_of_the_region() {
    let region = disk_region(Role::Inside, 0.8);
    let (set, kernel) = filled(&region, Distribution::Lattice, 16, 1.5);
    let new = |set: ParticleSet<DVec2>| {
        Simulation::new(
            Acoustics::new(1.0).unwrap(),
            *region.domain(),
            kernel,
            set,
            |_| [0.0; 3],
            SolverOptions::default(),
        )
        .unwrap()
    };
    let err = |b: Boundary<DVec2, 3>, set: ParticleSet<DVec2>| match new(set).with_boundary(b) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    let in_region = || Boundary::new().in_region(region.clone());
    let e = err(in_region(), set.clone());
    assert!(e.contains("tag 'wall' has no condition"), "{e}");
    let e = err(
        in_region()
            .with_tag("wall", Condition::Wall, None)
            .with_tag("door", Condition::Wall, None),
        set.clone(),
    );
    assert!(
        e.contains("no shape has the tag 'door'") && e.contains("wall"),
        "{e}"
    );
    let e = err(
        in_region().with_tag("wall", Condition::Characteristic, None),
        set.clone(),
    );
    assert!(e.contains("tag 'wall'") && e.contains("needs data"), "{e}");
    // A particle outside the region.
    let mut x = set.positions().to_vec();
    x[3] = DVec2::new(0.85, 0.0);
    let outside = ParticleSet::new(x, set.volumes().to_vec()).unwrap();
    let e = err(in_region().with_tag("wall", Condition::Wall, None), outside);
    assert!(
        e.contains("particle 3") && e.contains("outside the region"),
        "{e}"
    );
}

#[test]
fn free_stream_is_exact_around_a_ball_and_an_stl_like_mesh_in_3d() {
    // The 3D counterpart of the disk test: a periodic cube with a removed ball and a removed
    // polyhedral sphere (triangles, as read from a surface file), one `wall` tag on both, the
    // sampled Voronoi volumes; the constant state with itself as data stays constant with the
    // consistent coefficients (same bound as in 2D), and drifts by O(1e-2) or more with the
    // paper's boundary vectors.
    use rsph_geometry::{DVec3, Mesh};
    use rsph_operators::sampled_voronoi_volumes_in;
    use std::sync::Arc;
    let domain = Domain::new(DVec3::splat(-1.0), DVec3::splat(2.0), [true; 3]).unwrap();
    let region = Region::new(
        domain,
        vec![
            TaggedShape {
                shape: Shape::Ball {
                    center: [0.45, 0.0, 0.05],
                    radius: 0.35,
                },
                role: Role::Outside,
                tag: "wall".into(),
            },
            TaggedShape {
                shape: Shape::Solid {
                    mesh: Arc::new(Mesh::sphere([-0.45, 0.1, 0.0], 0.3, 2).unwrap()),
                },
                role: Role::Outside,
                tag: "wall".into(),
            },
        ],
    )
    .unwrap();
    let c = [1.0, 0.5, -0.25, 0.125];
    let drift = |dist: Distribution, options: SolverOptions| {
        let set = dist.generate(&domain, &[12, 12, 12]).unwrap();
        let h = set.spacing();
        let set = region.clip(set, 0.25 * h).unwrap();
        let w = sampled_voronoi_volumes_in(&region, set.positions(), h, 4).unwrap();
        let set = ParticleSet::new(set.positions().to_vec(), w).unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, 3, 1.5 * h).unwrap();
        let mut sim: Simulation<DVec3, Acoustics, 4> = Simulation::new(
            Acoustics::new(1.0).unwrap(),
            domain,
            kernel,
            set,
            |_| c,
            options,
        )
        .unwrap()
        .with_boundary(Boundary::new().in_region(region.clone()).with_tag(
            "wall",
            Condition::Characteristic,
            Some(Box::new(move |_, _| c)),
        ))
        .unwrap();
        let dt = sim.stable_time_step();
        for _ in 0..50 {
            sim.step(dt).unwrap();
        }
        sim.states()
            .iter()
            .flat_map(|u| (0..4).map(move |k| (u[k] - c[k]).abs()))
            .fold(0.0, f64::max)
    };
    let jittered = Distribution::Jittered {
        amplitude: 0.3,
        seed: 2,
    };
    let paper = drift(jittered, SolverOptions::default());
    assert!(paper > 1e-2, "the paper's vectors drift by only {paper:e}");
    for dist in [jittered, Distribution::Random { seed: 8 }] {
        for base in [SolverOptions::default(), muscl()] {
            let d = drift(dist, consistent(base));
            eprintln!(
                "{dist:?} {:?}: drift {d:e} (paper {paper:e})",
                base.reconstruction
            );
            assert!(d < 1e-9, "{dist:?} {:?}: drift {d:e}", base.reconstruction);
        }
    }
}
