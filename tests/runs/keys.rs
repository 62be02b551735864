//! Values that pass their own checks but break a later computation are reported under the key
//! that set them, not under the key whose computation failed.

use super::*;
use rsph::run::check;

fn error_of(name: &str, set: &[&str]) -> String {
    format!("{:#}", check(&example(name, set), None).unwrap_err())
}

#[test]
fn overflowing_parameters_and_lengths_are_blamed_on_their_keys() {
    let e = error_of("acoustics-2d", &["model.c0=1e308"]);
    assert!(
        e.starts_with("key `model.c0`: ") && e.contains("1e308"),
        "{e}"
    );
    let e = error_of("general-1d", &["model.flux=[[[0.0, 1e300], [1e300, 0.0]]]"]);
    assert!(e.starts_with("key `model.flux[0][0][1]`: "), "{e}");
    for lengths in ["[1e300, 1e300]", "[1e-160, 1e-160]"] {
        let e = error_of("acoustics-2d", &[&format!("domain.length={lengths}")]);
        assert!(e.starts_with("key `domain.length`: "), "{lengths}: {e}");
    }
    // A wave vector that underflows in a box whose volume does not.
    let e = error_of(
        "acoustics-2d",
        &["domain.length=[1e200, 1e-200]", "initial.modes=[1, 0]"],
    );
    assert!(e.starts_with("key `domain.length`: "), "{e}");
    // Zero modes are the modes' fault.
    let e = error_of("acoustics-2d", &["initial.modes=[0, 0]"]);
    assert!(e.starts_with("key `initial.modes`: "), "{e}");
}

#[test]
fn the_matrices_of_the_general_model_are_blamed_on_their_own_key() {
    let e = error_of(
        "general-1d",
        &["model.symmetriser=[[-1.0, 0.0], [0.0, 1.0]]"],
    );
    assert!(
        e.starts_with("key `model.symmetriser`: ") && e.contains("A0"),
        "{e}"
    );
    let e = error_of(
        "general-1d",
        &["model.symmetriser=[[1.0, 0.5], [0.0, 1.0]]"],
    );
    assert!(e.starts_with("key `model.symmetriser`: "), "{e}");
    let e = error_of("general-1d", &["model.flux=[[[0.0, 1.0], [2.0, 0.0]]]"]);
    assert!(
        e.starts_with("key `model.flux`: ") && e.contains("F^1"),
        "{e}"
    );
    let e = error_of("general-1d", &["model.symmetriser=[[1.0, 0.0]]"]);
    assert!(e.starts_with("key `model.symmetriser`: "), "{e}");
}
