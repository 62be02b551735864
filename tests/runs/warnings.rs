//! Keys that change nothing are warned about, on standard error, by `rsph check` as by `rsph
//! run`; particle files with points outside a periodic box are wrapped with a warning, and
//! files with two particles at one position are refused (issue 22, "Also").

use super::*;
use rsph::config::VolumesChoice;
use rsph::run::check;

/// A jitter and a seed on a lattice, a limiter without reconstruction: each warned about once,
/// naming its key, by both commands; the run still runs.
#[test]
fn ignored_keys_are_warned_about_by_check_and_run() {
    let config = example_path("advection-1d");
    let set = [
        "--set",
        "particles.jitter=0.3",
        "--set",
        "particles.seed=7",
        "--set",
        "scheme.limiter=mc",
        "--set",
        "time.final=0.01",
    ];
    let dir = scratch("warnings-run");
    let out = dir.join("out").to_string_lossy().into_owned();
    let mut run_args = vec!["run", config.as_str(), "--out", out.as_str()];
    run_args.extend(set);
    let mut check_args = vec!["check", config.as_str()];
    check_args.extend(set);
    for args in [check_args, run_args] {
        let (code, _, err, _) = rsph(&args);
        assert_eq!(code, Some(0), "{args:?}: {err}");
        for key in ["particles.jitter", "particles.seed", "scheme.limiter"] {
            let lines: Vec<&str> = err
                .lines()
                .filter(|l| l.starts_with("warning: ") && l.contains(&format!("`{key}`")))
                .collect();
            assert_eq!(lines.len(), 1, "{args:?}: {key}: {err}");
            assert!(lines[0].contains("is ignored"), "{}", lines[0]);
        }
    }
    // Without them, nothing to say.
    let (code, _, err, _) = rsph(&["check", &config]);
    assert_eq!(code, Some(0));
    assert!(!err.contains("warning"), "{err}");
}

/// Every example is free of warnings, and so is the `config.toml` a run writes of it (which
/// holds every key, at its default or not).
#[test]
fn the_examples_have_no_warnings() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        // The configurations; examples/ also holds the data files they read.
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let cfg = RunConfig::from_file(&path, &[]).unwrap();
        assert_eq!(cfg.warnings(), Vec::<String>::new(), "{path:?}");
        let written = RunConfig::from_toml(&cfg.to_toml(), "config.toml", &[]).unwrap();
        assert_eq!(written.warnings(), Vec::<String>::new(), "{path:?} written");
        assert_eq!(
            written, cfg,
            "{path:?}: the written configuration reads back the same"
        );
    }
}

/// A CSV particle file of `n` lattice points on the periodic unit interval, volume 1/n, with
/// `shift(i)` added to point i (n a power of 2, so that every shifted and wrapped coordinate
/// is exact).
fn points_file(dir: &Path, n: usize, shift: impl Fn(usize) -> f64) -> PathBuf {
    let mut text = String::from("x,volume\n");
    for i in 0..n {
        let x = (i as f64 + 0.5) / n as f64 + shift(i);
        text.push_str(&format!("{x:?},{:?}\n", 1.0 / n as f64));
    }
    let path = dir.join("points.csv");
    std::fs::write(&path, text).unwrap();
    path
}

/// 1D advection on the particles of `points` (a configuration of its own: the example's
/// `per_side` would be an ignored key).
fn on_file(dir: &Path, points: &Path) -> (PathBuf, RunConfig) {
    let text = format!(
        "[domain]\ndimension = 1\n[particles]\ndistribution = \"file\"\nfile = \"{}\"\n\
         [model]\nname = \"advection\"\nvelocity = [1.0]\n[initial]\nsolution = \"plane-wave\"\n\
         [time]\nfinal = 0.01\n",
        points.display()
    );
    let path = dir.join("run.toml");
    std::fs::write(&path, text).unwrap();
    let cfg = RunConfig::from_file(&path, &[]).unwrap();
    (path, cfg)
}

/// Points one box length to the left or right of their place: wrapped, with one warning that
/// counts them, and the same run as the file written inside the box.
#[test]
fn particles_outside_a_periodic_box_are_wrapped_with_a_warning() {
    let dir = scratch("warnings-wrap");
    let inside = points_file(&dir, 64, |_| 0.0);
    let (_, cfg) = on_file(&dir, &inside);
    let reference = run(&cfg, &RunOptions::default()).unwrap();
    assert!(reference.warnings.is_empty(), "{:?}", reference.warnings);
    // 7 points moved out: 3 to the right (i = 0, 10, 20), 4 to the left (i = 30, 40, 50, 60).
    let outside = points_file(&dir, 64, |i| match i {
        0 | 10 | 20 => 1.0,
        30 | 40 | 50 | 60 => -1.0,
        _ => 0.0,
    });
    let (config, cfg) = on_file(&dir, &outside);
    let r = run(&cfg, &RunOptions::default()).unwrap();
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    assert!(
        r.warnings[0].contains("7 of the 64 particles")
            && r.warnings[0].contains("points.csv")
            && r.warnings[0].contains("particle 0"),
        "{}",
        r.warnings[0]
    );
    // The wrapped coordinates are exact: the same run bit for bit.
    assert_eq!(r.states, reference.states);
    let (code, _, err, _) = rsph(&["check", &config.to_string_lossy()]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(err.matches("warning: ").count(), 1, "{err}");
    assert!(err.contains("7 of the 64 particles"), "{err}");
}

/// Two particles at one position (here after wrapping: point 3 again, one box length away,
/// as point 57) are refused on every path, naming both, before any volume is computed.
#[test]
fn duplicate_particles_are_refused_naming_both() {
    let dir = scratch("warnings-duplicates");
    let n = 64;
    let path = points_file(&dir, n, |i| {
        if i == 57 {
            (3.0 - 57.0) / n as f64 + 1.0
        } else {
            0.0
        }
    });
    let (_, base) = on_file(&dir, &path);
    for volumes in [
        VolumesChoice::Given,
        VolumesChoice::KernelSum,
        VolumesChoice::Voronoi,
    ] {
        let mut cfg = base.clone();
        cfg.particles.volumes = volumes;
        let e = format!("{:#}", check(&cfg, None).unwrap_err());
        assert!(
            e.contains("key `particles.file`")
                && e.contains("points.csv")
                && e.contains("particles 3 and 57"),
            "{volumes:?}: {e}"
        );
    }
}
