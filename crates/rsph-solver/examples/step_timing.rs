//! Time per step of 2D acoustics on a jittered lattice (single run, no criterion):
//! `cargo run --release -p rsph-solver --example step_timing -- 500 10` (explicit Euler), or
//! `-- 500 10 van-leer` (SSP-RK3 with the bounded MUSCL reconstruction and that limiter, or
//! `none` for SSP-RK3 with the paper's scheme).
use rsph_geometry::{DVec2, Distribution, Domain};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::Acoustics;
use rsph_solver::{Integrator, Reconstruction, Simulation, SolverOptions};
use std::f64::consts::TAU;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let number = |k: usize, default| {
        args.get(k).map_or(default, |a| {
            a.parse()
                .expect("a number of particles per side, then of steps")
        })
    };
    let (n, steps) = (number(0, 500), number(1, 10));
    let options = match args.get(2).map(String::as_str) {
        None => SolverOptions::default(),
        Some(name) => SolverOptions {
            integrator: Integrator::SspRk3,
            reconstruction: match name {
                "none" => Reconstruction::Constant,
                limiter => Reconstruction::Muscl {
                    limiter: limiter.parse().expect("a limiter name"),
                    bounded: true,
                },
            },
            ..SolverOptions::default()
        },
    };
    let domain = Domain::<DVec2>::unit_periodic();
    let set = Distribution::Jittered {
        amplitude: 0.2,
        seed: 1,
    }
    .generate(&domain, &[n, n])
    .expect("set");
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).expect("kernel");
    let u0 = |x: DVec2| {
        let s = (TAU * (x.x + 2.0 * x.y)).sin();
        [s, s / 5f64.sqrt(), 2.0 * s / 5f64.sqrt()]
    };
    let mut sim = Simulation::new(
        Acoustics::new(1.0).expect("c0"),
        domain,
        kernel,
        set,
        u0,
        options,
    )
    .expect("setup");
    let dt = sim.stable_time_step();
    let t = std::time::Instant::now();
    for _ in 0..steps {
        sim.step(dt).expect("step");
    }
    let per = t.elapsed().as_secs_f64() / steps as f64;
    println!(
        "{:.4} s per step, {:.3e} particle-steps/s, {:.0} B/particle",
        per,
        (n * n) as f64 / per,
        sim.memory_bytes() as f64 / (n * n) as f64
    );
}
