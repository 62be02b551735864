//! Physics tests of the built-in models, each against an independent expectation.
//!
//! Tolerances: all test data have entries of order one (speeds ≤ 3, |u| ≤ 1, |k| ≤ 25). The
//! closed forms and the Jacobi fallback are backward stable, so they agree to a few p·ε ≈ 1e-15;
//! the bound 1e-12 leaves three orders of margin while any wrong formula is off by O(1).
//! PDE residuals combine terms of size |k|·speed ≈ 60 computed to ε each (≈ 1e-14); 1e-10 is
//! the bound required of exact solutions.

#![allow(clippy::needless_range_loop)]

use glam::{DMat3, DVec2, DVec3};
use rsph_geometry::Vector;
use rsph_models::eigen::{SymmetricEigen, abs_matrix, spectral_radius};
use rsph_models::exact::{
    self, ExactSolution, SmoothField, box_wave_vector, gaussian_pulse, jet, plane_wave,
};
use rsph_models::models::elastodynamics::stress_basis;
use rsph_models::{
    Acoustics, Advection, CompressiveAdvection, Damping, Dual64, Elastodynamics, General,
    LagrangianAdvection, LinearizedEuler, Mat, Maxwell, MaxwellTe, MaxwellTm, Model, ModelError,
    State, Transported, VariableAcoustics, mat_vec,
};

/// splitmix64: a seeded, reproducible generator.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }

    fn vector<V: Vector>(&mut self, lo: f64, hi: f64) -> V {
        V::from_fn(|_| self.uniform(lo, hi))
    }

    fn unit<V: Vector>(&mut self) -> V {
        loop {
            let v: V = self.vector(-1.0, 1.0);
            let n = v.norm();
            if n > 0.1 {
                return v * (1.0 / n);
            }
        }
    }

    fn state<const P: usize>(&mut self) -> State<P> {
        std::array::from_fn(|_| self.uniform(-1.0, 1.0))
    }
}

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{what}: component {i}: {x} vs {y}");
    }
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// The closed forms against the eigendecomposition fallback, symmetry of every `F̃^α`, and the
/// spectrum of `M(n)` against `speeds(x, n)` (the physical wave speeds).
fn check_closed_forms<V: Vector, const P: usize, M: Model<V, P>>(
    model: &M,
    speeds: impl Fn(V, V) -> Vec<f64>,
    seed: u64,
) {
    let mut rng = Rng(seed);
    for _ in 0..200 {
        let x: V = rng.vector(-2.0, 2.0);
        let t = rng.uniform(0.0, 1.0);
        let n: V = rng.unit();
        let u: State<P> = rng.state();
        for a in 0..V::DIM {
            let f = model.flux_matrix(a, x, t);
            for r in 0..P {
                for c in 0..P {
                    assert_eq!(f[r][c], f[c][r], "{} F̃^{a} not symmetric", model.name());
                }
            }
        }
        let m: Mat<P> = model.normal_matrix(x, t, n);
        let name = model.name();
        close(
            &model.normal_flux(x, t, n, &u),
            &mat_vec(&m, &u),
            1e-13,
            name,
        );
        close(
            &model.normal_flux_abs(x, t, n, &u),
            &mat_vec(&abs_matrix(&m), &u),
            1e-12,
            name,
        );
        assert!(
            (model.max_speed(x, t, n) - spectral_radius(&m)).abs() < 1e-12,
            "{name}"
        );
        // The pair bracket |a| [M(n) s − |M(n)| d] for a = |a| n, |a| ∈ [0.1, 10), from the
        // matrices (relative 1e-12 of the O(|a|) values).
        let len = rng.uniform(0.1, 10.0);
        let d: State<P> = rng.state();
        let (cm, am) = (mat_vec(&m, &u), mat_vec(&abs_matrix(&m), &d));
        let expected: State<P> = std::array::from_fn(|k| len * (cm[k] - am[k]));
        let got = model.pair_flux(x, t, n * len, len, 1.0 / len, &u, &d);
        let scaled: State<P> = std::array::from_fn(|k| got[k] / len);
        let unit: State<P> = std::array::from_fn(|k| expected[k] / len);
        close(&scaled, &unit, 1e-12, name);
        let e = SymmetricEigen::new(&m);
        close(&e.values, &sorted(speeds(x, n)), 1e-12, name);
    }
}

/// `[−s, …, s]` patterns.
fn pm(s: f64, times: usize) -> Vec<f64> {
    (0..times).flat_map(|_| [s, -s]).collect()
}

fn zeros(k: usize) -> Vec<f64> {
    vec![0.0; k]
}

#[test]
fn advection_closed_forms_and_speeds() {
    let c1 = 0.7;
    check_closed_forms(&Advection::new(c1).unwrap(), |_, n| vec![c1 * n], 1);
    let c2 = DVec2::new(1.0, -0.5);
    check_closed_forms(&Advection::new(c2).unwrap(), |_, n| vec![c2.dot(n)], 2);
    let c3 = DVec3::new(0.3, -0.5, 1.2);
    check_closed_forms(&Advection::new(c3).unwrap(), |_, n| vec![c3.dot(n)], 3);
    check_closed_forms(&LagrangianAdvection::new(c1).unwrap(), |_, _| zeros(1), 4);
    check_closed_forms(&LagrangianAdvection::new(c2).unwrap(), |_, _| zeros(1), 5);
    check_closed_forms(&LagrangianAdvection::new(c3).unwrap(), |_, _| zeros(1), 6);
}

#[test]
fn acoustics_speeds_are_plus_minus_c0_and_zero() {
    let c0 = 1.7;
    let m = Acoustics::new(c0).unwrap();
    // ±c0 and 0 (d − 1 times).
    check_closed_forms::<f64, 2, _>(&m, |_, _| pm(c0, 1), 7);
    check_closed_forms::<DVec2, 3, _>(&m, |_, _| [pm(c0, 1), zeros(1)].concat(), 8);
    check_closed_forms::<DVec3, 4, _>(&m, |_, _| [pm(c0, 1), zeros(2)].concat(), 9);
}

#[test]
fn maxwell_speeds() {
    let (eps, mu): (f64, f64) = (2.0, 0.5); // c = 1
    let c: f64 = 1.0 / (eps * mu).sqrt();
    // 3D: ±c twice and 0 twice; TE/TM: ±c and 0.
    check_closed_forms(
        &Maxwell::new(eps, mu).unwrap(),
        |_, _| [pm(c, 2), zeros(2)].concat(),
        10,
    );
    let (eps, mu) = (4.0, 1.0); // c = 1/2
    let c = 0.5;
    check_closed_forms(
        &MaxwellTe::new(eps, mu).unwrap(),
        |_, _| [pm(c, 1), zeros(1)].concat(),
        11,
    );
    check_closed_forms(
        &MaxwellTm::new(eps, mu).unwrap(),
        |_, _| [pm(c, 1), zeros(1)].concat(),
        12,
    );
    check_closed_forms(
        &Maxwell::new(eps, mu).unwrap(),
        |_, _| [pm(c, 2), zeros(2)].concat(),
        13,
    );
}

#[test]
fn elastic_speeds_are_p_and_s() {
    for (i, &(rho, lambda, mu)) in [(1.0, 2.0, 1.0), (2.5, -0.5, 1.5), (0.8, 0.0, 0.3)]
        .iter()
        .enumerate()
    {
        let m = Elastodynamics::new(rho, lambda, mu).unwrap();
        let cp = ((lambda + 2.0 * mu) / rho).sqrt();
        let cs = (mu / rho).sqrt();
        let s = 20 + 3 * i as u64;
        check_closed_forms::<f64, 2, _>(&m, |_, _| pm(cp, 1), s);
        // 2D: ±c_p, ±c_s, 0; 3D: ±c_p, ±c_s twice, 0 three times.
        check_closed_forms::<DVec2, 5, _>(
            &m,
            |_, _| [pm(cp, 1), pm(cs, 1), zeros(1)].concat(),
            s + 1,
        );
        check_closed_forms::<DVec3, 9, _>(
            &m,
            |_, _| [pm(cp, 1), pm(cs, 2), zeros(3)].concat(),
            s + 2,
        );
    }
}

#[test]
fn linearized_euler_speeds() {
    let c0 = 1.0;
    // Subsonic and supersonic flows (the latter makes U0·n ± c0 change sign).
    for (i, &scale) in [0.4, 2.5].iter().enumerate() {
        let s = 30 + 3 * i as u64;
        let u1 = scale;
        check_closed_forms(
            &LinearizedEuler::new(c0, u1).unwrap(),
            move |_, n| {
                let sn = u1 * n;
                vec![sn + c0, sn - c0]
            },
            s,
        );
        let u2 = DVec2::new(0.6, -0.8) * scale;
        check_closed_forms(
            &LinearizedEuler::new(c0, u2).unwrap(),
            move |_, n| {
                let sn = u2.dot(n);
                vec![sn + c0, sn - c0, sn]
            },
            s + 1,
        );
        let u3 = DVec3::new(0.48, -0.6, 0.64) * scale;
        check_closed_forms(
            &LinearizedEuler::new(c0, u3).unwrap(),
            move |_, n| {
                let sn = u3.dot(n);
                vec![sn + c0, sn - c0, sn, sn]
            },
            s + 2,
        );
    }
}

#[test]
fn variable_and_transported_speeds() {
    let k = DVec2::new(2.0 * std::f64::consts::PI, -std::f64::consts::PI);
    let m = VariableAcoustics::<DVec2, 3>::new(1.5, 0.4, k, Damping::All(0.3)).unwrap();
    // c0(x) = 1.5 (1 + 0.4 sin(κ·x)) recomputed here.
    let c = |x: DVec2| 1.5 * (1.0 + 0.4 * k.dot(x).sin());
    check_closed_forms(&m, move |x, _| vec![c(x), -c(x), 0.0], 40);
    let m3 = VariableAcoustics::<DVec3, 4>::new(1.0, 0.2, DVec3::ONE, Damping::None).unwrap();
    let c3 = |x: DVec3| 1.0 + 0.2 * (x.x + x.y + x.z).sin();
    check_closed_forms(&m3, move |x, _| vec![c3(x), -c3(x), 0.0, 0.0], 41);
    let m1 = VariableAcoustics::<f64, 2>::new(2.0, 0.5, 3.0, Damping::Velocity(1.0)).unwrap();
    check_closed_forms(&m1, |x, _| pm(2.0 * (1.0 + 0.5 * (3.0 * x).sin()), 1), 42);
    let t = Transported::new(Acoustics::new(2.0).unwrap(), DVec2::new(1.0, 1.0), "t").unwrap();
    check_closed_forms(&t, |_, _| vec![2.0, -2.0, 0.0], 43);
}

#[test]
fn general_matches_its_matrices_and_speeds() {
    // Two advection speeds coupled: F^1 = [[1, 1], [1, −1]] has eigenvalues ±√2.
    let g = General::<f64, 2>::new(&[vec![vec![1.0, 1.0], vec![1.0, -1.0]]], None).unwrap();
    assert!(!Model::<f64, 2>::closed_form(&g));
    check_closed_forms(&g, |_, n| vec![2f64.sqrt() * n, -(2f64.sqrt()) * n], 50);
    // The acoustic matrices given as a general 2D system have the acoustic speeds.
    let f = |a: usize| -> Mat<3> {
        Model::<DVec2, 3>::flux_matrix(&Acoustics::new(1.3).unwrap(), a, DVec2::ZERO, 0.0)
    };
    let g2 = General::<DVec2, 3>::from_matrices(&[f(0), f(1)], None).unwrap();
    check_closed_forms(&g2, |_, _| vec![1.3, -1.3, 0.0], 51);
}

/// Every exact solution of a constant-coefficient model satisfies its PDE (residual by automatic
/// differentiation), and sine waves are periodic on the box.
fn check_plane_waves<V: Vector, const P: usize, M: Model<V, P>>(
    model: &M,
    conv: &exact::Waves<P>,
    lengths: V,
    seed: u64,
) {
    let mut rng = Rng(seed);
    let mut all = conv.clone();
    for index in 0..P {
        let modes: Vec<i32> = (0..V::DIM).map(|a| [1, -2, 3][(index + a) % 3]).collect();
        let k = box_wave_vector(lengths, &modes).unwrap();
        let w = plane_wave(
            model,
            k,
            index,
            rng.uniform(0.5, 1.5),
            rng.uniform(0.0, 6.0),
        )
        .unwrap();
        all = all.superpose(w);
        let dir: V = rng.unit();
        let pulse = gaussian_pulse(model, dir, index, 1.0, 0.2, 0.15, Some(3.0)).unwrap();
        all = all.superpose(pulse);
    }
    for _ in 0..30 {
        let x: V = rng.vector(-1.0, 1.0);
        let t = rng.uniform(0.0, 2.0);
        for field in [conv, &all] {
            let r = exact::residual(model, field, x, t).unwrap();
            close(&r, &[0.0; P], 1e-10, model.name());
        }
        // Periodicity of the convergence wave: u(x + L_α e_α) = u(x).
        for a in 0..V::DIM {
            let mut shift = V::ZERO;
            shift.set(a, lengths.get(a));
            close(
                &conv.value(x + shift, t),
                &conv.value(x, t),
                1e-12,
                "periodicity",
            );
        }
    }
}

#[test]
fn plane_waves_are_exact_for_every_constant_model() {
    let l1 = 2.0;
    let l2 = DVec2::new(1.0, 2.0);
    let l3 = DVec3::new(1.0, 1.5, 2.0);
    let ac = Acoustics::new(1.2).unwrap();
    check_plane_waves::<f64, 2, _>(&ac, &ac.convergence_solution(l1).unwrap(), l1, 60);
    check_plane_waves::<DVec2, 3, _>(&ac, &ac.convergence_solution(l2).unwrap(), l2, 61);
    check_plane_waves::<DVec3, 4, _>(&ac, &ac.convergence_solution(l3).unwrap(), l3, 62);
    let adv = Advection::new(DVec2::new(0.5, -1.0)).unwrap();
    check_plane_waves(&adv, &adv.convergence_solution(l2).unwrap(), l2, 63);
    let lag = LagrangianAdvection::new(DVec3::new(0.5, -1.0, 0.2)).unwrap();
    check_plane_waves(&lag, &lag.convergence_solution(l3).unwrap(), l3, 64);
    let mx = Maxwell::new(1.0, 2.0).unwrap();
    check_plane_waves(&mx, &mx.convergence_solution(l3).unwrap(), l3, 65);
    let te = MaxwellTe::new(1.0, 1.0).unwrap();
    check_plane_waves(&te, &te.convergence_solution(l2).unwrap(), l2, 66);
    let tm = MaxwellTm::new(2.0, 1.0).unwrap();
    check_plane_waves(&tm, &tm.convergence_solution(l2).unwrap(), l2, 67);
    let el = Elastodynamics::new(1.5, 0.5, 1.0).unwrap();
    check_plane_waves::<f64, 2, _>(&el, &el.convergence_solution(l1).unwrap(), l1, 68);
    check_plane_waves::<DVec2, 5, _>(&el, &el.convergence_solution(l2).unwrap(), l2, 69);
    check_plane_waves::<DVec3, 9, _>(&el, &el.convergence_solution(l3).unwrap(), l3, 70);
    let eu = LinearizedEuler::new(1.0, DVec2::new(0.3, -0.2)).unwrap();
    check_plane_waves(&eu, &eu.convergence_solution(l2).unwrap(), l2, 71);
    let lagr = eu.lagrangian().unwrap();
    check_plane_waves(&lagr, &lagr.convergence_solution(l2).unwrap(), l2, 72);
    let eu3 = LinearizedEuler::new(2.0, DVec3::new(0.3, -0.2, 1.0)).unwrap();
    check_plane_waves(&eu3, &eu3.convergence_solution(l3).unwrap(), l3, 73);
    let g = General::<f64, 2>::new(&[vec![vec![1.0, 1.0], vec![1.0, -1.0]]], None).unwrap();
    check_plane_waves(&g, &g.convergence_solution(l1).unwrap(), l1, 74);
}

#[test]
fn lagrangian_euler_has_the_eulerian_solution() {
    // The same PDE in two frames: the plane waves coincide (same frequency and values).
    let eu = LinearizedEuler::new(1.0, DVec2::new(0.3, -0.2)).unwrap();
    let l = DVec2::new(1.0, 2.0);
    let a = eu.convergence_solution::<3>(l).unwrap();
    let b = eu
        .lagrangian()
        .unwrap()
        .convergence_solution::<3>(l)
        .unwrap();
    assert!((a.modes[0].frequency - b.modes[0].frequency).abs() < 1e-13);
    let x = DVec2::new(0.2, 0.7);
    close(&a.value(x, 0.4), &b.value(x, 0.4), 1e-13, "frames");
    // And the Lagrangian frame moves the particles with U0.
    assert_eq!(
        Model::<DVec2, 3>::transport(&eu.lagrangian().unwrap(), x, 0.0),
        Some((eu.flow(), 0.0))
    );
}

#[test]
fn gaussian_pulse_translates() {
    // 1D acoustics: the right-going pulse of speed c0 satisfies u(x + c0 t, t) = u(x, 0).
    let c0 = 1.5;
    let m = Acoustics::new(c0).unwrap();
    let p = gaussian_pulse::<f64, 2, _>(&m, 1.0, 1, 1.0, 0.0, 0.1, None).unwrap();
    for &x in &[-0.3, 0.0, 0.05, 0.2] {
        close(
            &p.value(x + c0 * 0.7, 0.7),
            &p.value(x, 0.0),
            1e-14,
            "translation",
        );
        // Profile exp(−x²/(2w²)) times r = (1, 1)/√2.
        let g = (-x * x / (2.0 * 0.01)).exp() / 2f64.sqrt();
        close(&p.value(x, 0.0), &[g, g], 1e-15, "profile");
    }
    // Periodised: the pulse re-enters after one period L.
    let pp = gaussian_pulse::<f64, 2, _>(&m, 1.0, 1, 1.0, 0.0, 0.1, Some(2.0)).unwrap();
    close(
        &pp.value(0.1, 2.0 / c0),
        &pp.value(0.1, 0.0),
        1e-13,
        "period",
    );
}

/// `d/dh f` at 0 by the 8th-order central difference (error `O(h^8)`, round-off `≈ ε|f|/h`).
fn diff8(f: impl Fn(f64) -> f64, h: f64) -> f64 {
    let c = [4.0 / 5.0, -1.0 / 5.0, 4.0 / 105.0, -1.0 / 280.0];
    (1..=4)
        .map(|j| c[j - 1] * (f(j as f64 * h) - f(-(j as f64) * h)))
        .sum::<f64>()
        / h
}

/// Residual of the variable-coefficient model by finite differences of the trait's own
/// `F̃^α(x) u(x, t)` (independent of the automatic differentiation inside the model).
fn check_manufactured<V: Vector, const P: usize>(model: &VariableAcoustics<V, P>, seed: u64)
where
    VariableAcoustics<V, P>: Model<V, P>,
{
    let field = model.manufactured().unwrap().clone();
    let mut rng = Rng(seed);
    // h = 1e-3: truncation ≈ h^8 |∂^9 f| ≈ 1e-24·1e9, round-off ≈ 1e-16/1e-3 → residual ≈ 1e-12.
    let h = 1e-3;
    for _ in 0..20 {
        let x: V = rng.vector(-1.0, 1.0);
        let t = rng.uniform(0.0, 1.0);
        let u = field.value(x, t);
        let mut r: [f64; P] = std::array::from_fn(|i| {
            diff8(|s| ExactSolution::<V, P>::value(&field, x, t + s)[i], h)
        });
        for a in 0..V::DIM {
            for (i, ri) in r.iter_mut().enumerate() {
                *ri += diff8(
                    |s| {
                        let mut y = x;
                        y.set(a, x.get(a) + s);
                        mat_vec(&model.flux_matrix(a, y, t), &field.value(y, t))[i]
                    },
                    h,
                );
            }
        }
        let b = model.damping(x, t, &u).unwrap_or([0.0; P]);
        let s = model.source(x, t).unwrap();
        for i in 0..P {
            r[i] += b[i] - s[i];
        }
        close(&r, &[0.0; P], 1e-10, "manufactured residual");
    }
}

#[test]
fn manufactured_solutions_satisfy_the_variable_model() {
    let tau = 2.0 * std::f64::consts::PI;
    let m1 = VariableAcoustics::<f64, 2>::new(1.0, 0.3, tau, Damping::All(0.5)).unwrap();
    let u1 = m1.convergence_solution(1.0).unwrap();
    check_manufactured(&m1.with_manufactured_source(u1), 80);
    let k2 = DVec2::new(tau, 2.0 * tau);
    let m2 = VariableAcoustics::<DVec2, 3>::new(1.2, 0.5, k2, Damping::Velocity(0.7)).unwrap();
    let u2 = m2.convergence_solution(DVec2::new(1.0, 0.5)).unwrap();
    check_manufactured(&m2.with_manufactured_source(u2), 81);
    let m3 =
        VariableAcoustics::<DVec3, 4>::new(0.8, 0.25, DVec3::splat(tau), Damping::None).unwrap();
    let u3 = m3.convergence_solution(DVec3::ONE).unwrap();
    check_manufactured(&m3.with_manufactured_source(u3), 82);
}

#[test]
fn source_in_one_dimension_matches_hand_derivative() {
    // 1D, c0(x) = c̄(1 + δ sin κx), B0 = σ I, u* = (sin θ, ½ sin(θ + ½)), θ = kx − ωt:
    // S_q = ∂t q + ∂x(c0 v) + σ q, S_v = ∂t v + ∂x(c0 q) + σ v, derived by hand.
    let (cb, d, kappa, sigma) = (1.0, 0.3, 2.0, 0.5);
    let m = VariableAcoustics::<f64, 2>::new(cb, d, kappa, Damping::All(sigma)).unwrap();
    let u = m.convergence_solution(1.0).unwrap();
    let m = m.with_manufactured_source(u);
    let k = 2.0 * std::f64::consts::PI;
    let w = cb * k;
    for &(x, t) in &[(0.1, 0.2), (0.7, 1.3), (-0.4, 0.05)] {
        let th = k * x - w * t;
        let c = cb * (1.0 + d * (kappa * x).sin());
        let dc = cb * d * kappa * (kappa * x).cos();
        let (q, v) = (th.sin(), 0.5 * (th + 0.5).sin());
        let (dq, dv) = (k * th.cos(), 0.5 * k * (th + 0.5).cos());
        let sq = -w * th.cos() + dc * v + c * dv + sigma * q;
        let sv = -0.5 * w * (th + 0.5).cos() + dc * q + c * dq + sigma * v;
        close(
            &Model::<f64, 2>::source(&m, x, t).unwrap(),
            &[sq, sv],
            1e-13,
            "hand source",
        );
    }
}

/// The compressive-advection model in one frame: `div a` against automatic differentiation of
/// the model's `a(x)`, `F̃ + a = c`, and the manufactured residual
/// `∂t u* + Σα ∂α(a^α u*) + Σα ∂α(F̃^α u*) − S` by 8th-order finite differences of the trait's own
/// `transport` and `flux_matrix` (independent of the automatic differentiation inside the model).
fn check_compressive<V: Vector>(model: &CompressiveAdvection<V>, seed: u64) {
    let field = model.manufactured().unwrap().clone();
    let c = model.velocity();
    let mut rng = Rng(seed);
    let h = 1e-3;
    for _ in 0..20 {
        let x: V = rng.vector(-1.0, 1.0);
        let t = rng.uniform(0.0, 1.0);
        let transport = |y: V| Model::<V, 1>::transport(model, y, t);
        let (a, div) = transport(x).unwrap_or((V::from_fn(|_| 0.0), 0.0));
        // div a by automatic differentiation of the model's own a(x).
        let xs = x.to_array3();
        let mut div_ad = 0.0;
        for al in 0..V::DIM {
            let seeded: [Dual64; 3] =
                std::array::from_fn(|b| Dual64::new(xs[b], if b == al { 1.0 } else { 0.0 }));
            let ad = model.transport_at(&seeded[..V::DIM]);
            if model.is_moving() {
                assert!((ad[al].re - a.get(al)).abs() < 1e-15, "a(x)");
            }
            div_ad += ad[al].eps;
        }
        let div_expected = if model.is_moving() { div_ad } else { 0.0 };
        assert!(
            (div - div_expected).abs() < 1e-12,
            "div a: {div} vs {div_expected}"
        );
        // The total flux is c in both frames.
        for al in 0..V::DIM {
            let f = Model::<V, 1>::flux_matrix(model, al, x, t)[0][0];
            assert!((f + a.get(al) - c.get(al)).abs() < 1e-15, "F̃ + a = c");
        }
        // The manufactured residual, by finite differences.
        let u = |y: V, s: f64| ExactSolution::<V, 1>::value(&field, y, s)[0];
        let mut r = diff8(|s| u(x, t + s), h);
        for al in 0..V::DIM {
            r += diff8(
                |s| {
                    let mut y = x;
                    y.set(al, x.get(al) + s);
                    let ay = transport(y).map_or(0.0, |(a, _)| a.get(al));
                    (ay + Model::<V, 1>::flux_matrix(model, al, y, t)[0][0]) * u(y, t)
                },
                h,
            );
        }
        r -= Model::<V, 1>::source(model, x, t).unwrap()[0];
        assert!(r.abs() <= 1e-10, "manufactured residual {r}");
    }
}

#[test]
fn compressive_advection_is_manufactured_and_compressive() {
    let tau = 2.0 * std::f64::consts::PI;
    let m1 = CompressiveAdvection::new(1.0, 0.2, tau).unwrap();
    let u1 = m1.convergence_solution(1.0).unwrap();
    let m1 = m1.with_manufactured_source(u1);
    check_compressive(&m1, 90);
    check_compressive(&m1.clone().eulerian(), 91);
    let c2 = DVec2::new(1.0, -0.5);
    let m2 = CompressiveAdvection::new(c2, 0.7, DVec2::new(tau, 2.0 * tau)).unwrap();
    let u2 = m2.convergence_solution(DVec2::new(1.0, 0.5)).unwrap();
    let m2 = m2.with_manufactured_source(u2);
    check_compressive(&m2, 92);
    check_compressive(&m2.clone().eulerian(), 93);
    let m3 = CompressiveAdvection::new(DVec3::new(0.3, -0.5, 1.2), 0.3, DVec3::splat(tau)).unwrap();
    let u3 = m3.convergence_solution(DVec3::ONE).unwrap();
    check_compressive(&m3.with_manufactured_source(u3), 94);
    // div a ≠ 0: the particles really are compressed (1D, κ = 2π: div a = 2πA cos 2πx).
    let (a, div) = Model::<f64, 1>::transport(&m1, 0.5, 0.0).unwrap();
    assert!(a.abs() < 1e-15 && (div + tau * 0.2).abs() < 1e-14);
    assert!(Model::<f64, 1>::transport(&m1.clone().eulerian(), 0.5, 0.0).is_none());
    assert!(!Model::<f64, 1>::constant_flux(&m1));
    assert!(Model::<f64, 1>::constant_flux(&m1.clone().eulerian()));
    // Hand-derived source, 1D: u* = sin(kx − ωt), ω = ck/2, S = ∂t u* + c ∂x u* = (ck/2) cos.
    for &(x, t) in &[(0.1, 0.2), (0.7, 1.3), (-0.4, 0.05)] {
        let th = tau * x - 0.5 * tau * t;
        let s = Model::<f64, 1>::source(&m1, x, t).unwrap()[0];
        assert!((s - 0.5 * tau * th.cos()).abs() < 1e-13, "hand source");
    }
    // Closed forms: M(n) = (c − a(x))·n.
    let (ca, ka) = (DVec2::new(1.0, -0.5), DVec2::new(tau, 2.0 * tau));
    let m = CompressiveAdvection::new(ca, 0.7, ka).unwrap();
    let rel = move |x: DVec2| ca - 0.7 * DVec2::new((ka.x * x.x).sin(), (ka.y * x.y).sin());
    check_closed_forms(&m, move |x, n| vec![rel(x).dot(n)], 95);
    check_closed_forms(&m.eulerian(), move |_, n| vec![ca.dot(n)], 96);
}

#[test]
fn maxwell_te_is_acoustics() {
    // (q, v_x, v_y) = (H_z, E_y, −E_x) maps Maxwell TE (c = 1) onto acoustics (c0 = 1).
    let te = MaxwellTe::new(1.0, 1.0).unwrap();
    let ac = Acoustics::new(1.0).unwrap();
    let map = |u: [f64; 3]| [u[2], u[1], -u[0]];
    let mut rng = Rng(90);
    for _ in 0..100 {
        let n: DVec2 = rng.unit();
        let x: DVec2 = rng.vector(-1.0, 1.0);
        let u: State<3> = rng.state();
        let f_te = te.normal_flux(x, 0.0, n, &u);
        let f_ac = Model::<DVec2, 3>::normal_flux(&ac, x, 0.0, n, &map(u));
        close(&f_ac, &map(f_te), 1e-15, "M(n)");
        let a_te = te.normal_flux_abs(x, 0.0, n, &u);
        let a_ac = Model::<DVec2, 3>::normal_flux_abs(&ac, x, 0.0, n, &map(u));
        close(&a_ac, &map(a_te), 1e-15, "|M(n)|");
        // Assembled matrices: M_ac(n) Φ = Φ M_te(n) entry by entry.
        let m_te = te.normal_matrix(x, 0.0, n);
        let m_ac = Model::<DVec2, 3>::normal_matrix(&ac, x, 0.0, n);
        for j in 0..3 {
            let mut e = [0.0; 3];
            e[j] = 1.0;
            let lhs = mat_vec(&m_ac, &map(e));
            let rhs = map(mat_vec(&m_te, &e));
            close(&lhs, &rhs, 1e-15, "operators");
        }
    }
}

#[test]
fn maxwell_plane_wave_is_transverse() {
    // 3D plane wave of speed +c: E ⊥ k, H ⊥ k, h = k̂ × e / ... (|e| = |h|, e ⊥ h).
    let m = Maxwell::new(1.0, 1.0).unwrap();
    let k = DVec3::new(0.0, 0.0, 2.0);
    let w = plane_wave(&m, k, 5, 1.0, 0.0).unwrap();
    let r = w.modes[0].amplitude;
    let (e, h) = (DVec3::new(r[0], r[1], r[2]), DVec3::new(r[3], r[4], r[5]));
    assert!(e.z.abs() < 1e-14 && h.z.abs() < 1e-14);
    assert!(e.dot(h).abs() < 1e-14 && (e.length() - h.length()).abs() < 1e-14);
    // Right-going (+c along k̂): the Poynting vector e × h points along +k̂.
    assert!(e.cross(h).z > 0.0);
}

#[test]
fn elastic_waves_satisfy_the_physical_equations() {
    // Map the symmetrised plane waves back to (v, σ) and check ρ ∂t v = div σ and
    // ∂t σ = λ (div v) I + μ (∇v + ∇vᵀ) with automatic-differentiation jets.
    fn check<V: Vector, const P: usize>(m: &Elastodynamics, lengths: V)
    where
        Elastodynamics: Model<V, P>,
    {
        let (rho, lambda, mu) = m.parameters();
        let d = V::DIM;
        let mut field = m.convergence_solution::<V, P>(lengths).unwrap();
        for index in 0..P {
            let k = box_wave_vector(lengths, &[1, -1, 2][..d]).unwrap();
            field = field.superpose(plane_wave(m, k, index, 1.0, 0.3).unwrap());
        }
        let mut rng = Rng(100 + d as u64);
        for _ in 0..10 {
            let x: V = rng.vector(-1.0, 1.0);
            let j = jet(&field, x, rng.uniform(0.0, 1.0));
            let sigma = |u: &State<P>| m.stress_from_state(d, &u[d..]).unwrap();
            let st = sigma(&j.time);
            let sx: Vec<[[f64; 3]; 3]> = (0..d).map(|b| sigma(&j.space[b])).collect();
            for a in 0..d {
                let div: f64 = (0..d).map(|b| sx[b][a][b]).sum();
                assert!((rho * j.time[a] - div).abs() < 1e-10, "momentum {a}");
                for b in 0..d {
                    let divv: f64 = (0..d).map(|c| j.space[c][c]).sum();
                    let id = if a == b { 1.0 } else { 0.0 };
                    let rhs = lambda * divv * id + mu * (j.space[b][a] + j.space[a][b]);
                    assert!((st[a][b] - rhs).abs() < 1e-10, "constitutive {a}{b}");
                }
            }
        }
        // The stress conversion round-trips.
        let tau: Vec<f64> = (0..P - d).map(|k| 0.3 * k as f64 - 0.5).collect();
        let s = m.stress_from_state(d, &tau).unwrap();
        close(
            &m.state_from_stress(d, &s).unwrap(),
            &tau,
            1e-14,
            "round trip",
        );
    }
    let m = Elastodynamics::new(1.3, 0.7, 0.9).unwrap();
    check::<f64, 2>(&m, 1.0);
    check::<DVec2, 5>(&m, DVec2::new(1.0, 2.0));
    check::<DVec3, 9>(&m, DVec3::new(1.0, 2.0, 1.5));
    // The basis is orthonormal for the Frobenius product.
    for d in 1..=3 {
        let b = stress_basis(d);
        for (i, ei) in b.iter().enumerate() {
            for (j, ej) in b.iter().enumerate() {
                let dot: f64 = (0..3)
                    .map(|r| (0..3).map(|c| ei[r][c] * ej[r][c]).sum::<f64>())
                    .sum();
                assert!((dot - if i == j { 1.0 } else { 0.0 }).abs() < 1e-15);
            }
        }
    }
    // 1D: τ = σ/(ρ c_p).
    let s = m.stress_from_state(1, &[1.0]).unwrap();
    assert!((s[0][0] - 1.3 * m.p_speed()).abs() < 1e-14);
}

#[test]
fn symmetriser_gives_symmetric_system_with_generalised_speeds() {
    // A0 ∂t u + F^α ∂α u = 0 with SPD A0 and symmetric F^α (p = 3, d = 2).
    let a0: Mat<3> = [[2.0, 0.5, 0.1], [0.5, 1.5, -0.3], [0.1, -0.3, 1.0]];
    let f1: Mat<3> = [[1.0, 0.2, 0.0], [0.2, -0.5, 0.7], [0.0, 0.7, 0.3]];
    let f2: Mat<3> = [[0.0, 1.0, -0.4], [1.0, 0.6, 0.0], [-0.4, 0.0, -1.0]];
    let g = General::<DVec2, 3>::from_matrices(&[f1, f2], Some(&a0)).unwrap();
    // A0⁻¹ by glam (independent of the Jacobi code); glam stores columns.
    let inv = DMat3::from_cols_array_2d(&a0).transpose().inverse();
    let a0_inv: Mat<3> = std::array::from_fn(|r| std::array::from_fn(|c| inv.col(c)[r]));
    let mut rng = Rng(110);
    for _ in 0..50 {
        let n: DVec2 = rng.unit();
        let m = g.normal_matrix(DVec2::ZERO, 0.0, n);
        for r in 0..3 {
            for c in 0..3 {
                assert_eq!(m[r][c], m[c][r]);
            }
        }
        // The spectrum of a 3 × 3 matrix is fixed by tr(B), tr(B²), tr(B³) (Newton's
        // identities): compare the power sums of the eigenvalues of M(n) with those of
        // B = A0⁻¹ F(n).
        let fnm: Mat<3> =
            std::array::from_fn(|r| std::array::from_fn(|c| f1[r][c] * n.x + f2[r][c] * n.y));
        let b: Mat<3> = std::array::from_fn(|r| {
            std::array::from_fn(|c| (0..3).map(|k| a0_inv[r][k] * fnm[k][c]).sum())
        });
        let lam = SymmetricEigen::new(&m).values;
        let mut bk = b;
        for power in 1..=3 {
            let tr: f64 = (0..3).map(|i| bk[i][i]).sum();
            let sum: f64 = lam.iter().map(|l| l.powi(power)).sum();
            assert!((tr - sum).abs() < 1e-12, "power {power}: {tr} vs {sum}");
            bk = std::array::from_fn(|r| {
                std::array::from_fn(|c| (0..3).map(|k| bk[r][k] * b[k][c]).sum())
            });
        }
    }
    // w = A0^{1/2} u round-trips, and the plane waves of the symmetric system, mapped back to
    // u = A0^{−1/2} w, satisfy the original A0 ∂t u + Σ F^α ∂α u = 0.
    let u = [0.3, -1.0, 0.8];
    close(
        &g.from_symmetric_variables(&g.to_symmetric_variables(&u)),
        &u,
        1e-14,
        "round trip",
    );
    let wave = g.convergence_solution(DVec2::new(1.0, 1.0)).unwrap();
    let x = DVec2::new(0.3, 0.4);
    let j = jet(&wave, x, 0.2);
    let back = |w: &State<3>| g.from_symmetric_variables(w);
    let mut r = mat_vec(&a0, &back(&j.time));
    for (f, s) in [(f1, &j.space[0]), (f2, &j.space[1])] {
        let fs = mat_vec(&f, &back(s));
        for i in 0..3 {
            r[i] += fs[i];
        }
    }
    close(&r, &[0.0; 3], 1e-12, "original system");
}

#[test]
fn bad_input_is_rejected_with_a_named_error() {
    // Non-symmetric flux matrix: the entry is named.
    let e = General::<f64, 2>::new(&[vec![vec![1.0, 2.0], vec![3.0, 1.0]]], None).unwrap_err();
    assert!(
        matches!(e, ModelError::NonSymmetric { row: 0, col: 1, .. }),
        "{e}"
    );
    assert!(
        e.to_string().contains("F̃^1") && e.to_string().contains("(0, 1)"),
        "{e}"
    );
    // Non-symmetric and indefinite symmetrisers.
    let f = vec![vec![vec![1.0, 0.0], vec![0.0, 1.0]]];
    let bad = [vec![1.0, 0.5], vec![0.0, 1.0]];
    assert!(matches!(
        General::<f64, 2>::new(&f, Some(&bad)),
        Err(ModelError::NonSymmetric { .. })
    ));
    let indef = [vec![1.0, 2.0], vec![2.0, 1.0]];
    assert!(matches!(
        General::<f64, 2>::new(&f, Some(&indef)),
        Err(ModelError::NotPositiveDefinite { .. })
    ));
    // Wrong sizes: p and d are checked against the type.
    assert!(matches!(
        General::<f64, 3>::new(&f, None),
        Err(ModelError::WrongSize {
            expected: 3,
            got: 2,
            ..
        })
    ));
    assert!(matches!(
        General::<DVec2, 2>::new(&f, None),
        Err(ModelError::WrongSize {
            expected: 2,
            got: 1,
            ..
        })
    ));
    let ragged = vec![vec![vec![1.0, 0.0], vec![0.0]]];
    assert!(General::<f64, 2>::new(&ragged, None).is_err());
    let nan = vec![vec![vec![f64::NAN, 0.0], vec![0.0, 1.0]]];
    assert!(matches!(
        General::<f64, 2>::new(&nan, None),
        Err(ModelError::NonFinite { .. })
    ));
    // Parameters.
    assert!(Acoustics::new(0.0).unwrap_err().to_string().contains("c0"));
    assert!(Acoustics::new(f64::NAN).is_err());
    assert!(
        Maxwell::new(1.0, -1.0)
            .unwrap_err()
            .to_string()
            .contains("mu")
    );
    assert!(MaxwellTe::new(f64::INFINITY, 1.0).is_err());
    assert!(
        Elastodynamics::new(1.0, -1.0, 1.0)
            .unwrap_err()
            .to_string()
            .contains("lambda")
    );
    assert!(Elastodynamics::new(1.0, 1.0, 0.0).is_err());
    assert!(Elastodynamics::new(0.0, 1.0, 1.0).is_err());
    assert!(
        Advection::new(DVec2::new(1.0, f64::NAN))
            .unwrap_err()
            .to_string()
            .contains("velocity[1]")
    );
    assert!(LinearizedEuler::new(1.0, DVec3::new(0.0, f64::INFINITY, 0.0)).is_err());
    assert!(VariableAcoustics::<f64, 2>::new(1.0, 1.0, 1.0, Damping::None).is_err());
    assert!(VariableAcoustics::<f64, 2>::new(1.0, 0.1, 1.0, Damping::All(-1.0)).is_err());
    assert!(VariableAcoustics::<f64, 3>::new(1.0, 0.1, 1.0, Damping::None).is_err());
    // Exact-solution builders.
    let ac = Acoustics::new(1.0).unwrap();
    assert!(plane_wave::<DVec2, 3, _>(&ac, DVec2::ZERO, 0, 1.0, 0.0).is_err());
    assert!(plane_wave::<DVec2, 3, _>(&ac, DVec2::X, 3, 1.0, 0.0).is_err());
    assert!(box_wave_vector(DVec2::new(1.0, 0.0), &[1, 1]).is_err());
    assert!(box_wave_vector(DVec2::ONE, &[1]).is_err());
    let var = VariableAcoustics::<f64, 2>::new(1.0, 0.1, 1.0, Damping::None).unwrap();
    assert!(plane_wave(&var, 1.0, 0, 1.0, 0.0).is_err());
    let w = var.convergence_solution(1.0).unwrap();
    assert!(exact::residual(&var, &w, 0.0, 0.0).is_err());
    assert!(CompressiveAdvection::new(1.0, f64::NAN, 1.0).is_err());
    assert!(CompressiveAdvection::new(DVec2::new(1.0, f64::INFINITY), 0.1, DVec2::ONE).is_err());
    assert!(CompressiveAdvection::new(1.0, 0.1, f64::NAN).is_err());
}

/// A builder that reports what the registry built: the model's own name, its dimension, the
/// state size and the variables' total length.
struct Record {
    dimension: usize,
    manufactured: bool,
}

impl rsph_models::registry::Builder for Record {
    type Output = (&'static str, usize, usize, usize, bool);
    fn dimension(&self) -> usize {
        self.dimension
    }
    fn lengths<V: rsph_geometry::Vector>(&self) -> V {
        V::from_fn(|_| 1.0)
    }
    fn manufactured(&self) -> bool {
        self.manufactured
    }
    fn model<V: rsph_geometry::Vector, M: Model<V, P> + 'static, const P: usize>(
        self,
        model: M,
        manufactured: Option<rsph_models::Waves<P>>,
    ) -> Self::Output {
        let vars: usize = model.variables().iter().map(|v| v.len).sum();
        (model.name(), V::DIM, P, vars, manufactured.is_some())
    }
}

#[test]
fn the_registry_builds_every_model_in_every_dimension_it_lists() {
    use rsph_models::ParameterValue::{List, Number};
    use rsph_models::registry::{build, catalogue, find_model};
    let names: Vec<&str> = catalogue().iter().map(|m| m.name).collect();
    let expected = [
        "advection",
        "advection-lagrangian",
        "advection-compressive",
        "acoustics",
        "maxwell",
        "maxwell-te",
        "maxwell-tm",
        "elastodynamics",
        "linearized-euler",
        "general",
        "variable-acoustics",
    ];
    assert_eq!(names, expected);
    // State sizes by hand: scalar models 1, acoustics-like d + 1, Maxwell 6 and 3,
    // elastodynamics d + d(d + 1)/2, the general system the size of its matrices (2 here).
    let size = |name: &str, d: usize| match name {
        "advection" | "advection-lagrangian" | "advection-compressive" => 1,
        "acoustics" | "linearized-euler" | "variable-acoustics" => d + 1,
        "maxwell" => 6,
        "maxwell-te" | "maxwell-tm" => 3,
        "elastodynamics" => d + d * (d + 1) / 2,
        "general" => 2,
        other => panic!("{other}"),
    };
    for info in catalogue() {
        for &d in info.dimensions {
            let mut values = std::collections::BTreeMap::new();
            if info.name == "general" {
                let m = List(vec![
                    List(vec![Number(0.0), Number(1.0)]),
                    List(vec![Number(1.0), Number(0.0)]),
                ]);
                values.insert("flux".to_owned(), List(vec![m; d]));
            }
            let manufactured = info.has_solution("manufactured");
            let (name, dim, p, vars, exact) = build(
                info.name,
                &values,
                Record {
                    dimension: d,
                    manufactured,
                },
            )
            .unwrap_or_else(|e| panic!("{} in {d}D: {e}", info.name));
            // The catalogue names are the models' own names.
            assert_eq!((name, dim), (info.name, d));
            assert_eq!(p, size(info.name, d), "{name} in {d}D");
            assert_eq!(vars, p, "{name}: the variables cover the state once");
            assert_eq!(exact, manufactured, "{name}");
        }
        // Not in the other dimensions.
        for d in (1..=3).filter(|d| !info.dimensions.contains(d)) {
            let e = build(
                info.name,
                &Default::default(),
                Record {
                    dimension: d,
                    manufactured: false,
                },
            )
            .unwrap_err();
            assert!(e.to_string().contains("exists in"), "{e}");
        }
    }
    let ac = find_model("acoustics").unwrap();
    assert_eq!(ac.dimensions, &[1, 2, 3]);
    assert!(find_model("nope").is_none());
    let v = Model::<DVec3, 9>::variables(&Elastodynamics::new(1.0, 2.0, 1.0).unwrap());
    assert_eq!(v[0].name, "velocity");
}

#[test]
fn the_registry_reads_parameters_against_the_description() {
    use rsph_models::ParameterValue::{List, Number, Text};
    use rsph_models::registry::build;
    let record = |d: usize| Record {
        dimension: d,
        manufactured: false,
    };
    let run = |name: &str, d: usize, values: &[(&str, rsph_models::ParameterValue)]| {
        let values = values
            .iter()
            .map(|(k, v)| ((*k).to_owned(), v.clone()))
            .collect();
        build(name, &values, record(d))
    };
    let e = run("acoustics", 2, &[("speed", Number(2.0))]).unwrap_err();
    assert_eq!(e.parameter(), Some("speed"));
    assert!(e.to_string().contains("(known: c0)"), "{e}");
    let e = run("acoustics", 2, &[("c0", Text("fast".into()))]).unwrap_err();
    assert!(e.to_string().contains("expected a number"), "{e}");
    let e = run("acoustics", 2, &[("c0", Number(-1.0))]).unwrap_err();
    assert_eq!(e.parameter(), Some("c0"));
    let e = run("advection", 2, &[("velocity", List(vec![Number(1.0)]))]).unwrap_err();
    assert!(e.to_string().contains("1 entries for a 2D domain"), "{e}");
    // One number is a vector of R^1.
    assert!(run("advection", 1, &[("velocity", Number(2.0))]).is_ok());
    let e = run("linearized-euler", 2, &[("frame", Text("rotating".into()))]).unwrap_err();
    assert!(e.to_string().contains("eulerian, lagrangian"), "{e}");
    let e = run("general", 1, &[]).unwrap_err();
    assert_eq!(e.parameter(), Some("flux"));
    let e = run("general", 1, &[("flux", List(vec![Number(1.0)]))]).unwrap_err();
    assert!(e.to_string().contains("list of matrices"), "{e}");
    let e = run("nope", 1, &[]).unwrap_err();
    assert!(e.to_string().contains("known: advection"), "{e}");
    let e = build(
        "acoustics",
        &Default::default(),
        Record {
            dimension: 2,
            manufactured: true,
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("no manufactured solution"), "{e}");
}

/// A user type can implement `ExactSolution` directly, next to the blanket impl for
/// `SmoothField` types, and both are usable as trait objects.
struct Constant;

impl ExactSolution<f64, 1> for Constant {
    fn value(&self, _x: f64, _t: f64) -> State<1> {
        [2.0]
    }
}

struct Ramp;

impl SmoothField<1> for Ramp {
    fn eval<S: rsph_models::Scalar>(&self, x: &[S], t: S) -> [S; 1] {
        [x[0] * 3.0 + t]
    }
}

#[test]
fn user_exact_solutions() {
    let list: Vec<Box<dyn ExactSolution<f64, 1>>> = vec![Box::new(Constant), Box::new(Ramp)];
    assert_eq!(list[0].value(0.5, 1.0), [2.0]);
    assert_eq!(list[1].value(0.5, 1.0), [2.5]);
    let j = jet(&Ramp, 0.5, 1.0);
    assert_eq!((j.value, j.time, j.space[0]), ([2.5], [1.0], [3.0]));
}
