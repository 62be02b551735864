//! Building E_i, B_i and the pair vectors, and applying D_h to a 3-component field, on a 2D
//! jittered lattice of 1e6 particles (Wendland C2, ε = 1.5h).
//! `cargo bench -p rsph-operators --bench operators`.

use criterion::{Criterion, criterion_group, criterion_main};
use rsph_geometry::{DVec2, Distribution, Domain, NeighborList};
use rsph_kernels::{Kernel, KernelKind};
use rsph_operators::{Pairs, Particles, Renormalization, derivative, pair_derivative};
use std::hint::black_box;

fn operators(c: &mut Criterion) {
    let domain = Domain::<DVec2>::unit_periodic();
    let set = Distribution::Jittered {
        amplitude: 0.2,
        seed: 1,
    }
    .generate(&domain, &[1000, 1000])
    .unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
    let neighbors = NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
    let p = Particles::new(&domain, set.positions(), set.volumes(), &neighbors, &kernel);
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let computed = Pairs::new(p, &b);
    let a = computed.vectors();
    let stored = Pairs::stored(p, &a);
    eprintln!(
        "{} particles, {} pairs; stored pair vectors {:.0} B/particle, neighbour lists {:.0} B/particle",
        p.len(),
        neighbors.num_pairs(),
        std::mem::size_of_val(a.as_slice()) as f64 / p.len() as f64,
        neighbors.memory_bytes() as f64 / p.len() as f64
    );
    let f: Vec<[f64; 3]> = set
        .positions()
        .iter()
        .map(|x| [x.x.sin(), x.y.cos(), x.x * x.y])
        .collect();
    let mut out = vec![[DVec2::ZERO; 3]; p.len()];

    let mut group = c.benchmark_group("operators_2d_1e6");
    group.sample_size(10);
    let mut bm = b.clone();
    group.bench_function("renormalization_E_B", |bench| {
        bench.iter(|| bm.recompute(black_box(&p), Default::default()).unwrap())
    });
    group.bench_function("pair_vectors", |bench| {
        bench.iter(|| black_box(&computed).vectors())
    });
    group.bench_function("D_h_3_components_on_the_fly", |bench| {
        bench.iter(|| pair_derivative(black_box(&computed), &f, &mut out))
    });
    group.bench_function("D_h_3_components_stored_pairs", |bench| {
        bench.iter(|| pair_derivative(black_box(&stored), &f, &mut out))
    });
    group.bench_function("gradient_B_i_3_components", |bench| {
        bench.iter(|| derivative(black_box(&computed), &f, &mut out))
    });
    group.finish();
}

criterion_group!(benches, operators);
criterion_main!(benches);
