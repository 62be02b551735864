//! Neighbour search: bin + list all neighbours within 3h (the default support, ε = 1.5h with a
//! support of 2ε) of jittered lattices. `cargo bench -p rsph-geometry --bench neighbors`.

use criterion::{Criterion, criterion_group, criterion_main};
use rsph_geometry::{CellGrid, DVec2, DVec3, Distribution, Domain, NeighborList, Vector};
use std::hint::black_box;

fn bench_case<V: Vector>(c: &mut Criterion, name: &str, per_side: usize) {
    let domain = Domain::<V>::unit_periodic();
    let set = Distribution::Jittered {
        amplitude: 0.2,
        seed: 1,
    }
    .generate(&domain, &vec![per_side; V::DIM])
    .unwrap();
    let radius = 3.0 * set.spacing();
    let mut grid = CellGrid::default();
    let mut list = NeighborList::default();
    let mut group = c.benchmark_group("neighbors");
    group.sample_size(10);
    group.bench_function(name, |b| {
        b.iter(|| {
            grid.build(&domain, black_box(set.positions()), radius, &mut list)
                .unwrap();
            black_box(list.num_pairs())
        })
    });
    group.finish();
    eprintln!(
        "{name}: {} particles, {:.1} neighbours per particle",
        set.len(),
        list.num_pairs() as f64 / set.len() as f64
    );
}

fn neighbors(c: &mut Criterion) {
    bench_case::<DVec2>(c, "2d_1e5_radius_3h", 316);
    bench_case::<DVec2>(c, "2d_1e6_radius_3h", 1000);
    bench_case::<DVec3>(c, "3d_1e5_radius_3h", 46);
}

criterion_group!(benches, neighbors);
criterion_main!(benches);
