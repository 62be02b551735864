//! An output directory holds one run: a new run refuses a directory with another run's files
//! unless told to overwrite them, and then removes them (and only them); no run leaves a
//! summary that is not its own.

use super::*;

/// `advection-1d` with frames every `interval`.
fn advection(interval: &str) -> RunConfig {
    example("advection-1d", &[&format!("output.interval={interval}")])
}

#[test]
fn a_new_run_refuses_a_directory_that_holds_another_run() {
    let dir = scratch("outdir-refuse");
    run_into(&advection("0.1"), &dir, How::default()).unwrap();
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let before = contents(&dir);
    let other = example("acoustics-2d", &[]);
    let e = failure(run_into(&other, &dir, How::default()));
    assert!(
        e.contains("holds the files of an earlier run")
            && e.contains("--overwrite")
            && e.contains("config.toml"),
        "{e}"
    );
    assert_eq!(contents(&dir), before, "a refused run changes nothing");
    // The same configuration again is refused as well: it would mix with the first.
    failure(run_into(&advection("0.1"), &dir, How::default()));
    // A restart into a directory that holds another run is refused too.
    let a = scratch("outdir-refuse-other");
    run_into(
        &other,
        &a,
        How {
            stop_after: Some(3),
            ..Default::default()
        },
    )
    .unwrap();
    let e = failure(run_into(
        &other,
        &dir,
        How {
            restart: Some(&a.join("checkpoint.rsphck")),
            ..Default::default()
        },
    ));
    assert!(
        e.contains("holds the files of another run") && e.contains("model.name"),
        "{e}"
    );
    assert_eq!(contents(&dir), before);
}

#[test]
fn overwrite_replaces_the_other_runs_files_and_keeps_foreign_ones() {
    let dir = scratch("outdir-overwrite");
    // Ten frames, a checkpoint and particle files.
    let first = example(
        "advection-1d",
        &[
            "output.interval=0.1",
            "output.csv_particles=true",
            "output.checkpoint=true",
        ],
    );
    run_into(&first, &dir, How::default()).unwrap();
    assert!(dir.join("frame_00010.vtu").exists());
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    std::fs::create_dir(dir.join("plots")).unwrap();
    std::fs::write(dir.join("frame_00003.vtu.bak"), "mine too").unwrap();
    // Fewer frames, no particle files.
    let second = advection("0.5");
    let r = run_into(
        &second,
        &dir,
        How {
            overwrite: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(
        listing(&dir),
        [
            "checkpoint.rsphck",
            "config.toml",
            "diagnostics.csv",
            "frame_00000.vtu",
            "frame_00001.vtu",
            "frame_00002.vtu",
            "frame_00003.vtu.bak",
            "frames.pvd",
            "notes.txt",
            "plots",
            "summary.json",
        ]
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
        "mine"
    );
    let json = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(
        json.contains(&format!("\"steps\": {}", r.summary.steps)),
        "{json}"
    );
    assert_eq!(steps(&dir).len(), r.summary.steps + 1);
}

#[test]
fn a_run_that_does_not_finish_leaves_no_summary() {
    let dir = scratch("outdir-summary");
    run_into(&advection("0.25"), &dir, How::default()).unwrap();
    assert!(dir.join("summary.json").exists());
    // A new run, stopped before the end: the first run's summary is gone with its files.
    run_into(
        &example("acoustics-2d", &[]),
        &dir,
        How {
            overwrite: true,
            stop_after: Some(4),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!dir.join("summary.json").exists());
    assert_eq!(steps(&dir), [0, 1, 2, 3, 4]);
    // The restart that finishes it writes its own; a restart that stops again removes it.
    let ck = dir.join("checkpoint.rsphck");
    let continued = |stop_after| {
        run_into(
            &example("acoustics-2d", &[]),
            &dir,
            How {
                restart: Some(&ck),
                stop_after,
                ..Default::default()
            },
        )
        .unwrap()
    };
    continued(Some(10));
    assert!(!dir.join("summary.json").exists());
    std::fs::copy(&ck, dir.join("step10")).unwrap();
    continued(None);
    assert!(dir.join("summary.json").exists());
    let ck = dir.join("step10");
    let r = run_into(
        &example("acoustics-2d", &[]),
        &dir,
        How {
            restart: Some(&ck),
            stop_after: Some(20),
            ..Default::default()
        },
    );
    r.unwrap();
    assert!(!dir.join("summary.json").exists());
}

#[test]
fn a_directory_of_foreign_files_only_is_used_as_it_is() {
    let dir = scratch("outdir-foreign");
    std::fs::write(dir.join("README"), "results go here").unwrap();
    run_into(&advection("0.5"), &dir, How::default()).unwrap();
    assert!(dir.join("summary.json").exists());
    assert_eq!(
        std::fs::read_to_string(dir.join("README")).unwrap(),
        "results go here"
    );
}

#[test]
fn overwrite_keeps_the_particle_file_the_run_reads() {
    let dir = scratch("outdir-particles");
    run_into(
        &example("advection-1d", &["output.csv_particles=true"]),
        &dir,
        How::default(),
    )
    .unwrap();
    // The particles of the first run's last frame, as the particle file of the next run.
    let file = dir.join("particles_00004.csv");
    let text = std::fs::read_to_string(&file).unwrap();
    let volume = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "volume")
        .unwrap();
    let set: String = text
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            format!("{},{}\n", f[0], f[volume])
        })
        .collect();
    assert!(set.starts_with("x,volume\n"), "{set}");
    std::fs::write(&file, set).unwrap();
    let cfg = example(
        "advection-1d",
        &[
            "particles.distribution=file",
            &format!("particles.file={:?}", file.to_str().unwrap()),
            "particles.per_side=1",
        ],
    );
    run_into(
        &cfg,
        &dir,
        How {
            overwrite: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(file.exists());
    assert!(dir.join("summary.json").exists());
}

#[test]
fn the_command_line_refuses_and_overwrites_as_the_library_does() {
    let dir = scratch("outdir-cli");
    let out = dir.join("run");
    let out = out.to_str().unwrap();
    let file = example_path("advection-1d");
    let (code, _, err, _) = rsph(&["run", &file, "--out", out]);
    assert_eq!(code, Some(0), "{err}");
    let (code, _, err, _) = rsph(&["run", &file, "--out", out]);
    assert_eq!(code, Some(1));
    assert!(err.contains("--overwrite"), "{err}");
    for flag in ["--overwrite", "--force"] {
        let (code, _, err, _) = rsph(&["run", &file, "--out", out, flag]);
        assert_eq!(code, Some(0), "{flag}: {err}");
    }
}
