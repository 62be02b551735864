//! Measures the largest stable CFL number of the scheme on lattices and disordered sets (the
//! step is `CFL · min Δx_i / max ρ(M_ij)`, docs/theory.md §7, probed beyond 1):
//! 2D acoustics (plane wave, wave vector 2π(1, 2)) on 48² particles, Wendland C2, ε = 1.5h,
//! explicit Euler and SSP-RK3, 4000 steps per run (1000 with `--muscl`). A run counts as stable
//! when the energy `Σ w |u|²` stays finite and ends below its initial value; the cells give the
//! largest and the final ratio `E/E(0)` (on disordered sets the energy may rise for a while before it decays,
//! docs/theory.md §8).
//!
//! `cargo bench -p rsph-solver --bench cfl_scan [-- --muscl]`; with `--muscl` the
//! scan covers the MUSCL reconstruction (docs/theory.md §10) with SSP-RK2 and SSP-RK3 instead.

use rsph_geometry::{DVec2, Distribution, Domain};
use rsph_kernels::{Kernel, KernelKind};
use rsph_models::Acoustics;
use rsph_solver::{Integrator, Limiter, Reconstruction, Simulation, SolverOptions};
use std::f64::consts::TAU;

fn main() {
    let sets = [
        ("lattice", Distribution::Lattice),
        (
            "jittered-0.2",
            Distribution::Jittered {
                amplitude: 0.2,
                seed: 1,
            },
        ),
        (
            "jittered-0.4",
            Distribution::Jittered {
                amplitude: 0.4,
                seed: 1,
            },
        ),
        ("random", Distribution::Random { seed: 1 }),
    ];
    let cfls = [0.5, 0.8, 1.0, 1.2, 1.5, 2.0];
    let muscl = std::env::args().any(|a| a == "--muscl");
    // MUSCL steps cost 2–4 times more: 1000 steps, enough for an unstable mode to show.
    let steps = if muscl { 1000 } else { 4000 };
    let vl = Reconstruction::Muscl {
        limiter: Limiter::VanLeer,
        bounded: true,
    };
    let unlimited = Reconstruction::Muscl {
        limiter: Limiter::Unlimited,
        bounded: false,
    };
    let schemes: Vec<(Integrator, Reconstruction, &str)> = if muscl {
        vec![
            (Integrator::SspRk2, vl, "muscl van-leer bounded"),
            (Integrator::SspRk3, vl, "muscl van-leer bounded"),
            (Integrator::SspRk2, unlimited, "muscl unlimited"),
            (Integrator::SspRk3, unlimited, "muscl unlimited"),
        ]
    } else {
        vec![
            (Integrator::Euler, Reconstruction::Constant, "paper"),
            (Integrator::SspRk3, Reconstruction::Constant, "paper"),
        ]
    };
    println!(
        "| set | integrator | scheme | {} |",
        cfls.map(|c| format!("CFL {c}")).join(" | ")
    );
    println!("|---|---|---|{}", "---|".repeat(cfls.len()));
    for (name, dist) in sets {
        for &(integrator, reconstruction, label) in &schemes {
            let cells: Vec<String> = cfls
                .iter()
                .map(|&cfl| {
                    let (max, end) = energy_ratios(dist, integrator, reconstruction, cfl, steps);
                    if max.is_finite() && end <= 1.0 {
                        format!("stable (max {max:.3}, end {end:.1e})")
                    } else {
                        format!("**unstable** (max {max:.2e})")
                    }
                })
                .collect();
            println!(
                "| {name} | {integrator} | {label} | {} |",
                cells.join(" | ")
            );
        }
    }
}

/// `(max_n E(t^n) / E(0), E(end) / E(0))` over `steps` steps (infinite once the state blows up).
fn energy_ratios(
    dist: Distribution,
    integrator: Integrator,
    reconstruction: Reconstruction,
    cfl: f64,
    steps: usize,
) -> (f64, f64) {
    let domain = Domain::<DVec2>::unit_periodic();
    let per_axis = if matches!(dist, Distribution::Random { .. }) {
        [48 * 48, 1]
    } else {
        [48, 48]
    };
    let set = dist.generate(&domain, &per_axis).expect("valid set");
    // Random sets get a wider kernel so every particle has neighbours spanning the plane.
    let eta = if matches!(dist, Distribution::Random { .. }) {
        2.0
    } else {
        1.5
    };
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, eta * set.spacing()).expect("valid kernel");
    // Steps of `cfl` times the CFL = 1 step, so that numbers above 1 can be probed too.
    let options = SolverOptions {
        cfl: 1.0,
        integrator,
        reconstruction,
        ..SolverOptions::default()
    };
    let u0 = |x: DVec2| {
        let s = (TAU * (x.x + 2.0 * x.y)).sin();
        [s, s / 5f64.sqrt(), 2.0 * s / 5f64.sqrt()]
    };
    let mut sim = Simulation::new(
        Acoustics::new(1.0).expect("c0 > 0"),
        domain,
        kernel,
        set,
        u0,
        options,
    )
    .expect("valid setup");
    let e0 = sim.diagnostics().energy;
    let dt = cfl * sim.stable_time_step();
    let mut worst: f64 = 1.0;
    for _ in 0..steps {
        if sim.step(dt).is_err() {
            return (f64::INFINITY, f64::INFINITY);
        }
        let e = sim.diagnostics().energy / e0;
        if !e.is_finite() || e > 1e6 {
            return (f64::INFINITY, f64::INFINITY);
        }
        worst = worst.max(e);
    }
    (worst, sim.diagnostics().energy / e0)
}
