//! Cost and accuracy of the consistent pair coefficients (`docs/theory.md` §11) against the
//! number of particles: `cargo bench -p rsph-correction --bench correction_scaling
//! [--features sparse-cholesky] -- DIM SET SOLVER N... [--volumes V]` with SET `jittered` or
//! `random`, SOLVER `cg`, `cholesky` or `two-level`, and V `given` (the generator's, default), `kernel-sum`
//! or `voronoi`.
use rsph_correction::{ConsistentPairs, CorrectionOptions, CorrectionSolver};
use rsph_geometry::{DVec2, DVec3, Distribution, Domain, NeighborList, Vector};
use rsph_kernels::{Kernel, KernelKind};
use rsph_operators::{Particles, Renormalization, kernel_sum_volumes, voronoi_volumes};
use std::time::Instant;

fn run<V: Vector>(set: &str, solver: &str, volumes: &str, n: usize) {
    let domain = Domain::<V>::unit_periodic();
    let (dist, eta) = match set {
        "random" => (Distribution::Random { seed: 17 }, 2.0),
        _ => (
            Distribution::Jittered {
                amplitude: 0.2,
                seed: 17,
            },
            1.5,
        ),
    };
    let s = dist.generate(&domain, &vec![n; V::DIM]).expect("set");
    let kernel = Kernel::new(KernelKind::WendlandC2, V::DIM, eta * s.spacing()).expect("kernel");
    let neighbors =
        NeighborList::build(&domain, s.positions(), kernel.support_radius()).expect("neighbours");
    let t = Instant::now();
    let w = match volumes {
        "kernel-sum" => kernel_sum_volumes(&Particles::new(
            &domain,
            s.positions(),
            s.volumes(),
            &neighbors,
            &kernel,
        )),
        "voronoi" => voronoi_volumes(&domain, s.positions()).expect("voronoi volumes"),
        _ => s.volumes().to_vec(),
    };
    let volume_time = t.elapsed().as_secs_f64();
    let p = Particles::new(&domain, s.positions(), &w, &neighbors, &kernel);
    let b = Renormalization::compute(&p, Default::default()).expect("renormalization");
    let options = CorrectionOptions {
        solver: match solver {
            "cholesky" => CorrectionSolver::Cholesky,
            "two-level" => CorrectionSolver::TwoLevel {
                tolerance: 1e-12,
                max_iterations: 50_000,
            },
            _ => CorrectionSolver::ConjugateGradient {
                tolerance: 1e-12,
                max_iterations: 50_000,
            },
        },
        warm_start: false,
    };
    let t = Instant::now();
    match ConsistentPairs::build(&p, &b, &options) {
        Ok((_, r)) => println!(
            "{}D {set} ({volumes} volumes, {volume_time:.2} s) N = {:>8}: {:>6} iterations in {} round(s), residuals {:.1e} / {:.1e}, {:.2} s, workspace {:.1} MB, factor {}, coarse levels {}",
            V::DIM,
            s.len(),
            r.iterations,
            r.rounds,
            r.zero_order_residual,
            r.first_order_residual,
            t.elapsed().as_secs_f64(),
            r.workspace_bytes as f64 / 1e6,
            r.factor_nonzeros,
            r.coarse_levels
        ),
        Err(e) => println!(
            "{}D {set} N = {:>8}: {e} ({:.2} s)",
            V::DIM,
            s.len(),
            t.elapsed().as_secs_f64()
        ),
    }
}

fn main() {
    // `cargo bench` appends `--bench`.
    let mut args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let mut volumes = String::from("given");
    if let Some(k) = args.iter().position(|a| a == "--volumes") {
        volumes = args.get(k + 1).expect("--volumes needs a value").clone();
        args.drain(k..k + 2);
    }
    let (dim, set, solver) = (args[0].as_str(), args[1].as_str(), args[2].as_str());
    for n in args[3..]
        .iter()
        .map(|a| a.parse::<usize>().expect("a count per side"))
    {
        match dim {
            "1" => run::<f64>(set, solver, &volumes, n),
            "3" => run::<DVec3>(set, solver, &volumes, n),
            _ => run::<DVec2>(set, solver, &volumes, n),
        }
    }
}
