//! Where runs meet: restarts from checkpoints, output directories that already hold a run, and
//! the limits a configuration is checked against before anything is allocated; what a
//! configuration gets by default or is warned about, and stiff damping.

mod consistent;
mod keys;
mod limits;
mod outdir;
mod probes;
mod restart;
mod stiff;
mod warnings;

use rsph::config::RunConfig;
use rsph::run::{RunOptions, RunResult, run};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// An example configuration with overrides.
fn example(name: &str, overrides: &[&str]) -> RunConfig {
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(format!("{name}.toml"));
    let o: Vec<String> = overrides.iter().map(|s| (*s).to_owned()).collect();
    RunConfig::from_file(&file, &o).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// An empty scratch directory.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("runs")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// How a test runs.
#[derive(Default)]
struct How<'a> {
    restart: Option<&'a Path>,
    stop_after: Option<usize>,
    overwrite: bool,
}

/// Runs `cfg` into `dir`.
fn run_into(cfg: &RunConfig, dir: &Path, how: How<'_>) -> anyhow::Result<RunResult> {
    run(
        cfg,
        &RunOptions {
            out_dir: Some(dir.to_owned()),
            restart: how.restart.map(Path::to_owned),
            stop_after_steps: how.stop_after,
            overwrite: how.overwrite,
            ..Default::default()
        },
    )
}

/// The error of a run that must fail, with its causes.
fn failure(r: anyhow::Result<RunResult>) -> String {
    match r {
        Ok(r) => panic!("the run succeeded: {:?}", r.summary),
        Err(e) => format!("{e:#}"),
    }
}

/// The names of the files in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Every file of `dir` with its content.
fn contents(dir: &Path) -> Vec<(String, Vec<u8>)> {
    listing(dir)
        .into_iter()
        .map(|n| {
            let bytes = std::fs::read(dir.join(&n)).unwrap();
            (n, bytes)
        })
        .collect()
}

/// The step column of `diagnostics.csv`.
fn steps(dir: &Path) -> Vec<u64> {
    std::fs::read_to_string(dir.join("diagnostics.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

/// Runs the `rsph` binary with `args`: (exit code, stdout, stderr, seconds).
fn rsph(args: &[&str]) -> (Option<i32>, String, String, Duration) {
    let start = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_rsph"))
        .args(args)
        .output()
        .expect("rsph runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        start.elapsed(),
    )
}

fn example_path(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(format!("{name}.toml"))
        .to_string_lossy()
        .into_owned()
}
