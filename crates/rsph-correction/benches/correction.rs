//! Building the consistent pair coefficients (`docs/theory.md` §11) on a 2D jittered lattice
//! (±0.2h, Wendland C2, ε = 1.5h, about 27 neighbours), one configuration per run so that the
//! peak memory of the process belongs to it:
//!
//! ```text
//! cargo bench -p rsph-correction --bench correction -- <cg|cholesky|two-level> <n per axis> [max iterations] [tolerance]
//! cargo bench -p rsph-correction --features sparse-cholesky --bench correction -- cholesky 100
//! cargo bench -p rsph-correction --features sparse-cholesky --bench correction -- two-level 1000
//! ```
//!
//! The last is the target of 10⁶ particles in under 30 s (`docs/performance.md`; the generator's
//! volumes here, Voronoi volumes in the `correction_scaling` example).
//!
//! Prints the set-up and build times, the iterations, the constraint residuals and the memory
//! (the solver's own accounting and the process's peak resident set).

use rsph_correction::{ConsistentPairs, CorrectionError, CorrectionOptions, CorrectionSolver};
use rsph_geometry::{DVec2, Distribution, Domain, NeighborList};
use rsph_kernels::{Kernel, KernelKind};
use rsph_operators::{Particles, Renormalization};
use std::time::Instant;

/// Peak resident set of this process in bytes (Linux; 0 elsewhere).
fn peak_rss() -> usize {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<usize>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let solver = args.first().map_or("cg", String::as_str);
    let n: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(100);
    let max_iterations: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(20_000);
    let tolerance: f64 = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(1e-12);
    let t = Instant::now();
    let domain = Domain::<DVec2>::unit_periodic();
    let set = Distribution::Jittered {
        amplitude: 0.2,
        seed: 1,
    }
    .generate(&domain, &[n, n])
    .unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
    let neighbors = NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
    let p = Particles::new(&domain, set.positions(), set.volumes(), &neighbors, &kernel);
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let setup = t.elapsed().as_secs_f64();
    let rss_setup = peak_rss();
    let options = CorrectionOptions {
        solver: match solver {
            "cholesky" => CorrectionSolver::Cholesky,
            "two-level" => CorrectionSolver::TwoLevel {
                tolerance,
                max_iterations,
            },
            _ => CorrectionSolver::ConjugateGradient {
                tolerance,
                max_iterations,
            },
        },
        ..Default::default()
    };
    let t = Instant::now();
    let result = ConsistentPairs::build(&p, &b, &options);
    let build = t.elapsed().as_secs_f64();
    let rss = peak_rss();
    println!(
        "{solver}: N = {} ({} pairs, {:.1} per particle), set-up {setup:.2} s, build {build:.3} s, \
         peak RSS {:.0} MB (after set-up {:.0} MB)",
        p.len(),
        neighbors.num_pairs(),
        neighbors.num_pairs() as f64 / p.len() as f64,
        rss as f64 / 1e6,
        rss_setup as f64 / 1e6
    );
    match result {
        Ok((pairs, r)) => println!(
            "  iterations {}, residuals {:.1e} (zero order) {:.1e} (first order), before {:.1e}; \
             max |δ|/max |C| {:.3}; factor entries {}, coarse levels {}; result {:.0} B/particle, \
             solver workspace {:.0} B/particle; {:.3} ms per iteration",
            r.iterations,
            r.zero_order_residual,
            r.first_order_residual,
            r.initial_residual,
            r.max_relative_correction,
            r.factor_nonzeros,
            r.coarse_levels,
            pairs.memory_bytes() as f64 / p.len() as f64,
            r.workspace_bytes as f64 / p.len() as f64,
            1e3 * build / r.iterations.max(1) as f64
        ),
        Err(CorrectionError::CorrectionNotConverged {
            iterations,
            residual,
            ..
        }) => println!(
            "  not converged: {iterations} iterations, residual {residual:.2e}; {:.3} ms per iteration",
            1e3 * build / iterations.max(1) as f64
        ),
        Err(e) => println!("  error: {e}"),
    }
}
