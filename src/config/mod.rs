//! The run configuration: a TOML file read by serde, with `--set KEY=VALUE` overrides.
//!
//! Every closed set of choices is an enum, so an unknown keyword is an error that lists the
//! accepted ones; unknown keys and wrong types are errors naming the key path. This layer checks
//! what only it knows (the shape of the file: which keys go together, array lengths against the
//! dimension); the ranges of the numerics are checked once, by the library that owns them
//! ([`rsph_solver::SolverOptions::validate`], the model constructors, the geometry), and
//! reported under the key that set them (see [`crate::run`]). The key names are stable;
//! `examples/*.toml` use them all.

mod choices;
mod restart;
mod warnings;

pub use choices::{
    Compression, CorrectionSolverChoice, DistributionName, PairCorrectionChoice,
    ReconstructionChoice, SingularChoice, SolutionChoice, VOLUME_SAMPLES, VolumesChoice,
};
pub use restart::{KeyDifference, RESTART_MAY_CHANGE, restart_may_change};
pub use rsph_kernels::KernelKind;
pub use rsph_models::ParameterValue;
pub use rsph_solver::{Integrator, KernelWidth, Limiter};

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
    /// A key of the wrong type, an unknown key or an unknown keyword.
    #[error("{origin}: key `{key}`: {message}")]
    Key {
        /// The file.
        origin: String,
        /// The dotted key path.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A value inconsistent with the rest of the file.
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
    /// `[[boundary]]`: the conditions on the faces of the axes that are not periodic and on
    /// the tags of the shapes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub boundary: Vec<BoundaryConfig>,
    /// `[[shape]]`: shapes that cut the box into the region the particles fill (2D and 3D,
    /// `docs/theory.md` §13).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shape: Vec<ShapeConfig>,
    /// `[[probe]]`: points where the state is written after every step (`probes.csv`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub probe: Vec<ProbeConfig>,
}

/// One `[[probe]]` entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeConfig {
    /// The name (the prefix of its columns in `probes.csv`).
    pub name: String,
    /// The point, d coordinates.
    pub point: Vec<f64>,
}

/// The kind of a `[[shape]]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShapeKind {
    /// `center`, `radius`.
    Disk,
    /// `center`, `inner`, `outer`.
    Annulus,
    /// `lower`, `upper`.
    Rectangle,
    /// `vertices`, or `file` (a CSV with header `x,y`, or a `.vtp` whose points are the
    /// vertices in order).
    Polygon,
    /// `center`, `radius` (3D).
    Ball,
    /// `file`: a closed triangulated surface, `.stl` (ASCII or binary) or `.vtp` (3D); the
    /// shape is the solid it encloses.
    Surface,
}

/// Whether a `[[shape]]` is kept or removed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RoleChoice {
    /// The region lies inside the union of the kept shapes.
    Inside,
    /// The shape is removed from the region (a hole, a scatterer).
    Outside,
}

/// One `[[shape]]` entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeConfig {
    /// `disk`, `annulus`, `rectangle`, `polygon` (2D), `ball` or `surface` (3D).
    pub kind: ShapeKind,
    /// `inside` (kept) or `outside` (removed).
    pub role: RoleChoice,
    /// The tag of its boundary (`[[boundary]] tags = [...]`).
    pub tag: String,
    /// Disk, annulus, ball: the centre.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center: Option<Vec<f64>>,
    /// Disk, ball: the radius.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Annulus: the inner radius.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inner: Option<f64>,
    /// Annulus: the outer radius.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outer: Option<f64>,
    /// Rectangle: the lower corner.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower: Option<Vec<f64>>,
    /// Rectangle: the upper corner.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper: Option<Vec<f64>>,
    /// Polygon: the vertices.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertices: Option<Vec<Vec<f64>>>,
    /// Polygon: a file of vertices; surface: the surface's file (relative paths are relative
    /// to the configuration file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
}

/// One `[[boundary]]` entry: a condition on a group of faces and tags.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryConfig {
    /// Face names: `x-`, `x+`, `y-`, `y+`, `z-`, `z+`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faces: Vec<String>,
    /// Tags of `[[shape]]` entries.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tags: Vec<String>,
    /// The condition (`rsph models` lists each model's).
    pub condition: String,
    /// The data of a characteristic condition: `"exact"` (the run's exact solution) or one
    /// formula in `x`, `y`, `z`, `t` per unknown.
    #[serde(default)]
    pub data: Option<BoundaryDataConfig>,
}

/// `data` of a `[[boundary]]` entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BoundaryDataConfig {
    /// A keyword: `"exact"`.
    Keyword(String),
    /// One formula per unknown.
    Formulas(Vec<String>),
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
    /// The particle file (`file`): CSV with header `x[,y[,z]],volume`, or `.vtu` / `.vtp`
    /// with a `volume` point array. Relative paths are relative to the configuration file.
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// The volumes `w_i` (default: those of the generator or the file; with
    /// `scheme.pair_correction = "consistent"`, Voronoi cells in 1D and 2D on sets other than
    /// lattices; with `[[shape]]`, Voronoi cells clipped by the region, sampled in 3D).
    #[serde(default)]
    pub volumes: VolumesChoice,
    /// With `[[shape]]`: generated particles closer than this fraction of the spacing to the
    /// region's curves are dropped (default 0.25, `docs/theory.md` §13, "Filling").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boundary_gap: Option<f64>,
}

/// `[kernel]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KernelConfig {
    /// The kernel family (default Wendland C2).
    #[serde(default)]
    pub name: KernelKind,
    /// `ε = eta · h` (default 1.5).
    #[serde(default = "default_eta")]
    pub eta: f64,
    /// `uniform` (default: `ε` for every pair) or `voronoi` (`ε_ij = ε max(s_i, s_j)` with the
    /// Voronoi width factors of `docs/theory.md` §3; 1D and 2D, fixed particles, with
    /// `scheme.pair_correction = "consistent"`).
    #[serde(default)]
    pub width: KernelWidth,
}

fn default_eta() -> f64 {
    1.5
}

impl Default for KernelConfig {
    fn default() -> Self {
        Self {
            name: KernelKind::default(),
            eta: default_eta(),
            width: KernelWidth::default(),
        }
    }
}

/// `[model]`: the name and the model's own parameters (read against the model's description
/// when the model is built).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// A model of `rsph models`.
    pub name: String,
    /// Its parameters.
    #[serde(flatten)]
    pub parameters: BTreeMap<String, ParameterValue>,
}

/// `[initial]`: an exact-solution family of the model, or formulas.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// The family.
    pub solution: SolutionChoice,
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
    /// CFL number (default 0.5; the range is the solver's).
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// The integrator (default `euler`, the paper's).
    #[serde(default)]
    pub integrator: Integrator,
    /// Upper bound on Δt (needed when nothing propagates, e.g. pure Lagrangian transport).
    #[serde(default)]
    pub max_dt: Option<f64>,
}

fn default_cfl() -> f64 {
    0.5
}

/// `[scheme]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SchemeConfig {
    /// A named set of defaults for the other keys of the scheme, the kernel width and the time
    /// step ([`PRESETS`]): `paper` (the paper's first-order scheme, the defaults) or `fast`
    /// (the MUSCL reconstruction, MC limiter, SSP-RK3 at a large CFL number, and the kernel
    /// width for the particle set). Keys given explicitly take precedence.
    #[serde(default)]
    pub preset: Option<String>,
    /// Renormalize the kernel gradient (default true); false gives the plain SPH gradient B = I.
    #[serde(default = "yes")]
    pub renormalize: bool,
    /// Threshold on rcond(E_i) (default 1e-6).
    #[serde(default = "default_rcond")]
    pub min_rcond: f64,
    /// What to do with a singular `E_i` (default `error`).
    #[serde(default)]
    pub singular: SingularChoice,
    /// λ of the `regularize` policy (default 1e-3).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// Verlet skin for moving particles, fraction of the support (default 0.2).
    #[serde(default = "default_skin")]
    pub skin: f64,
    /// States of the pair flux (default `none`, the paper's scheme).
    #[serde(default)]
    pub reconstruction: ReconstructionChoice,
    /// Slope limiter of `muscl` (default `van-leer`; `third-order` is the κ = 1/3 blend).
    #[serde(default)]
    pub limiter: Limiter,
    /// Bound the `muscl` increments by the local range, so that no new extrema appear on a
    /// lattice (default true).
    #[serde(default = "yes")]
    pub bounded: bool,
    /// Pair vectors (default `none`, the paper's operator).
    #[serde(default)]
    pub pair_correction: PairCorrectionChoice,
    /// Solver of `consistent` (default `two-level` in the command line, which has the
    /// `sparse-cholesky` feature; `cg` without it).
    #[serde(default)]
    pub correction_solver: CorrectionSolverChoice,
    /// Relative constraint residual at which `cg` and `two-level` stop (default 1e-12).
    #[serde(default = "default_correction_tolerance")]
    pub correction_tolerance: f64,
    /// Iteration limit of `cg` and `two-level` (default 20000).
    #[serde(default = "default_correction_iterations")]
    pub correction_max_iterations: usize,
    /// Store the pair geometry of fixed particles and evaluate each undirected pair once
    /// (default true; the same results, faster, about 64 B more per undirected pair in 2D).
    #[serde(default = "yes")]
    pub store_pairs: bool,
}

/// The presets of `scheme.preset` and the keys they set: `(key, value on lattices, value on
/// other sets)`. `fast` is the fastest combination measured to reach a given L2 error on the
/// 2D acoustic plane wave (`cargo xtask bench --accuracy`, `docs/performance.md` "Time to
/// accuracy"): MUSCL with the κ = 1/3 blend (`third-order`, `docs/theory.md` §10: third order
/// on lattices, half the particles of `mc` for the same error), η = 0.75 on lattices (support
/// 1.5h: the 8 nearest neighbours in 2D, the 18 face and edge ones in 3D, the diagonal ones
/// with a small weight), where the renormalized operator is consistent without a correction;
/// η = 1.2 on other sets, whose consistent pair coefficients need more neighbours (at η = 1
/// the correction's set-up is the longer part); SSP-RK3 at CFL 1.8, below the blend's measured
/// limit (random initial data on the η = 0.75 lattice: stable at 1.9, unstable at 2).
pub const PRESETS: &[(&str, &[PresetKey])] = &[
    ("paper", &[]),
    (
        "fast",
        &[
            ("scheme", "reconstruction", "muscl", "muscl"),
            ("scheme", "limiter", "third-order", "third-order"),
            ("scheme", "bounded", "false", "false"),
            ("time", "integrator", "ssp-rk3", "ssp-rk3"),
            ("time", "cfl", "1.8", "1.8"),
            ("kernel", "eta", "0.75", "1.2"),
        ],
    ),
];

/// One key of a preset: `(section, key, value on lattices, value on other sets)`.
pub type PresetKey = (&'static str, &'static str, &'static str, &'static str);

/// Fills in the keys of `scheme.preset` that the table does not give.
fn apply_preset(table: &mut toml::Table) -> Result<(), ConfigError> {
    let Some(value) = table
        .get("scheme")
        .and_then(toml::Value::as_table)
        .and_then(|t| t.get("preset"))
    else {
        return Ok(());
    };
    let known = || PRESETS.iter().map(|p| p.0).collect::<Vec<_>>().join(", ");
    let name = value.as_str().ok_or_else(|| ConfigError::Invalid {
        key: "scheme.preset".to_owned(),
        message: format!("expected a preset name ({}), found {value}", known()),
    })?;
    let Some((_, keys)) = PRESETS.iter().find(|p| p.0 == name) else {
        return Err(ConfigError::Invalid {
            key: "scheme.preset".to_owned(),
            message: format!("unknown preset \"{name}\" (known: {})", known()),
        });
    };
    let lattice = table
        .get("particles")
        .and_then(toml::Value::as_table)
        .and_then(|t| t.get("distribution"))
        .and_then(toml::Value::as_str)
        == Some("lattice");
    for (section, key, on_lattice, elsewhere) in keys.iter() {
        let v = if lattice { on_lattice } else { elsewhere };
        let value = format!("v = {v}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String((*v).to_owned()));
        let entry = table
            .entry((*section).to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(t) = entry {
            t.entry((*key).to_owned()).or_insert(value);
        }
    }
    Ok(())
}

fn yes() -> bool {
    true
}
fn default_rcond() -> f64 {
    1e-6
}
fn default_lambda() -> f64 {
    1e-3
}
fn default_skin() -> f64 {
    0.2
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
            preset: None,
            renormalize: true,
            min_rcond: default_rcond(),
            singular: SingularChoice::default(),
            lambda: default_lambda(),
            skin: default_skin(),
            reconstruction: ReconstructionChoice::default(),
            limiter: Limiter::default(),
            bounded: true,
            pair_correction: PairCorrectionChoice::default(),
            correction_solver: CorrectionSolverChoice::default(),
            correction_tolerance: default_correction_tolerance(),
            correction_max_iterations: default_correction_iterations(),
            store_pairs: true,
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
    /// Compression of the `.vtu` arrays (default `none`).
    #[serde(default)]
    pub compression: Compression,
    /// Also write particle data as CSV at every frame (default false).
    #[serde(default)]
    pub csv_particles: bool,
    /// Write a checkpoint at every frame (default false) and at the end.
    #[serde(default)]
    pub checkpoint: bool,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            interval: None,
            vtu: true,
            compression: Compression::default(),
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
        if let Some(dir) = path.parent() {
            for shape in &mut config.shape {
                if let Some(f) = &shape.file
                    && f.is_relative()
                {
                    shape.file = Some(dir.join(f));
                }
            }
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
    pub fn from_table(mut table: toml::Table, origin: &str) -> Result<Self, ConfigError> {
        apply_preset(&mut table)?;
        let given = |section: &str, key: &str| {
            table
                .get(section)
                .and_then(toml::Value::as_table)
                .is_some_and(|t| t.contains_key(key))
        };
        let (volumes_set, solver_set) = (
            given("particles", "volumes"),
            given("scheme", "correction_solver"),
        );
        let mut config: RunConfig = serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| ConfigError::Key {
                origin: origin.to_owned(),
                key: e.path().to_string(),
                message: e.into_inner().to_string(),
            })?;
        config.resolve_dependent_defaults(volumes_set, solver_set);
        config.validate()?;
        Ok(config)
    }

    /// The configuration as TOML text (stored beside results and in checkpoints).
    pub fn to_toml(&self) -> String {
        toml::to_string(self)
            .unwrap_or_else(|e| format!("# configuration could not be written: {e}\n"))
    }

    /// Checks what only the file's layout decides: the dimension, array lengths against it,
    /// and keys that need or exclude others. Ranges of the numerics are the libraries' (see the
    /// module documentation).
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
        if p.distribution == DistributionName::Hexagonal && d != 2 {
            return invalid(
                "particles.distribution",
                "hexagonal lattices exist in 2D only",
            );
        }
        let i = &self.initial;
        if (i.solution == SolutionChoice::Formula) != i.formula.is_some() {
            return invalid(
                "initial.formula",
                "is required with solution = \"formula\" and only then",
            );
        }
        check_len("initial.modes", i.modes.as_ref().map(Vec::len))?;
        for (k, s) in self.shape.iter().enumerate() {
            let dim = match s.kind {
                ShapeKind::Ball | ShapeKind::Surface => 3,
                _ => 2,
            };
            if dim != d {
                return invalid(
                    &format!("shape[{k}].kind"),
                    format!(
                        "a {} is {dim}D; this box is {d}D (disk, annulus, rectangle and polygon cut 2D boxes, ball and surface 3D ones)",
                        format!("{:?}", s.kind).to_lowercase()
                    ),
                );
            }
        }
        if let Some(g) = p.boundary_gap
            && !(g.is_finite() && (0.0..1.0).contains(&g))
        {
            return invalid("particles.boundary_gap", format!("{g} is not in [0, 1)"));
        }
        for (k, probe) in self.probe.iter().enumerate() {
            let key = format!("probe[{k}]");
            if probe.name.is_empty()
                || !probe
                    .name
                    .chars()
                    .all(|c| c.is_alphanumeric() || c == '_' || c == '-')
            {
                return invalid(
                    &format!("{key}.name"),
                    format!(
                        "'{}' is not a name of letters, digits, '_' and '-'",
                        probe.name
                    ),
                );
            }
            if self.probe[..k].iter().any(|q| q.name == probe.name) {
                return invalid(
                    &format!("{key}.name"),
                    format!("'{}' is used twice", probe.name),
                );
            }
            check_len(&format!("{key}.point"), Some(probe.point.len()))?;
            if probe.point.iter().any(|x| !x.is_finite()) {
                return invalid(
                    &format!("{key}.point"),
                    "has a coordinate that is not finite",
                );
            }
        }
        for (k, b) in self.boundary.iter().enumerate() {
            if b.faces.is_empty() && b.tags.is_empty() {
                return invalid(&format!("boundary[{k}]"), "names no face and no tag");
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
mod fuzz;
#[cfg(test)]
pub(crate) mod tests;
