//! The closed forms of `M(n) u`, `|M(n)| u` and `ρ(M(n))` against the eigendecomposition, and
//! the spectra against the physical wave speeds.

use super::*;

/// The closed forms against the eigendecomposition fallback, symmetry of every `F̃^α`, and the
/// spectrum of `M(n)` against `speeds(x, n)` (the physical wave speeds).
pub(crate) fn check_closed_forms<V: Vector, const P: usize, M: Model<V, P>>(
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
    const { assert!(!<General<f64, 2> as Model<f64, 2>>::CLOSED_FORM) };
    check_closed_forms(&g, |_, n| vec![2f64.sqrt() * n, -(2f64.sqrt()) * n], 50);
    // The acoustic matrices given as a general 2D system have the acoustic speeds.
    let f = |a: usize| -> Mat<3> {
        Model::<DVec2, 3>::flux_matrix(&Acoustics::new(1.3).unwrap(), a, DVec2::ZERO, 0.0)
    };
    let g2 = General::<DVec2, 3>::from_matrices(&[f(0), f(1)], None).unwrap();
    check_closed_forms(&g2, |_, _| vec![1.3, -1.3, 0.0], 51);
}
