//! Consistent pair coefficients (docs/theory.md §11), each property checked against an
//! independent expectation: the corrected pairs computed by the library are compared with sums
//! assembled here from the uncorrected pair vectors, and with a dense brute-force solution of
//! the weighted least-norm problem.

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

#[test]
fn the_correction_vanishes_on_periodic_lattices() {
    // On a lattice B_j = B_i = I up to round-off, so C already satisfies both constraints (the
    // initial residual is round-off, ~1e-16) and the minimal correction is zero: the solver
    // returns without iterating. The bound 1e-12 of max|δ|/max|C| leaves room for the round-off
    // of the residual (~1e-15) amplified by a well-conditioned lattice system.
    fn check<V: Vector>(n: usize) {
        let fx = Fixture::<V>::new(Domain::unit_periodic(), Distribution::Lattice, n, 1.5);
        let (pairs, r) = fx.build(&Default::default());
        assert!(r.initial_residual < 1e-13, "{}D: {r:?}", V::DIM);
        assert!(r.max_relative_correction <= 1e-12, "{}D: {r:?}", V::DIM);
        let plain = fx.plain();
        let max_a = plain.norms().iter().fold(0.0f64, |m, &x| m.max(x));
        for (a, b) in pairs.as_slice().iter().zip(plain.pair_vectors()) {
            assert!((*a - *b).norm() <= 1e-12 * max_a);
        }
    }
    check::<f64>(40);
    check::<DVec2>(16);
    check::<DVec3>(8);
}

#[test]
fn corrected_pairs_are_antisymmetric_and_exact_for_constants_and_linear_functions() {
    // CG tolerance 1e-12 on the relative constraint residual; the checks below (recomputed here
    // from the stored pairs) allow 1e-10: the linear error is at most d times the first-order
    // residual (≤ 3e-12) plus the round-off of ~100 terms of size |g| (~1e-14).
    fn check<V: Vector>(n: usize, sets: &[(Distribution, f64)]) {
        for &(dist, eta) in sets {
            let fx = Fixture::<V>::new(Domain::unit_periodic(), dist, n, eta);
            let (pairs, report) = fx.build(&cg(1e-12));
            let rev = reverse_pairs(&fx.neighbors);
            for (k, &kk) in rev.iter().enumerate() {
                assert_eq!(
                    pairs.pair_vector(kk),
                    -pairs.pair_vector(k),
                    "{}D {dist:?}: pair {k}",
                    V::DIM
                );
            }
            let (zero, lin) = consistency_errors(&fx, &pairs);
            assert!(
                zero <= 1e-10 && lin <= 1e-10,
                "{}D {dist:?}: zero order {zero:e}, linear {lin:e}, {report:?}",
                V::DIM
            );
            // Before the correction both fail at O(1e-2 … 1).
            assert!(report.initial_residual > 1e-3, "{}D {dist:?}", V::DIM);
            // The corrected derivative agrees with the sum above for f = g·x near the centre (the
            // linear function jumps at the seam): exact to round-off.
            let p = fx.particles();
            let g = V::from_fn(|a| [3.0, -2.0, 0.5][a]);
            let f: Vec<f64> = fx.set.positions().iter().map(|&x| g.dot(x)).collect();
            let mut grad = vec![V::ZERO; p.len()];
            pair_derivative(&pairs.pairs(p), &f, &mut grad);
            let reach = fx.neighbors.radius();
            for (x, gr) in fx.set.positions().iter().zip(&grad) {
                if (0..V::DIM).all(|a| (x.get(a) - 0.5).abs() < 0.5 - reach) {
                    assert!((*gr - g).norm() <= 1e-10 * g.norm(), "{}D {dist:?}", V::DIM);
                }
            }
        }
    }
    let sets = |eta_random: f64| {
        vec![
            (
                Distribution::Jittered {
                    amplitude: 0.2,
                    seed: 1,
                },
                1.5,
            ),
            (
                Distribution::Jittered {
                    amplitude: 0.4,
                    seed: 3,
                },
                1.5,
            ),
            (Distribution::Random { seed: 4 }, eta_random),
        ]
    };
    check::<f64>(40, &sets(2.5));
    check::<DVec2>(14, &sets(2.5));
    check::<DVec3>(8, &sets(1.8));
}

#[test]
fn the_corrected_derivative_of_a_state_matches_the_scalar_one() {
    // Component k of the state derivative is the scalar derivative of component k: same sums in
    // the same order, so bitwise equal.
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 5,
        },
        12,
        1.5,
    );
    let (pairs, _) = fx.build(&cg(1e-12));
    let p = fx.particles();
    let f: Vec<[f64; 2]> = fx
        .set
        .positions()
        .iter()
        .map(|x| [(6.0 * x.x).sin(), x.y.cos()])
        .collect();
    let mut out = vec![[DVec2::ZERO; 2]; p.len()];
    pair_derivative(&pairs.pairs(p), &f, &mut out);
    for k in 0..2 {
        let fk: Vec<f64> = f.iter().map(|v| v[k]).collect();
        let mut gk = vec![DVec2::ZERO; p.len()];
        pair_derivative(&pairs.pairs(p), &fk, &mut gk);
        assert!(out.iter().zip(&gk).all(|(a, b)| a[k] == *b));
    }
}

/// Eigen-decomposition of a symmetric matrix by cyclic Jacobi rotations (row-major, n × n):
/// returns (eigenvalues, eigenvectors as columns of a row-major matrix).
fn jacobi_eigen(mut a: Vec<f64>, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum();
        let diag: f64 = (0..n).map(|i| a[i * n + i] * a[i * n + i]).sum();
        if off <= 1e-32 * diag {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| a[i * n + i]).collect(), v)
}

/// The minimal correction by brute force: the dense constraint matrix `G` over undirected
/// edges, `K = G Ω Gᵀ` formed densely, its pseudo-inverse by a Jacobi eigen-decomposition, and
/// `δ = Ω Gᵀ K⁺ r^α`. Returns `δ^α_ij` per directed pair (CSR order).
fn brute_force<V: Vector>(fx: &Fixture<V>) -> Vec<V> {
    let d = V::DIM;
    let bs = 1 + d;
    let n = fx.set.len();
    let plain = fx.plain();
    let w = fx.set.volumes();
    let edges: Vec<(usize, usize, usize)> = (0..n)
        .flat_map(|i| {
            fx.neighbors
                .range(i)
                .zip(fx.neighbors.neighbors(i))
                .filter(move |&(_, &j)| (j as usize) > i)
                .map(move |(k, &j)| (i, j as usize, k))
        })
        .collect();
    let rows = bs * n;
    let ne = edges.len();
    // G (rows × edges) and ω.
    let mut g = vec![0.0; rows * ne];
    let mut omega = vec![0.0; ne];
    for (e, &(i, j, k)) in edges.iter().enumerate() {
        let s = fx.s(i, j);
        g[(i * bs) * ne + e] = 1.0;
        g[(j * bs) * ne + e] = -1.0;
        for b in 0..d {
            g[(i * bs + 1 + b) * ne + e] = s.get(b);
            g[(j * bs + 1 + b) * ne + e] = s.get(b);
        }
        omega[e] = w[i] * w[j] * plain.norms()[k];
    }
    let mut kmat = vec![0.0; rows * rows];
    for r in 0..rows {
        for c in 0..rows {
            kmat[r * rows + c] = (0..ne)
                .map(|e| g[r * ne + e] * omega[e] * g[c * ne + e])
                .sum();
        }
    }
    let (eig, vecs) = jacobi_eigen(kmat, rows);
    let top = eig.iter().fold(0.0f64, |m, &x| m.max(x));
    let mut delta = vec![V::ZERO; fx.neighbors.num_pairs()];
    for al in 0..d {
        // r^α from the uncorrected C_ij = w_i w_j A_ij.
        let mut r = vec![0.0; rows];
        for i in 0..n {
            r[i * bs + 1 + al] = w[i];
            for (k, &j) in fx.neighbors.range(i).zip(fx.neighbors.neighbors(i)) {
                let j = j as usize;
                let c = plain.pair_vectors()[k].get(al) * w[i] * w[j];
                r[i * bs] -= c;
                let s = fx.s(i, j);
                for b in 0..d {
                    r[i * bs + 1 + b] -= c * s.get(b);
                }
            }
        }
        // λ = K⁺ r over the eigenvalues above 1e-12 of the largest (the constants in the
        // zero-order multipliers are the only null vectors: eigenvalue ~1e-16 · top).
        let mut lambda = vec![0.0; rows];
        for m in 0..rows {
            if eig[m] > 1e-12 * top {
                let coef: f64 =
                    (0..rows).map(|r2| vecs[r2 * rows + m] * r[r2]).sum::<f64>() / eig[m];
                for r2 in 0..rows {
                    lambda[r2] += coef * vecs[r2 * rows + m];
                }
            }
        }
        for (e, &(i, j, k)) in edges.iter().enumerate() {
            let de = omega[e] * (0..rows).map(|r2| g[r2 * ne + e] * lambda[r2]).sum::<f64>();
            delta[k].set(al, de);
            let kk = fx
                .neighbors
                .range(j)
                .zip(fx.neighbors.neighbors(j))
                .find(|&(_, &l)| l as usize == i)
                .unwrap()
                .0;
            delta[kk].set(al, -de);
        }
    }
    delta
}

#[test]
fn the_correction_is_the_minimal_one() {
    // The brute-force pseudo-inverse solution is the exact weighted least-norm correction; the
    // library's δ = w_i w_j (Ã_ij − A_ij) must equal it. With the CG tolerance 1e-14 the
    // difference is bounded by the residual times the conditioning of these tiny systems
    // (≤ 1e3): 1e-10 of max |C| is a safe bound.
    fn check<V: Vector>(n: usize, eta: f64) {
        let fx = Fixture::<V>::new(
            Domain::unit_periodic(),
            Distribution::Jittered {
                amplitude: 0.3,
                seed: 11,
            },
            n,
            eta,
        );
        let (pairs, _) = fx.build(&cg(1e-14));
        let plain = fx.plain();
        let w = fx.set.volumes();
        let expected = brute_force(&fx);
        let mut max_c = 0.0f64;
        let mut max_err = 0.0f64;
        let mut max_delta = 0.0f64;
        for i in 0..fx.set.len() {
            for (k, &j) in fx.neighbors.range(i).zip(fx.neighbors.neighbors(i)) {
                let ww = w[i] * w[j as usize];
                let delta = (pairs.pair_vector(k) - plain.pair_vectors()[k]) * ww;
                max_c = max_c.max(plain.norms()[k] * ww);
                max_err = max_err.max((delta - expected[k]).norm());
                max_delta = max_delta.max(expected[k].norm());
            }
        }
        assert!(max_delta > 1e-3 * max_c, "{}D: trivial correction", V::DIM);
        assert!(
            max_err <= 1e-10 * max_c,
            "{}D: |δ − δ_dense| = {max_err:e}, max |C| = {max_c:e}",
            V::DIM
        );
    }
    // N = 12 in 1D (4 neighbours each); 5 × 5 in 2D with η = 1.1 so that the support 2.2h stays
    // below half the box (12 neighbours each).
    check::<f64>(12, 1.5);
    check::<DVec2>(5, 1.1);
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn cholesky_and_conjugate_gradient_agree() {
    // Both solve the same system; CG stops at the relative residual 1e-13, Cholesky is
    // backward stable. The corrected pairs then differ by the residual times the conditioning
    // seen by δ (≤ 1e3 on 256 particles): 1e-9 of max |A| is a safe bound.
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.4,
            seed: 2,
        },
        16,
        1.5,
    );
    let (a, ra) = fx.build(&cg(1e-13));
    let (b, rb) = fx.build(&cholesky());
    assert!(
        rb.zero_order_residual < 1e-12 && rb.first_order_residual < 1e-12,
        "{rb:?}"
    );
    assert!(rb.factor_nonzeros > 0 && ra.factor_nonzeros == 0);
    let (diff, max_a) = difference(&a, &b);
    assert!(diff <= 1e-9 * max_a, "difference {diff:e} of max {max_a:e}");
}

#[cfg(feature = "sparse-cholesky")]
fn two_level(tolerance: f64) -> CorrectionOptions {
    CorrectionOptions {
        solver: CorrectionSolver::TwoLevel {
            tolerance,
            max_iterations: 50_000,
        },
        ..Default::default()
    }
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn two_level_agrees_with_cholesky_in_iterations_that_do_not_grow_with_n() {
    // The same minimal correction as the direct solve (the bound of
    // cholesky_and_conjugate_gradient_agree), and the coarse level takes the near-null modes:
    // block-Jacobi CG needs about N^{3/2} iterations (measured 674 → 4323 from 16² to 32²),
    // the two-level one about the same count at both sizes (measured 42 and 43; the
    // additive form of the same pieces, without the smoothing steps, took 66 and 70).
    let mut counts = Vec::new();
    for n in [16, 32] {
        let fx = Fixture::<DVec2>::new(
            Domain::unit_periodic(),
            Distribution::Jittered {
                amplitude: 0.4,
                seed: 2,
            },
            n,
            1.5,
        );
        let (a, ra) = fx.build(&two_level(1e-13));
        let (b, _) = fx.build(&cholesky());
        assert!(
            ra.zero_order_residual < 1e-13 && ra.first_order_residual < 1e-13,
            "{ra:?}"
        );
        let (diff, max_a) = difference(&a, &b);
        assert!(
            diff <= 1e-9 * max_a,
            "{n}²: difference {diff:e} of max {max_a:e}"
        );
        let (_, rc) = fx.build(&cg(1e-13));
        counts.push((ra.iterations, rc.iterations));
    }
    let ((t16, c16), (t32, c32)) = (counts[0], counts[1]);
    assert!(c32 > 3 * c16, "block Jacobi: {c16} → {c32}");
    assert!(4 * t32 < 5 * t16 + 20, "two-level: {t16} → {t32}");
    assert!(10 * t32 < c32, "two-level {t32} against block Jacobi {c32}");
    assert!(t16.max(t32) <= 50, "two-level: {t16}, {t32}");
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn two_level_works_in_3d() {
    // The same code on a 3D set (8³ jittered): the Cholesky answer to 1e-9 of max |A|, in
    // well under half the block-Jacobi iterations (measured 36 against 242).
    let fx = Fixture::<DVec3>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 6,
        },
        8,
        1.5,
    );
    let (a, ra) = fx.build(&two_level(1e-12));
    let (b, _) = fx.build(&cholesky());
    let (diff, max_a) = difference(&a, &b);
    assert!(diff <= 1e-9 * max_a, "difference {diff:e} of max {max_a:e}");
    let (_, rc) = fx.build(&cg(1e-12));
    assert!(
        4 * ra.iterations < rc.iterations,
        "two-level {} against block Jacobi {}",
        ra.iterations,
        rc.iterations
    );
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn two_level_is_bitwise_identical_for_one_and_two_threads() {
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 4,
        },
        48,
        1.5,
    );
    same_for_one_and_two_threads(&fx, &two_level(1e-12));
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn two_level_with_a_coarse_hierarchy() {
    // 144² particles: the B-spline grid has 72² = 5184 nodes, more than the 4096 that are
    // factorised, so it is coarsened once (36²) and smoothed by damped Jacobi. The V-cycle
    // must not cost iterations against the exact coarse solve of a 48² set of the same kind
    // (measured 39 against 38), and it stays bitwise independent of the thread count.
    let fixture = |n| {
        Fixture::<DVec2>::new(
            Domain::unit_periodic(),
            Distribution::Jittered {
                amplitude: 0.3,
                seed: 4,
            },
            n,
            1.5,
        )
    };
    let (large, small) = (fixture(144), fixture(48));
    let (_, rl) = large.build(&two_level(1e-12));
    let (_, rs) = small.build(&two_level(1e-12));
    assert_eq!((rl.coarse_levels, rs.coarse_levels), (2, 1));
    assert!(
        rl.zero_order_residual < 1e-12 && rl.first_order_residual < 1e-12,
        "{rl:?}"
    );
    assert!(
        rl.iterations <= rs.iterations + 5 && rl.iterations <= 50,
        "hierarchy {} against one level {}",
        rl.iterations,
        rs.iterations
    );
    same_for_one_and_two_threads(&large, &two_level(1e-12));
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn two_level_rebuilds_reuse_the_coarse_level_of_the_first_build() {
    // Particles moved by 0.1h in a smooth pattern: the rebuild keeps the coarse level built at
    // the old positions (still a valid preconditioner), reaches the tolerance, and gives the
    // correction of a fresh Cholesky build on the moved set (the bound of
    // cholesky_and_conjugate_gradient_agree). A cold build never reuses one.
    let mut fx = moving_set(32);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let (mut pairs, first) = ConsistentPairs::build(&p, &b, &two_level(1e-12)).unwrap();
    assert!(!first.reused_coarse_level);
    move_smoothly(&mut fx, 0.1);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let again = pairs.rebuild(&p, &b, &two_level(1e-12)).unwrap();
    assert!(again.reused_coarse_level, "{again:?}");
    assert!(
        again.zero_order_residual < 1e-12 && again.first_order_residual < 1e-12,
        "{again:?}"
    );
    let (exact, _) = ConsistentPairs::build(&p, &b, &cholesky()).unwrap();
    let (diff, max_a) = difference(&pairs, &exact);
    assert!(diff <= 1e-9 * max_a, "{diff:e} of {max_a:e}");
    let (_, cold) = ConsistentPairs::build(&p, &b, &two_level(1e-12)).unwrap();
    assert!(!cold.reused_coarse_level);
}

#[cfg(not(feature = "sparse-cholesky"))]
#[test]
fn two_level_without_the_feature_is_a_clear_error() {
    let fx = Fixture::<f64>::new(Domain::unit_periodic(), Distribution::Lattice, 20, 1.5);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let err = ConsistentPairs::build(
        &p,
        &b,
        &CorrectionOptions {
            solver: CorrectionSolver::TwoLevel {
                tolerance: 1e-12,
                max_iterations: 100,
            },
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("sparse-cholesky"), "{err}");
}

#[cfg(not(feature = "sparse-cholesky"))]
#[test]
fn cholesky_without_the_feature_is_a_clear_error() {
    let fx = Fixture::<f64>::new(Domain::unit_periodic(), Distribution::Lattice, 20, 1.5);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let err = ConsistentPairs::build(&p, &b, &cholesky()).unwrap_err();
    assert!(matches!(err, CorrectionError::InvalidOption(_)));
    assert!(err.to_string().contains("sparse-cholesky"));
}

#[test]
fn conjugate_gradient_is_bitwise_identical_for_one_and_two_threads() {
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.2,
            seed: 9,
        },
        // Large enough that the fixed chunks of 1024 particles split the work.
        48,
        1.5,
    );
    same_for_one_and_two_threads(&fx, &cg(1e-8));
}

#[test]
fn centred_flux_is_skew_symmetric_only_with_the_correction() {
    // Σ_i Σ_j |C_ij| u_i (n_ij·c)(u_i + u_j) = Σ_i u_i² (Σ_j C_ij)·c + Σ_ij (C_ij·c) u_i u_j; the
    // second sum vanishes pair by pair (antisymmetric C, symmetric u_i u_j), the first only
    // when Σ_j C_ij = 0. With C̃ it is bounded by the zero-order residual (≤ 1e-13 relative, CG
    // tolerance) times Σ u_i² Σ_j |C_ij| |c|: 1e-12 of Σ |terms| is a safe bound.
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 4,
        },
        16,
        1.5,
    );
    let (pairs, _) = fx.build(&cg(1e-13));
    let plain = fx.plain();
    let w = fx.set.volumes();
    let c = DVec2::new(0.8, -0.6);
    // Random data from a portable hash.
    let u: Vec<f64> = (0..fx.set.len())
        .map(|i| {
            let x = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect();
    let energy = |a: &dyn Fn(usize) -> DVec2| {
        let (mut sum, mut abs) = (0.0, 0.0);
        for i in 0..fx.set.len() {
            for (k, &j) in fx.neighbors.range(i).zip(fx.neighbors.neighbors(i)) {
                let j = j as usize;
                let cij = a(k) * (w[i] * w[j]);
                // |C_ij| (n_ij·c) = C_ij·c.
                let t = u[i] * cij.dot(c) * (u[i] + u[j]);
                sum += t;
                abs += t.abs();
            }
        }
        sum / abs
    };
    let corrected = energy(&|k| pairs.pair_vector(k));
    let uncorrected = energy(&|k| plain.pair_vectors()[k]);
    assert!(corrected.abs() <= 1e-12, "{corrected:e}");
    assert!(uncorrected.abs() >= 1e-3, "{uncorrected:e}");
}

#[test]
fn warm_start_from_the_previous_multipliers() {
    // A moved set (every particle shifted by 0.01h in a smooth pattern) warm-started from the
    // previous multipliers converges in fewer iterations than from zero, to the same result
    // (both at the tolerance 1e-12: the pairs agree to 1e-8 of max |A|, the residual times the
    // conditioning of δ on 144 particles).
    let mut fx = moving_set(12);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let (mut pairs, first) = ConsistentPairs::build(&p, &b, &cg(1e-12)).unwrap();
    let first_lambda = pairs.multipliers().to_vec();
    move_smoothly(&mut fx, 0.01);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let warm = pairs.rebuild(&p, &b, &cg(1e-12)).unwrap();
    let (cold_pairs, cold) = ConsistentPairs::build(&p, &b, &cg(1e-12)).unwrap();
    assert!(
        warm.iterations < cold.iterations,
        "warm {} vs cold {} (first build {})",
        warm.iterations,
        cold.iterations,
        first.iterations
    );
    let from = ConsistentPairs::build_from(&p, &b, &cg(1e-12), &first_lambda)
        .unwrap()
        .1;
    assert!(from.iterations <= cold.iterations);
    let (diff, max_a) = difference(&pairs, &cold_pairs);
    assert!(diff <= 1e-8 * max_a, "{diff:e}");
    let wrong = ConsistentPairs::build_from(&p, &b, &cg(1e-12), &[0.0; 3]).unwrap_err();
    assert!(matches!(wrong, CorrectionError::InvalidOption(_)));
}

#[test]
fn refinement_rounds_reach_the_tolerance_where_one_solve_stalls() {
    // 1D, jittered ±0.3h, N = 100: cond(K) ~ (kh)^-6 ≈ 1e11, the multipliers of a single solve
    // are large and smooth, and their brackets λ_i − λ_j + s·(μ_i + μ_j) lose digits: one
    // conjugate gradient to 1e-12 stalls near 5e-12 (measured: 50 000 iterations without
    // converging). The rounds of docs/theory.md §11 solve for the remaining defect with small
    // multipliers and reach 1e-12 in about 1 500 iterations; 5 000 allowed.
    let fx = Fixture::<f64>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 17,
        },
        100,
        1.5,
    );
    let options = CorrectionOptions {
        solver: CorrectionSolver::ConjugateGradient {
            tolerance: 1e-12,
            max_iterations: 5000,
        },
        warm_start: false,
    };
    let (pairs, report) = fx.build(&options);
    assert!(report.rounds >= 2, "{report:?}");
    assert!(
        report.zero_order_residual <= 1e-12 && report.first_order_residual <= 1e-12,
        "{report:?}"
    );
    // And independently of the report: exact for constants and linear functions.
    let (zero, first) = consistency_errors(&fx, &pairs);
    assert!(zero < 1e-10 && first < 1e-10, "{zero:e} {first:e}");
}

#[test]
fn bad_input_is_reported() {
    // A box closed along y: the error names axis 1.
    let domain = Domain::new(DVec2::ZERO, DVec2::splat(1.0), [true, false, true]).unwrap();
    let fx = Fixture::<DVec2>::new(domain, Distribution::Lattice, 12, 1.5);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let err = ConsistentPairs::build(&p, &b, &Default::default()).unwrap_err();
    assert_eq!(err, CorrectionError::NonPeriodicAxis { axis: 1 });
    assert!(err.to_string().contains("axis 1"), "{err}");

    // Two clusters of 1D particles separated by gaps wider than the support: the groups do
    // not wrap around the box, the constraints contradict each other, and the error says so
    // (and names a particle of the second group) instead of failing to converge.
    let domain = Domain::<f64>::unit_periodic();
    let x: Vec<f64> = (0..20)
        .map(|k| 0.05 + 0.02 * k as f64)
        .chain((0..20).map(|k| 0.55 + 0.02 * k as f64))
        .collect();
    let set = ParticleSet::new(x, vec![0.025; 40]).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 1, 0.03).unwrap();
    let neighbors = NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
    let p = Particles::new(&domain, set.positions(), set.volumes(), &neighbors, &kernel);
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    match ConsistentPairs::build(&p, &b, &Default::default()).unwrap_err() {
        e @ CorrectionError::DisconnectedPairs {
            components,
            particle,
            ..
        } => {
            assert_eq!((components, particle), (2, 20), "{e}");
            assert!(e.to_string().contains("2 disconnected groups"), "{e}");
        }
        e => panic!("unexpected {e}"),
    }

    // One iteration cannot solve the system on a jittered set: the error names the iteration
    // count and the residual reached.
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 1,
        },
        12,
        1.5,
    );
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let options = CorrectionOptions {
        solver: CorrectionSolver::ConjugateGradient {
            tolerance: 1e-12,
            max_iterations: 1,
        },
        ..Default::default()
    };
    match ConsistentPairs::build(&p, &b, &options).unwrap_err() {
        e @ CorrectionError::CorrectionNotConverged {
            iterations,
            residual,
            tolerance,
        } => {
            assert_eq!(iterations, 1);
            assert!(residual > tolerance && residual.is_finite());
            let msg = e.to_string();
            assert!(
                msg.contains("after 1 iteration") && msg.contains("residual"),
                "{msg}"
            );
        }
        e => panic!("unexpected {e}"),
    }
    // A non-positive tolerance.
    let bad = CorrectionOptions {
        solver: CorrectionSolver::ConjugateGradient {
            tolerance: 0.0,
            max_iterations: 10,
        },
        ..Default::default()
    };
    assert!(matches!(
        ConsistentPairs::build(&p, &b, &bad),
        Err(CorrectionError::BadOption {
            option: "tolerance",
            ..
        })
    ));
}

#[cfg(feature = "sparse-cholesky")]
#[test]
fn voronoi_widths_connect_sets_with_gaps() {
    // A uniformly random 1D set (gaps wider than the support 3h) and a random 2D set with a
    // stripe 3.6h wide emptied, both with η = 1.5: the fixed kernel splits them (disconnected
    // pairs, or a one-sided E_i), the Voronoi widths of docs/theory.md §3 give corrected pairs
    // exact for constants and linear functions (1e-10, the bound).
    fn check<V: Vector>(fx: Fixture<V>) {
        let p = fx.particles();
        // Either E_i (an operator error) or the correction fails.
        let fixed_fails = match Renormalization::compute(&p, Default::default()) {
            Ok(b) => ConsistentPairs::build(&p, &b, &cholesky()).is_err(),
            Err(_) => true,
        };
        assert!(
            fixed_fails,
            "{}D: the fixed kernel should fail here",
            V::DIM
        );
        let fx = fx.with_voronoi_cells();
        let s = fx.widths.as_deref().unwrap();
        assert!(s.iter().all(|&s| s >= 1.0) && s.iter().any(|&s| s > 1.5));
        let (pairs, report) = fx.build(&cholesky());
        let (zero, first) = consistency_errors(&fx, &pairs);
        assert!(
            zero < 1e-10 && first < 1e-10,
            "{}D: {zero:e} {first:e} {report:?}",
            V::DIM
        );
    }
    check(Fixture::<f64>::new(
        Domain::unit_periodic(),
        Distribution::Random { seed: 3 },
        400,
        1.5,
    ));
    let mut fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Random { seed: 5 },
        24,
        1.5,
    );
    let x: Vec<DVec2> = fx
        .set
        .positions()
        .iter()
        .copied()
        .filter(|x| !(0.45..0.6).contains(&x.x))
        .collect();
    let w = vec![1.0 / x.len() as f64; x.len()];
    fx.neighbors = NeighborList::build(&fx.domain, &x, fx.kernel.support_radius()).unwrap();
    fx.set = ParticleSet::new(x, w).unwrap();
    check(fx);
}

#[test]
fn unit_widths_change_nothing_and_wider_pairs_follow_the_wider_kernel() {
    // s_i = 1 everywhere: bitwise the pair vectors without widths. s_i = 2 everywhere: the pair
    // vectors of a kernel of length 2ε (to a few ulps: the same sums of other roundings).
    let fx = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 3,
        },
        12,
        1.5,
    );
    let ones = vec![1.0; fx.set.len()];
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let plain = Plain::of(&p, &b);
    let p1 = p.with_widths(Some(&ones));
    let unit = Plain::of(
        &p1,
        &Renormalization::compute(&p1, Default::default()).unwrap(),
    );
    assert!(plain.pair_vectors() == unit.pair_vectors());

    let twos = vec![2.0; fx.set.len()];
    let wide = Fixture::<DVec2>::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 3,
        },
        12,
        3.0,
    );
    let pw = wide.particles();
    let expected = Plain::of(
        &pw,
        &Renormalization::compute(&pw, Default::default()).unwrap(),
    );
    // The lists of the wide kernel hold every pair of the narrow one widened twice.
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * wide.set.spacing()).unwrap();
    let p2 = Particles {
        kernel: &kernel,
        ..pw
    }
    .with_widths(Some(&twos));
    let got = Plain::of(
        &p2,
        &Renormalization::compute(&p2, Default::default()).unwrap(),
    );
    let max = expected.norms().iter().copied().fold(0.0, f64::max);
    for (a, e) in got.pair_vectors().iter().zip(expected.pair_vectors()) {
        assert!((*a - *e).norm() <= 1e-12 * max, "{a:?} vs {e:?}");
    }
}

#[test]
fn iterative_settings_out_of_range_name_their_field() {
    let with = |tolerance: f64, max_iterations: usize| CorrectionOptions {
        solver: CorrectionSolver::ConjugateGradient {
            tolerance,
            max_iterations,
        },
        ..Default::default()
    };
    for (options, field) in [
        (with(0.0, 10), "tolerance"),
        (with(f64::NAN, 10), "tolerance"),
        (with(1e-12, 0), "max_iterations"),
    ] {
        match options.validate() {
            Err(CorrectionError::BadOption { option, .. }) => assert_eq!(option, field),
            other => panic!("{options:?}: {other:?}"),
        }
    }
    assert!(with(1e-12, 1).validate().is_ok());
    // A build checks them before any work.
    let fx = Fixture::<f64>::new(Domain::unit_periodic(), Distribution::Lattice, 20, 1.5);
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let err = ConsistentPairs::build(&p, &b, &with(-1.0, 10)).unwrap_err();
    assert!(err.to_string().contains("`tolerance`"), "{err}");
}
