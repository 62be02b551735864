//! Study files: `xtask/studies/<name>.toml`.
//!
//! ```toml
//! name = "advection-1d-sine"              # must match the file name
//! description = "…"
//! resolutions = [50, 100, 200, 400, 800]  # particles.per_side of each level, increasing
//! distributions = ["lattice", "mapped", "jittered"]
//! check = "l2"                            # error the bands apply to: "l2" (default), "spacetime" or "l1"
//!
//! [quick]
//! resolutions = [100, 200, 400]           # the levels of --quick
//!
//! [distribution.jittered]                 # optional, per distribution label
//! set = { "particles.jitter" = 0.25, "particles.seed" = 7 }
//! # per_level = { "kernel.eta" = [3.0, 3.7, 4.4, 5.1, 5.8] }   (one value per level of `resolutions`)
//! # generate = { kind = "jittered-voronoi", jitter = 0.25, seed = 7 }   (1D, written by xtask)
//!
//! [[variant]]
//! name = "renormalized"
//! set = {}                                # run-configuration overrides, dotted keys
//! distributions = ["lattice", "jittered"] # optional: the distributions it runs on (default all)
//! [variant.bands]                         # --quick: band of the fitted order, per distribution
//! lattice = [0.85, 1.1]                   # one-line justification in a comment
//!
//! [run]                                   # a complete run configuration (examples/*.toml)
//! …
//! ```
//!
//! A run of level `n` is `[run]` with, in this order, `particles.distribution = "<label>"` (when
//! the label is a built-in distribution), the distribution's `set`, its `per_level` values of
//! level `n`, the variant's `set`, and `particles.per_side = n`. `--quick` runs the (variant, distribution) pairs that have a band.

mod format;

use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use format::parse;

/// Built-in particle generators of the run configuration (`particles.distribution`).
const BUILT_IN: [&str; 5] = ["lattice", "jittered", "random", "hexagonal", "mapped"];

/// A parsed study file.
#[derive(Clone, Debug)]
pub struct Study {
    /// The name (= file stem).
    pub name: String,
    /// One paragraph saying what is measured.
    pub description: String,
    /// Where it was read from (for messages).
    pub origin: String,
    /// The file's text, recorded beside the results.
    pub text: String,
    /// The `[run]` table.
    pub run: toml::Table,
    /// `particles.per_side` of the levels of a full run.
    pub resolutions: Vec<usize>,
    /// The levels of `--quick`.
    pub quick_resolutions: Vec<usize>,
    /// The particle sets, in order.
    pub distributions: Vec<DistributionSpec>,
    /// The variants, in order.
    pub variants: Vec<Variant>,
    /// The error the bands apply to.
    pub check: ErrorKind,
}

/// Which error a band constrains; study files name it by its [`label`](Self::label).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
pub enum ErrorKind {
    /// The discrete L2 error at the final time.
    #[serde(rename = "l2")]
    Final,
    /// The space–time L2 error.
    #[serde(rename = "spacetime")]
    SpaceTime,
    /// The discrete L1 error at the final time.
    #[serde(rename = "l1")]
    L1,
}

impl ErrorKind {
    /// As written in study files and tables.
    pub fn label(self) -> &'static str {
        match self {
            ErrorKind::Final => "l2",
            ErrorKind::SpaceTime => "spacetime",
            ErrorKind::L1 => "l1",
        }
    }
}

/// A particle set of a study.
#[derive(Clone, Debug)]
pub struct DistributionSpec {
    /// The label used in tables and in `variant.distributions` / `variant.bands`.
    pub label: String,
    /// Overrides applied after `particles.distribution = label`.
    pub set: Vec<(String, toml::Value)>,
    /// Overrides that change with the level: per key, one value per entry of the study's
    /// `resolutions` (applied after `set`).
    pub per_level: Vec<(String, Vec<toml::Value>)>,
    /// A set written by xtask as a particle file instead of a built-in generator.
    pub generate: Option<Generator>,
}

/// Particle sets that the run configuration cannot generate itself; xtask writes them as
/// `particles.file` CSV files.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Generator {
    /// 1D: the jittered lattice `x_k = (k + ½ + U(−δ, δ)) h` with the volumes of its Voronoi
    /// cells, `w_k = (x_{k+1} − x_{k−1}) / 2` (periodic), which partition the box.
    JitteredVoronoi {
        /// δ, the jitter as a fraction of h, in [0, 0.5).
        jitter: f64,
        /// Seed of the generator.
        seed: u64,
    },
}

/// A variant: a name and run-configuration overrides.
#[derive(Clone, Debug)]
pub struct Variant {
    /// Name used in tables and plots.
    pub name: String,
    /// Overrides, dotted keys.
    pub set: Vec<(String, toml::Value)>,
    /// The distribution labels it runs on.
    pub distributions: Vec<String>,
    /// Band of the fitted order in `--quick`, per distribution label.
    pub bands: BTreeMap<String, Band>,
}

/// A closed interval for the fitted order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Band {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Band {
    /// Whether `order` lies in the band (a missing order never does).
    pub fn contains(&self, order: Option<f64>) -> bool {
        order.is_some_and(|p| p >= self.lo && p <= self.hi)
    }
}

impl std::fmt::Display for Band {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}, {}]", self.lo, self.hi)
    }
}

/// One run of a study: a (variant, distribution) series at one level.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// The variant's name.
    pub variant: String,
    /// The distribution's label.
    pub distribution: String,
    /// `particles.per_side`.
    pub per_side: usize,
    /// The overrides applied to `[run]`, `KEY=VALUE` as for `rsph run --set`.
    pub overrides: Vec<String>,
    /// The validated configuration.
    pub config: rsph::config::RunConfig,
    /// A particle file to write before the run.
    pub particle_file: Option<(Generator, PathBuf)>,
}

/// The directory of the shipped studies.
pub fn studies_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("studies")
}

/// Every `*.toml` file of `dir`, sorted by name.
pub fn list(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("listing the study directory {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    Ok(files)
}

/// Reads and checks a study file.
pub fn load(path: &Path) -> Result<Study> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading study file {}", path.display()))?;
    // Named relative to the workspace root when it is inside it (messages, meta.json).
    let root = studies_dir();
    let root = root.parent().and_then(Path::parent);
    let origin = root
        .and_then(|r| path.strip_prefix(r).ok())
        .unwrap_or(path)
        .display()
        .to_string();
    let study = parse(&text, &origin)?;
    if let Some(stem) = path.file_stem().and_then(|s| s.to_str())
        && stem != study.name
    {
        bail!(
            "{origin}: key `name`: '{}' differs from the file name '{stem}'",
            study.name
        );
    }
    Ok(study)
}

impl Study {
    /// The (variant, distribution) series of a full run or of `--quick`, in run order
    /// (distribution-major, as listed).
    pub fn series(&self, quick: bool) -> Vec<(&Variant, &DistributionSpec)> {
        let mut out = Vec::new();
        for d in &self.distributions {
            for v in &self.variants {
                if v.distributions.contains(&d.label) && (!quick || v.bands.contains_key(&d.label))
                {
                    out.push((v, d));
                }
            }
        }
        out
    }

    /// The levels of a full run or of `--quick`.
    pub fn levels(&self, quick: bool) -> &[usize] {
        if quick {
            &self.quick_resolutions
        } else {
            &self.resolutions
        }
    }

    /// Builds and validates the configuration of every run; particle files go under `out`.
    pub fn runs(&self, quick: bool, out: &Path) -> Result<Vec<RunSpec>> {
        let text = toml::to_string(&self.run).with_context(|| {
            format!("{}: key `run`: cannot be written back as TOML", self.origin)
        })?;
        let mut specs = Vec::new();
        for (v, d) in self.series(quick) {
            for &n in self.levels(quick) {
                let mut overrides = Vec::new();
                let push =
                    |o: &mut Vec<String>, k: &str, v: &toml::Value| o.push(format!("{k}={v}"));
                let mut particle_file = None;
                if d.generate.is_none() && BUILT_IN.contains(&d.label.as_str()) {
                    push(
                        &mut overrides,
                        "particles.distribution",
                        &toml::Value::String(d.label.clone()),
                    );
                }
                for (k, val) in &d.set {
                    push(&mut overrides, k, val);
                }
                if let Some(level) = self.resolutions.iter().position(|&m| m == n) {
                    for (k, values) in &d.per_level {
                        push(&mut overrides, k, &values[level]);
                    }
                }
                for (k, val) in &v.set {
                    push(&mut overrides, k, val);
                }
                if let Some(g) = d.generate {
                    let path = out.join("particles").join(format!("{}-{n}.csv", d.label));
                    push(
                        &mut overrides,
                        "particles.distribution",
                        &toml::Value::String("file".into()),
                    );
                    push(
                        &mut overrides,
                        "particles.file",
                        &toml::Value::String(path.display().to_string()),
                    );
                    particle_file = Some((g, path));
                }
                push(
                    &mut overrides,
                    "particles.per_side",
                    &toml::Value::Integer(n as i64),
                );
                let what = format!(
                    "{} [run] with variant '{}', distribution '{}', per_side {n}",
                    self.origin, v.name, d.label
                );
                let config = rsph::config::RunConfig::from_toml(&text, &what, &overrides)
                    .with_context(|| format!("{what} (overrides: {})", overrides.join(" ")))?;
                if particle_file.is_some() && config.domain.dimension != 1 {
                    bail!(
                        "{}: key `distribution.{}.generate`: jittered-voronoi sets exist in 1D only",
                        self.origin,
                        d.label
                    );
                }
                specs.push(RunSpec {
                    variant: v.name.clone(),
                    distribution: d.label.clone(),
                    per_side: n,
                    overrides,
                    config,
                    particle_file,
                });
            }
        }
        Ok(specs)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) const TINY: &str = r#"
name = "tiny"
description = "1D advection of a sine on three levels."
resolutions = [20, 40, 80]
distributions = ["lattice", "jittered", "voronoi"]

[quick]
resolutions = [20, 40]

[distribution.jittered]
set = { "particles.jitter" = 0.25, "particles.seed" = 5 }

[distribution.voronoi]
generate = { kind = "jittered-voronoi", jitter = 0.25, seed = 5 }

[[variant]]
name = "renormalized"
[variant.bands]
lattice = [0.5, 1.2]

[[variant]]
name = "plain"
set = { "scheme.renormalize" = false }
distributions = ["lattice"]

[[variant]]
name = "rk3"
[variant.set]
time.integrator = "ssp-rk3"

[run]
domain.dimension = 1
particles = { distribution = "lattice", per_side = 10 }
model = { name = "advection", velocity = [1.0] }
initial = { solution = "plane-wave", modes = [1] }
time = { final = 0.25 }
"#;

    #[test]
    fn parses_series_and_overrides() {
        let s = parse(TINY, "tiny.toml").unwrap();
        assert_eq!(s.resolutions, [20, 40, 80]);
        assert_eq!(s.check, ErrorKind::Final);
        let series: Vec<(String, String)> = s
            .series(false)
            .iter()
            .map(|(v, d)| (v.name.clone(), d.label.clone()))
            .collect();
        assert_eq!(series.len(), 7);
        assert_eq!(series[1], ("plain".into(), "lattice".into()));
        assert_eq!(s.series(true).len(), 1);
        assert_eq!(
            s.variants[2].set,
            [(
                "time.integrator".to_owned(),
                toml::Value::String("ssp-rk3".into())
            )]
        );
        let dir = Path::new("/nonexistent/out");
        let runs = s.runs(false, dir).unwrap();
        assert_eq!(runs.len(), 21);
        let jit = runs
            .iter()
            .find(|r| r.distribution == "jittered" && r.variant == "rk3" && r.per_side == 40)
            .unwrap();
        assert_eq!(jit.config.particles.jitter, Some(0.25));
        assert_eq!(jit.config.time.integrator, rsph::config::Integrator::SspRk3);
        assert_eq!(jit.config.particles.per_side, Some(40));
        let plain = runs.iter().find(|r| r.variant == "plain").unwrap();
        assert!(!plain.config.scheme.renormalize);
        let vor = runs.iter().find(|r| r.distribution == "voronoi").unwrap();
        assert_eq!(
            vor.config.particles.distribution,
            rsph::config::DistributionName::File
        );
        assert!(vor.particle_file.is_some());
    }

    pub(crate) fn err(text: &str) -> String {
        format!("{:#}", parse(text, "bad.toml").unwrap_err())
    }

    const PER_LEVEL: &str = "set = { \"particles.jitter\" = 0.25, \"particles.seed\" = 5 }\n\
                             per_level = { \"kernel.eta\" = [2.0, 2.5, 3.0] }";

    #[test]
    fn per_level_values_follow_the_levels() {
        // A band on the jittered set, so that --quick runs it too.
        let text = TINY
            .replace(
                "set = { \"particles.jitter\" = 0.25, \"particles.seed\" = 5 }",
                PER_LEVEL,
            )
            .replace(
                "lattice = [0.5, 1.2]",
                "lattice = [0.5, 1.2]\njittered = [0.5, 1.2]",
            );
        let s = parse(&text, "tiny.toml").unwrap();
        for (quick, levels) in [(false, &[20, 40, 80][..]), (true, &[20, 40][..])] {
            let runs = s.runs(quick, Path::new("/nonexistent/out")).unwrap();
            for (&n, eta) in levels.iter().zip([2.0, 2.5, 3.0]) {
                let jit: Vec<_> = runs
                    .iter()
                    .filter(|r| r.distribution == "jittered" && r.per_side == n)
                    .collect();
                assert!(!jit.is_empty());
                for r in jit {
                    assert_eq!(r.config.kernel.eta, eta, "{} at {n}", r.variant);
                }
            }
            // The other distributions keep the run's kernel.
            let lattice = runs.iter().find(|r| r.distribution == "lattice").unwrap();
            assert_eq!(lattice.config.kernel.eta, 1.5);
        }
        let e = err(&text.replace("[2.0, 2.5, 3.0]", "[2.0, 2.5]"));
        assert!(
            e.contains("distribution.jittered.per_level.kernel.eta") && e.contains("2 values"),
            "{e}"
        );
        let e = err(&text.replace("[2.0, 2.5, 3.0]", "2.0"));
        assert!(e.contains("one value per level"), "{e}");
        let e = err(&text.replace("resolutions = [20, 40]", "resolutions = [20, 30]"));
        assert!(e.contains("quick level 30"), "{e}");
    }

    #[test]
    fn bad_files_name_the_file_and_key() {
        let e = err(&TINY.replace("resolutions = [20, 40, 80]", "resolutions = [20, 10]"));
        assert!(e.contains("bad.toml") && e.contains("`resolutions`"), "{e}");
        let e = err(&TINY.replace("lattice = [0.5, 1.2]", "lattice = [1.2, 0.5]"));
        assert!(e.contains("variant[0].bands.lattice"), "{e}");
        let e = err(&TINY.replace("lattice = [0.5, 1.2]", "mapped = [0.5, 1.2]"));
        assert!(e.contains("variant[0].bands.mapped"), "{e}");
        let e = err(&TINY.replace(
            "distributions = [\"lattice\"]",
            "distributions = [\"grid\"]",
        ));
        assert!(
            e.contains("variant[1].distributions") && e.contains("grid"),
            "{e}"
        );
        let e = err(&TINY.replace("name = \"plain\"", "name = \"rk3\""));
        assert!(e.contains("variant[2].name") && e.contains("twice"), "{e}");
        let e = err(&TINY.replace("[quick]", "colour = 1\n[quick]"));
        assert!(e.contains("key `colour`: unknown field `colour`"), "{e}");
        let e = err(&TINY.replace("kind = \"jittered-voronoi\"", "kind = \"sobol\""));
        assert!(
            e.contains("distribution.voronoi.generate.kind") && e.contains("jittered-voronoi"),
            "{e}"
        );
        let e = err(&TINY.replace("[run]", "[nothing]"));
        assert!(e.contains("`nothing`"), "{e}");
        let e = err(&TINY.replace("time.integrator", "particles.per_side"));
        assert!(
            e.contains("variant[2].set") && e.contains("per_side"),
            "{e}"
        );
        let e = err("name = ");
        assert!(e.contains("bad.toml") && e.contains("TOML"), "{e}");
        // A bad override is caught when the runs are built, before anything runs.
        let s = parse(&TINY.replace("\"ssp-rk3\"", "\"rk4\""), "bad.toml").unwrap();
        let e = format!("{:#}", s.runs(false, Path::new("/tmp")).unwrap_err());
        assert!(
            e.contains("bad.toml") && e.contains("time.integrator") && e.contains("rk3"),
            "{e}"
        );
    }

    #[test]
    fn shipped_studies_are_valid() {
        let files = list(&studies_dir()).unwrap();
        assert!(files.len() >= 9, "{files:?}");
        for f in files {
            let s = load(&f).unwrap();
            assert!(s.resolutions.len() >= 5, "{}: fewer than 5 levels", s.name);
            assert!(
                s.series(true)
                    .iter()
                    .all(|(v, d)| v.bands.contains_key(&d.label))
            );
            s.runs(false, Path::new("/tmp/unused")).unwrap();
            s.runs(true, Path::new("/tmp/unused")).unwrap();
        }
    }
}
