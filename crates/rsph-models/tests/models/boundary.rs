//! Ghost states against the physics they encode: the average `(u + ĝ)/2` satisfies the
//! condition (`v·n = 0`, `q = 0`, `n × E = 0`, `n × H = 0`, `σn = 0`, `v = 0`: derived here
//! from the physical statement, not from the code), and every reflecting condition is
//! dissipative for the boundary bracket: `u·M(n)ĝ + u·|M(n)|(u − ĝ) ≥ 0`, with `|M|` from the
//! numerical eigendecomposition (the energy estimate of `docs/theory.md` §12).

use super::*;
use rsph_models::Condition;
use rsph_models::catalogue::ModelInfo;

/// `u·M ĝ + u·|M|(u − ĝ)` for the numerical `|M|`.
fn dissipation<V: Vector, M: Model<V, P>, const P: usize>(
    m: &M,
    n: V,
    u: &State<P>,
    g: &State<P>,
) -> f64 {
    let mm = m.normal_matrix(V::ZERO, 0.0, n);
    let abs = abs_matrix(&mm);
    let mg = mat_vec(&mm, g);
    let d: State<P> = std::array::from_fn(|k| u[k] - g[k]);
    let ad = mat_vec(&abs, &d);
    (0..P).map(|k| u[k] * (mg[k] + ad[k])).sum()
}

/// For every condition `info` lists and random states and normals: `check(c, n, u, ū)` on
/// the average `ū = (u + ĝ)/2`, and the dissipation; the others are `None`.
fn check_model<V: Vector, M: Model<V, P>, const P: usize>(
    m: &M,
    info: &ModelInfo,
    check: impl Fn(Condition, V, &State<P>) -> f64,
) {
    let mut rng = Rng(11);
    for c in Condition::ALL {
        let listed = info.conditions.contains(&c);
        for _ in 0..50 {
            let n: V = rng.unit();
            let u: State<P> = rng.state();
            let g = m.ghost_state(c, n, &u);
            assert_eq!(g.is_some(), listed, "{}: {c}", info.name);
            let Some(g) = g else { break };
            let mean: State<P> = std::array::from_fn(|k| 0.5 * (u[k] + g[k]));
            let defect = check(c, n, &mean);
            assert!(defect < 1e-13, "{}: {c} violated by {defect:e}", info.name);
            let dis = dissipation(m, n, &u, &g);
            assert!(dis > -1e-13, "{}: {c} produces energy {dis:e}", info.name);
        }
    }
}

/// `|Σ_a n_a u[first + a]|` (a normal component).
fn normal<V: Vector, const P: usize>(n: V, u: &State<P>, first: usize) -> f64 {
    (0..V::DIM)
        .map(|a| n.get(a) * u[first + a])
        .sum::<f64>()
        .abs()
}

/// `|n × w|` for a 3-vector `w` at `u[first..first + 3]`.
fn cross(n: DVec3, u: &[f64], first: usize) -> f64 {
    n.cross(DVec3::new(u[first], u[first + 1], u[first + 2]))
        .length()
}

#[test]
fn acoustic_conditions() {
    fn acoustic<V: Vector, const P: usize>(c: Condition, n: V, u: &State<P>) -> f64 {
        match c {
            Condition::Wall => normal(n, u, 1),
            Condition::PressureRelease => u[0].abs(),
            _ => unreachable!(),
        }
    }
    let info = rsph_models::registry::find_model("acoustics").unwrap();
    check_model::<f64, _, 2>(&Acoustics::new(1.3).unwrap(), info, acoustic);
    check_model::<DVec2, _, 3>(&Acoustics::new(1.3).unwrap(), info, acoustic);
    check_model::<DVec3, _, 4>(&Acoustics::new(0.7).unwrap(), info, acoustic);
    // The slip wall of linearised Euler, without a mean flow (the wall of acoustics).
    let info = rsph_models::registry::find_model("linearized-euler").unwrap();
    check_model::<DVec2, _, 3>(
        &LinearizedEuler::new(1.0, DVec2::ZERO).unwrap(),
        info,
        acoustic,
    );
}

#[test]
fn maxwell_conditions() {
    let info = rsph_models::registry::find_model("maxwell").unwrap();
    check_model::<DVec3, _, 6>(&Maxwell::new(2.0, 0.5).unwrap(), info, |c, n, u| match c {
        Condition::Pec => cross(n, u, 0),
        Condition::Pmc => cross(n, u, 3),
        _ => unreachable!(),
    });
    // TE: (E_x, E_y, H_z), E in the plane, H = H_z e_z. TM: (H_x, H_y, E_z).
    let te = |c: Condition, n: DVec2, u: &State<3>| {
        let n3 = DVec3::new(n.x, n.y, 0.0);
        match c {
            Condition::Pec => cross(n3, &[u[0], u[1], 0.0], 0),
            Condition::Pmc => cross(n3, &[0.0, 0.0, u[2]], 0),
            _ => unreachable!(),
        }
    };
    let info = rsph_models::registry::find_model("maxwell-te").unwrap();
    check_model::<DVec2, _, 3>(&MaxwellTe::new(1.0, 1.0).unwrap(), info, te);
    let info = rsph_models::registry::find_model("maxwell-tm").unwrap();
    check_model::<DVec2, _, 3>(&MaxwellTm::new(1.0, 1.0).unwrap(), info, |c, n, u| {
        let n3 = DVec3::new(n.x, n.y, 0.0);
        match c {
            Condition::Pec => cross(n3, &[0.0, 0.0, u[2]], 0),
            Condition::Pmc => cross(n3, &[u[0], u[1], 0.0], 0),
            _ => unreachable!(),
        }
    });
}

#[test]
fn elastic_conditions() {
    let m = Elastodynamics::new(1.5, 2.0, 0.8).unwrap();
    let info = rsph_models::registry::find_model("elastodynamics").unwrap();
    fn elastic<V: Vector, const P: usize>(
        m: &Elastodynamics,
        c: Condition,
        n: V,
        u: &State<P>,
    ) -> f64 {
        let d = V::DIM;
        match c {
            Condition::Clamped => (0..d).map(|a| u[a].abs()).fold(0.0, f64::max),
            Condition::TractionFree => {
                // The physical traction σ n of the scaled stress.
                let s = m.stress_from_state(d, &u[d..]).unwrap();
                (0..d)
                    .map(|a| (0..d).map(|b| s[a][b] * n.get(b)).sum::<f64>().abs())
                    .fold(0.0, f64::max)
            }
            _ => unreachable!(),
        }
    }
    check_model::<f64, _, 2>(&m, info, |c, n, u| elastic(&m, c, n, u));
    check_model::<DVec2, _, 5>(&m, info, |c, n, u| elastic(&m, c, n, u));
    check_model::<DVec3, _, 9>(&m, info, |c, n, u| elastic(&m, c, n, u));
}

#[test]
fn outflow_and_models_without_reflections() {
    let a = Advection::new(DVec2::new(1.0, -0.5)).unwrap();
    let u = [0.3];
    assert_eq!(a.ghost_state(Condition::Outflow, DVec2::X, &u), Some(u));
    assert_eq!(a.ghost_state(Condition::Wall, DVec2::X, &u), None);
    let info = rsph_models::registry::find_model("general").unwrap();
    assert!(info.conditions.is_empty());
    // Every listed condition is a model's own (the universal ones are not listed).
    for info in rsph_models::registry::catalogue() {
        assert!(
            info.conditions.iter().all(|c| !c.is_universal()),
            "{}",
            info.name
        );
    }
}
