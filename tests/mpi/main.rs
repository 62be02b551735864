//! Distributed runs through MPI (feature `mpi`, `docs/scaling.md`): `mpirun -np k rsph run`
//! for k = 1–4 on the 2-core machine (`--oversubscribe`) writes, for the examples that can be
//! distributed, the serial run's frames (the states of every particle bitwise, read back
//! through the `.pvtu` indices), its checkpoint (bitwise) and its diagnostics (the step sizes
//! bitwise, the sums to round-off), its particle CSV files (byte for byte) and its probes (to
//! round-off); a run stopped on 3 ranks continues on 2 bitwise (fixed and moving particles); bad
//! input ends every rank with a clear message.

use rsph::io::{Checkpoint, VtuData, read_pvtu, read_vtu};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The examples compared: first order and MUSCL, periodic boxes, walls, absorbing, inflow and
/// traction-free faces, a region with curved walls, the consistent pair coefficients (two-level
/// and Cholesky solvers; periodic, in a box with walls, in a polygon region) and Voronoi kernel
/// widths on disordered sets, moving particles (migrating between the ranks), 1D, 2D and 3D,
/// closed-form, general and variable-coefficient models.
const EXAMPLES: [&str; 17] = [
    "acoustics-2d",
    "acoustics-2d-muscl",
    "acoustics-2d-disordered",
    "advection-1d-random",
    "acoustics-2d-rigid-box-jittered",
    "acoustics-2d-polygon-room",
    "acoustics-2d-rigid-box",
    "acoustics-2d-absorbing",
    "acoustics-2d-room",
    "maxwell-3d",
    "advection-1d-inflow",
    "general-1d",
    "variable-coefficient-1d",
    "elastic-strip",
    "linearized-euler-2d",
    "moving-particles-2d",
    "advection-lagrangian-2d",
];

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(format!("{name}.toml"))
}

/// Runs `command` to its end, or fails the test after `limit` (a rank waiting forever for
/// another is a bug this test must report, not hang on).
fn finish(mut command: Command, limit: Duration) -> Output {
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("mpirun and rsph start");
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            child.kill().unwrap();
            panic!("{command:?} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

/// `rsph run config --out out args…` serially (`np = 0`) or on `np` ranks.
fn rsph(np: usize, config: &Path, out: &Path, args: &[&str]) -> Output {
    let bin = env!("CARGO_BIN_EXE_rsph");
    let mut command = if np == 0 {
        Command::new(bin)
    } else {
        let mut c = Command::new("mpirun");
        c.args(["--oversubscribe", "-np", &np.to_string(), bin]);
        // Containers run as root; Open MPI refuses that unless told it is meant.
        c.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
        c
    };
    command
        .arg("run")
        .arg(config)
        .arg("--out")
        .arg(out)
        .args(["--threads", "1"])
        .args(args);
    finish(command, Duration::from_secs(300))
}

fn succeeded(what: &str, o: &Output) {
    assert!(
        o.status.success(),
        "{what} failed:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The frames of a run's collection, in order.
fn frames(dir: &Path) -> Vec<String> {
    rsph::io::read_pvd(dir.join("frames.pvd"))
        .unwrap()
        .into_iter()
        .map(|e| e.file)
        .collect()
}

/// A frame of the serial run and the same frame of a distributed run, compared particle by
/// particle (by id): every array bitwise.
fn same_frame(serial: &VtuData, distributed: &VtuData, what: &str) {
    let n = serial.len();
    assert_eq!(distributed.len(), n, "{what}: particles");
    let ids = &distributed.array("id").expect("id").values;
    let mut at = vec![usize::MAX; n];
    for (k, &id) in ids.iter().enumerate() {
        assert!(at[id as usize] == usize::MAX, "{what}: particle {id} twice");
        at[id as usize] = k;
    }
    for (i, &k) in at.iter().enumerate() {
        assert_eq!(
            serial.points[i].map(f64::to_bits),
            distributed.points[k].map(f64::to_bits),
            "{what}: position of particle {i}"
        );
    }
    for a in &serial.arrays {
        let b = distributed
            .array(&a.name)
            .unwrap_or_else(|| panic!("{what}: no array {}", a.name));
        let c = a.components;
        assert_eq!(b.components, c, "{what}: {}", a.name);
        for (i, &k) in at.iter().enumerate() {
            for j in 0..c {
                let (x, y) = (a.values[i * c + j], b.values[k * c + j]);
                assert!(
                    x.to_bits() == y.to_bits(),
                    "{what}: {}[{j}] of particle {i}: {x:e} serially, {y:e} distributed",
                    a.name
                );
            }
        }
    }
}

/// The diagnostics: same columns and rows; step, time and Δt bitwise, minima and maxima
/// exactly (a minimum is exact in any order); the sums (mass, energy, error, outflow) to round-off of
/// another summation order: `1e-12` of the largest value of the file (N ≤ 2·10⁴ terms).
fn same_diagnostics(serial: &Path, distributed: &Path, what: &str) {
    let read = |p: &Path| std::fs::read_to_string(p.join("diagnostics.csv")).unwrap();
    let (a, b) = (read(serial), read(distributed));
    let (mut la, mut lb) = (a.lines(), b.lines());
    let header: Vec<&str> = la.next().unwrap().split(',').collect();
    assert_eq!(lb.next().unwrap().split(',').collect::<Vec<_>>(), header);
    let rows = |l: std::str::Lines<'_>| -> Vec<Vec<f64>> {
        l.map(|r| r.split(',').map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    let (ra, rb) = (rows(la), rows(lb));
    assert_eq!(ra.len(), rb.len(), "{what}: rows");
    let scale = ra
        .iter()
        .flat_map(|r| r[3..].iter())
        .filter(|v| v.is_finite())
        .fold(1.0f64, |m, v| m.max(v.abs()));
    for (row, (x, y)) in ra.iter().zip(&rb).enumerate() {
        for (c, name) in header.iter().enumerate() {
            let extreme = name.starts_with("min_") || name.starts_with("max_");
            let ok = if ["step", "time", "dt"].contains(name) {
                x[c].to_bits() == y[c].to_bits()
            } else if extreme {
                // Exact, up to the sign of a zero (the minimum of 0 and −0 is either).
                x[c] == y[c]
            } else {
                (x[c] - y[c]).abs() <= 1e-12 * scale || (x[c].is_nan() && y[c].is_nan())
            };
            assert!(ok, "{what}: row {row}, {name}: {} against {}", x[c], y[c]);
        }
    }
}

fn same_checkpoint(serial: &Path, distributed: &Path, what: &str) {
    let read = |p: &Path| Checkpoint::read(p.join("checkpoint.rsphck")).unwrap();
    let (a, b) = (read(serial), read(distributed));
    assert_eq!(
        (a.step, a.time.to_bits()),
        (b.step, b.time.to_bits()),
        "{what}"
    );
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.positions), bits(&b.positions), "{what}: positions");
    assert_eq!(bits(&a.volumes), bits(&b.volumes), "{what}: volumes");
    assert_eq!(bits(&a.states), bits(&b.states), "{what}: states");
}

#[test]
fn distributed_runs_write_the_serial_runs_results_on_one_to_four_ranks() {
    let root = tempfile::tempdir().unwrap();
    for name in EXAMPLES {
        let config = example(name);
        let serial = root.path().join(format!("{name}-serial"));
        succeeded(name, &rsph(0, &config, &serial, &["--overwrite"]));
        let serial_frames = frames(&serial);
        for np in 1..=4 {
            let what = format!("{name} on {np} ranks");
            let out = root.path().join(format!("{name}-{np}"));
            succeeded(&what, &rsph(np, &config, &out, &["--overwrite"]));
            let distributed_frames = frames(&out);
            assert_eq!(distributed_frames.len(), serial_frames.len(), "{what}");
            for (s, d) in serial_frames.iter().zip(&distributed_frames) {
                let a = read_vtu(serial.join(s)).unwrap();
                // One rank runs serially (a `.vtu` per frame), more write `.pvtu` indices.
                let b = if np == 1 {
                    read_vtu(out.join(d)).unwrap()
                } else {
                    assert!(d.ends_with(".pvtu"), "{what}: {d}");
                    read_pvtu(out.join(d)).unwrap()
                };
                same_frame(&a, &b, &format!("{what}, {d}"));
            }
            same_diagnostics(&serial, &out, &what);
            same_checkpoint(&serial, &out, &what);
        }
    }
}

/// `probes.csv`: same columns and rows; step and time bitwise, the values to round-off of the
/// fit's sums in another order (`1e-12` of the largest value: the moment matrices are sums of
/// at most a few hundred positive terms, well conditioned by the stencil's growth rule).
fn same_probes(serial: &Path, distributed: &Path, what: &str) {
    let read = |p: &Path| std::fs::read_to_string(p.join("probes.csv")).unwrap();
    let (a, b) = (read(serial), read(distributed));
    let (mut la, mut lb) = (a.lines(), b.lines());
    assert_eq!(la.next(), lb.next(), "{what}: header");
    let rows = |l: std::str::Lines<'_>| -> Vec<Vec<f64>> {
        l.map(|r| r.split(',').map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    let (ra, rb) = (rows(la), rows(lb));
    assert!(ra.len() > 10, "{what}: {} rows", ra.len());
    assert_eq!(ra.len(), rb.len(), "{what}: rows");
    let scale = ra
        .iter()
        .flat_map(|r| r[2..].iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.1, "{what}: the probes see the wave ({scale})");
    for (row, (x, y)) in ra.iter().zip(&rb).enumerate() {
        assert_eq!(x[0].to_bits(), y[0].to_bits(), "{what}: row {row}, step");
        assert_eq!(x[1].to_bits(), y[1].to_bits(), "{what}: row {row}, time");
        for c in 2..x.len() {
            assert!(
                (x[c] - y[c]).abs() <= 1e-12 * scale,
                "{what}: row {row}, column {c}: {} against {}",
                x[c],
                y[c]
            );
        }
    }
}

#[test]
fn probes_and_particle_files_of_distributed_runs_are_the_serial_runs() {
    // The MUSCL plane wave with three probes (one on a periodic seam, one between particles)
    // and particle CSV files: each file of rank 0 is the serial run's, byte for byte.
    let root = tempfile::tempdir().unwrap();
    let mut text = std::fs::read_to_string(example("acoustics-2d-muscl")).unwrap();
    text = text.replace("[output]", "[output]\ncsv_particles = true");
    for (name, point) in [
        ("seam", "[0.0, 0.5]"),
        ("between", "[0.3071, 0.7123]"),
        ("corner", "[0.999, 0.001]"),
    ] {
        text.push_str(&format!(
            "\n[[probe]]\nname = \"{name}\"\npoint = {point}\n"
        ));
    }
    let config = root.path().join("probed.toml");
    std::fs::write(&config, text).unwrap();
    let serial = root.path().join("serial");
    succeeded("serial", &rsph(0, &config, &serial, &[]));
    let csv: Vec<String> = std::fs::read_dir(&serial)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f.starts_with("particles_") && f.ends_with(".csv"))
        .collect();
    assert_eq!(csv.len(), 3, "{csv:?}");
    for np in [2, 3] {
        let what = format!("probes on {np} ranks");
        let out = root.path().join(format!("np{np}"));
        succeeded(&what, &rsph(np, &config, &out, &[]));
        same_probes(&serial, &out, &what);
        for f in &csv {
            let a = std::fs::read(serial.join(f)).unwrap();
            let b = std::fs::read(out.join(f)).unwrap();
            assert!(a == b, "{what}: {f} differs from the serial run's");
        }
    }
}

/// Fixed particles and moving ones (whose shares are formed again around the checkpoint's
/// reference positions), stopped at a step that is not a rebuild of the lists.
#[test]
fn a_run_stopped_on_three_ranks_continues_on_two_bitwise() {
    let root = tempfile::tempdir().unwrap();
    for (name, stop) in [("acoustics-2d-muscl", 40), ("advection-lagrangian-2d", 23)] {
        let config = example(name);
        let serial = root.path().join(format!("{name}-serial"));
        succeeded(name, &rsph(0, &config, &serial, &[]));
        let out = root.path().join(format!("{name}-restarted"));
        let stop_after = stop.to_string();
        succeeded(
            &format!("{name}: 3 ranks, stopped"),
            &rsph(3, &config, &out, &["--stop-after", &stop_after]),
        );
        let ck = out.join("checkpoint.rsphck");
        assert_eq!(Checkpoint::read(&ck).unwrap().step, stop);
        let ck = ck.to_string_lossy().into_owned();
        succeeded(
            &format!("{name}: 2 ranks, restarted"),
            &rsph(2, &config, &out, &["--restart", &ck]),
        );
        let last = frames(&serial).pop().unwrap();
        let a = read_vtu(serial.join(&last)).unwrap();
        let b = read_pvtu(out.join(frames(&out).pop().unwrap())).unwrap();
        same_frame(&a, &b, &format!("{name} restarted on 2 ranks"));
        same_checkpoint(&serial, &out, &format!("{name} restarted on 2 ranks"));
    }
}

#[test]
fn bad_distributed_runs_end_every_rank_with_a_clear_error() {
    let root = tempfile::tempdir().unwrap();
    let cases = [
        // An error of every rank (the set is too small for its kernel) ends the run.
        (
            "advection-1d",
            vec!["--set", "particles.per_side=3"],
            "search radius 1 is at least half the periodic box",
        ),
        (
            "moving-particles-2d",
            vec!["--set", "scheme.pair_correction=consistent"],
            "consistent pair coefficients of moving particles",
        ),
    ];
    for (name, args, message) in cases {
        let o = rsph(4, &example(name), &root.path().join(name), &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{name} succeeded");
        assert!(err.contains(message), "{name}: {err}");
    }
    // Rank 0 finds another run's files in the output directory: every rank stops.
    let taken = root.path().join("taken");
    succeeded("first run", &rsph(2, &example("advection-1d"), &taken, &[]));
    let o = rsph(3, &example("acoustics-2d"), &taken, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--overwrite"), "{err}");
}
