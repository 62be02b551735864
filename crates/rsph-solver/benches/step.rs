//! One step of 2D acoustics on a 1000 × 1000 jittered lattice (±0.2h), Wendland C2, ε = 1.5h
//! (about 27 neighbours): explicit Euler and SSP-RK3 with the paper's scheme, and SSP-RK3 with
//! the MUSCL reconstruction (docs/theory.md §10) for each limiter:
//! `cargo bench -p rsph-solver --bench step`.
//! `cargo xtask bench` runs the same case end to end and reports throughput and memory.

use criterion::{Criterion, criterion_group, criterion_main};
use rsph_geometry::{DVec2, Distribution, Domain};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::Acoustics;
use rsph_solver::{Integrator, Limiter, Reconstruction, Simulation, SolverOptions};
use std::f64::consts::TAU;

fn step(c: &mut Criterion) {
    let domain = Domain::<DVec2>::unit_periodic();
    let set = Distribution::Jittered {
        amplitude: 0.2,
        seed: 1,
    }
    .generate(&domain, &[1000, 1000])
    .unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
    let mut group = c.benchmark_group("step_acoustics_2d_1e6");
    group.sample_size(10);
    let muscl = |limiter| Reconstruction::Muscl {
        limiter,
        bounded: true,
    };
    for (name, integrator, reconstruction) in [
        ("euler", Integrator::Euler, Reconstruction::Constant),
        ("ssp-rk3", Integrator::SspRk3, Reconstruction::Constant),
        (
            "ssp-rk3-muscl-unlimited",
            Integrator::SspRk3,
            muscl(Limiter::Unlimited),
        ),
        (
            "ssp-rk3-muscl-minmod",
            Integrator::SspRk3,
            muscl(Limiter::Minmod),
        ),
        (
            "ssp-rk3-muscl-van-leer",
            Integrator::SspRk3,
            muscl(Limiter::VanLeer),
        ),
        ("ssp-rk3-muscl-mc", Integrator::SspRk3, muscl(Limiter::Mc)),
    ] {
        let options = SolverOptions {
            integrator,
            reconstruction,
            ..SolverOptions::default()
        };
        let mut sim = Simulation::new(
            Acoustics::new(1.0).unwrap(),
            domain,
            kernel,
            set.clone(),
            |x: DVec2| {
                let s = (TAU * (x.x + 2.0 * x.y)).sin();
                [s, s / 5f64.sqrt(), 2.0 * s / 5f64.sqrt()]
            },
            options,
        )
        .unwrap();
        let dt = sim.stable_time_step();
        group.bench_function(name, |b| b.iter(|| sim.step(dt).unwrap()));
    }
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
