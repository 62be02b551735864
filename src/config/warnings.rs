//! Defaults that depend on other keys, and warnings about keys that a configuration sets but
//! that change nothing (or that are known to give poor results).
//!
//! - With `scheme.pair_correction = "consistent"`, `particles.volumes` and
//!   `scheme.correction_solver` left out default to what the correction needs
//!   ([`RunConfig::resolve_dependent_defaults`]): Voronoi volumes (a partition of the box) on
//!   sets that are not lattices, in 1D and 2D, and the two-level solver. A choice made
//!   explicitly is kept.
//! - [`RunConfig::warnings`] lists keys that are ignored (a jitter on a lattice, a limiter
//!   without reconstruction, …) and explicit combinations known not to work. A key set to its
//!   default value changes nothing either way and is not reported, so that a configuration
//!   written by rsph (`config.toml`, which holds every key) reads back without warnings.

use super::{
    CorrectionSolverChoice, DistributionName, PairCorrectionChoice, ReconstructionChoice,
    RunConfig, SchemeConfig, SingularChoice, SolutionChoice, VolumesChoice,
};

impl DistributionName {
    /// The configuration name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lattice => "lattice",
            Self::Jittered => "jittered",
            Self::Random => "random",
            Self::Hexagonal => "hexagonal",
            Self::Mapped => "mapped",
            Self::File => "file",
        }
    }

    /// Whether the generator's volumes are already the Voronoi cells of its set (lattices).
    fn volumes_are_cells(self) -> bool {
        matches!(self, Self::Lattice | Self::Hexagonal)
    }
}

/// Whether the command line has the solvers of the `sparse-cholesky` feature.
const SPARSE_SOLVERS: bool = cfg!(feature = "sparse-cholesky");

impl RunConfig {
    /// Fills the keys whose default depends on others, where the file (or `--set`) left them
    /// out: `volumes_set` / `solver_set` say whether `particles.volumes` /
    /// `scheme.correction_solver` were given. With the consistent pair vectors, the volumes
    /// default to `voronoi` (1D and 2D, sets other than lattices, whose volumes are already
    /// the cells) and the solver to `two-level` (with the `sparse-cholesky` feature), the
    /// recipe of `docs/theory.md` §11.
    pub(crate) fn resolve_dependent_defaults(&mut self, volumes_set: bool, solver_set: bool) {
        // The generator's volumes do not partition a region cut by shapes.
        if !volumes_set && !self.shape.is_empty() {
            self.particles.volumes = VolumesChoice::Voronoi;
        }
        if self.scheme.pair_correction != PairCorrectionChoice::Consistent {
            return;
        }
        if !volumes_set
            && self.domain.dimension <= 2
            && !self.particles.distribution.volumes_are_cells()
        {
            self.particles.volumes = VolumesChoice::Voronoi;
        }
        if !solver_set && SPARSE_SOLVERS {
            self.scheme.correction_solver = CorrectionSolverChoice::TwoLevel;
        }
    }

    /// Keys this configuration sets that change nothing, and explicit combinations known to
    /// give poor results, as messages naming the keys.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        let p = &self.particles;
        let d = p.distribution;
        let ignored = |key: &str, why: String| format!("key `{key}` is ignored: {why}");
        let on = format!("the distribution is \"{}\"", d.name());
        if p.jitter.is_some() && d != DistributionName::Jittered {
            w.push(ignored(
                "particles.jitter",
                format!("{on}, only \"jittered\" has one"),
            ));
        }
        if p.seed.is_some() && !matches!(d, DistributionName::Jittered | DistributionName::Random) {
            w.push(ignored(
                "particles.seed",
                format!("{on}, only \"jittered\" and \"random\" are random"),
            ));
        }
        if p.amplitude.is_some() && d != DistributionName::Mapped {
            w.push(ignored(
                "particles.amplitude",
                format!("{on}, only \"mapped\" has one"),
            ));
        }
        if p.file.is_some() && d != DistributionName::File {
            w.push(ignored(
                "particles.file",
                format!("{on}; set distribution = \"file\" to read it"),
            ));
        }
        if p.per_side.is_some() && d == DistributionName::File {
            w.push(ignored(
                "particles.per_side",
                "the particles are read from particles.file".to_owned(),
            ));
        }
        self.initial_warnings(&mut w);
        self.scheme_warnings(&mut w);
        if self.output.compression != Default::default() && !self.output.vtu {
            w.push(ignored(
                "output.compression",
                "output.vtu = false writes no .vtu frames".to_owned(),
            ));
        }
        w
    }

    fn initial_warnings(&self, w: &mut Vec<String>) {
        let i = &self.initial;
        let keys: [(&str, bool, &[SolutionChoice]); 6] = {
            use SolutionChoice::{GaussianPulse, PlaneWave};
            [
                ("modes", i.modes.is_some(), &[PlaneWave, GaussianPulse]),
                ("eigen", i.eigen.is_some(), &[PlaneWave, GaussianPulse]),
                (
                    "amplitude",
                    i.amplitude.is_some(),
                    &[PlaneWave, GaussianPulse],
                ),
                ("phase", i.phase.is_some(), &[PlaneWave]),
                ("width", i.width.is_some(), &[GaussianPulse]),
                ("center", i.center.is_some(), &[GaussianPulse]),
            ]
        };
        for (key, set, used) in keys {
            if set && !used.contains(&i.solution) {
                w.push(format!(
                    "key `initial.{key}` is ignored: initial.solution = \"{}\" does not use it",
                    i.solution.name()
                ));
            }
        }
    }

    fn scheme_warnings(&self, w: &mut Vec<String>) {
        let s = &self.scheme;
        let default = SchemeConfig::default();
        let ignored = |key: &str, why: &str| format!("key `scheme.{key}` is ignored: {why}");
        if s.reconstruction == ReconstructionChoice::None {
            let why = "scheme.reconstruction = \"none\" (set it to \"muscl\")";
            if s.limiter != default.limiter {
                w.push(ignored("limiter", why));
            }
            if s.bounded != default.bounded {
                w.push(ignored("bounded", why));
            }
        }
        if !s.renormalize {
            let why = "scheme.renormalize = false";
            if s.min_rcond != default.min_rcond {
                w.push(ignored("min_rcond", why));
            }
            if s.singular != default.singular {
                w.push(ignored("singular", why));
            }
        }
        if s.lambda != default.lambda && s.singular != SingularChoice::Regularize {
            w.push(ignored(
                "lambda",
                "only scheme.singular = \"regularize\" uses it",
            ));
        }
        if s.pair_correction == PairCorrectionChoice::None {
            let why = "scheme.pair_correction = \"none\"";
            if s.correction_solver != default.correction_solver {
                w.push(ignored("correction_solver", why));
            }
            if s.correction_tolerance != default.correction_tolerance {
                w.push(ignored("correction_tolerance", why));
            }
            if s.correction_max_iterations != default.correction_max_iterations {
                w.push(ignored("correction_max_iterations", why));
            }
            return;
        }
        if s.correction_solver == CorrectionSolverChoice::Cholesky {
            let why = "the cholesky solver is direct";
            if s.correction_tolerance != default.correction_tolerance {
                w.push(ignored("correction_tolerance", why));
            }
            if s.correction_max_iterations != default.correction_max_iterations {
                w.push(ignored("correction_max_iterations", why));
            }
        }
        self.consistent_warnings(w);
    }

    /// Explicit choices known to spoil the consistent pair vectors (`docs/theory.md` §11).
    fn consistent_warnings(&self, w: &mut Vec<String>) {
        let p = &self.particles;
        let dim = self.domain.dimension;
        let disordered = !p.distribution.volumes_are_cells();
        match p.volumes {
            VolumesChoice::Given if disordered && dim <= 2 => w.push(
                "particles.volumes = \"given\" with scheme.pair_correction = \"consistent\": \
                 these volumes are not a partition of the box, and the correction is exact in \
                 their quadrature (on 1D advection with a ±0.2h jitter, 400 particles, the \
                 error is 0.17 against 0.031 with Voronoi volumes); leave particles.volumes out \
                 or set it to \"voronoi\""
                    .to_owned(),
            ),
            VolumesChoice::Given if disordered => w.push(
                "particles.volumes = \"given\" with scheme.pair_correction = \"consistent\" in \
                 3D: these volumes are not a partition of the box; \"voronoi\" (in 3D cells \
                 measured on a grid of 4 samples per spacing) is \
                 one"
                .to_owned(),
            ),
            VolumesChoice::KernelSum if disordered => w.push(
                "particles.volumes = \"kernel-sum\" with scheme.pair_correction = \
                 \"consistent\": kernel-sum volumes are not a partition of the box, and on \
                 random sets the correction grows at fine resolutions; \"voronoi\" is \
                 the recommended choice"
                    .to_owned(),
            ),
            _ => {}
        }
        let s = &self.scheme;
        // The plain conjugate gradient needs about N^{3/d} iterations (docs/theory.md §11).
        let n = p
            .per_side
            .filter(|_| p.distribution != DistributionName::File);
        if s.correction_solver == CorrectionSolverChoice::Cg
            && let Some(n) = n
        {
            let iterations = (n as f64).powi(dim as i32).powf(3.0 / dim as f64);
            if iterations > s.correction_max_iterations as f64 {
                let better = if SPARSE_SOLVERS {
                    "set scheme.correction_solver = \"two-level\" (or leave it out)"
                } else {
                    "build with the sparse-cholesky feature for the two-level solver"
                };
                w.push(format!(
                    "scheme.correction_solver = \"cg\" with {n}^{dim} particles: the plain \
                     conjugate gradient needs about N^(3/d) = {iterations:.1e} iterations, more \
                     than scheme.correction_max_iterations = {}; {better}",
                    s.correction_max_iterations
                ));
            }
        }
    }
}
