//! Exact solutions against their PDEs: plane waves, pulses, manufactured fields, and the
//! cross-checks between models.

use super::*;
use crate::speeds::check_closed_forms;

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
