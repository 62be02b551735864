//! `cargo xtask bench`: the step throughput of 2D acoustics on a 1000 × 1000 jittered lattice
//! (±0.2h), Wendland C2, ε = 1.5h (about 27 neighbours), fixed particles.

use anyhow::{Context, Result, bail};
use rsph::geometry::{DVec2, Distribution, Domain};
use rsph::kernels::{Kernel, KernelKind};
use rsph::models::Acoustics;
use rsph::solver::{Integrator, Reconstruction, Simulation, SolverOptions};
use std::f64::consts::TAU;
use std::time::Instant;

pub fn run(args: &[String]) -> Result<()> {
    let mut per_side = 1000usize;
    let mut steps = 20usize;
    let mut integrator = Integrator::Euler;
    let mut reconstruction = Reconstruction::Constant;
    let mut store_pairs = true;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().with_context(|| format!("{a} needs a value"));
        match a.as_str() {
            "--per-side" => per_side = value()?.parse().context("--per-side")?,
            "--steps" => steps = value()?.parse().context("--steps")?,
            "--integrator" => integrator = value()?.parse().context("--integrator")?,
            "--recompute-pairs" => store_pairs = false,
            "--muscl" => {
                reconstruction = Reconstruction::Muscl {
                    limiter: value()?.parse().context("--muscl")?,
                    bounded: true,
                }
            }
            other => bail!("unknown option {other}"),
        }
    }
    let domain = Domain::<DVec2>::unit_periodic();
    let t = Instant::now();
    let set = Distribution::Jittered {
        amplitude: 0.2,
        seed: 1,
    }
    .generate(&domain, &[per_side, per_side])?;
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing())?;
    let options = SolverOptions {
        integrator,
        reconstruction,
        store_pairs,
        ..SolverOptions::default()
    };
    let u0 = |x: DVec2| {
        let s = (TAU * (x.x + 2.0 * x.y)).sin();
        [s, s / 5f64.sqrt(), 2.0 * s / 5f64.sqrt()]
    };
    let mut sim = Simulation::new(Acoustics::new(1.0)?, domain, kernel, set, u0, options)?;
    let setup = t.elapsed().as_secs_f64();
    let dt = sim.stable_time_step();
    let t = Instant::now();
    for _ in 0..steps {
        sim.step(dt)?;
    }
    let wall = t.elapsed().as_secs_f64();
    let n = sim.len() as f64;
    let pairs = sim.neighbors().num_pairs() as f64;
    let stages = match integrator {
        Integrator::Euler => 1.0,
        Integrator::SspRk2 => 2.0,
        Integrator::SspRk3 => 3.0,
    };
    println!(
        "2D acoustics, {per_side}² jittered lattice (±0.2h), Wendland C2, eta 1.5, {integrator}, reconstruction {}, {steps} steps, pair geometry {}",
        match reconstruction {
            Reconstruction::Constant => "none".to_owned(),
            Reconstruction::Muscl { limiter, .. } => format!("muscl ({limiter}, bounded)"),
        },
        if store_pairs { "stored" } else { "recomputed" }
    );
    println!(
        "threads                     {}",
        rayon::current_num_threads()
    );
    println!("particles                   {n:.0}");
    println!("neighbours per particle     {:.2}", pairs / n);
    println!("setup (set, neighbours, B)  {setup:.3} s");
    println!("time per step               {:.4} s", wall / steps as f64);
    println!(
        "particle-steps per second   {:.3e}",
        n * steps as f64 / wall
    );
    println!(
        "pair interactions per s     {:.3e}",
        pairs * steps as f64 * stages / wall
    );
    println!(
        "simulation memory           {:.0} B/particle",
        sim.memory_bytes() as f64 / n
    );
    if let Some(peak) = peak_rss_bytes() {
        println!(
            "peak resident memory        {:.0} B/particle ({:.1} MB)",
            peak / n,
            peak / 1e6
        );
    }
    Ok(())
}

/// `VmHWM` of `/proc/self/status` (Linux), in bytes.
fn peak_rss_bytes() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}
