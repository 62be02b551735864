//! Time per step of 2D acoustics on a jittered lattice (single run, no criterion):
//! `cargo bench -p rsph-solver --bench step_timing -- 500 10` (explicit Euler), or
//! `-- 500 10 van-leer` (SSP-RK3 with the bounded MUSCL reconstruction and that limiter, or
//! `none` for SSP-RK3 with the paper's scheme), or `-- 1000 10 ratio`: the cost of one SSP-RK3
//! step with each MUSCL limiter relative to the first-order step, the schemes' steps
//! interleaved round by round in one process so that the machine's drifts affect all alike.
use rsph_geometry::{DVec2, Distribution, Domain};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::Acoustics;
use rsph_solver::{Integrator, Limiter, Reconstruction, Simulation, SolverOptions};
use std::f64::consts::TAU;

fn main() {
    // `cargo bench` appends `--bench`.
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let number = |k: usize, default| {
        args.get(k).map_or(default, |a| {
            a.parse()
                .expect("a number of particles per side, then of steps")
        })
    };
    let (n, steps) = (number(0, 500), number(1, 10));
    if args.get(2).map(String::as_str) == Some("ratio") {
        return ratio(n, steps);
    }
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
    let mut sim = setup(n, options);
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

/// Interleaved timing of the first-order SSP-RK3 step and the bounded MUSCL step of every
/// limiter: per scheme the median and the minimum over `rounds` steps, and their ratios to the
/// first-order step's.
fn ratio(n: usize, rounds: usize) {
    let schemes: Vec<(&str, Reconstruction)> =
        std::iter::once(("first order", Reconstruction::Constant))
            .chain(
                [
                    Limiter::Unlimited,
                    Limiter::Minmod,
                    Limiter::VanLeer,
                    Limiter::Mc,
                ]
                .into_iter()
                .map(|limiter| {
                    (
                        limiter.name(),
                        Reconstruction::Muscl {
                            limiter,
                            bounded: true,
                        },
                    )
                }),
            )
            .collect();
    let mut sims: Vec<_> = schemes
        .iter()
        .map(|&(_, reconstruction)| {
            let sim = setup(
                n,
                SolverOptions {
                    integrator: Integrator::SspRk3,
                    reconstruction,
                    ..SolverOptions::default()
                },
            );
            let dt = sim.stable_time_step();
            (sim, dt)
        })
        .collect();
    // One untimed step each: first touch of the buffers.
    for (sim, dt) in &mut sims {
        sim.step(*dt).expect("step");
    }
    let mut times = vec![Vec::with_capacity(rounds); sims.len()];
    for _ in 0..rounds {
        for ((sim, dt), t) in sims.iter_mut().zip(&mut times) {
            let start = std::time::Instant::now();
            sim.step(*dt).expect("step");
            t.push(start.elapsed().as_secs_f64());
        }
    }
    let stats: Vec<(f64, f64)> = times
        .iter_mut()
        .map(|t| {
            t.sort_by(f64::total_cmp);
            (t[t.len() / 2], t[0])
        })
        .collect();
    println!("{n}² particles, {rounds} interleaved SSP-RK3 steps per scheme");
    for ((name, _), &(median, min)) in schemes.iter().zip(&stats) {
        println!(
            "{name:>12}: median {median:.4} s (×{:.2}), min {min:.4} s (×{:.2})",
            median / stats[0].0,
            min / stats[0].1
        );
    }
}

fn setup(n: usize, options: SolverOptions) -> Simulation<DVec2, Acoustics, 3> {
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
    Simulation::new(
        Acoustics::new(1.0).expect("c0"),
        domain,
        kernel,
        set,
        u0,
        options,
    )
    .expect("setup")
}
