//! The properties of the renormalized operators (docs/theory.md §4), each checked against an
//! independent expectation: exact derivatives of linear functions, discrete summation by parts,
//! conservation, antisymmetry, and measured convergence orders.

use proptest::prelude::*;
use rsph_geometry::{
    DVec2, DVec3, Distribution, Domain, Matrix, NeighborList, ParticleSet, Vector,
};
use rsph_kernels::{Kernel, KernelKind};
use rsph_operators::{
    OperatorError, PairBlock, Pairs, Particles, Renormalization, RenormalizationOptions,
    SingularPolicy, adjoint, derivative, pair_derivative, sph_derivative, zero_order_defect,
};

struct Fixture<V: Vector> {
    domain: Domain<V>,
    set: ParticleSet<V>,
    kernel: Kernel,
    neighbors: NeighborList,
}

impl<V: Vector> Fixture<V> {
    fn new(domain: Domain<V>, dist: Distribution, n: usize, eta: f64) -> Self {
        let set = dist.generate(&domain, &vec![n; V::DIM]).unwrap();
        Self::from_set(domain, set, eta)
    }
    fn from_set(domain: Domain<V>, set: ParticleSet<V>, eta: f64) -> Self {
        let kernel = Kernel::new(KernelKind::WendlandC2, V::DIM, eta * set.spacing()).unwrap();
        let neighbors =
            NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
        Self {
            domain,
            set,
            kernel,
            neighbors,
        }
    }
    fn particles(&self) -> Particles<'_, V> {
        Particles::new(
            &self.domain,
            self.set.positions(),
            self.set.volumes(),
            &self.neighbors,
            &self.kernel,
        )
    }
}

fn closed<V: Vector>() -> Domain<V> {
    Domain::new(V::ZERO, V::splat(1.0), [false; 3]).unwrap()
}

/// Which matrix renormalizes the kernel gradient.
#[derive(Clone, Copy)]
enum Renormalized {
    /// `B_i`: [`derivative`].
    PerParticle,
    /// `B_ij`: [`pair_derivative`].
    Pair,
}

/// Max over particles of |D_h f − c| / |c| for f = c·x.
fn linear_error<V: Vector>(
    fx: &Fixture<V>,
    mode: Renormalized,
    c: V,
    b: &Renormalization<V>,
    only: impl Fn(V) -> bool,
) -> f64 {
    let p = fx.particles();
    let f: Vec<f64> = fx.set.positions().iter().map(|&x| c.dot(x)).collect();
    let mut g = vec![V::ZERO; p.len()];
    let pairs = Pairs::new(p, b);
    match mode {
        Renormalized::PerParticle => derivative(&pairs, &f, &mut g),
        Renormalized::Pair => pair_derivative(&pairs, &f, &mut g),
    }
    fx.set
        .positions()
        .iter()
        .zip(&g)
        .filter(|(x, _)| only(**x))
        .map(|(_, &gi)| (gi - c).norm() / c.norm())
        .fold(0.0, f64::max)
}

fn all_sets() -> Vec<(Distribution, f64)> {
    // Random sets get a wider kernel so that every particle of a closed box, corners included,
    // has neighbours spanning R^d.
    vec![
        (Distribution::Lattice, 1.5),
        (
            Distribution::Jittered {
                amplitude: 0.4,
                seed: 3,
            },
            1.5,
        ),
        (Distribution::Random { seed: 4 }, 2.5),
        (Distribution::Mapped { amplitude: 0.4 }, 1.5),
    ]
}

fn exact_for_linear<V: Vector>(n: usize) {
    let c = V::from_fn(|a| [3.0, -2.0, 0.5][a]);
    for (dist, eta) in all_sets() {
        // A closed box: particles near the walls have one-sided neighbourhoods, and D_h with B_i
        // is still exact there (the identity B_i E_i = I does not need symmetry).
        let fx = Fixture::new(closed::<V>(), dist, n, eta);
        let b = Renormalization::compute(&fx.particles(), Default::default()).unwrap();
        let err = linear_error(&fx, Renormalized::PerParticle, c, &b, |_| true);
        // Round-off: ~30–100 terms of size |c| |r| w |∇ζ| ~ |c|, times cond(E_i) ≤ 1e2 → ~1e-13.
        assert!(err < 1e-12, "{}D {dist:?}: relative error {err:e}", V::DIM);
    }
}

#[test]
fn renormalized_derivative_is_exact_for_linear_functions() {
    exact_for_linear::<f64>(200);
    exact_for_linear::<DVec2>(40);
    exact_for_linear::<DVec3>(12);
}

#[test]
fn pair_renormalization_is_exact_on_a_lattice_and_plain_sph_is_not_on_jittered_sets() {
    let c = DVec2::new(1.0, 2.0);
    // Periodic lattice: all B_i are equal, so B_ij = B_i. The linear function jumps at the seam,
    // so only particles one support away from it are checked.
    let fx = Fixture::new(
        Domain::<DVec2>::unit_periodic(),
        Distribution::Lattice,
        40,
        1.5,
    );
    let b = Renormalization::compute(&fx.particles(), Default::default()).unwrap();
    let r = fx.kernel.support_radius();
    let inside = |x: DVec2| x.x > r && x.x < 1.0 - r && x.y > r && x.y < 1.0 - r;
    let err = linear_error(&fx, Renormalized::Pair, c, &b, inside);
    assert!(err < 1e-12, "lattice, B_ij: {err:e}");

    // Jittered set in a closed box: plain SPH gradient (no renormalization) against D_h with B_i.
    let fx = Fixture::new(
        closed::<DVec2>(),
        Distribution::Jittered {
            amplitude: 0.3,
            seed: 11,
        },
        40,
        1.5,
    );
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let interior = |x: DVec2| x.x > r && x.x < 1.0 - r && x.y > r && x.y < 1.0 - r;
    let f: Vec<f64> = fx.set.positions().iter().map(|&x| c.dot(x)).collect();
    let mut g = vec![DVec2::ZERO; p.len()];
    sph_derivative(&p, &f, &mut g);
    let plain = fx
        .set
        .positions()
        .iter()
        .zip(&g)
        .filter(|(x, _)| interior(**x))
        .map(|(_, &gi)| (gi - c).length() / c.length())
        .fold(0.0, f64::max);
    let renorm = linear_error(&fx, Renormalized::PerParticle, c, &b, interior);
    // The plain gradient misses the kernel-sum error: tens of percent on a ±0.3h set.
    assert!(
        plain > 0.05,
        "plain SPH error {plain:e} is expected to be O(1e-1)"
    );
    assert!(
        renorm < 1e-12 && plain / renorm > 1e10,
        "plain {plain:e} vs renormalized {renorm:e}"
    );
    eprintln!(
        "jittered ±0.3h, interior: plain SPH relative error {plain:.3e}, renormalized {renorm:.3e}"
    );
}

/// For every directed pair (i, j) the position k' of (j, i).
fn reverse_pairs(list: &NeighborList) -> Vec<usize> {
    (0..list.len())
        .flat_map(|i| {
            list.neighbors(i).iter().map(move |&j| {
                let j = j as usize;
                list.range(j).start
                    + list
                        .neighbors(j)
                        .iter()
                        .position(|&k| k as usize == i)
                        .expect("symmetric lists")
            })
        })
        .collect()
}

fn check_identities<V: Vector>(fx: &Fixture<V>, tol: f64) {
    let p = fx.particles();
    let b = Renormalization::compute(
        &p,
        RenormalizationOptions {
            policy: SingularPolicy::Identity,
            ..Default::default()
        },
    )
    .unwrap();
    let g = Pairs::new(p, &b);
    let a = g.vectors();
    for (k, &kr) in reverse_pairs(&fx.neighbors).iter().enumerate() {
        assert_eq!(a[k], -a[kr], "A_ji = −A_ij must hold bitwise (pair {k})");
    }
    // Smooth periodic test fields.
    let phi: Vec<f64> = fx
        .set
        .positions()
        .iter()
        .map(|&x| (6.0 * x.get(0)).sin() + x.norm_squared())
        .collect();
    let psi: Vec<f64> = fx
        .set
        .positions()
        .iter()
        .map(|&x| (4.0 * x.get(V::DIM - 1)).cos() * 2.0 - 0.3)
        .collect();
    let w = fx.set.volumes();
    let mut dphi = vec![V::ZERO; p.len()];
    let mut dstar = vec![V::ZERO; p.len()];
    pair_derivative(&g, &phi, &mut dphi);
    adjoint(&g, &psi, &mut dstar);
    for axis in 0..V::DIM {
        // Σ_i w_i D*_h ψ(x_i) = 0: every pair cancels with its reverse.
        // The scale is the sum of the magnitudes of all pair terms w_i w_j |ψ_i + ψ_j| |A_ij^α|.
        let sum: f64 = (0..p.len()).map(|i| w[i] * dstar[i].get(axis)).sum();
        let scale: f64 = (0..p.len())
            .flat_map(|i| {
                fx.neighbors
                    .range(i)
                    .zip(fx.neighbors.neighbors(i))
                    .map(move |(k, &j)| (i, k, j as usize))
            })
            .map(|(i, k, j)| w[i] * w[j] * (psi[i] + psi[j]).abs() * a[k].get(axis).abs())
            .sum();
        assert!(
            sum.abs() <= tol * scale,
            "axis {axis}: Σ w D*ψ = {sum:e} (scale {scale:e})"
        );
        // (D_h φ, ψ)_h = −(φ, D*_h ψ)_h.
        let lhs: f64 = (0..p.len())
            .map(|i| w[i] * dphi[i].get(axis) * psi[i])
            .sum();
        let rhs: f64 = (0..p.len())
            .map(|i| w[i] * phi[i] * dstar[i].get(axis))
            .sum();
        let scale: f64 = (0..p.len())
            .flat_map(|i| {
                fx.neighbors
                    .range(i)
                    .zip(fx.neighbors.neighbors(i))
                    .map(move |(k, &j)| (i, k, j as usize))
            })
            .map(|(i, k, j)| {
                w[i] * w[j]
                    * a[k].get(axis).abs()
                    * (phi[i].abs() + phi[j].abs())
                    * (psi[i].abs() + psi[j].abs())
            })
            .sum();
        assert!(
            (lhs + rhs).abs() <= tol * scale,
            "axis {axis}: {lhs:e} vs {rhs:e}"
        );
    }
}

#[test]
fn summation_by_parts_conservation_and_antisymmetry() {
    // Round-off in sums of ~N·30 terms: 1e-12 relative to the sum of magnitudes.
    for (dist, _) in all_sets() {
        check_identities(
            &Fixture::new(Domain::<f64>::unit_periodic(), dist, 300, 1.5),
            1e-12,
        );
        check_identities(
            &Fixture::new(Domain::<DVec2>::unit_periodic(), dist, 30, 1.5),
            1e-12,
        );
        check_identities(&Fixture::new(closed::<DVec3>(), dist, 9, 1.5), 1e-12);
    }
}

#[test]
fn zero_order_defect_vanishes_on_a_lattice_only() {
    let max_defect = |fx: &Fixture<DVec2>| {
        let p = fx.particles();
        let b = Renormalization::compute(&p, Default::default()).unwrap();
        let g = Pairs::new(p, &b);
        let mut s = vec![DVec2::ZERO; p.len()];
        zero_order_defect(&g, &mut s);
        // Scale: Σ_j w_j |A_ij| ~ 1/h.
        let scale = g
            .vectors()
            .iter()
            .zip(fx.neighbors.indices())
            .map(|(a, &j)| a.norm() * fx.set.volumes()[j as usize])
            .sum::<f64>()
            / p.len() as f64;
        s.iter().map(|v| v.length()).fold(0.0, f64::max) / scale
    };
    let lattice = max_defect(&Fixture::new(
        Domain::unit_periodic(),
        Distribution::Lattice,
        32,
        1.5,
    ));
    let jittered = max_defect(&Fixture::new(
        Domain::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.2,
            seed: 5,
        },
        32,
        1.5,
    ));
    // On the lattice the pairs ±r cancel exactly up to round-off; on a jittered set they do not.
    assert!(lattice < 1e-13, "lattice defect {lattice:e}");
    assert!(jittered > 1e-2, "jittered defect {jittered:e}");
}

/// Max error of D_h sin(2πx) sin(2πy) with B_ij on a mapped lattice of n² particles.
fn mapped_pair_error(n: usize) -> f64 {
    let fx = Fixture::new(
        Domain::<DVec2>::unit_periodic(),
        Distribution::Mapped { amplitude: 0.3 },
        n,
        1.5,
    );
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let tau = std::f64::consts::TAU;
    let f: Vec<f64> = fx
        .set
        .positions()
        .iter()
        .map(|x| (tau * x.x).sin() * (tau * x.y).sin())
        .collect();
    let mut g = vec![DVec2::ZERO; p.len()];
    pair_derivative(&Pairs::new(p, &b), &f, &mut g);
    fx.set
        .positions()
        .iter()
        .zip(&g)
        .map(|(x, gi)| {
            let exact = DVec2::new(
                (tau * x.x).cos() * (tau * x.y).sin(),
                (tau * x.x).sin() * (tau * x.y).cos(),
            ) * tau;
            (*gi - exact).length()
        })
        .fold(0.0, f64::max)
}

#[test]
fn pair_renormalized_derivative_converges_on_a_mapped_lattice() {
    let ns = [16, 32, 64, 128];
    let errors: Vec<f64> = ns.iter().map(|&n| mapped_pair_error(n)).collect();
    let orders: Vec<f64> = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
    eprintln!("mapped lattice, D_h with B_ij: errors {errors:?}, orders {orders:?}");
    // Theory (Lanson & Vila 2005, eq. (3)): O(ε) for the per-particle B_i; symmetrising B
    // keeps the order on a smoothly mapped set. Measured orders are ≈ 2 (docs/theory.md §4);
    // the band [1.5, 2.5] fails if the error stops decreasing or the operator is inconsistent.
    for o in &orders {
        assert!((1.5..2.5).contains(o), "orders {orders:?}");
    }
}

#[test]
fn singular_matrices_are_detected_and_handled_by_policy() {
    // Two separated clusters on a line in 2D: every E_i has rank 1.
    let domain = closed::<DVec2>();
    let line: Vec<DVec2> = (0..20)
        .map(|k| DVec2::new(0.05 + 0.045 * k as f64, 0.5))
        .collect();
    let set = ParticleSet::new(line.clone(), vec![0.045 * 0.045; 20]).unwrap();
    let kernel = Kernel::new(KernelKind::WendlandC2, 2, 0.06).unwrap();
    let neighbors = NeighborList::build(&domain, set.positions(), kernel.support_radius()).unwrap();
    let p = Particles::new(&domain, set.positions(), set.volumes(), &neighbors, &kernel);
    let err = Renormalization::compute(&p, Default::default()).unwrap_err();
    match &err {
        OperatorError::SingularRenormalization {
            particle,
            neighbors,
            count,
            ..
        } => {
            assert_eq!((*particle, *count), (0, 20));
            assert_eq!(
                *neighbors, 2,
                "particle 0 sees two neighbours within 0.12 (at 0.045 and 0.09)"
            );
        }
        e => panic!("unexpected {e}"),
    }
    let msg = err.to_string();
    assert!(
        msg.contains("particle 0") && msg.contains("0.05") && msg.contains("2 neighbours"),
        "{msg}"
    );

    let id = Renormalization::compute(
        &p,
        RenormalizationOptions {
            policy: SingularPolicy::Identity,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(id.report().corrected, 20);
    assert!(
        id.matrices()
            .iter()
            .all(|m| *m == rsph_geometry::DMat2::IDENTITY)
    );

    // Tikhonov: along the line (x) the derivative of f = 2x stays exact to O(λ²) for interior
    // particles; across it there is no information and the y-component is ~0.
    let reg = Renormalization::compute(
        &p,
        RenormalizationOptions {
            policy: SingularPolicy::Regularize { lambda: 1e-4 },
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(reg.report().corrected, 20);
    let f: Vec<f64> = line.iter().map(|x| 2.0 * x.x + 5.0 * x.y).collect();
    let mut g = vec![DVec2::ZERO; 20];
    derivative(&Pairs::new(p, &reg), &f, &mut g);
    for gi in &g {
        assert!((gi.x - 2.0).abs() < 1e-6 && gi.y.abs() < 1e-12, "{gi:?}");
    }

    // An isolated particle: E_i = 0, rcond = 0.
    let lone = ParticleSet::new(vec![DVec2::new(0.5, 0.5)], vec![1.0]).unwrap();
    let nl = NeighborList::build(&domain, lone.positions(), 0.1).unwrap();
    let k = Kernel::new(KernelKind::WendlandC2, 2, 0.05).unwrap();
    let p = Particles::new(&domain, lone.positions(), lone.volumes(), &nl, &k);
    assert!(matches!(
        Renormalization::compute(&p, Default::default()),
        Err(OperatorError::SingularRenormalization { rcond: 0.0, .. })
    ));
    assert!(
        Renormalization::compute(
            &p,
            RenormalizationOptions {
                min_rcond: 2.0,
                ..Default::default()
            }
        )
        .is_err()
    );
}

/// The pair loop against an independent O(N²) evaluation: for every particle it visits exactly
/// the neighbours within the kernel support (and those the list keeps beyond it with a zero
/// vector), in list order, with `r_ij`, `A_ij = ½(B_i + B_j) ∇ζ(r_ij)` from the kernel's own
/// gradient, `|A_ij|`, `1/|A_ij|` and the midpoint; the gradient at a particle is
/// `B_i Σ_j w_j (f_j − f_i) ∇ζ(r_ij)` summed here pair by pair.
fn pair_loop_matches_brute_force<V: Vector>(fx: &Fixture<V>) {
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let pairs = Pairs::new(p, &b);
    let x = fx.set.positions();
    let w = fx.set.volumes();
    let support = fx.kernel.support_radius();
    let f: Vec<f64> = x
        .iter()
        .map(|&y| (3.0 * y.get(0)).sin() + y.norm_squared())
        .collect();
    let mut g = PairBlock::default();
    for i in 0..x.len() {
        let mut visited = Vec::new();
        pairs.for_each_block(i, &mut g, |blk, js| {
            for (k, &j) in js.iter().enumerate() {
                visited.push((j as usize, blk.a[k], blk.r[k], blk.len[k], blk.inv[k]));
            }
        });
        let inside: Vec<usize> = (0..x.len())
            .filter(|&j| j != i && fx.domain.displacement(x[i], x[j]).norm() < support)
            .collect();
        let mut listed: Vec<usize> = visited.iter().map(|v| v.0).collect();
        assert_eq!(
            listed,
            fx.neighbors
                .neighbors(i)
                .iter()
                .map(|&j| j as usize)
                .collect::<Vec<_>>(),
            "particle {i}: list order"
        );
        listed.sort_unstable();
        listed.retain(|j| inside.contains(j));
        assert_eq!(listed, inside, "particle {i}: the pairs inside the support");
        let mut grad = V::ZERO;
        for &(j, a, r, len, inv) in &visited {
            let want_r = fx.domain.displacement(x[i], x[j]);
            let want_a = b
                .pair_matrix(i, j)
                .mul_vec(fx.kernel.gradient(want_r, want_r.norm()));
            let scale = want_a.norm().max(1e-300);
            assert!((r - want_r).norm() <= 1e-15, "r of ({i}, {j})");
            assert!((a - want_a).norm() <= 1e-14 * scale, "A of ({i}, {j})");
            assert!((len - want_a.norm()).abs() <= 1e-14 * scale);
            if len > 0.0 {
                assert!((inv * len - 1.0).abs() <= 1e-15);
            }
            let mid = fx.domain.wrap(x[j] + want_r * 0.5);
            assert!(
                (pairs.midpoint(j, r) - mid).norm() <= 1e-15,
                "midpoint of ({i}, {j})"
            );
            grad += fx.kernel.gradient(want_r, want_r.norm()) * (w[j] * (f[j] - f[i]));
        }
        let want = b.matrix(i).mul_vec(grad);
        let got = pairs.gradient_at(i, &f, &mut g, |_| {});
        assert!(
            (got - want).norm() <= 1e-12 * want.norm().max(1.0),
            "gradient at {i}: {got:?} vs {want:?}"
        );
    }
}

#[test]
fn the_pair_loop_visits_the_pairs_of_the_support_with_their_geometry() {
    // Tolerances: A_ij is the same product in another association (1e-14 relative), r and the
    // midpoint are exact differences up to the minimum image (1e-15 on a unit box), and the
    // gradient sums the same terms in another order (1e-12 relative to its size).
    let jittered = Distribution::Jittered {
        amplitude: 0.3,
        seed: 4,
    };
    pair_loop_matches_brute_force(&Fixture::new(
        Domain::<f64>::unit_periodic(),
        jittered,
        40,
        1.5,
    ));
    pair_loop_matches_brute_force(&Fixture::new(
        Domain::<DVec2>::unit_periodic(),
        jittered,
        14,
        1.5,
    ));
    pair_loop_matches_brute_force(&Fixture::new(closed::<DVec2>(), jittered, 12, 2.0));
    pair_loop_matches_brute_force(&Fixture::new(
        Domain::<DVec3>::unit_periodic(),
        jittered,
        7,
        1.5,
    ));
}

/// Stored vectors replace the paper's in every operator: with `A_ij` collected and stored, the
/// results are bitwise those of the computed ones.
#[test]
fn stored_pair_vectors_give_the_same_operators() {
    let fx = Fixture::new(
        Domain::<DVec2>::unit_periodic(),
        Distribution::Jittered {
            amplitude: 0.2,
            seed: 9,
        },
        16,
        1.5,
    );
    let p = fx.particles();
    let b = Renormalization::compute(&p, Default::default()).unwrap();
    let computed = Pairs::new(p, &b);
    let a = computed.vectors();
    let stored = Pairs::stored(p, &a);
    assert_eq!(stored.vectors(), a);
    let f: Vec<f64> = fx.set.positions().iter().map(|x| x.x.sin() * x.y).collect();
    let (mut d1, mut d2) = (vec![DVec2::ZERO; p.len()], vec![DVec2::ZERO; p.len()]);
    adjoint(&computed, &f, &mut d1);
    adjoint(&stored, &f, &mut d2);
    assert_eq!(d1, d2);
    pair_derivative(&computed, &f, &mut d1);
    pair_derivative(&stored, &f, &mut d2);
    assert_eq!(d1, d2);
}

#[test]
fn results_are_bitwise_identical_for_one_and_two_threads() {
    let fx = Fixture::new(
        Domain::<DVec2>::unit_periodic(),
        Distribution::Random { seed: 8 },
        80,
        2.0,
    );
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let p = fx.particles();
            let b = Renormalization::compute(&p, Default::default()).unwrap();
            let g = Pairs::new(p, &b);
            let f: Vec<[f64; 3]> = fx
                .set
                .positions()
                .iter()
                .map(|x| [x.x.sin(), x.y.cos(), x.x * x.y])
                .collect();
            let mut out = vec![[DVec2::ZERO; 3]; p.len()];
            adjoint(&g, &f, &mut out);
            let mut grad = vec![[DVec2::ZERO; 3]; p.len()];
            derivative(&g, &f, &mut grad);
            (g.vectors(), out, grad)
        })
    };
    assert_eq!(run(1), run(2));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// The identities hold on arbitrary random sets with arbitrary positive volumes.
    #[test]
    fn identities_on_random_sets(seed in 0u64..1000, n in 30usize..150, eta in 1.2f64..3.0, vol_seed in 0u64..1000) {
        let domain = Domain::<DVec2>::unit_periodic();
        let base = Distribution::Random { seed }.generate(&domain, &[n, 1]).unwrap();
        // Volumes: positive, varying by a factor up to 3, mean 1/n.
        let mut s = vol_seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let volumes: Vec<f64> = (0..n).map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (0.5 + ((s >> 11) as f64 / (1u64 << 53) as f64)) / n as f64
        }).collect();
        let set = ParticleSet::new(base.positions().to_vec(), volumes).unwrap();
        // Cap ε = η h so that the support 2ε stays below half the periodic box (0.48 < 0.5),
        // with h the spacing of these volumes, which can exceed 1/√n.
        let eta = eta.min(0.24 / set.spacing());
        let fx = Fixture::from_set(domain, set, eta);
        check_identities(&fx, 1e-12);
    }
}
