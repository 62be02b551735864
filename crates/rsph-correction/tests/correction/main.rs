//! Consistent pair coefficients (docs/theory.md §11), each property checked against an
//! independent expectation: the corrected pairs computed by the library are compared with sums
//! assembled here from the uncorrected pair vectors, and with a dense brute-force solution of
//! the weighted least-norm problem. One binary: the constraints and minimality (`exactness`),
//! the solvers (`solvers`), and the corrected pairs in use — the flux, rebuilds, widths, bad
//! input (`usage`).

use rsph_correction::{
    ConsistentPairs, CorrectionError, CorrectionOptions, CorrectionReport, CorrectionSolver,
};
use rsph_geometry::{DVec2, DVec3, Distribution, Domain, NeighborList, ParticleSet, Vector};
use rsph_kernels::{Kernel, KernelKind};
use rsph_operators::{Pairs, Particles, Renormalization, pair_derivative};

/// The uncorrected pair vectors `A_ij` and their norms, from the pair loop of the operators.
struct Plain<V: Vector> {
    a: Vec<V>,
    norms: Vec<f64>,
}

impl<V: Vector> Plain<V> {
    fn of(p: &Particles<'_, V>, b: &Renormalization<V>) -> Self {
        let a = Pairs::new(*p, b).vectors();
        let norms = a.iter().map(|v| v.norm()).collect();
        Self { a, norms }
    }
    fn pair_vectors(&self) -> &[V] {
        &self.a
    }
    fn norms(&self) -> &[f64] {
        &self.norms
    }
}

struct Fixture<V: Vector> {
    domain: Domain<V>,
    set: ParticleSet<V>,
    kernel: Kernel,
    neighbors: NeighborList,
    widths: Option<Vec<f64>>,
}

impl<V: Vector> Fixture<V> {
    fn new(domain: Domain<V>, dist: Distribution, n: usize, eta: f64) -> Self {
        let set = dist.generate(&domain, &vec![n; V::DIM]).unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, V::DIM, eta * set.spacing()).unwrap();
        let neighbors =
            NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
        Self {
            domain,
            set,
            kernel,
            neighbors,
            widths: None,
        }
    }
    /// The same set with Voronoi volumes and Voronoi widths (docs/theory.md §3): the lists
    /// keep the pairs inside `κ ε max(s_i, s_j)`.
    #[cfg(feature = "sparse-cholesky")]
    fn with_voronoi_cells(mut self) -> Self {
        let x = self.set.positions().to_vec();
        let w = rsph_operators::voronoi_volumes(&self.domain, &x).unwrap();
        let s = rsph_operators::voronoi_widths(&self.domain, &x).unwrap();
        let widest = s.iter().copied().fold(1.0, f64::max);
        let radius = self.kernel.support_radius() * widest;
        self.neighbors = NeighborList::build(&self.domain, &x, radius).unwrap();
        rsph_operators::retain_widened_pairs(
            &mut self.neighbors,
            &self.domain,
            &x,
            &self.kernel,
            &s,
        );
        self.set = ParticleSet::new(x, w).unwrap();
        self.widths = Some(s);
        self
    }
    fn particles(&self) -> Particles<'_, V> {
        Particles::new(
            &self.domain,
            self.set.positions(),
            self.set.volumes(),
            &self.neighbors,
            &self.kernel,
        )
        .with_widths(self.widths.as_deref())
    }
    fn build(&self, options: &CorrectionOptions) -> (ConsistentPairs<V>, CorrectionReport) {
        let p = self.particles();
        let b = Renormalization::compute(&p, Default::default()).unwrap();
        ConsistentPairs::build(&p, &b, options).unwrap()
    }
    /// The uncorrected `A_ij`, from the existing operator layer.
    fn plain(&self) -> Plain<V> {
        let p = self.particles();
        let b = Renormalization::compute(&p, Default::default()).unwrap();
        Plain::of(&p, &b)
    }
    /// `x_j − x_i` for pair `k = (i, j)`.
    fn s(&self, i: usize, j: usize) -> V {
        let x = self.set.positions();
        self.domain.displacement(x[j], x[i])
    }
}

/// The `n × n` set jittered by ±0.3h (seed 8) that the moving-particle tests start from.
fn moving_set(n: usize) -> Fixture<DVec2> {
    Fixture::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 8,
        },
        n,
        1.5,
    )
}

/// Moves every particle of `fx` by up to `amount · h` in a smooth periodic pattern and rebuilds
/// its neighbour lists.
fn move_smoothly(fx: &mut Fixture<DVec2>, amount: f64) {
    let h = fx.set.spacing();
    let domain = fx.domain;
    let (x, _) = fx.set.parts_mut();
    for xi in x.iter_mut() {
        let shift = DVec2::new((6.3 * xi.y).sin(), (6.3 * xi.x).cos()) * (amount * h);
        *xi = domain.wrap(*xi + shift);
    }
    fx.neighbors =
        NeighborList::build(&domain, fx.set.positions(), fx.kernel.support_radius()).unwrap();
}

/// `max_k |a_k − b_k|` and `max_k |b_k|` over the corrected pair vectors.
fn difference<V: Vector>(a: &ConsistentPairs<V>, b: &ConsistentPairs<V>) -> (f64, f64) {
    let max_b = b.as_slice().iter().fold(0.0f64, |m, x| m.max(x.norm()));
    let diff = a
        .as_slice()
        .iter()
        .zip(b.as_slice())
        .fold(0.0f64, |m, (x, y)| m.max((*x - *y).norm()));
    (diff, max_b)
}

/// Builds with one and with two threads and asserts bitwise equal reports, pair vectors and
/// multipliers.
fn same_for_one_and_two_threads(fx: &Fixture<DVec2>, options: &CorrectionOptions) {
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| fx.build(options))
    };
    let (a, ra) = run(1);
    let (b, rb) = run(2);
    assert_eq!(ra, rb);
    assert!(a.as_slice() == b.as_slice());
    assert!(a.multipliers() == b.multipliers());
}

fn cholesky() -> CorrectionOptions {
    CorrectionOptions {
        solver: CorrectionSolver::Cholesky,
        ..Default::default()
    }
}

fn cg(tolerance: f64) -> CorrectionOptions {
    CorrectionOptions {
        solver: CorrectionSolver::ConjugateGradient {
            tolerance,
            max_iterations: 50_000,
        },
        ..Default::default()
    }
}

/// For every directed pair `k = (i, j)` the index of `(j, i)`.
fn reverse_pairs(list: &NeighborList) -> Vec<usize> {
    let mut rev = vec![usize::MAX; list.num_pairs()];
    for i in 0..list.len() {
        for (k, &j) in list.range(i).zip(list.neighbors(i)) {
            let j = j as usize;
            let kk = list
                .range(j)
                .zip(list.neighbors(j))
                .find(|&(_, &l)| l as usize == i)
                .map(|(kk, _)| kk)
                .expect("neighbour lists are symmetric");
            rev[k] = kk;
        }
    }
    rev
}

/// Max over particles of `|Σ_j w_i w_j Ã_ij|_∞ / Σ_j w_i w_j |A_ij|` and of
/// `|Σ_j w_j ((x_j − x_i)·g) Ã_ij − g| / |g|` for a fixed `g`, computed from the stored pairs.
fn consistency_errors<V: Vector>(fx: &Fixture<V>, pairs: &ConsistentPairs<V>) -> (f64, f64) {
    let plain = fx.plain();
    let w = fx.set.volumes();
    let g = V::from_fn(|a| [3.0, -2.0, 0.5][a]);
    let (mut zero, mut lin) = (0.0f64, 0.0f64);
    for i in 0..fx.set.len() {
        let (mut sum, mut scale, mut d) = (V::ZERO, 0.0, V::ZERO);
        for (k, &j) in fx.neighbors.range(i).zip(fx.neighbors.neighbors(i)) {
            let j = j as usize;
            let a = pairs.pair_vector(k);
            sum += a * (w[i] * w[j]);
            scale += w[i] * w[j] * plain.norms()[k];
            d += a * (w[j] * fx.s(i, j).dot(g));
        }
        zero = zero.max((0..V::DIM).map(|a| sum.get(a).abs()).fold(0.0, f64::max) / scale);
        lin = lin.max((d - g).norm() / g.norm());
    }
    (zero, lin)
}

mod bounded;
mod curved;
mod exactness;
mod solvers;
mod usage;
