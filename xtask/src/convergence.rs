//! `cargo xtask convergence`: the convergence studies of `xtask/studies/*.toml`.
//!
//! Every study runs each of its (variant, distribution) series at every level, then writes
//! `results.csv`, `fits.csv`, `results.md`, `meta.json` and log–log plots of the errors against h
//! (`l2.png`/`.svg`, `spacetime.png`/`.svg`) to `<out>/<study>/`. `--quick` runs the series that
//! have a band on the reduced levels and fails when a fitted order leaves its band. `--doc` runs
//! the full studies and writes `docs/convergence.md` and `docs/convergence/`.

mod doc;
mod fit;
mod generate;
mod output;
pub(crate) mod plot;
mod study;

use anyhow::{Context, Result, bail};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
use study::{Band, ErrorKind, RunSpec, Study};

/// One level of a series.
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    /// `particles.per_side`.
    pub per_side: usize,
    /// The characteristic spacing of the set.
    pub h: f64,
    /// Number of particles.
    pub particles: usize,
    /// Time steps.
    pub steps: usize,
    /// L2 error at the final time.
    pub l2: f64,
    /// Space–time L2 error.
    pub spacetime: f64,
    /// L1 error at the final time.
    pub l1: f64,
    /// Neighbours per particle.
    pub neighbors: f64,
    /// The first time step.
    pub first_dt: f64,
    /// Wall time of the time loop, seconds.
    pub wall: f64,
    /// Wall time of the whole run (set-up included), seconds.
    pub total: f64,
}

/// A (variant, distribution) series.
#[derive(Clone, Debug)]
pub struct Series {
    /// Variant name.
    pub variant: String,
    /// Distribution label.
    pub distribution: String,
    /// The levels, coarse to fine.
    pub levels: Vec<Level>,
    /// The band of `--quick`, if any.
    pub band: Option<Band>,
}

impl Series {
    fn column(&self, kind: ErrorKind) -> (Vec<f64>, Vec<f64>) {
        let h = self.levels.iter().map(|l| l.h).collect();
        let e = self
            .levels
            .iter()
            .map(|l| match kind {
                ErrorKind::Final => l.l2,
                ErrorKind::SpaceTime => l.spacetime,
                ErrorKind::L1 => l.l1,
            })
            .collect();
        (h, e)
    }

    /// EOC per level (`None` for the first).
    pub fn eocs(&self, kind: ErrorKind) -> Vec<Option<f64>> {
        let (h, e) = self.column(kind);
        fit::eocs(&h, &e)
    }

    /// The least-squares order over all levels.
    pub fn order(&self, kind: ErrorKind) -> Option<f64> {
        let (h, e) = self.column(kind);
        fit::fitted_order(&h, &e)
    }
}

/// The results of one study.
#[derive(Clone, Debug)]
pub struct StudyResult {
    /// The study.
    pub study: Study,
    /// Whether this was a `--quick` run.
    pub quick: bool,
    /// The series, in run order.
    pub series: Vec<Series>,
    /// Wall time of the study, seconds.
    pub seconds: f64,
    /// Where the results are.
    pub dir: PathBuf,
}

/// A fitted order outside its band.
#[derive(Clone, Debug)]
pub struct BandFailure {
    study: String,
    variant: String,
    distribution: String,
    kind: ErrorKind,
    order: Option<f64>,
    band: Band,
}

impl std::fmt::Display for BandFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let order = self
            .order
            .map_or_else(|| "undefined".to_owned(), |p| format!("{p:.3}"));
        write!(
            f,
            "study {} / variant {} / distribution {}: fitted order of the {} error {order} is outside the band {}",
            self.study,
            self.variant,
            self.distribution,
            self.kind.label(),
            self.band
        )
    }
}

impl StudyResult {
    /// The series whose fitted order leaves its band.
    pub fn band_failures(&self) -> Vec<BandFailure> {
        let kind = self.study.check;
        self.series
            .iter()
            .filter_map(|s| {
                let band = s.band?;
                let order = s.order(kind);
                (!band.contains(order)).then(|| BandFailure {
                    study: self.study.name.clone(),
                    variant: s.variant.clone(),
                    distribution: s.distribution.clone(),
                    kind,
                    order,
                    band,
                })
            })
            .collect()
    }
}

struct Options {
    studies: Vec<String>,
    quick: bool,
    out: Option<PathBuf>,
    doc: bool,
    from_results: bool,
    threads: Option<usize>,
    list: bool,
}

fn parse_args(args: &[String]) -> Result<Options> {
    let mut o = Options {
        studies: Vec::new(),
        quick: false,
        out: None,
        doc: false,
        from_results: false,
        threads: None,
        list: false,
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().with_context(|| format!("{a} needs a value"));
        match a.as_str() {
            "--study" => o.studies.push(value()?.clone()),
            "--quick" => o.quick = true,
            "--out" => o.out = Some(PathBuf::from(value()?)),
            "--doc" => o.doc = true,
            "--from-results" => o.from_results = true,
            "--threads" => {
                let v = value()?;
                let n: usize = v
                    .parse()
                    .with_context(|| format!("--threads {v}: not a number"))?;
                if n == 0 {
                    bail!("--threads must be at least 1");
                }
                o.threads = Some(n);
            }
            "--list" => o.list = true,
            other => bail!("unknown option {other}\n{}", crate::USAGE),
        }
    }
    if o.doc && o.quick {
        bail!(
            "--doc writes docs/convergence.md from a full run: it cannot be combined with --quick"
        );
    }
    if o.from_results && !o.doc {
        bail!("--from-results only makes sense with --doc");
    }
    if o.doc && !o.studies.is_empty() {
        bail!("--doc covers every study: it cannot be combined with --study");
    }
    Ok(o)
}

/// The workspace root (the parent of `xtask/`).
fn workspace_root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.parent().unwrap_or(here).to_path_buf()
}

/// `cargo xtask convergence …`.
pub fn run(args: &[String]) -> Result<()> {
    let o = parse_args(args)?;
    let dir = study::studies_dir();
    let mut studies = Vec::new();
    for path in study::list(&dir)? {
        studies.push(study::load(&path)?);
    }
    if o.list {
        for s in &studies {
            println!(
                "{:<28} {} levels ({} quick), {} series: {}",
                s.name,
                s.resolutions.len(),
                s.quick_resolutions.len(),
                s.series(false).len(),
                s.description
            );
        }
        return Ok(());
    }
    if !o.studies.is_empty() {
        let known: Vec<&str> = studies.iter().map(|s| s.name.as_str()).collect();
        if let Some(bad) = o.studies.iter().find(|n| !known.contains(&n.as_str())) {
            bail!(
                "--study {bad}: no such study in {} (known: {})",
                dir.display(),
                known.join(", ")
            );
        }
        studies.retain(|s| o.studies.contains(&s.name));
    }
    if let Some(n) = o.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting up the thread pool")?;
    }
    let root = workspace_root();
    let base = o.out.clone().unwrap_or_else(|| {
        root.join("target").join(if o.quick {
            "convergence-quick"
        } else {
            "convergence"
        })
    });
    if o.from_results {
        let mut results = Vec::new();
        let mut context = None;
        for s in studies {
            let dir = base.join(&s.name);
            let (r, c) = output::read_back(s, &dir)?;
            for kind in [ErrorKind::Final, ErrorKind::SpaceTime] {
                plot::plot_study(&r, kind, &dir.join(kind.label()))?;
            }
            let first = context.get_or_insert_with(|| c.clone());
            if c.revision != first.revision {
                first.others.push((r.study.name.clone(), c.revision));
            }
            results.push(r);
        }
        let context = context.context("no study to document")?;
        let seconds = results.iter().map(|r| r.seconds).sum();
        let path = doc::write(&root, &results, &context, seconds)?;
        println!(
            "wrote {} from the results in {}",
            path.display(),
            base.display()
        );
        return Ok(());
    }
    let context = output::RunContext::capture(&root, args);
    let start = Instant::now();
    let mut results = Vec::new();
    let mut failures = Vec::new();
    for s in studies {
        if s.series(o.quick).is_empty() {
            println!("{}: no series with a band, skipped in --quick", s.name);
            continue;
        }
        let dir = base.join(&s.name);
        let r = run_study(s, o.quick, &dir, &context)?;
        if o.quick {
            for f in r.band_failures() {
                println!("FAILED {f}");
                failures.push(f);
            }
        }
        results.push(r);
    }
    let seconds = start.elapsed().as_secs_f64();
    println!(
        "{} studies, {} runs in {seconds:.1} s ({} threads); results in {}",
        results.len(),
        results
            .iter()
            .map(|r| r.series.iter().map(|s| s.levels.len()).sum::<usize>())
            .sum::<usize>(),
        rayon::current_num_threads(),
        base.display()
    );
    if o.doc {
        let path = doc::write(&root, &results, &context, seconds)?;
        println!("wrote {}", path.display());
    }
    if !failures.is_empty() {
        let list: Vec<String> = failures.iter().map(|f| format!("  {f}")).collect();
        bail!(
            "{} fitted order(s) outside their band:\n{}",
            failures.len(),
            list.join("\n")
        );
    }
    Ok(())
}

/// Runs every series of a study and writes its results.
fn run_study(
    s: Study,
    quick: bool,
    dir: &Path,
    context: &output::RunContext,
) -> Result<StudyResult> {
    let specs = s.runs(quick, dir)?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let start = Instant::now();
    let mut series: Vec<Series> = Vec::new();
    let total = specs.len();
    for (k, spec) in specs.iter().enumerate() {
        let level = execute(spec).with_context(|| {
            format!(
                "study {} ({}): variant '{}', distribution '{}', per_side {}",
                s.name, s.origin, spec.variant, spec.distribution, spec.per_side
            )
        })?;
        println!(
            "[{:>3}/{total}] {:<26} {:<16} {:<16} per_side {:>5}  l2 {:.4e}  space-time {:.4e}  {:>6} steps  {:>7.2} s",
            k + 1,
            s.name,
            spec.variant,
            spec.distribution,
            spec.per_side,
            level.l2,
            level.spacetime,
            level.steps,
            level.total
        );
        let _ = std::io::stdout().flush();
        match series
            .last_mut()
            .filter(|x| x.variant == spec.variant && x.distribution == spec.distribution)
        {
            Some(x) => x.levels.push(level),
            None => {
                let band = s
                    .variants
                    .iter()
                    .find(|v| v.name == spec.variant)
                    .and_then(|v| v.bands.get(&spec.distribution))
                    .copied();
                series.push(Series {
                    variant: spec.variant.clone(),
                    distribution: spec.distribution.clone(),
                    levels: vec![level],
                    band,
                });
            }
        }
    }
    let result = StudyResult {
        study: s,
        quick,
        series,
        seconds: start.elapsed().as_secs_f64(),
        dir: dir.to_path_buf(),
    };
    output::write_all(&result, &specs, context)?;
    for x in &result.series {
        let band = x.band.filter(|_| quick).map_or(String::new(), |b| {
            let ok = b.contains(x.order(result.study.check));
            format!("  band {b} {}", if ok { "ok" } else { "FAILED" })
        });
        println!(
            "  {:<26} {:<22} {:<16} fitted order: l2 {}  space-time {}  l1 {}{band}",
            result.study.name,
            x.variant,
            x.distribution,
            output::fmt_order(x.order(ErrorKind::Final)),
            output::fmt_order(x.order(ErrorKind::SpaceTime)),
            output::fmt_order(x.order(ErrorKind::L1)),
        );
    }
    Ok(result)
}

/// One run.
fn execute(spec: &RunSpec) -> Result<Level> {
    let start = Instant::now();
    if let Some((g, path)) = &spec.particle_file {
        generate::write(g, &spec.config, spec.per_side, path)?;
    }
    let r = rsph::run::run(&spec.config, &rsph::run::RunOptions::default())?;
    let total = start.elapsed().as_secs_f64();
    let s = r.summary;
    let l2 = s.l2_error.with_context(
        || "the run has no exact solution to compare with (key `run.initial.solution`)",
    )?;
    let spacetime = s
        .spacetime_l2_error
        .context("the run reports no space–time error")?;
    let l1 = s.l1_error.context("the run reports no L1 error")?;
    Ok(Level {
        per_side: spec.per_side,
        h: s.h,
        particles: s.particles,
        steps: s.steps,
        l2,
        spacetime,
        l1,
        neighbors: s.neighbors_per_particle,
        first_dt: s.first_dt,
        wall: s.wall_seconds,
        total,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> Study {
        study::parse(study::tests::TINY, "tiny.toml").unwrap()
    }

    #[test]
    fn two_runs_give_bitwise_identical_errors() {
        let dir = tempfile::tempdir().unwrap();
        let context = output::RunContext::capture(&workspace_root(), &[]);
        let base = dir.path().to_path_buf();
        let a = run_study(tiny(), false, &base.join("a/tiny"), &context).unwrap();
        // The second run on a single thread: the errors do not depend on the thread count.
        let b = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| run_study(tiny(), false, &base.join("b/tiny"), &context))
            .unwrap();
        assert_eq!(a.series.len(), 7);
        let bits = |r: &StudyResult| -> Vec<(u64, u64)> {
            r.series
                .iter()
                .flat_map(|s| {
                    s.levels
                        .iter()
                        .map(|l| (l.l2.to_bits(), l.spacetime.to_bits()))
                })
                .collect()
        };
        assert_eq!(bits(&a), bits(&b));
        assert!(bits(&a).iter().all(|&(e, _)| f64::from_bits(e) > 0.0));
        // The error columns of the two CSV files agree character for character.
        let columns = |d: &Path| -> Vec<String> {
            let text = std::fs::read_to_string(d.join("tiny").join("results.csv")).unwrap();
            text.lines()
                .map(|l| l.split(',').skip(7).take(4).collect::<Vec<_>>().join(","))
                .collect()
        };
        let ca = columns(&base.join("a"));
        assert_eq!(ca.len(), 22);
        assert_eq!(ca[0], "l2_error,spacetime_l2_error,eoc,spacetime_eoc");
        assert_eq!(ca, columns(&base.join("b")));
        for f in [
            "results.md",
            "fits.csv",
            "meta.json",
            "l2.png",
            "l2.svg",
            "spacetime.svg",
        ] {
            assert!(base.join("a/tiny").join(f).is_file(), "{f}");
        }
    }

    #[test]
    fn bands_flag_orders_outside() {
        let mut r = StudyResult {
            study: tiny(),
            quick: true,
            series: Vec::new(),
            seconds: 0.0,
            dir: PathBuf::new(),
        };
        let level = |n: usize, e: f64| Level {
            per_side: n,
            h: 1.0 / n as f64,
            particles: n,
            steps: n,
            l2: e,
            spacetime: e,
            l1: e,
            neighbors: 4.0,
            first_dt: 0.5 / n as f64,
            wall: 0.0,
            total: 0.0,
        };
        let band = Band { lo: 0.8, hi: 1.2 };
        for (name, e2) in [("first", 0.05), ("flat", 0.1)] {
            r.series.push(Series {
                variant: name.into(),
                distribution: "lattice".into(),
                levels: vec![level(10, 0.1), level(20, e2)],
                band: Some(band),
            });
        }
        let f = r.band_failures();
        assert_eq!(f.len(), 1);
        let msg = f[0].to_string();
        assert!(
            msg.contains("tiny") && msg.contains("flat") && msg.contains("lattice"),
            "{msg}"
        );
        assert!(msg.contains("0.000") && msg.contains("[0.8, 1.2]"), "{msg}");
    }

    #[test]
    fn options() {
        let s = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let o = parse_args(&s(&[
            "--study", "a", "--study", "b", "--quick", "--out", "x",
        ]))
        .unwrap();
        assert_eq!(o.studies, ["a", "b"]);
        assert!(o.quick && o.out == Some(PathBuf::from("x")));
        assert!(parse_args(&s(&["--doc", "--quick"])).is_err());
        assert!(parse_args(&s(&["--from-results"])).is_err());
        assert!(
            parse_args(&s(&["--doc", "--from-results"]))
                .unwrap()
                .from_results
        );
        assert!(parse_args(&s(&["--study"])).is_err());
        assert!(parse_args(&s(&["--fast"])).is_err());
        assert!(parse_args(&s(&["--threads", "0"])).is_err());
    }
}
