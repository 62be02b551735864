//! The stored reference values of the examples.

/// Regression values of every example, as stored reference errors: `(example, steps, L2 error at
/// T (`None` without exact solution), E(T)/E(0))`, from the runs of commit 75ef165 (the state before the application layer, the
/// pair loop and the correction solver were restructured; the three examples that commit did not
/// have were run with its binary). Runs are bitwise reproducible for any thread count, so an
/// unintended change of the numerics shows here; an intended one updates this table in the same
/// commit and says why. Tolerance `1e-12 |ref| + 1e-15`: 1e-12 relative, with an absolute floor
/// for the Lagrangian example, whose error is round-off (1.2e-15). The six bounded examples
/// (`[[boundary]]`) were added with the boundary conditions and pinned from their first runs, as
/// was `acoustics-2d-rigid-box-jittered` with the consistent coefficients of bounded boxes, and
/// `acoustics-2d-rigid-disk`, `acoustics-2d-polygon-room` and `acoustics-2d-cylinder` with the
/// curved boundaries of regions, `acoustics-3d-sphere-stl` with the surfaces of 3D regions
/// and `acoustics-2d-fast` with
/// `scheme.preset = "fast"` (pinned again when the preset took the κ = 1/3 blend at CFL 1.8 and
/// the example a 96² lattice).
pub const REFERENCE: &[(&str, usize, Option<f64>, f64)] = &[
    (
        "acoustics-2d",
        95,
        Some(0.37942622191807157),
        0.21568805350437487,
    ),
    ("acoustics-2d-absorbing", 140, None, 0.0015473931212695012),
    (
        "acoustics-2d-disordered",
        32,
        Some(0.027304091232595685),
        0.978598815491118,
    ),
    (
        "acoustics-2d-fast",
        54,
        Some(0.0012437539526268988),
        0.9964859515608095,
    ),
    (
        "acoustics-2d-muscl",
        94,
        Some(0.02257392561513122),
        0.9733914872885534,
    ),
    (
        "acoustics-2d-rigid-box",
        66,
        Some(0.1081100513116083),
        0.6578239520480714,
    ),
    (
        "acoustics-2d-rigid-box-jittered",
        70,
        Some(0.002829377261443755),
        0.9969364335652163,
    ),
    ("acoustics-2d-cylinder", 131, None, 0.22399883010099964),
    ("acoustics-2d-polygon-room", 396, None, 0.4666223738800311),
    (
        "acoustics-2d-rigid-disk",
        42,
        Some(0.03663834816364437),
        0.9437723591535658,
    ),
    ("acoustics-2d-room", 196, None, 0.10937556399201605),
    ("acoustics-3d-sphere-stl", 34, None, 0.586827162204966),
    (
        "acoustics-3d",
        20,
        Some(0.29730731659087506),
        0.34518360257653435,
    ),
    (
        "advection-1d",
        300,
        Some(0.05583284004593863),
        0.8483172290042861,
    ),
    (
        "advection-1d-inflow",
        225,
        Some(0.07221954486199612),
        0.8528493641987203,
    ),
    (
        "advection-1d-random",
        280,
        Some(0.07256897053624543),
        0.8075201573399272,
    ),
    (
        "advection-lagrangian-2d",
        50,
        Some(1.1714070690953702e-15),
        1.0,
    ),
    (
        "elastic-strip",
        94,
        Some(0.1006088061065845),
        0.7369439377102641,
    ),
    (
        "elastodynamics-2d",
        74,
        Some(0.1574688868535397),
        0.6770832785293835,
    ),
    (
        "general-1d",
        150,
        Some(0.028490372834653947),
        0.9210413828945394,
    ),
    (
        "linearized-euler-2d",
        57,
        Some(0.1873543838541339),
        0.5410764859492248,
    ),
    (
        "maxwell-3d",
        16,
        Some(0.24777477754624203),
        0.4256832127451966,
    ),
    (
        "maxwell-te-2d",
        94,
        Some(0.18556071946968217),
        0.5446695595851442,
    ),
    (
        "maxwell-te-cavity",
        66,
        Some(0.10811005131160827),
        0.6578239520480714,
    ),
    (
        "maxwell-tm-2d",
        54,
        Some(0.08823712990473274),
        0.7666377963638867,
    ),
    (
        "moving-particles-2d",
        36,
        Some(0.13088307504609883),
        0.665277284223439,
    ),
    (
        "variable-coefficient-1d",
        188,
        Some(0.0309147990784299),
        0.9361178635883447,
    ),
];

/// The stored values of an example (see [`REFERENCE`]).
pub fn check_reference(name: &str, s: &rsph::run::RunSummary) {
    let &(_, steps, l2, energy) = REFERENCE
        .iter()
        .find(|r| r.0 == name)
        .unwrap_or_else(|| panic!("{name}: no stored reference values"));
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs() + 1e-15;
    assert_eq!(s.steps, steps, "{name}: steps");
    match (s.l2_error, l2) {
        (Some(got), Some(l2)) => assert!(close(got, l2), "{name}: L2 error {got:e} against {l2:e}"),
        (None, None) => {}
        (got, l2) => panic!("{name}: L2 error {got:?} against {l2:?}"),
    }
    assert!(
        close(s.energy_ratio, energy),
        "{name}: energy ratio {} against {energy}",
        s.energy_ratio
    );
}
