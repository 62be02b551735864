//! Time per explicit Euler step of 2D acoustics on a jittered lattice (single run, no criterion):
//! `cargo run --release -p rsph-solver --example step_timing -- 500 10`.
use rsph_geometry::{DVec2, Distribution, Domain};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::Acoustics;
use rsph_solver::{Simulation, SolverOptions};
use std::f64::consts::TAU;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("a number"))
        .collect();
    let (n, steps) = (
        args.first().copied().unwrap_or(500),
        args.get(1).copied().unwrap_or(10),
    );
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
        SolverOptions::default(),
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
