//! The run configuration: a TOML file (serde), with `--set KEY=VALUE` overrides.
//!
//! Unknown keys, wrong types and out-of-range values are rejected with the key path and the
//! reason. The key names below are stable; `examples/*.toml` use them all.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Errors of the configuration layer; every message names the key (or the file) at fault.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("cannot read configuration file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Not valid TOML.
    #[error("{origin}: not valid TOML: {message}")]
    Syntax {
        /// The file (or `--set`).
        origin: String,
        /// toml's message, with line and column.
        message: String,
    },
    /// A key of the wrong type, or an unknown key.
    #[error("{origin}: key `{key}`: {message}")]
    Key {
        /// The file.
        origin: String,
        /// The dotted key path.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// An out-of-range or inconsistent value.
    #[error("key `{key}`: {message}")]
    Invalid {
        /// The dotted key path.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A malformed `--set` argument.
    #[error("--set {0}: expected KEY=VALUE with a dotted key, e.g. --set kernel.eta=2")]
    Override(String),
}

fn invalid<T>(key: &str, message: impl Into<String>) -> Result<T, ConfigError> {
    Err(ConfigError::Invalid {
        key: key.to_owned(),
        message: message.into(),
    })
}

/// A whole run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The box.
    pub domain: DomainConfig,
    /// The particle set.
    pub particles: ParticlesConfig,
    /// The smoothing kernel.
    #[serde(default)]
    pub kernel: KernelConfig,
    /// The model and its parameters.
    pub model: ModelConfig,
    /// The initial condition.
    pub initial: InitialConfig,
    /// Final time, CFL number, integrator.
    pub time: TimeConfig,
    /// Options of the spatial scheme.
    #[serde(default)]
    pub scheme: SchemeConfig,
    /// What is written, and when.
    #[serde(default)]
    pub output: OutputConfig,
}

/// `[domain]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainConfig {
    /// 1, 2 or 3.
    pub dimension: usize,
    /// Lower corner (default: the origin).
    #[serde(default)]
    pub lower: Option<Vec<f64>>,
    /// Edge lengths (default: 1 on every axis).
    #[serde(default)]
    pub length: Option<Vec<f64>>,
    /// Periodicity per axis (default: periodic on every axis).
    #[serde(default)]
    pub periodic: Option<Vec<bool>>,
}

impl DomainConfig {
    /// The lower corner, d entries.
    pub fn lower(&self) -> Vec<f64> {
        self.lower
            .clone()
            .unwrap_or_else(|| vec![0.0; self.dimension])
    }
    /// The edge lengths, d entries.
    pub fn length(&self) -> Vec<f64> {
        self.length
            .clone()
            .unwrap_or_else(|| vec![1.0; self.dimension])
    }
    /// The periodicity flags padded to 3.
    pub fn periodic(&self) -> [bool; 3] {
        let p = self
            .periodic
            .clone()
            .unwrap_or_else(|| vec![true; self.dimension]);
        std::array::from_fn(|a| p.get(a).copied().unwrap_or(true))
    }
}

/// Particle generators (`particles.distribution`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DistributionName {
    /// Cell-centred lattice.
    Lattice,
    /// Lattice with a uniform jitter of `particles.jitter` h.
    Jittered,
    /// Uniformly random points.
    Random,
    /// Hexagonal lattice (2D).
    Hexagonal,
    /// Smoothly mapped lattice with Jacobian volumes (`particles.amplitude`).
    Mapped,
    /// Read from `particles.file` (`.csv` or `.vtu`).
    File,
}

/// `[particles]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesConfig {
    /// The generator.
    pub distribution: DistributionName,
    /// Particles along each axis (for `random`: N = per_side^d points).
    #[serde(default)]
    pub per_side: Option<usize>,
    /// Jitter amplitude as a fraction of h, in [0, 0.5) (`jittered`; default 0.2).
    #[serde(default)]
    pub jitter: Option<f64>,
    /// Seed of the portable generator (`jittered`, `random`; default 1).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Map amplitude in (−1, 1) (`mapped`; default 0.3).
    #[serde(default)]
    pub amplitude: Option<f64>,
    /// The particle file (`file`): CSV with header `x[,y[,z]],volume`, or `.vtu` with a
    /// `volume` point array. Relative paths are relative to the configuration file.
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// `given` (default: the generator's or the file's volumes), `kernel-sum`
    /// (`w_i = 1/Σ_j ζ(x_i − x_j)`) or `voronoi` (exact Voronoi cells, 1D and 2D).
    #[serde(default)]
    pub volumes: Option<String>,
}

/// `[kernel]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KernelConfig {
    /// `wendland-c2` (default), `wendland-c4`, `wendland-c6`, `cubic-spline`, `quintic-spline`,
    /// `gaussian`.
    #[serde(default = "default_kernel")]
    pub name: String,
    /// `ε = eta · h` (default 1.5).
    #[serde(default = "default_eta")]
    pub eta: f64,
    /// `uniform` (default: `ε` for every pair) or `voronoi` (`ε_ij = ε max(s_i, s_j)` with the
    /// Voronoi width factors of `docs/theory.md` §3; 1D and 2D, fixed particles, with
    /// `scheme.pair_correction = "consistent"`).
    #[serde(default = "default_width")]
    pub width: String,
}

fn default_kernel() -> String {
    "wendland-c2".to_owned()
}
fn default_eta() -> f64 {
    1.5
}
fn default_width() -> String {
    "uniform".to_owned()
}

impl Default for KernelConfig {
    fn default() -> Self {
        Self {
            name: default_kernel(),
            eta: default_eta(),
            width: default_width(),
        }
    }
}

/// `[model]`: the name and the model's own parameters (checked against the catalogue).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// A model of `rsph models`.
    pub name: String,
    /// Its parameters.
    #[serde(flatten)]
    pub parameters: BTreeMap<String, toml::Value>,
}

/// `[initial]`: an exact-solution family of the model, or formulas.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// `plane-wave`, `gaussian-pulse`, `manufactured`, or `formula`.
    pub solution: String,
    /// Plane wave: integer wave numbers per axis, `k = 2π m / L` (default all 1).
    #[serde(default)]
    pub modes: Option<Vec<i32>>,
    /// Eigenpair of `M(k̂)`, by increasing eigenvalue (default: the largest).
    #[serde(default)]
    pub eigen: Option<usize>,
    /// Amplitude (default 1).
    #[serde(default)]
    pub amplitude: Option<f64>,
    /// Phase of a plane wave (default 0).
    #[serde(default)]
    pub phase: Option<f64>,
    /// Gaussian pulse: width (default 0.05 L).
    #[serde(default)]
    pub width: Option<f64>,
    /// Gaussian pulse: centre along the direction of travel (default L/2).
    #[serde(default)]
    pub center: Option<f64>,
    /// Formulas in `x`, `y`, `z` (and `t` for an exact solution of advection), one per
    /// component; `PI` is π. Example: `["sin(2*PI*x)"]`.
    #[serde(default)]
    pub formula: Option<Vec<String>>,
}

/// `[time]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeConfig {
    /// Final time T ≥ 0.
    #[serde(rename = "final")]
    pub final_time: f64,
    /// CFL number in (0, 1] (default 0.5).
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// `euler` (default), `ssp-rk2`, `ssp-rk3`.
    #[serde(default = "default_integrator")]
    pub integrator: String,
    /// Upper bound on Δt (needed when nothing propagates, e.g. pure Lagrangian transport).
    #[serde(default)]
    pub max_dt: Option<f64>,
}

fn default_cfl() -> f64 {
    0.5
}
fn default_integrator() -> String {
    "euler".to_owned()
}

/// `[scheme]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SchemeConfig {
    /// Renormalize the kernel gradient (default true); false gives the plain SPH gradient B = I.
    #[serde(default = "yes")]
    pub renormalize: bool,
    /// Threshold on rcond(E_i) (default 1e-6).
    #[serde(default = "default_rcond")]
    pub min_rcond: f64,
    /// `error` (default), `identity`, `regularize`.
    #[serde(default = "default_policy")]
    pub singular: String,
    /// λ of the `regularize` policy (default 1e-3).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// Verlet skin for moving particles, fraction of the support (default 0.2).
    #[serde(default = "default_skin")]
    pub skin: f64,
    /// States of the pair flux: `none` (default, the paper's scheme) or `muscl` (linear
    /// reconstruction to the pair midpoint, second order; needs `ssp-rk2` or `ssp-rk3`).
    #[serde(default = "default_reconstruction")]
    pub reconstruction: String,
    /// Slope limiter of `muscl`: `van-leer` (default), `minmod`, `mc`, `unlimited`.
    #[serde(default = "default_limiter")]
    pub limiter: String,
    /// Bound the `muscl` increments by the local range, so that no new extrema appear on a
    /// lattice (default true).
    #[serde(default = "yes")]
    pub bounded: bool,
    /// Pair vectors: `none` (default, the paper's operator) or `consistent` (the minimal
    /// antisymmetric correction exact for constants and linear functions; periodic boxes).
    #[serde(default = "default_pair_correction")]
    pub pair_correction: String,
    /// Solver of `consistent`: `cg` (default), `cholesky`, or `two-level` (the conjugate
    /// gradient with a B-spline coarse level, for large sets); the last two need the
    /// `sparse-cholesky` feature (on in the command line).
    #[serde(default = "default_correction_solver")]
    pub correction_solver: String,
    /// Relative constraint residual at which `cg` and `two-level` stop (default 1e-12).
    #[serde(default = "default_correction_tolerance")]
    pub correction_tolerance: f64,
    /// Iteration limit of `cg` and `two-level` (default 20000).
    #[serde(default = "default_correction_iterations")]
    pub correction_max_iterations: usize,
}

fn yes() -> bool {
    true
}
fn default_rcond() -> f64 {
    1e-6
}
fn default_policy() -> String {
    "error".to_owned()
}
fn default_lambda() -> f64 {
    1e-3
}
fn default_skin() -> f64 {
    0.2
}
fn default_reconstruction() -> String {
    "none".to_owned()
}
fn default_limiter() -> String {
    "van-leer".to_owned()
}
fn default_pair_correction() -> String {
    "none".to_owned()
}
fn default_correction_solver() -> String {
    "cg".to_owned()
}
fn default_correction_tolerance() -> f64 {
    1e-12
}
fn default_correction_iterations() -> usize {
    20_000
}

impl Default for SchemeConfig {
    fn default() -> Self {
        Self {
            renormalize: true,
            min_rcond: default_rcond(),
            singular: default_policy(),
            lambda: default_lambda(),
            skin: default_skin(),
            reconstruction: default_reconstruction(),
            limiter: default_limiter(),
            bounded: true,
            pair_correction: default_pair_correction(),
            correction_solver: default_correction_solver(),
            correction_tolerance: default_correction_tolerance(),
            correction_max_iterations: default_correction_iterations(),
        }
    }
}

/// `[output]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// Time between two frames (default: the initial and the final state only).
    #[serde(default)]
    pub interval: Option<f64>,
    /// Write `.vtu` frames and a `.pvd` collection (default true).
    #[serde(default = "yes")]
    pub vtu: bool,
    /// `none` (default, raw binary) or `zlib`.
    #[serde(default = "default_compression")]
    pub compression: String,
    /// Also write particle data as CSV at every frame (default false).
    #[serde(default)]
    pub csv_particles: bool,
    /// Write a checkpoint at every frame (default false) and at the end.
    #[serde(default)]
    pub checkpoint: bool,
}

fn default_compression() -> String {
    "none".to_owned()
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            interval: None,
            vtu: true,
            compression: default_compression(),
            csv_particles: false,
            checkpoint: false,
        }
    }
}

impl RunConfig {
    /// Reads and validates a configuration file, applying `overrides` (`KEY=VALUE`) first.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the key.
    pub fn from_file(path: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_owned(),
            source,
        })?;
        let mut config = Self::from_toml(&text, &path.display().to_string(), overrides)?;
        if let Some(file) = &config.particles.file
            && file.is_relative()
            && let Some(dir) = path.parent()
        {
            config.particles.file = Some(dir.join(file));
        }
        Ok(config)
    }

    /// Parses and validates a configuration from TOML text; `origin` names it in messages.
    ///
    /// # Errors
    /// [`ConfigError`] naming the key.
    pub fn from_toml(text: &str, origin: &str, overrides: &[String]) -> Result<Self, ConfigError> {
        let mut table: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ConfigError::Syntax {
                    origin: origin.to_owned(),
                    message: e.to_string(),
                })?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        Self::from_table(table, origin)
    }

    /// Deserializes and validates a TOML table.
    ///
    /// # Errors
    /// [`ConfigError`] naming the key.
    pub fn from_table(table: toml::Table, origin: &str) -> Result<Self, ConfigError> {
        let config: RunConfig = serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| {
                let key = e.path().to_string();
                ConfigError::Key {
                    origin: origin.to_owned(),
                    key,
                    message: e.into_inner().to_string(),
                }
            })?;
        config.validate()?;
        Ok(config)
    }

    /// The configuration as TOML text (stored beside results and in checkpoints).
    pub fn to_toml(&self) -> String {
        toml::to_string(self)
            .unwrap_or_else(|e| format!("# configuration could not be written: {e}\n"))
    }

    /// Checks every range that does not need the model catalogue.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let d = self.domain.dimension;
        if !(1..=3).contains(&d) {
            return invalid("domain.dimension", format!("{d} is not 1, 2 or 3"));
        }
        let check_len = |key: &str, n: Option<usize>| match n {
            Some(n) if n != d => invalid(key, format!("has {n} entries for a {d}D domain")),
            _ => Ok(()),
        };
        check_len("domain.lower", self.domain.lower.as_ref().map(Vec::len))?;
        check_len("domain.length", self.domain.length.as_ref().map(Vec::len))?;
        check_len(
            "domain.periodic",
            self.domain.periodic.as_ref().map(Vec::len),
        )?;
        if let Some(l) = self
            .domain
            .length
            .as_ref()
            .and_then(|l| l.iter().find(|&&v| !(v.is_finite() && v > 0.0)))
        {
            return invalid(
                "domain.length",
                format!("{l} is not a finite positive length"),
            );
        }
        if let Some(l) = self
            .domain
            .lower
            .as_ref()
            .and_then(|l| l.iter().find(|v| !v.is_finite()))
        {
            return invalid("domain.lower", format!("{l} is not finite"));
        }
        let p = &self.particles;
        match p.distribution {
            DistributionName::File => {
                if p.file.is_none() {
                    return invalid("particles.file", "is required with distribution = \"file\"");
                }
            }
            _ => match p.per_side {
                None => {
                    return invalid(
                        "particles.per_side",
                        "is required for generated particle sets",
                    );
                }
                Some(0) => return invalid("particles.per_side", "must be at least 1"),
                Some(n)
                    if n.checked_pow(d as u32)
                        .is_none_or(|t| t > u32::MAX as usize) =>
                {
                    return invalid(
                        "particles.per_side",
                        format!("{n}^{d} particles exceed 2^32 − 1"),
                    );
                }
                _ => {}
            },
        }
        if let Some(j) = p.jitter
            && !(0.0..0.5).contains(&j)
        {
            return invalid("particles.jitter", format!("{j} is outside [0, 0.5)"));
        }
        if let Some(a) = p.amplitude
            && !(a.abs() < 1.0)
        {
            return invalid("particles.amplitude", format!("{a} is outside (−1, 1)"));
        }
        match p.volumes.as_deref() {
            None | Some("given") | Some("kernel-sum") => {}
            Some("voronoi") if d <= 2 => {}
            Some("voronoi") => {
                return invalid(
                    "particles.volumes",
                    "voronoi volumes are computed in 1D and 2D only",
                );
            }
            Some(other) => {
                return invalid(
                    "particles.volumes",
                    format!("unknown '{other}' (known: given, kernel-sum, voronoi)"),
                );
            }
        }
        if p.distribution == DistributionName::Hexagonal && d != 2 {
            return invalid(
                "particles.distribution",
                "hexagonal lattices exist in 2D only",
            );
        }
        if !(self.kernel.eta.is_finite() && self.kernel.eta > 0.0) {
            return invalid(
                "kernel.eta",
                format!("{} is not a finite positive number", self.kernel.eta),
            );
        }
        if self
            .kernel
            .name
            .parse::<rsph_kernels::KernelKind>()
            .is_err()
        {
            return invalid(
                "kernel.name",
                format!(
                    "unknown kernel '{}' (known: wendland-c2, wendland-c4, wendland-c6, cubic-spline, quintic-spline, gaussian)",
                    self.kernel.name
                ),
            );
        }
        let t = &self.time;
        if !(t.final_time.is_finite() && t.final_time >= 0.0) {
            return invalid(
                "time.final",
                format!("{} is not a finite time ≥ 0", t.final_time),
            );
        }
        if !(t.cfl.is_finite() && t.cfl > 0.0 && t.cfl <= 1.0) {
            return invalid("time.cfl", format!("{} is outside (0, 1]", t.cfl));
        }
        if t.integrator.parse::<rsph_solver::Integrator>().is_err() {
            return invalid(
                "time.integrator",
                format!(
                    "unknown integrator '{}' (known: euler, ssp-rk2, ssp-rk3)",
                    t.integrator
                ),
            );
        }
        if let Some(m) = t.max_dt
            && !(m.is_finite() && m > 0.0)
        {
            return invalid(
                "time.max_dt",
                format!("{m} is not a finite positive time step"),
            );
        }
        let s = &self.scheme;
        if !(s.min_rcond.is_finite() && (0.0..1.0).contains(&s.min_rcond)) {
            return invalid(
                "scheme.min_rcond",
                format!("{} is outside [0, 1)", s.min_rcond),
            );
        }
        if !["error", "identity", "regularize"].contains(&s.singular.as_str()) {
            return invalid(
                "scheme.singular",
                format!(
                    "unknown policy '{}' (known: error, identity, regularize)",
                    s.singular
                ),
            );
        }
        if !(s.lambda.is_finite() && s.lambda > 0.0) {
            return invalid(
                "scheme.lambda",
                format!("{} is not a finite positive number", s.lambda),
            );
        }
        if !(s.skin.is_finite() && s.skin >= 0.0) {
            return invalid(
                "scheme.skin",
                format!("{} is not a finite number ≥ 0", s.skin),
            );
        }
        if !["none", "muscl"].contains(&s.reconstruction.as_str()) {
            return invalid(
                "scheme.reconstruction",
                format!(
                    "unknown reconstruction '{}' (known: none, muscl)",
                    s.reconstruction
                ),
            );
        }
        if let Err(e) = s.limiter.parse::<rsph_solver::Limiter>() {
            return invalid("scheme.limiter", e.to_string());
        }
        if !["none", "consistent"].contains(&s.pair_correction.as_str()) {
            return invalid(
                "scheme.pair_correction",
                format!(
                    "unknown pair correction '{}' (known: none, consistent)",
                    s.pair_correction
                ),
            );
        }
        if !["cg", "cholesky", "two-level"].contains(&s.correction_solver.as_str()) {
            return invalid(
                "scheme.correction_solver",
                format!(
                    "unknown correction solver '{}' (known: cg, cholesky, two-level)",
                    s.correction_solver
                ),
            );
        }
        if !(s.correction_tolerance.is_finite() && s.correction_tolerance > 0.0) {
            return invalid(
                "scheme.correction_tolerance",
                format!("{} is not a finite positive number", s.correction_tolerance),
            );
        }
        if s.correction_max_iterations == 0 {
            return invalid("scheme.correction_max_iterations", "must be ≥ 1".to_owned());
        }
        match self.kernel.width.as_str() {
            "uniform" => {}
            "voronoi" if d > 2 => {
                return invalid(
                    "kernel.width",
                    "voronoi widths are computed in 1D and 2D only",
                );
            }
            "voronoi" if s.pair_correction != "consistent" => {
                return invalid(
                    "kernel.width",
                    "voronoi widths change the pair vectors, which then need \
                     scheme.pair_correction = \"consistent\"",
                );
            }
            "voronoi" => {}
            other => {
                return invalid(
                    "kernel.width",
                    format!("unknown '{other}' (known: uniform, voronoi)"),
                );
            }
        }
        if s.reconstruction == "muscl" && t.integrator == "euler" {
            return invalid(
                "scheme.reconstruction",
                "muscl with the explicit Euler integrator is unstable for wave problems; \
                 set time.integrator = \"ssp-rk2\" or \"ssp-rk3\""
                    .to_owned(),
            );
        }
        let o = &self.output;
        if let Some(i) = o.interval
            && !(i.is_finite() && i > 0.0)
        {
            return invalid(
                "output.interval",
                format!("{i} is not a finite positive time"),
            );
        }
        if !["none", "zlib"].contains(&o.compression.as_str()) {
            return invalid(
                "output.compression",
                format!(
                    "unknown compression '{}' (known: none, zlib)",
                    o.compression
                ),
            );
        }
        let i = &self.initial;
        let known = ["plane-wave", "gaussian-pulse", "manufactured", "formula"];
        if !known.contains(&i.solution.as_str()) {
            return invalid(
                "initial.solution",
                format!(
                    "unknown solution '{}' (known: {})",
                    i.solution,
                    known.join(", ")
                ),
            );
        }
        if (i.solution == "formula") != i.formula.is_some() {
            return invalid(
                "initial.formula",
                "is required with solution = \"formula\" and only then",
            );
        }
        check_len("initial.modes", i.modes.as_ref().map(Vec::len))?;
        if let Some(w) = i.width
            && !(w.is_finite() && w > 0.0)
        {
            return invalid(
                "initial.width",
                format!("{w} is not a finite positive width"),
            );
        }
        for (key, v) in [
            ("initial.amplitude", i.amplitude),
            ("initial.phase", i.phase),
            ("initial.center", i.center),
        ] {
            if let Some(v) = v
                && !v.is_finite()
            {
                return invalid(key, format!("{v} is not finite"));
            }
        }
        Ok(())
    }
}

/// Applies `KEY=VALUE` to the table: `VALUE` is read as a TOML value (`2`, `1.5`, `true`,
/// `[1, 2]`, `"text"`), or as a plain string when it is not one (`--set kernel.name=gaussian`).
fn apply_override(table: &mut toml::Table, arg: &str) -> Result<(), ConfigError> {
    let (key, value) = arg
        .split_once('=')
        .ok_or_else(|| ConfigError::Override(arg.to_owned()))?;
    let path: Vec<&str> = key.trim().split('.').collect();
    if path.iter().any(|p| p.is_empty()) {
        return Err(ConfigError::Override(arg.to_owned()));
    }
    let value = value.trim();
    let parsed = format!("v = {value}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_owned()));
    let mut node = table;
    for (k, part) in path.iter().enumerate() {
        if k + 1 == path.len() {
            node.insert((*part).to_owned(), parsed);
            break;
        }
        let entry = node
            .entry((*part).to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = match entry {
            toml::Value::Table(t) => t,
            _ => {
                return Err(ConfigError::Invalid {
                    key: path[..=k].join("."),
                    message: format!("--set {arg}: `{}` is not a table", path[..=k].join(".")),
                });
            }
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
[domain]
dimension = 2
[particles]
distribution = "lattice"
per_side = 16
[model]
name = "acoustics"
c0 = 1.0
[initial]
solution = "plane-wave"
modes = [1, 2]
[time]
final = 0.5
"#;

    #[test]
    fn parses_with_defaults_and_overrides() {
        let c = RunConfig::from_toml(
            BASE,
            "base",
            &[
                "kernel.eta=2".into(),
                "particles.per_side=32".into(),
                "kernel.name=gaussian".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.kernel.eta, 2.0);
        assert_eq!(c.kernel.name, "gaussian");
        assert_eq!(c.particles.per_side, Some(32));
        assert_eq!(c.time.cfl, 0.5);
        assert_eq!(c.time.integrator, "euler");
        assert_eq!(c.model.parameters["c0"], toml::Value::Float(1.0));
        assert_eq!(c.domain.periodic(), [true; 3]);
        // Round trip through TOML.
        let again = RunConfig::from_toml(&c.to_toml(), "again", &[]).unwrap();
        assert_eq!(again, c);
    }

    fn err(text: &str, overrides: &[&str]) -> String {
        let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        RunConfig::from_toml(text, "case.toml", &o)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn bad_input_names_the_key() {
        let unknown = err(
            &BASE.replace("per_side = 16", "per_side = 16\nspacing = 3"),
            &[],
        );
        assert!(
            unknown.contains("particles") && unknown.contains("spacing"),
            "{unknown}"
        );
        let wrong_type = err(BASE, &["particles.per_side=\"many\""]);
        assert!(wrong_type.contains("particles.per_side"), "{wrong_type}");
        let range = err(BASE, &["time.cfl=1.5"]);
        assert!(
            range.contains("time.cfl") && range.contains("1.5"),
            "{range}"
        );
        let dist = err(BASE, &["particles.distribution=grid"]);
        assert!(
            dist.contains("particles.distribution") && dist.contains("lattice"),
            "{dist}"
        );
        let integ = err(BASE, &["time.integrator=rk4"]);
        assert!(
            integ.contains("time.integrator") && integ.contains("ssp-rk3"),
            "{integ}"
        );
        assert!(err(BASE, &["particles.jitter=0.7"]).contains("particles.jitter"));
        assert!(err(BASE, &["kernel.name=spline"]).contains("kernel.name"));
        assert!(err(BASE, &["domain.length=[1.0]"]).contains("domain.length"));
        assert!(err(BASE, &["domain.dimension=4"]).contains("domain.dimension"));
        assert!(err(BASE, &["kernel"]).contains("--set kernel"));
        assert!(err(BASE, &["time.final.x=1"]).contains("time.final"));
        assert!(err("[domain\n", &[]).contains("case.toml"));
        assert!(err(&BASE.replace("final = 0.5", ""), &[]).contains("final"));
        let pc = err(BASE, &["scheme.pair_correction=exact"]);
        assert!(
            pc.contains("scheme.pair_correction") && pc.contains("consistent"),
            "{pc}"
        );
        assert!(err(BASE, &["scheme.correction_solver=lu"]).contains("scheme.correction_solver"));
        let w = err(BASE, &["kernel.width=adaptive"]);
        assert!(w.contains("kernel.width") && w.contains("voronoi"), "{w}");
        let w = err(BASE, &["kernel.width=voronoi"]);
        assert!(
            w.contains("kernel.width") && w.contains("scheme.pair_correction"),
            "{w}"
        );
        assert!(
            err(BASE, &["scheme.correction_tolerance=0"]).contains("scheme.correction_tolerance")
        );
        assert!(
            err(BASE, &["scheme.correction_max_iterations=0"])
                .contains("scheme.correction_max_iterations")
        );
    }
}
