//! Symmetrisers, bad input, and the registry of models.

use super::*;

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
    // Numbers too large to compute with are refused, naming the entry.
    let e = run("acoustics", 2, &[("c0", Number(1e308))]).unwrap_err();
    assert_eq!(e.parameter(), Some("c0"));
    assert!(e.to_string().contains("1e308 is out of range"), "{e}");
    let row = |a: f64, b: f64| List(vec![Number(a), Number(b)]);
    let flux = List(vec![List(vec![row(0.0, 1.0), row(1.0, -2e200)])]);
    let e = run("general", 1, &[("flux", flux)]).unwrap_err();
    assert_eq!(e.parameter(), Some("flux[0][1][1]"));
    assert!(run("acoustics", 2, &[("c0", Number(1e100))]).is_ok());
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
