//! A restart continues the run its checkpoint comes from, and only that one: the stored
//! configuration is compared key by key, the checkpoint's time and step are checked, and the
//! series continue from the checkpoint's step.

use super::*;
use rsph::io::Checkpoint;

#[test]
fn a_checkpoint_of_another_configuration_is_refused_with_the_keys_that_differ() {
    let dir = scratch("restart-other");
    let acoustics = example("acoustics-2d", &[]);
    run_into(
        &acoustics,
        &dir,
        How {
            stop_after: Some(5),
            ..Default::default()
        },
    )
    .unwrap();
    let ck = dir.join("checkpoint.rsphck");
    let restart = |cfg: &RunConfig, name: &str| {
        let out = scratch(&format!("restart-other-{name}"));
        std::fs::remove_dir(&out).unwrap();
        let r = run_into(
            cfg,
            &out,
            How {
                restart: Some(&ck),
                ..Default::default()
            },
        );
        (r, out)
    };
    // The acoustic state is not a Maxwell field.
    let (r, out) = restart(&example("maxwell-te-2d", &[]), "maxwell");
    let e = failure(r);
    assert!(
        e.contains("checkpoint.rsphck") && e.contains("another configuration"),
        "{e}"
    );
    assert!(
        e.contains("model.name (\"acoustics\" before, \"maxwell-te\" now)"),
        "{e}"
    );
    assert!(!out.exists(), "a refused restart writes nothing");
    // Another sound speed, kernel or particle set: each named.
    for (set, key) in [
        ("model.c0=2", "model.c0"),
        ("kernel.name=gaussian", "kernel.name"),
        ("particles.distribution=random", "particles.distribution"),
        ("kernel.eta=2", "kernel.eta"),
        ("time.cfl=0.3", "time.cfl"),
        ("scheme.renormalize=false", "scheme.renormalize"),
    ] {
        let (r, _) = restart(&example("acoustics-2d", &[set]), key);
        let e = failure(r);
        assert!(
            e.contains(&format!("this key differ: {key} (")),
            "{set}: {e}"
        );
    }
    // The final time and the output may change.
    let (r, out) = restart(
        &example(
            "acoustics-2d",
            &[
                "time.final=0.6",
                "output.interval=0.2",
                "output.compression=zlib",
                "output.csv_particles=true",
            ],
        ),
        "allowed",
    );
    let r = r.unwrap();
    assert_eq!(r.summary.final_time, 0.6);
    assert!(out.join("summary.json").exists());
}

/// The uninterrupted run of `acoustics-2d` (95 steps, frames every 0.1) into `dir`.
fn whole(dir: &Path) -> RunResult {
    run_into(&example("acoustics-2d", &[]), dir, How::default()).unwrap()
}

#[test]
fn restarts_from_one_checkpoint_rewrite_what_followed_it() {
    let reference = scratch("restart-series-whole");
    let full = whole(&reference);
    let dir = scratch("restart-series");
    let cfg = example("acoustics-2d", &[]);
    run_into(
        &cfg,
        &dir,
        How {
            stop_after: Some(5),
            ..Default::default()
        },
    )
    .unwrap();
    let ck5 = dir.join("step5.rsphck");
    std::fs::rename(dir.join("checkpoint.rsphck"), &ck5).unwrap();
    // A run killed at step 62 (frames 1–3 written, its own checkpoint lost), restarted from the
    // checkpoint of step 5: twice, as a user who is not sure the first one worked.
    run_into(
        &cfg,
        &dir,
        How {
            restart: Some(&ck5),
            stop_after: Some(62),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(steps(&dir).last(), Some(&62));
    for _ in 0..2 {
        let r = run_into(
            &cfg,
            &dir,
            How {
                restart: Some(&ck5),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.states, full.states);
        // Each step once, in order: the series is the uninterrupted run's, byte for byte.
        assert_eq!(
            steps(&dir),
            (0..=full.summary.steps as u64).collect::<Vec<_>>()
        );
        for name in ["diagnostics.csv", "frames.pvd"] {
            assert_eq!(
                std::fs::read_to_string(dir.join(name)).unwrap(),
                std::fs::read_to_string(reference.join(name)).unwrap(),
                "{name}"
            );
        }
        // The same frames, with the same bits (the restart is bitwise).
        let mut theirs = contents(&reference);
        theirs.retain(|(n, _)| n.starts_with("frame_"));
        let mut ours = contents(&dir);
        ours.retain(|(n, _)| n.starts_with("frame_"));
        assert_eq!(ours, theirs);
    }
}

#[test]
fn a_checkpoint_at_the_final_time_or_with_an_impossible_time_or_step_is_refused() {
    let dir = scratch("restart-finished");
    whole(&dir);
    let before = contents(&dir);
    let ck = dir.join("checkpoint.rsphck");
    let restart = |cfg: &RunConfig, path: &Path| {
        failure(run_into(
            cfg,
            &dir,
            How {
                restart: Some(path),
                ..Default::default()
            },
        ))
    };
    // The finished run at t = 0.5: nothing to continue to 0.5, nor to 0.2.
    for t in ["0.5", "0.2"] {
        let e = restart(&example("acoustics-2d", &[&format!("time.final={t}")]), &ck);
        assert!(
            e.contains("at t = 0.5") && e.contains(&format!("past time.final = {t}")),
            "{e}"
        );
    }
    // Forged checkpoints.
    let good = Checkpoint::read(&ck).unwrap();
    let forged = |name: &str, edit: &dyn Fn(&mut Checkpoint)| {
        let mut c = good.clone();
        edit(&mut c);
        let path = dir.parent().unwrap().join(name);
        c.write(&path).unwrap();
        restart(&example("acoustics-2d", &["time.final=1"]), &path)
    };
    let e = forged("negative.rsphck", &|c| c.time = -1.0);
    assert!(
        e.contains("negative.rsphck") && e.contains("time -1"),
        "{e}"
    );
    let e = forged("nan.rsphck", &|c| c.time = f64::NAN);
    assert!(e.contains("time NaN"), "{e}");
    let e = forged("huge-step.rsphck", &|c| c.step = 1 << 63);
    assert!(e.contains("step 9223372036854775808"), "{e}");
    let e = forged("step-zero.rsphck", &|c| c.step = 0);
    assert!(e.contains("step 0 at time 0.5"), "{e}");
    let e = forged("no-config.rsphck", &|c| c.configuration.clear());
    assert!(e.contains("holds no run configuration"), "{e}");
    // Nothing of the finished run was touched.
    assert_eq!(contents(&dir), before);
    // Raising the final time continues it.
    let r = run_into(
        &example("acoustics-2d", &["time.final=0.6"]),
        &dir,
        How {
            restart: Some(&ck),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(r.summary.final_time, 0.6);
    let times: Vec<f64> = rsph::io::read_pvd(dir.join("frames.pvd"))
        .unwrap()
        .iter()
        .map(|e| e.time)
        .collect();
    assert_eq!(times.len(), 7, "{times:?}");
    assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
}

#[test]
fn a_checkpoint_copied_into_an_empty_directory_is_restarted_there() {
    let a = scratch("restart-copied-a");
    let cfg = example("acoustics-2d", &[]);
    run_into(
        &cfg,
        &a,
        How {
            stop_after: Some(5),
            ..Default::default()
        },
    )
    .unwrap();
    let b = scratch("restart-copied-b");
    std::fs::copy(a.join("checkpoint.rsphck"), b.join("checkpoint.rsphck")).unwrap();
    let r = run_into(
        &cfg,
        &b,
        How {
            restart: Some(&b.join("checkpoint.rsphck")),
            ..Default::default()
        },
    )
    .unwrap();
    // The series starts after the checkpoint's step; the frames after its time.
    assert_eq!(steps(&b), (6..=r.summary.steps as u64).collect::<Vec<_>>());
    let files: Vec<String> = rsph::io::read_pvd(b.join("frames.pvd"))
        .unwrap()
        .into_iter()
        .map(|e| e.file)
        .collect();
    assert_eq!(files[0], "frame_00001.vtu");
    assert_eq!(files.len(), 5);
}
