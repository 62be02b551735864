//! Tests of the configuration layer: defaults, overrides, round trips and errors naming the key.

use super::*;

/// A small valid configuration (2D acoustics, 16² lattice) that tests elsewhere in the crate
/// start from too.
pub(crate) const BASE: &str = r#"
[domain]
dimension = 2
[particles]
distribution = "lattice"
per_side = 16
[model]
name = "acoustics"
c0 = 1.0
[initial]
solution = "plane-wave"
modes = [1, 2]
[time]
final = 0.5
"#;

#[test]
fn parses_with_defaults_and_overrides() {
    let c = RunConfig::from_toml(
        BASE,
        "base",
        &[
            "kernel.eta=2".into(),
            "particles.per_side=32".into(),
            "kernel.name=gaussian".into(),
        ],
    )
    .unwrap();
    assert_eq!(c.kernel.eta, 2.0);
    assert_eq!(c.kernel.name, KernelKind::Gaussian);
    assert_eq!(c.particles.per_side, Some(32));
    assert_eq!(c.time.cfl, 0.5);
    assert_eq!(c.time.integrator, Integrator::Euler);
    assert_eq!(c.scheme.limiter, Limiter::VanLeer);
    assert_eq!(c.particles.volumes, VolumesChoice::Given);
    assert_eq!(c.model.parameters["c0"], ParameterValue::Number(1.0));
    assert_eq!(c.domain.periodic(), [true; 3]);
    // Round trip through TOML.
    let again = RunConfig::from_toml(&c.to_toml(), "again", &[]).unwrap();
    assert_eq!(again, c);
}

fn err(text: &str, overrides: &[&str]) -> String {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    RunConfig::from_toml(text, "case.toml", &o)
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_input_names_the_key() {
    let unknown = err(
        &BASE.replace("per_side = 16", "per_side = 16\nspacing = 3"),
        &[],
    );
    assert!(
        unknown.contains("particles") && unknown.contains("spacing"),
        "{unknown}"
    );
    let wrong_type = err(BASE, &["particles.per_side=\"many\""]);
    assert!(wrong_type.contains("particles.per_side"), "{wrong_type}");
    assert!(err(BASE, &["domain.length=[1.0]"]).contains("domain.length"));
    assert!(err(BASE, &["domain.dimension=4"]).contains("domain.dimension"));
    assert!(err(BASE, &["kernel"]).contains("--set kernel"));
    assert!(err(BASE, &["time.final.x=1"]).contains("time.final"));
    assert!(err("[domain\n", &[]).contains("case.toml"));
    assert!(err(&BASE.replace("final = 0.5", ""), &[]).contains("final"));
    assert!(err(BASE, &["initial.modes=[1]"]).contains("initial.modes"));
    assert!(
        err(
            BASE,
            &["particles.distribution=hexagonal", "domain.dimension=3"]
        )
        .contains("hexagonal")
    );
    let formula = err(BASE, &["initial.formula=[\"x\"]"]);
    assert!(formula.contains("initial.formula"), "{formula}");
}

/// Every closed set of choices is an enum whose error names the key and lists the accepted
/// values.
#[test]
fn unknown_keywords_list_the_accepted_ones() {
    for (key, value, listed) in [
        ("particles.distribution", "grid", "lattice"),
        ("particles.volumes", "exact", "kernel-sum"),
        ("kernel.name", "spline", "wendland-c2"),
        ("kernel.width", "adaptive", "voronoi"),
        ("time.integrator", "rk4", "ssp-rk3"),
        ("scheme.singular", "ignore", "regularize"),
        ("scheme.reconstruction", "weno", "muscl"),
        ("scheme.limiter", "superbee", "van-leer"),
        ("scheme.pair_correction", "exact", "consistent"),
        ("scheme.correction_solver", "lu", "two-level"),
        ("output.compression", "lz4", "zlib"),
        ("initial.solution", "bump", "gaussian-pulse"),
    ] {
        let e = err(BASE, &[&format!("{key}={value}")]);
        assert!(
            e.contains(key) && e.contains(value) && e.contains(listed),
            "{key}: {e}"
        );
    }
}

/// The library enums read here print under the same names (`name()`) as serde reads them.
#[test]
fn library_choices_read_and_print_the_same_names() {
    let read =
        |key: &str, value: &str| RunConfig::from_toml(BASE, "base", &[format!("{key}={value}")]);
    for k in KernelKind::ALL {
        assert_eq!(read("kernel.name", k.name()).unwrap().kernel.name, k);
    }
    for i in [Integrator::Euler, Integrator::SspRk2, Integrator::SspRk3] {
        assert_eq!(
            read("time.integrator", i.name()).unwrap().time.integrator,
            i
        );
    }
    for l in Limiter::ALL {
        assert_eq!(read("scheme.limiter", l.name()).unwrap().scheme.limiter, l);
    }
    for w in [KernelWidth::Uniform, KernelWidth::Voronoi] {
        assert_eq!(read("kernel.width", w.name()).unwrap().kernel.width, w);
    }
}

#[test]
fn the_fast_preset_fills_in_the_keys_not_given() {
    let fast = |extra: &[&str]| {
        let mut o: Vec<String> = vec!["scheme.preset=fast".into()];
        o.extend(extra.iter().map(|s| s.to_string()));
        RunConfig::from_toml(BASE, "base", &o).unwrap()
    };
    // On a lattice: MUSCL, the κ = 1/3 blend, unbounded, SSP-RK3 at CFL 1.8, η = 0.75.
    let c = fast(&[]);
    assert_eq!(c.scheme.reconstruction, ReconstructionChoice::Muscl);
    assert_eq!(c.scheme.limiter, Limiter::ThirdOrder);
    assert!(!c.scheme.bounded);
    assert_eq!(c.time.integrator, Integrator::SspRk3);
    assert_eq!(c.time.cfl, 1.8);
    assert_eq!(c.kernel.eta, 0.75);
    // On other sets the wider kernel; keys given explicitly are kept.
    let c = fast(&["particles.distribution=jittered", "time.cfl=1.5"]);
    assert_eq!(c.kernel.eta, 1.2);
    assert_eq!(c.time.cfl, 1.5);
    // The written configuration reads back equal.
    let again = RunConfig::from_toml(&c.to_toml(), "written", &[]).unwrap();
    assert_eq!(again, c);
    // "paper" changes nothing.
    let paper = RunConfig::from_toml(BASE, "base", &["scheme.preset=paper".into()]).unwrap();
    let plain = RunConfig::from_toml(BASE, "base", &[]).unwrap();
    assert_eq!(paper.scheme.reconstruction, plain.scheme.reconstruction);
    assert_eq!(
        (paper.time.cfl, paper.kernel.eta),
        (plain.time.cfl, plain.kernel.eta)
    );
    // Unknown names are refused under the key, with the known ones.
    let e = RunConfig::from_toml(BASE, "base", &["scheme.preset=quick".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("scheme.preset") && e.contains("quick") && e.contains("paper, fast"),
        "{e}"
    );
}
