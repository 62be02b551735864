//! The corrected pairs meet the constraints, vanish where nothing needs correcting, and are the
//! minimal correction (against a dense brute-force solution).

use super::*;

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
