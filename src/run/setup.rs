//! From the configuration to what the solver takes: the box, the particle set with its volumes,
//! the kernel and the solver options; and the reverse map from a library's error to the
//! configuration key that set the value at fault.

use super::Warnings;
use crate::config::{
    CorrectionSolverChoice, DistributionName, PairCorrectionChoice, ReconstructionChoice,
    RoleChoice, RunConfig, ShapeKind, SingularChoice, VolumesChoice,
};
use anyhow::{Context, Result, anyhow, bail};
use rsph_geometry::{
    Distribution, Domain, NeighborList, ParticleSet, Region, Role, Shape, TaggedShape, Vector,
};
use rsph_kernels::Kernel;
use rsph_solver::{
    CorrectionOptions, CorrectionSolver, PairCorrection, Reconstruction, RenormalizationOptions,
    SingularPolicy, SolverError, SolverOptions,
};

/// Everything of a run that does not depend on the model.
pub(crate) struct Setup<V: Vector> {
    pub domain: Domain<V>,
    /// The box cut by the `[[shape]]` entries (the box itself without them).
    pub region: Region<V>,
    pub particles: ParticleSet<V>,
    pub kernel: Kernel,
    pub solver: SolverOptions,
}

/// The box, the particles (with the volumes of `particles.volumes`), the kernel and the solver
/// options of a configuration. `admit(n, key)` is asked before a set of `n` particles is made
/// (for a file: once it is read), with the key that sets the count; its error stops the setup.
///
/// # Errors
/// Geometry, file and kernel errors, under the key that set the value at fault; the error of
/// `admit`.
pub(crate) fn setup<V: Vector>(
    c: &RunConfig,
    admit: &dyn Fn(f64, &str) -> Result<()>,
    warnings: &Warnings,
) -> Result<Setup<V>> {
    let lower = c.domain.lower();
    let length = c.domain.length();
    let domain = Domain::new(
        V::from_fn(|a| lower[a]),
        V::from_fn(|a| length[a]),
        c.domain.periodic(),
    )
    .context("key `domain`")?;
    // The volumes and wave numbers of the box must stay finite and non-zero.
    let volume: f64 = length.iter().product();
    if !(volume.is_finite() && volume >= f64::MIN_POSITIVE) {
        bail!(
            "key `domain.length`: the box {length:?} has a volume of {volume:e}, which is not a \
             finite positive number"
        );
    }
    let region = region(c, &domain)?;
    let particles = particle_set(c, &domain, admit, warnings)?;
    let eps = c.kernel.eta * particles.spacing();
    let particles = fill(c, &region, particles)?;
    if !region.is_box() {
        // The estimate of the kept particles (the box's set was admitted before it was made).
        admit(particles.len() as f64, "particles.per_side")?;
    }
    let kernel = Kernel::new(c.kernel.name, V::DIM, eps).context("key `kernel.eta`")?;
    let particles = volumes(c, &region, &kernel, particles)?;
    Ok(Setup {
        domain,
        region,
        particles,
        kernel,
        solver: solver_options(c),
    })
}

/// The number of particles a generated set of `c` will have (`None` for a file).
pub(crate) fn generated_count(c: &RunConfig) -> Option<f64> {
    let n = c.particles.per_side.unwrap_or(0) as f64;
    let d = c.domain.dimension as i32;
    match c.particles.distribution {
        DistributionName::File => None,
        DistributionName::Hexagonal => {
            // As the generator: rows of spacing a √3/2, an even number of them.
            let l = c.domain.length();
            let (lx, ly) = (l[0], l.get(1).copied().unwrap_or(l[0]));
            let a = lx / n;
            let rows = ((ly / (a * 3f64.sqrt() / 2.0) / 2.0).round()).max(1.0) * 2.0;
            Some(n * rows)
        }
        _ => Some(n.powi(d)),
    }
}

fn particle_set<V: Vector>(
    c: &RunConfig,
    domain: &Domain<V>,
    admit: &dyn Fn(f64, &str) -> Result<()>,
    warnings: &Warnings,
) -> Result<ParticleSet<V>> {
    let p = &c.particles;
    if let Some(count) = generated_count(c) {
        admit(count, "particles.per_side")?;
    }
    let n = p.per_side.unwrap_or(0);
    let per_axis = vec![n; V::DIM];
    let seed = p.seed.unwrap_or(1);
    let (set, key) = match p.distribution {
        DistributionName::Lattice => (
            Distribution::Lattice.generate(domain, &per_axis),
            "particles",
        ),
        DistributionName::Jittered => (
            Distribution::Jittered {
                amplitude: p.jitter.unwrap_or(0.2),
                seed,
            }
            .generate(domain, &per_axis),
            "particles.jitter",
        ),
        DistributionName::Random => {
            let mut counts = vec![1; V::DIM];
            counts[0] = n.pow(V::DIM as u32);
            (
                Distribution::Random { seed }.generate(domain, &counts),
                "particles",
            )
        }
        DistributionName::Hexagonal => (
            Distribution::Hexagonal.generate(domain, &per_axis),
            "particles",
        ),
        DistributionName::Mapped => (
            Distribution::Mapped {
                amplitude: p.amplitude.unwrap_or(0.3),
            }
            .generate(domain, &per_axis),
            "particles.amplitude",
        ),
        DistributionName::File => {
            let path = p
                .file
                .as_ref()
                .ok_or_else(|| anyhow!("key `particles.file` is required"))?;
            let data = rsph_io::read_particles(path, Some(V::DIM))
                .with_context(|| format!("key `particles.file`: reading {}", path.display()))?;
            admit(data.len() as f64, "particles.file")?;
            let x: Vec<V> = data
                .positions
                .iter()
                .map(|q| V::from_fn(|a| q[a]))
                .collect();
            let x = wrap_into(domain, x, path, warnings);
            (ParticleSet::new(x, data.volumes), "particles.file")
        }
    };
    let set = set.with_context(|| format!("key `{key}`"))?;
    if set.is_empty() {
        bail!("key `particles`: the particle set is empty");
    }
    if let Some((i, j)) = rsph_geometry::coincident_particles(domain, set.positions()) {
        let x = set.positions()[i];
        let what = match &p.file {
            Some(f) if p.distribution == DistributionName::File => {
                format!("key `particles.file`: {}", f.display())
            }
            _ => format!("key `{key}`"),
        };
        bail!(
            "{what}: particles {i} and {j} are at the same position {x:?} (after wrapping into \
             the periodic box): every particle needs a position of its own"
        );
    }
    Ok(set)
}

/// The positions of a file with those outside the box on a periodic axis wrapped into it, and
/// one warning with their count (positions outside a bounded axis are refused later).
fn wrap_into<V: Vector>(
    domain: &Domain<V>,
    x: Vec<V>,
    path: &std::path::Path,
    warnings: &Warnings,
) -> Vec<V> {
    let (lo, len) = (domain.lower(), domain.length());
    let outside = |p: &V| {
        (0..V::DIM).any(|a| {
            let c = p.get(a);
            domain.is_periodic(a) && !(lo.get(a)..lo.get(a) + len.get(a)).contains(&c)
        })
    };
    let count = x.iter().filter(|p| outside(p)).count();
    if count == 0 {
        return x;
    }
    let first = x.iter().position(outside).unwrap_or(0);
    warnings.warn(format!(
        "key `particles.file`: {count} of the {} particles of {} lie outside the box on a \
         periodic axis and are wrapped into it (the first is particle {first} at {:?})",
        x.len(),
        path.display(),
        x[first]
    ));
    x.into_iter().map(|p| domain.wrap(p)).collect()
}

/// The box cut by the `[[shape]]` entries of `c` (`docs/theory.md` §13).
///
/// # Errors
/// A shape without the keys of its kind, a polygon file that cannot be read, and the region's
/// own errors (shapes that cross or leave the box), under `shape[k]` or `shape`.
pub(crate) fn region<V: Vector>(c: &RunConfig, domain: &Domain<V>) -> Result<Region<V>> {
    let mut shapes = Vec::with_capacity(c.shape.len());
    for (k, s) in c.shape.iter().enumerate() {
        let key = format!("shape[{k}]");
        let point = |name: &str, v: &Option<Vec<f64>>| -> Result<[f64; 2]> {
            match v.as_deref() {
                Some([x, y]) => Ok([*x, *y]),
                Some(v) => bail!(
                    "key `{key}.{name}`: {} entries, a point of the plane has 2",
                    v.len()
                ),
                None => bail!("key `{key}.{name}` is required for a {:?}", s.kind),
            }
        };
        let number = |name: &str, v: Option<f64>| -> Result<f64> {
            v.ok_or_else(|| anyhow!("key `{key}.{name}` is required for a {:?}", s.kind))
        };
        let point3 = |name: &str, v: &Option<Vec<f64>>| -> Result<[f64; 3]> {
            match v.as_deref() {
                Some([x, y, z]) => Ok([*x, *y, *z]),
                Some(v) => bail!(
                    "key `{key}.{name}`: {} entries, a point of space has 3",
                    v.len()
                ),
                None => bail!("key `{key}.{name}` is required for a {:?}", s.kind),
            }
        };
        let shape = match s.kind {
            ShapeKind::Ball => Shape::Ball {
                center: point3("center", &s.center)?,
                radius: number("radius", s.radius)?,
            },
            ShapeKind::Surface => {
                let Some(f) = &s.file else {
                    bail!("key `{key}.file` is required for a surface (an .stl or .vtp file)");
                };
                let m = rsph_io::read_surface(f).with_context(|| format!("key `{key}.file`"))?;
                let mesh = rsph_geometry::Mesh::new(m.vertices, m.triangles)
                    .map_err(|e| anyhow!("key `{key}.file`: surface file {}: {e}", f.display()))?;
                Shape::Solid {
                    mesh: std::sync::Arc::new(mesh),
                }
            }
            ShapeKind::Disk => Shape::Disk {
                center: point("center", &s.center)?,
                radius: number("radius", s.radius)?,
            },
            ShapeKind::Annulus => Shape::Annulus {
                center: point("center", &s.center)?,
                inner: number("inner", s.inner)?,
                outer: number("outer", s.outer)?,
            },
            ShapeKind::Rectangle => Shape::Rectangle {
                lower: point("lower", &s.lower)?,
                upper: point("upper", &s.upper)?,
            },
            ShapeKind::Polygon => {
                let vertices = match (&s.vertices, &s.file) {
                    (Some(v), None) => v
                        .iter()
                        .enumerate()
                        .map(|(j, p)| match p.as_slice() {
                            [x, y] => Ok([*x, *y]),
                            _ => bail!(
                                "key `{key}.vertices[{j}]`: {} entries, a vertex has 2",
                                p.len()
                            ),
                        })
                        .collect::<Result<Vec<_>>>()?,
                    (None, Some(f)) => {
                        rsph_io::read_polygon(f).with_context(|| format!("key `{key}.file`"))?
                    }
                    _ => bail!("key `{key}`: a polygon needs exactly one of `vertices` and `file`"),
                };
                Shape::Polygon { vertices }
            }
        };
        shapes.push(TaggedShape {
            shape,
            role: match s.role {
                RoleChoice::Inside => Role::Inside,
                RoleChoice::Outside => Role::Outside,
            },
            tag: s.tag.clone(),
        });
    }
    Region::new(*domain, shapes).context("key `shape`")
}

/// The particles of a region: a generated set clipped to it, `particles.boundary_gap` times
/// the spacing away from its curves; a file's set as it is, every particle inside.
fn fill<V: Vector>(
    c: &RunConfig,
    region: &Region<V>,
    set: ParticleSet<V>,
) -> Result<ParticleSet<V>> {
    if region.is_box() {
        return Ok(set);
    }
    if c.particles.distribution == DistributionName::File {
        if let Some(i) = set.positions().iter().position(|&x| !region.contains(x)) {
            let file = c
                .particles
                .file
                .as_ref()
                .map_or(String::new(), |f| f.display().to_string());
            bail!(
                "key `particles.file`: particle {i} of {file} at {:?} is outside the region of \
                 the [[shape]] entries",
                set.positions()[i].to_array3()
            );
        }
        return Ok(set);
    }
    let gap = c.particles.boundary_gap.unwrap_or(0.25) * set.spacing();
    region.clip(set, gap).context("key `shape`")
}

fn volumes<V: Vector>(
    c: &RunConfig,
    region: &Region<V>,
    kernel: &Kernel,
    set: ParticleSet<V>,
) -> Result<ParticleSet<V>> {
    let domain = region.domain();
    let w = match c.particles.volumes {
        VolumesChoice::Given => return Ok(set),
        VolumesChoice::KernelSum if !region.is_box() => bail!(
            "key `particles.volumes`: kernel-sum volumes miss the part of the kernel beyond the \
             region's curves; use \"voronoi\" (the default with [[shape]]: cells clipped by \
             the region)"
        ),
        VolumesChoice::KernelSum => {
            let nl = NeighborList::build(domain, set.positions(), kernel.support_radius())
                .context("key `particles.volumes`")?;
            let p =
                rsph_operators::Particles::new(domain, set.positions(), set.volumes(), &nl, kernel);
            // In a box with faces the mirror images continue the set across them.
            let mut exterior = rsph_operators::Exterior::new(domain);
            if !exterior.is_empty() {
                exterior.rebuild(&p).context("key `particles.volumes`")?;
            }
            rsph_operators::kernel_sum_volumes_with_exterior(&p, Some(&exterior))
        }
        VolumesChoice::Voronoi if V::DIM == 3 => rsph_operators::sampled_voronoi_volumes_in(
            region,
            set.positions(),
            set.spacing(),
            crate::config::VOLUME_SAMPLES,
        )
        .context("key `particles.volumes`")?,
        VolumesChoice::Voronoi => rsph_operators::voronoi_volumes_in(region, set.positions())
            .context("key `particles.volumes`")?,
    };
    ParticleSet::new(set.positions().to_vec(), w).context("key `particles.volumes`")
}

/// The solver options of `[time]`, `[scheme]` and `kernel.width`; their ranges are checked by
/// [`SolverOptions::validate`] when the simulation is built.
pub(crate) fn solver_options(c: &RunConfig) -> SolverOptions {
    let s = &c.scheme;
    let (tolerance, max_iterations) = (s.correction_tolerance, s.correction_max_iterations);
    SolverOptions {
        cfl: c.time.cfl,
        integrator: c.time.integrator,
        renormalize: s.renormalize,
        renormalization: RenormalizationOptions {
            min_rcond: s.min_rcond,
            policy: match s.singular {
                SingularChoice::Error => SingularPolicy::Error,
                SingularChoice::Identity => SingularPolicy::Identity,
                SingularChoice::Regularize => SingularPolicy::Regularize { lambda: s.lambda },
            },
        },
        skin: s.skin,
        max_dt: c.time.max_dt.unwrap_or(f64::INFINITY),
        reconstruction: match s.reconstruction {
            ReconstructionChoice::None => Reconstruction::Constant,
            ReconstructionChoice::Muscl => Reconstruction::Muscl {
                limiter: s.limiter,
                bounded: s.bounded,
            },
        },
        pair_correction: match s.pair_correction {
            PairCorrectionChoice::None => PairCorrection::Paper,
            PairCorrectionChoice::Consistent => PairCorrection::Consistent(CorrectionOptions {
                solver: match s.correction_solver {
                    CorrectionSolverChoice::Cholesky => CorrectionSolver::Cholesky,
                    CorrectionSolverChoice::TwoLevel => CorrectionSolver::TwoLevel {
                        tolerance,
                        max_iterations,
                    },
                    CorrectionSolverChoice::Cg => CorrectionSolver::ConjugateGradient {
                        tolerance,
                        max_iterations,
                    },
                },
                warm_start: true,
            }),
        },
        kernel_width: c.kernel.width,
        store_pairs: s.store_pairs,
    }
}

/// The configuration key of a field of [`SolverOptions`] (as [`SolverError::BadOption`] names
/// it).
fn solver_key(option: &str) -> &'static str {
    match option {
        "cfl" => "time.cfl",
        "integrator" => "time.integrator",
        "max_dt" => "time.max_dt",
        "skin" => "scheme.skin",
        "reconstruction" => "scheme.reconstruction",
        "pair_correction" => "scheme.pair_correction",
        "kernel_width" => "kernel.width",
        "boundary" => "boundary",
        "model" => "model.name",
        _ => "scheme",
    }
}

/// A solver error with the configuration key of the option at fault, when it is about one.
pub(crate) fn with_key(e: SolverError) -> anyhow::Error {
    let key = match &e {
        SolverError::BadOption { option, .. } => Some(solver_key(option).to_owned()),
        SolverError::Operator(rsph_operators::OperatorError::BadOption { option, .. }) => {
            Some(format!("scheme.{option}"))
        }
        SolverError::Correction(rsph_correction::CorrectionError::BadOption { option, .. }) => {
            Some(format!("scheme.correction_{option}"))
        }
        _ => None,
    };
    match key {
        Some(key) => anyhow::Error::new(e).context(format!("key `{key}`")),
        None => anyhow::Error::new(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(set: &[&str]) -> RunConfig {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        RunConfig::from_toml(crate::config::tests::BASE, "base", &set).unwrap()
    }

    #[test]
    fn the_defaults_are_the_papers_scheme() {
        let o = solver_options(&config(&[]));
        assert_eq!(o, SolverOptions::default());
    }

    #[test]
    fn every_scheme_key_reaches_its_solver_option() {
        let o = solver_options(&config(&[
            "time.cfl=0.3",
            "time.integrator=ssp-rk2",
            "time.max_dt=0.01",
            "scheme.renormalize=false",
            "scheme.min_rcond=1e-8",
            "scheme.singular=regularize",
            "scheme.lambda=0.01",
            "scheme.skin=0.5",
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "scheme.pair_correction=consistent",
            "scheme.correction_solver=two-level",
            "scheme.correction_tolerance=1e-10",
            "scheme.correction_max_iterations=77",
            "kernel.width=voronoi",
        ]));
        assert_eq!(o.cfl, 0.3);
        assert_eq!(o.integrator, rsph_solver::Integrator::SspRk2);
        assert_eq!(o.max_dt, 0.01);
        assert!(!o.renormalize);
        assert_eq!(
            o.renormalization,
            RenormalizationOptions {
                min_rcond: 1e-8,
                policy: SingularPolicy::Regularize { lambda: 0.01 },
            }
        );
        assert_eq!(o.skin, 0.5);
        assert_eq!(
            o.reconstruction,
            Reconstruction::Muscl {
                limiter: rsph_solver::Limiter::Mc,
                bounded: false,
            }
        );
        assert_eq!(
            o.pair_correction,
            PairCorrection::Consistent(CorrectionOptions {
                solver: CorrectionSolver::TwoLevel {
                    tolerance: 1e-10,
                    max_iterations: 77,
                },
                warm_start: true,
            })
        );
        assert_eq!(o.kernel_width, rsph_solver::KernelWidth::Voronoi);
        // Left out, the solver of the consistent pair vectors is the two-level one (the
        // command line has the sparse-cholesky feature); set, it is kept.
        let solver = |set: &[&str]| match solver_options(&config(set)).pair_correction {
            PairCorrection::Consistent(CorrectionOptions { solver, .. }) => solver,
            PairCorrection::Paper => panic!("{set:?}: no correction"),
        };
        assert!(matches!(
            solver(&["scheme.pair_correction=consistent"]),
            CorrectionSolver::TwoLevel { .. }
        ));
        assert!(matches!(
            solver(&[
                "scheme.pair_correction=consistent",
                "scheme.correction_solver=cg"
            ]),
            CorrectionSolver::ConjugateGradient { .. }
        ));
    }

    #[test]
    fn solver_errors_are_reported_under_their_key() {
        let cases = [
            (
                rsph_solver::SolverOptions {
                    cfl: 2.0,
                    ..Default::default()
                },
                "time.cfl",
            ),
            (
                rsph_solver::SolverOptions {
                    skin: -1.0,
                    ..Default::default()
                },
                "scheme.skin",
            ),
            (
                rsph_solver::SolverOptions {
                    renormalization: RenormalizationOptions {
                        min_rcond: 1.5,
                        ..Default::default()
                    },
                    ..Default::default()
                },
                "scheme.min_rcond",
            ),
            (
                rsph_solver::SolverOptions {
                    pair_correction: PairCorrection::Consistent(CorrectionOptions {
                        solver: CorrectionSolver::ConjugateGradient {
                            tolerance: -1.0,
                            max_iterations: 10,
                        },
                        warm_start: true,
                    }),
                    ..Default::default()
                },
                "scheme.correction_tolerance",
            ),
        ];
        for (options, key) in cases {
            let e = format!("{:#}", with_key(options.validate().unwrap_err()));
            assert!(e.starts_with(&format!("key `{key}`: ")), "{e}");
        }
        // An error about no option keeps its own words.
        let e = with_key(SolverError::InvalidOption("a reason".into()));
        assert_eq!(format!("{e:#}"), "invalid solver option: a reason");
    }

    #[test]
    fn volumes_from_the_positions_replace_the_generators() {
        let c = config(&[
            "particles.distribution=jittered",
            "particles.volumes=voronoi",
        ]);
        let s =
            setup::<rsph_geometry::DVec2>(&c, &|_, _| Ok(()), &Warnings::new(&c, None)).unwrap();
        let total: f64 = s.particles.volumes().iter().sum();
        // Voronoi cells partition the unit box: their areas sum to 1 up to round-off.
        assert!((total - 1.0).abs() < 1e-12, "{total}");
        assert!(
            s.particles
                .volumes()
                .iter()
                .any(|&w| (w - 1.0 / 256.0).abs() > 1e-6)
        );
        let c = config(&["particles.per_side=1", "kernel.eta=-2"]);
        let e = setup::<rsph_geometry::DVec2>(&c, &|_, _| Ok(()), &Warnings::new(&c, None))
            .err()
            .unwrap();
        assert!(format!("{e:#}").starts_with("key `kernel.eta`"), "{e:#}");
    }
}
