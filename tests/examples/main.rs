//! End-to-end: every file of `examples/` runs as a user would run it, and its output is read back
//! and checked against independent numbers (the exact solution evaluated here, conservation,
//! the L2 error recomputed from the written arrays). A restart from a checkpoint reproduces the
//! uninterrupted run bitwise.

mod boundary;
mod reference;

use boundary::{check_boundary_points, check_outflow};
use reference::{REFERENCE, check_reference};
use rsph::config::RunConfig;
use rsph::run::{RunOptions, run};
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

fn examples() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("examples directory")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("e2e")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn every_example_runs_and_its_output_reads_back() {
    let files = examples();
    assert_eq!(
        files.len(),
        REFERENCE.len(),
        "one stored reference per example: {files:?}"
    );
    for file in files {
        let name = file.file_stem().unwrap().to_string_lossy().into_owned();
        let cfg = RunConfig::from_file(&file, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
        let out = scratch(&name);
        let result = run(
            &cfg,
            &RunOptions {
                out_dir: Some(out.clone()),
                ..Default::default()
            },
        )
        .unwrap_or_else(|e| panic!("{name}: {e:#}"));
        let s = &result.summary;
        check_reference(&name, s);
        assert_eq!(s.final_time, cfg.time.final_time, "{name}");
        assert!(s.steps > 0, "{name}");

        // summary.json has the documented keys.
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        for key in [
            "particles",
            "steps",
            "final_time",
            "wall_seconds",
            "particle_steps_per_second",
            "mass_relative_drift",
            "energy_ratio",
            "l2_error",
        ] {
            assert!(json.get(key).is_some(), "{name}: summary.json lacks {key}");
        }
        assert_eq!(json["particles"].as_u64().unwrap() as usize, s.particles);

        // The last frame holds the final state; its error arrays reproduce the L2 error.
        let pvd = std::fs::read_to_string(out.join("frames.pvd")).unwrap();
        let last = pvd
            .rsplit("file=\"")
            .next()
            .unwrap()
            .split('"')
            .next()
            .unwrap();
        let frame = rsph::io::read_vtu(out.join(last)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(frame.len(), s.particles, "{name}");
        let volume = &frame.array("volume").expect("volume array").values;
        assert!(frame.array("id").is_some(), "{name}: id array");
        let p = result.states.len() / s.particles;
        let errors: Vec<&rsph::io::VtuArray> = frame
            .arrays
            .iter()
            .filter(|a| a.name.starts_with("error_"))
            .collect();
        // Every unknown is written under its name, vectors padded to 3 components with zeros:
        // the written values are the final states bitwise.
        assert_eq!(
            result.variables.iter().map(|v| v.2).sum::<usize>(),
            p,
            "{name}"
        );
        for (var, offset, len) in &result.variables {
            let a = frame
                .array(var)
                .unwrap_or_else(|| panic!("{name}: no array {var}"));
            assert!(a.components >= *len, "{name}: {var}");
            for i in 0..s.particles {
                for c in 0..a.components {
                    let expected = if c < *len {
                        result.states[i * p + offset + c]
                    } else {
                        0.0
                    };
                    assert_eq!(
                        a.values[i * a.components + c],
                        expected,
                        "{name}: {var}[{c}] of particle {i}"
                    );
                }
            }
        }
        if let Some(l2) = s.l2_error {
            assert!(
                !errors.is_empty(),
                "{name}: no error arrays despite an exact solution"
            );
            let sum: f64 = (0..s.particles)
                .map(|i| {
                    volume[i]
                        * errors
                            .iter()
                            .map(|a| {
                                (0..a.components)
                                    .map(|c| a.values[i * a.components + c].powi(2))
                                    .sum::<f64>()
                            })
                            .sum::<f64>()
                })
                .sum();
            // Same sum in another order: agreement to round-off.
            assert!(
                (sum.sqrt() - l2).abs() <= 1e-12 * l2.max(1e-300),
                "{name}: {} vs {l2}",
                sum.sqrt()
            );
            assert!(l2.is_finite() && l2 < 1.0, "{name}: L2 error {l2}");
        }
        // Conservation (no example but the manufactured one has sources or damping).
        if cfg.model.name != "variable-acoustics" {
            assert!(
                s.mass_relative_drift < 1e-12,
                "{name}: mass drift {}",
                s.mass_relative_drift
            );
            assert!(
                s.energy_ratio <= 1.0 + 1e-12,
                "{name}: energy ratio {}",
                s.energy_ratio
            );
        }
        let csv = std::fs::read_to_string(out.join("diagnostics.csv")).unwrap();
        if !cfg.boundary.is_empty() {
            check_outflow(&name, &cfg, s, &csv);
            check_boundary_points(&name, &cfg, &out);
            assert!(
                json.get("boundary_outflow").is_some(),
                "{name}: summary.json"
            );
        }
        assert_eq!(
            csv.lines().count(),
            s.steps + 2,
            "{name}: header + initial row + one row per step"
        );
    }
}

#[test]
fn advection_example_matches_the_exact_solution_written_here() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/advection-1d.toml");
    let cfg = RunConfig::from_file(&file, &[]).unwrap();
    let out = scratch("advection-exact");
    let r = run(
        &cfg,
        &RunOptions {
            out_dir: Some(out.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    let frame = rsph::io::read_vtu(out.join("frame_00004.vtu")).unwrap();
    let u = &frame.array("u").unwrap().values;
    let err = &frame.array("error_u").unwrap().values;
    for (i, x) in frame.points.iter().enumerate() {
        // u(x, 1) = sin(2π(x − 1)) for speed 1: the written error is u_i − that.
        let exact = (TAU * (x[0] - 1.0)).sin();
        assert!((err[i] - (u[i] - exact)).abs() < 1e-14, "particle {i}");
        assert_eq!(u[i], r.states[i], "the frame holds the final state bitwise");
    }
    // First-order upwind-like diffusion on 200 particles: the error is a few percent
    // (docs/convergence.md); a broken scheme gives O(1).
    let l2 = r.summary.l2_error.unwrap();
    assert!(l2 > 1e-3 && l2 < 0.1, "L2 error {l2}");
}

fn restart_matches(example: &str, stop: usize) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(example);
    let cfg = RunConfig::from_file(&file, &[]).unwrap();
    let whole = run(&cfg, &RunOptions::default()).unwrap();
    let out = scratch(&format!("restart-{example}"));
    let part = run(
        &cfg,
        &RunOptions {
            out_dir: Some(out.clone()),
            stop_after_steps: Some(stop),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(part.summary.steps, stop);
    let rest = run(
        &cfg,
        &RunOptions {
            out_dir: Some(out.clone()),
            restart: Some(out.join("checkpoint.rsphck")),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(rest.summary.steps, whole.summary.steps);
    assert_eq!(
        rest.states, whole.states,
        "{example}: restarted states differ"
    );
    assert_eq!(
        rest.positions, whole.positions,
        "{example}: restarted positions differ"
    );
    assert_eq!(rest.summary.l2_error, whole.summary.l2_error);
    assert_eq!(
        rest.summary.boundary_outflow, whole.summary.boundary_outflow,
        "{example}: outflow totals"
    );
    assert_eq!(
        rest.summary.mass_relative_drift,
        whole.summary.mass_relative_drift
    );
    assert_eq!(
        rest.summary.spacetime_l2_error,
        whole.summary.spacetime_l2_error
    );
}

#[test]
fn restart_from_a_checkpoint_is_bitwise_the_uninterrupted_run() {
    restart_matches("acoustics-2d.toml", 37);
    // Moving particles: the neighbour lists are rebuilt from the checkpointed reference positions.
    restart_matches("moving-particles-2d.toml", 13);
    // Boundaries: the outflow totals continue from the checkpoint.
    restart_matches("acoustics-2d-absorbing.toml", 51);
}

#[test]
fn a_bad_configuration_names_the_key() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/acoustics-2d.toml");
    // Ranges belong to the libraries that own them; `rsph check` and `rsph run` report them
    // under the key that set them.
    let checked = |set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        let cfg = RunConfig::from_file(&file, &set).unwrap();
        format!("{:#}", rsph::run::check(&cfg, None).unwrap_err())
    };
    for (set, key) in [
        (&["kernel.eta=-1"][..], "kernel.eta"),
        // Euler is measured stable up to CFL 1.5 (`Integrator::max_cfl`).
        (&["time.cfl=1.6"], "time.cfl"),
        (&["scheme.skin=-1"], "scheme.skin"),
        (&["time.max_dt=0"], "time.max_dt"),
        (&["scheme.min_rcond=2"], "scheme.min_rcond"),
        (
            &["scheme.singular=regularize", "scheme.lambda=0"],
            "scheme.lambda",
        ),
        (&["scheme.reconstruction=muscl"], "scheme.reconstruction"),
        (&["kernel.width=voronoi"], "kernel.width"),
        (
            &["particles.distribution=jittered", "particles.jitter=0.7"],
            "particles.jitter",
        ),
        (
            &["particles.distribution=mapped", "particles.amplitude=1.5"],
            "particles.amplitude",
        ),
        (&["domain.length=[1.0, -2.0]"], "domain"),
        (&["model.c0=-1"], "model.c0"),
        (&["initial.amplitude=nan"], "initial.amplitude"),
        (&["output.interval=1e-300"], "output.interval"),
        (&["initial.solution=manufactured"], "initial.solution"),
        (
            &[
                "scheme.pair_correction=consistent",
                "scheme.correction_tolerance=0",
            ],
            "scheme.correction_tolerance",
        ),
        (
            &[
                "scheme.pair_correction=consistent",
                "scheme.correction_max_iterations=0",
            ],
            "scheme.correction_max_iterations",
        ),
    ] {
        let e = checked(set);
        assert!(e.contains(&format!("key `{key}`")), "{set:?}: {e}");
    }
    let e = checked(&["time.cfl=1.6"]);
    assert!(e.contains("1.6 is outside (0, 1.5]"), "{e}");
    let cfg = RunConfig::from_file(&file, &["model.speed=2".into()]).unwrap();
    let e = format!("{:#}", run(&cfg, &RunOptions::default()).unwrap_err());
    assert!(e.contains("model.speed") && e.contains("c0"), "{e}");
    let cfg = RunConfig::from_file(&file, &["model.name=maxwell".into()]).unwrap();
    let e = format!("{:#}", run(&cfg, &RunOptions::default()).unwrap_err());
    assert!(e.contains("model.name") && e.contains("3"), "{e}");
    let cfg = RunConfig::from_file(
        &file,
        &[
            "initial.formula=[\"sin(w*x)\", \"0\", \"0\"]".into(),
            "initial.solution=formula".into(),
        ],
    )
    .unwrap();
    let e = format!("{:#}", run(&cfg, &RunOptions::default()).unwrap_err());
    assert!(e.contains("initial.formula[0]") && e.contains("'w'"), "{e}");
    let e = RunConfig::from_file(Path::new("no/such/file.toml"), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("no/such/file.toml"), "{e}");
}

#[test]
fn formula_with_t_is_an_exact_solution() {
    // A square wave advected at speed 1: signum(sin(2π(x − t))) is exact; the scheme smears it,
    // so only the first-order L1-type decay of its error is asserted loosely here.
    let text = r#"
[domain]
dimension = 1
[particles]
distribution = "lattice"
per_side = 100
[model]
name = "advection"
velocity = [1.0]
[initial]
solution = "formula"
formula = ["signum(sin(2*PI*(x - t)))"]
[time]
final = 0.5
"#;
    let cfg = RunConfig::from_toml(text, "square", &[]).unwrap();
    let r = run(&cfg, &RunOptions::default()).unwrap();
    let l2 = r
        .summary
        .l2_error
        .expect("t in the formula makes it the exact solution");
    // The exact initial error is zero, the final one O(1e-1) for a smeared discontinuity.
    assert!(
        r.errors[0].1 == 0.0 && l2 > 0.05 && l2 < 0.6,
        "errors {:?}",
        r.errors
    );
}

#[test]
fn compressive_transport_moves_the_particles_and_converges() {
    // 1D advection at c = 1 on particles moving with a(x) = 0.2 sin(2πx) (div a ≠ 0), with the
    // manufactured source of u* = sin(2π(x − t/2)) (docs/models.md, `advection-compressive`).
    let config = |n: usize| {
        let text = format!(
            r#"
[domain]
dimension = 1
[particles]
distribution = "lattice"
per_side = {n}
[model]
name = "advection-compressive"
velocity = [1.0]
amplitude = 0.2
[initial]
solution = "manufactured"
[time]
final = 0.5
"#
        );
        RunConfig::from_toml(&text, "compressive", &[]).unwrap()
    };
    let coarse = run(&config(100), &RunOptions::default()).unwrap();
    let fine = run(&config(200), &RunOptions::default()).unwrap();
    // The particles follow dx/dt = A sin(2πx): tan(πx(t)) = tan(πx0) exp(2πA t), up to the
    // O(Δt) error of the explicit Euler step.
    let growth = (TAU * 0.2 * 0.5).exp();
    let mut moved = 0.0f64;
    for (i, &x) in fine.positions.iter().enumerate() {
        let x0 = (i as f64 + 0.5) / 200.0;
        let exact = ((std::f64::consts::PI * x0).tan() * growth)
            .atan()
            .rem_euclid(std::f64::consts::PI)
            / std::f64::consts::PI;
        let d = (x - exact).abs();
        assert!(d.min(1.0 - d) < 2e-3, "particle {i}: {x} vs {exact}");
        moved = moved.max((x - x0).abs());
    }
    assert!(moved > 0.09, "largest displacement {moved}");
    // First order: the error halves with h.
    let (e1, e2) = (
        coarse.summary.l2_error.unwrap(),
        fine.summary.l2_error.unwrap(),
    );
    assert!(
        e2 < 0.05 && (1.8..2.2).contains(&(e1 / e2)),
        "errors {e1}, {e2}"
    );
}

#[test]
fn the_correction_solvers_of_the_command_line_agree() {
    // 2D acoustics on a jittered set with Voronoi volumes and consistent pair vectors: the
    // sparse Cholesky, the two-level and the block-Jacobi conjugate gradient solve the same
    // system to 1e-12, so the runs agree to the error's own digits (1e-9 relative: the
    // correction's conditioning on 576 particles times the tolerance).
    let text = r#"
[domain]
dimension = 2
[particles]
distribution = "jittered"
jitter = 0.4
per_side = 24
volumes = "voronoi"
[model]
name = "acoustics"
c0 = 1.0
[initial]
solution = "plane-wave"
modes = [1, 1]
[scheme]
pair_correction = "consistent"
[time]
final = 0.1
"#;
    let l2 = |solver: &str| {
        let set = format!("scheme.correction_solver={solver}");
        let cfg = RunConfig::from_toml(text, "solvers", &[set]).unwrap();
        let r = run(&cfg, &RunOptions::default()).unwrap();
        let c = r.summary.correction.expect("a correction report");
        assert!(
            c.zero_order_residual < 1e-11 && c.first_order_residual < 1e-11,
            "{solver}: {c:?}"
        );
        (r.summary.l2_error.expect("an exact solution"), c.iterations)
    };
    let (chol, _) = l2("cholesky");
    let (two, it_two) = l2("two-level");
    let (cg, it_cg) = l2("cg");
    for (name, e) in [("two-level", two), ("cg", cg)] {
        assert!((e / chol - 1.0).abs() < 1e-9, "{name}: {e} vs {chol}");
    }
    assert!(
        it_two < it_cg,
        "two-level {it_two} against cg {it_cg} iterations"
    );
}

#[test]
fn voronoi_widths_run_uniformly_random_1d_sets() {
    // 300 uniform random points with η = 1.5: gaps wider than the support 3h, which the fixed
    // kernel refuses (the error names the key to change); with kernel.width = "voronoi" a
    // constant state (an exact solution, formula with t) stays constant to round-off: 95 steps,
    // each adding at most about 1e-14 of the value (sums of ~20 terms; measured 4.3e-13 in
    // all), and a sine converges against the same run on 150 particles.
    let text = r#"
[domain]
dimension = 1
[particles]
distribution = "random"
seed = 7
per_side = 300
volumes = "voronoi"
[model]
name = "advection"
velocity = [1.0]
[initial]
solution = "formula"
formula = ["2.5 + 0*t"]
[scheme]
pair_correction = "consistent"
correction_solver = "cholesky"
[time]
final = 0.25
integrator = "ssp-rk3"
"#;
    let fixed = RunConfig::from_toml(text, "random-1d", &[]).unwrap();
    let e = format!("{:#}", run(&fixed, &RunOptions::default()).unwrap_err());
    assert!(e.contains("eta") || e.contains("kernel"), "{e}");
    let widths = ["kernel.width=voronoi".to_owned()];
    let cfg = RunConfig::from_toml(text, "random-1d", &widths).unwrap();
    let r = run(&cfg, &RunOptions::default()).unwrap();
    let l2 = r.summary.l2_error.expect("an exact solution");
    assert!(l2 < 95.0 * 1e-14 * 2.5, "constant state drifted by {l2:e}");

    let sine = |n: usize| {
        let mut set = widths.to_vec();
        set.extend([
            format!("particles.per_side={n}"),
            "initial.solution=\"plane-wave\"".to_owned(),
            "initial.modes=[1]".to_owned(),
        ]);
        let cfg =
            RunConfig::from_toml(&text.replace("formula = [\"2.5 + 0*t\"]", ""), "sine", &set)
                .unwrap();
        run(&cfg, &RunOptions::default())
            .unwrap()
            .summary
            .l2_error
            .unwrap()
    };
    let (coarse, fine) = (sine(150), sine(300));
    assert!(fine < 0.8 * coarse, "{coarse} → {fine}");

    // 20 particles: the widest support would pass half the box; the error names the particle.
    let mut few = widths.to_vec();
    few.push("particles.per_side=20".to_owned());
    let cfg = RunConfig::from_toml(text, "random-1d", &few).unwrap();
    let e = format!("{:#}", run(&cfg, &RunOptions::default()).unwrap_err());
    assert!(
        e.contains("kernel width 'voronoi': particle") && e.contains("half the periodic box"),
        "{e}"
    );
}

#[test]
fn bad_3d_geometry_is_named_with_its_file_and_key() {
    let example =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/acoustics-3d-sphere-stl.toml");
    let dir = scratch("bad-3d-geometry");
    std::fs::create_dir_all(&dir).unwrap();
    let stl = std::fs::read_to_string(example.with_file_name("sphere.stl")).unwrap();
    // The first facet removed (7 lines after `solid`): three edges open.
    let open: Vec<&str> = stl
        .lines()
        .enumerate()
        .filter(|(k, _)| !(1..8).contains(k))
        .map(|(_, l)| l)
        .collect();
    std::fs::write(dir.join("open.stl"), open.join("\n")).unwrap();
    std::fs::write(dir.join("part.obj"), "v 0 0 0\n").unwrap();
    std::fs::write(dir.join("sphere.stl"), &stl).unwrap();
    let text = std::fs::read_to_string(&example).unwrap();
    let checked = |text: String| {
        let path = dir.join("case.toml");
        std::fs::write(&path, text).unwrap();
        match RunConfig::from_file(&path, &[]) {
            Ok(cfg) => format!("{:#}", rsph::run::check(&cfg, None).unwrap_err()),
            Err(e) => format!("{e:#}"),
        }
    };
    let e = checked(text.replace("sphere.stl", "open.stl"));
    assert!(
        e.contains("key `shape[0].file`") && e.contains("open.stl") && e.contains("not closed"),
        "{e}"
    );
    let e = checked(text.replace("sphere.stl", "part.obj"));
    assert!(
        e.contains("part.obj") && e.contains("unknown extension"),
        "{e}"
    );
    let e = checked(text.replace("sphere.stl", "missing.stl"));
    assert!(
        e.contains("key `shape[0].file`") && e.contains("missing.stl"),
        "{e}"
    );
    let e = checked(text.replace(
        "kind = \"surface\"",
        "kind = \"ball\"\ncenter = [0.0, 0.0]\nradius = 0.3",
    ));
    assert!(
        e.contains("key `shape[0].center`") && e.contains("a point of space has 3"),
        "{e}"
    );
    let e = checked(text.replace(
        "kind = \"surface\"",
        "kind = \"disk\"\ncenter = [0.0, 0.0]\nradius = 0.3",
    ));
    assert!(
        e.contains("shape[0].kind") && e.contains("2D; this box is 3D"),
        "{e}"
    );
    let e = checked(text.replace("tags = [\"sphere\"]", "tags = [\"ball\"]"));
    assert!(
        e.contains("key `boundary[0].tags`") && e.contains("tag 'ball'"),
        "{e}"
    );
}
