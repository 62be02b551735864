//! The consistent pair coefficients asked for alone (issue 22, "Also"): the volumes and the
//! solver they need are the defaults, in `rsph check` as in `rsph run`.

use super::*;
use rsph::config::{CorrectionSolverChoice, VolumesChoice};
use rsph::run::check;

const CASE: [&str; 4] = [
    "scheme.pair_correction=consistent",
    "particles.distribution=jittered",
    "particles.jitter=0.2",
    "particles.per_side=400",
];

/// The case: before, the conjugate gradient stopped after 20,000 iterations at a
/// residual of 6.8e-4 (and with Cholesky, the generator's volumes gave an error of 0.19). The
/// defaults are now the documented recipe, Voronoi volumes and the two-level solver, whose
/// error the issue measured as 0.031: the run gives it (within 10 %, the spread of that
/// figure's two digits and of the jitter's seed is smaller) and the same bits as the recipe
/// written out.
#[test]
fn consistent_coefficients_alone_get_the_volumes_and_solver_they_need() {
    let cfg = example("advection-1d", &CASE);
    assert_eq!(cfg.particles.volumes, VolumesChoice::Voronoi);
    assert_eq!(
        cfg.scheme.correction_solver,
        CorrectionSolverChoice::TwoLevel
    );
    let text = check(&cfg, None).unwrap();
    assert!(text.contains("consistent pairs after"), "{text}");
    let r = run(&cfg, &RunOptions::default()).unwrap();
    let e = r.summary.l2_error.unwrap();
    assert!((e - 0.031).abs() < 0.1 * 0.031, "L2 error {e}");
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    let mut recipe: Vec<&str> = CASE.to_vec();
    recipe.extend([
        "particles.volumes=voronoi",
        "scheme.correction_solver=two-level",
    ]);
    let explicit = run(&example("advection-1d", &recipe), &RunOptions::default()).unwrap();
    assert_eq!(explicit.states, r.states);
}

/// A choice made explicitly is kept, and warned about when it is known to spoil the result.
#[test]
fn explicit_volumes_and_solvers_are_kept_with_a_warning() {
    let mut set: Vec<&str> = CASE.to_vec();
    set.extend(["particles.volumes=given", "scheme.correction_solver=cg"]);
    let cfg = example("advection-1d", &set);
    assert_eq!(cfg.particles.volumes, VolumesChoice::Given);
    assert_eq!(cfg.scheme.correction_solver, CorrectionSolverChoice::Cg);
    let w = cfg.warnings();
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(w[0].contains("particles.volumes = \"given\"") && w[0].contains("voronoi"));
    assert!(w[1].contains("correction_solver = \"cg\"") && w[1].contains("two-level"));
    // Lattices keep their own volumes, which are the cells already.
    let lattice = example("advection-1d", &["scheme.pair_correction=consistent"]);
    assert_eq!(lattice.particles.volumes, VolumesChoice::Given);
    assert_eq!(lattice.warnings(), Vec::<String>::new());
}
