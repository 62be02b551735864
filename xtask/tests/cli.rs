//! The `xtask` binary end to end: its tasks, their errors, and a small benchmark. (CI runs the
//! quick convergence studies through this binary; these tests are why `cargo test` builds it.)

use std::path::Path;
use std::process::{Command, Output};

fn xtask(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .expect("the xtask binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn help_names_every_task() {
    let out = xtask(&["help"]);
    assert!(out.status.success());
    let usage = text(&out.stdout);
    assert!(
        usage.contains("convergence") && usage.contains("bench"),
        "{usage}"
    );
}

#[test]
fn an_unknown_task_is_an_error_that_shows_the_usage() {
    let out = xtask(&["frobnicate"]);
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(
        err.contains("unknown task 'frobnicate'") && err.contains("convergence"),
        "{err}"
    );
}

#[test]
fn the_study_list_names_every_shipped_study() {
    let out = xtask(&["convergence", "--list"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let list = text(&out.stdout);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut studies = 0;
    for entry in std::fs::read_dir(dir).expect("xtask/studies") {
        let path = entry.expect("an entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            assert!(
                list.lines()
                    .any(|l| l.split_whitespace().next() == Some(&*name)),
                "{name} is not listed:\n{list}"
            );
            studies += 1;
        }
    }
    assert!(studies >= 10, "{studies} studies");
}

#[test]
fn the_benchmark_reports_its_figures_and_refuses_bad_options() {
    let out = xtask(&["bench", "--per-side", "24", "--steps", "2"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report = text(&out.stdout);
    let figure = |name: &str| {
        report
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().last())
            .unwrap_or_else(|| panic!("no {name} in\n{report}"))
            .to_owned()
    };
    assert_eq!(figure("particles "), "576");
    assert!(figure("particle-steps per second").parse::<f64>().unwrap() > 0.0);
    let out = xtask(&["bench", "--muscl", "superbee"]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("--muscl"),
        "{}",
        text(&out.stderr)
    );
}
