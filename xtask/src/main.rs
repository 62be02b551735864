//! `cargo xtask bench`, `cargo xtask convergence` and `cargo xtask cylinder`.

mod accuracy;
mod bench;
mod convergence;
mod cylinder;

use anyhow::{Result, bail};

fn main() {
    if let Err(e) = real_main() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn real_main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("bench") if args.iter().any(|a| a == "--accuracy") => accuracy::run(&args[1..]),
        Some("bench") => bench::run(&args[1..]),
        Some("convergence") => convergence::run(&args[1..]),
        Some("cylinder") => cylinder::run(&args[1..]),
        Some("help") | Some("--help") | None => {
            println!("{USAGE}");
            Ok(())
        }
        Some(other) => bail!("unknown task '{other}'\n{USAGE}"),
    }
}

const USAGE: &str = "usage: cargo xtask <task>
  convergence [--study NAME ...] [--quick] [--out DIR] [--doc] [--threads N] [--list]
        the convergence studies of xtask/studies/*.toml: errors, EOCs, fitted orders, plots, in
        DIR/<study>/ (default target/convergence/, target/convergence-quick/ with --quick);
        --quick runs the reduced levels and fails when a fitted order leaves its band;
        --doc runs every study in full and writes docs/convergence.md and docs/convergence/
  bench [--per-side N] [--steps N] [--integrator euler|ssp-rk2|ssp-rk3] [--muscl LIMITER]
        [--recompute-pairs]
        2D acoustics on a jittered lattice (default 1000 × 1000, 20 Euler steps): particle-steps/s,
        pair interactions/s, memory; --muscl adds the bounded MUSCL reconstruction with LIMITER;
        --recompute-pairs recomputes the pair geometry at every stage (the loop before stored pairs)
  bench --accuracy [--only TEXT ...] [--target E] [--repeat R] [--cap S] [--max-n N] [--no-peer]
        [--out DIR] [--at N --compare KEY=V1,V2]
        wall time to L2 <= E (default 1.58e-3) on the 2D acoustic plane wave for the scheme's
        options, the error-time Pareto front, and Clawpack on the same problem when python3
        imports clawpack (ratio of the times to the target); results in DIR (target/accuracy);
        --at N runs the selected variants at N only, the values of --compare (default
        scheme.store_pairs=true) interleaved over --repeat rounds
  cylinder [--per-side N ...] [--set KEY=VALUE ...] [--out DIR] [--doc]
        the rigid-cylinder benchmark (Tam & Hardin, Category 1 Problem 1) of
        xtask/cylinder/cylinder.toml at each N (default 200, 400, 800): errors of the pressure
        histories at A, B, C over 6 <= t <= 10 against xtask/cylinder/exact.csv, wall times, a
        plot, in DIR (target/cylinder); --doc also writes docs/convergence/cylinder.md and the plot";
