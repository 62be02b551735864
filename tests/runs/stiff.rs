//! The time step with a stiff zero-order term (`docs/theory.md` §7, "Damping and the time
//! step"): issue 22, defect 9.

use super::*;
use rsph::run::check;

/// `examples/variable-coefficient-1d.toml` with `model.sigma = 1e4` (B0 = σ I): the CFL step
/// (2.7e-3 on 200 particles) made `Δt σ ≈ 27`, so the run grew 26-fold per step and
/// overflowed. The damping bound `CFL · 2 / σ = 1e-4` now sets the step.
#[test]
fn a_stiff_damping_sets_the_time_step_and_the_run_converges() {
    let cfg = example("variable-coefficient-1d", &["model.sigma=1e4"]);
    let text = check(&cfg, None).unwrap();
    assert!(
        text.contains("first Δt = 1.0000e-4")
            && text.contains("damping bound CFL·2/‖B0‖ = 1.0000e-4 with ‖B0‖ = 1.0000e4")
            && text.contains("set by the damping"),
        "{text}"
    );
    let r = run(&cfg, &RunOptions::default()).unwrap();
    // 0.5 / 1e-4 steps, 2500 to each of the two output times: the bound, independently.
    assert_eq!(r.summary.steps, 5000);
    // The damping pulls the state onto the manufactured solution: the error is below that of
    // the example's σ = 0.5 (measured 3.1e-2 there, 1.2e-5 here), and far from the ~1e292 of
    // the unstable run.
    let mild = run(
        &example("variable-coefficient-1d", &[]),
        &RunOptions::default(),
    )
    .unwrap();
    let (stiff, mild) = (r.summary.l2_error.unwrap(), mild.summary.l2_error.unwrap());
    assert!(
        stiff < mild && stiff < 1e-3,
        "L2 error {stiff} (σ = 0.5: {mild})"
    );
}

/// A damping so stiff that the run would take 5e11 steps of 1e-12: said before anything is
/// stepped, with the bound that sets the step.
#[test]
fn a_step_count_beyond_1e7_is_warned_about() {
    let (code, _, err, _) = rsph(&[
        "check",
        &example_path("variable-coefficient-1d"),
        "--set",
        "model.sigma=1e12",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("warning: key `time.final`: the time step 1.000e-12")
            && err.contains("‖B0‖ = 1.000e12")
            && err.contains("needs about 5.0e11 steps"),
        "{err}"
    );
    let (_, _, err, _) = rsph(&["check", &example_path("variable-coefficient-1d")]);
    assert!(!err.contains("warning"), "{err}");
}
