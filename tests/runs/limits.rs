//! Configurations that pass the checks of their keys but ask for more than a run can give:
//! refused with a clear error before anything is allocated, in `rsph check` as in `rsph run`.

use super::*;
use rsph::run::{available_memory, check};
use std::time::{Duration, Instant};

#[test]
fn too_many_output_times_are_refused_by_check_and_run() {
    for set in [
        vec!["output.interval=1e-300"],
        vec!["time.final=1e300", "output.interval=1"],
    ] {
        let cfg = example("advection-1d", &set);
        let e = format!("{:#}", check(&cfg, None).unwrap_err());
        assert!(
            e.contains("key `output.interval`") && e.contains("output times, more than 1e5"),
            "{set:?}: {e}"
        );
        let dir = scratch("limits-frames");
        let e = failure(run_into(&cfg, &dir, How::default()));
        assert!(e.contains("key `output.interval`"), "{set:?}: {e}");
        assert_eq!(listing(&dir), Vec::<String>::new(), "nothing written");
    }
    let (code, _, err, _) = rsph(&[
        "check",
        &example_path("advection-1d"),
        "--set",
        "output.interval=1e-300",
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("1e-300 up to time.final = 1"), "{err}");
}

#[test]
fn a_particle_set_larger_than_the_memory_is_refused_with_the_estimate() {
    let Some(available) = available_memory() else {
        return; // Nothing is enforced where the available memory is unknown.
    };
    // 1e9 particles in 1D (192 GB) and 65535² in 2D (2 TB): refused before they are made.
    for (name, set, needed) in [
        ("advection-1d", "particles.per_side=1000000000", 1.9e11),
        ("acoustics-2d", "particles.per_side=65535", 2e12),
    ] {
        if available > needed {
            continue;
        }
        let cfg = example(name, &[set]);
        let start = Instant::now();
        let e = format!("{:#}", check(&cfg, None).unwrap_err());
        assert!(
            e.contains("key `particles.per_side`")
                && e.contains("particles need an estimated")
                && e.contains("of memory available"),
            "{name}: {e}"
        );
        let dir = scratch("limits-memory").join("out");
        let e = failure(run_into(&cfg, &dir, How::default()));
        assert!(e.contains("particles need an estimated"), "{name}: {e}");
        assert!(!dir.exists(), "a refused run creates no directory");
        assert!(
            start.elapsed() < Duration::from_secs(2),
            "refused before allocating"
        );
    }
    // `rsph check` prints the estimate of what it accepts.
    let (code, out, err, _) = rsph(&["check", &example_path("acoustics-2d")]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        out.contains("memory: estimated")
            && out.contains("bytes per particle")
            && out.contains("measured after it"),
        "{out}"
    );
}

#[test]
fn threads_are_bounded_and_zero_is_an_error() {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let file = example_path("advection-1d");
    let dir = scratch("limits-threads");
    let out = dir.join("run");
    let out = out.to_str().unwrap();
    for (n, says) in [
        ("0".to_owned(), "at least 1".to_owned()),
        ("100000000".to_owned(), format!("at most {}", 4 * cores)),
        (
            (4 * cores + 1).to_string(),
            format!("at most {}", 4 * cores),
        ),
    ] {
        let (code, _, err, took) = rsph(&["run", &file, "--threads", &n, "--out", out]);
        assert_eq!(code, Some(1), "--threads {n}: {err}");
        assert!(
            err.contains(&format!("--threads {n}")) && err.contains(&says),
            "{err}"
        );
        assert!(took < Duration::from_secs(5), "--threads {n}: {took:?}");
    }
    assert!(!Path::new(out).exists(), "nothing written");
    let (code, _, err, _) = rsph(&[
        "run",
        &file,
        "--threads",
        &(4 * cores).to_string(),
        "--out",
        out,
    ]);
    assert_eq!(code, Some(0), "{err}");
    let (_, help, _, _) = rsph(&["run", "--help"]);
    assert!(help.contains("from 1 to 4 per core"), "{help}");
}
