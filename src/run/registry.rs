//! The one place where a configuration becomes a concrete `Simulation<V, M, P>`: the model
//! registry of `rsph-models` builds the model for the configured dimension and hands it to
//! [`SimulationBuilder::model`], which is instantiated once per (dimension, model, state size)
//! and returns it as a [`DynSimulation`]. Everything else of the application layer works on the
//! trait object.

use super::Warnings;
use super::boundary::boundary;
use super::initial::initial;
use super::resources::{MemoryEstimate, Shape, available_memory};
use super::setup::{setup, with_key};
use crate::config::{
    PairCorrectionChoice, ReconstructionChoice, RunConfig, SchemeConfig, SolutionChoice,
};
use anyhow::{Context, Result};
use rsph_geometry::Vector;
use rsph_models::registry::Builder;
use rsph_models::{Model, ModelError, Waves};
use rsph_solver::{Communicator, DynSimulation, ExactSolutionFn, Integrator, Simulation};
use std::sync::Arc;

/// A simulation ready to step, with what the summary needs from its setup.
pub(crate) struct Built {
    pub sim: Box<dyn DynSimulation>,
    /// The characteristic spacing h of the particle set.
    pub h: f64,
    /// `Σ_i w_i Σ_c |u_ic(0)|`, the scale of the mass drift.
    pub abs_mass: f64,
    /// The memory estimated before the build.
    pub memory: MemoryEstimate,
    /// The memory available when the build started (`None` where it cannot be read).
    pub available: Option<f64>,
    /// With `[[shape]]`: the region's summary for `rsph check`.
    pub geometry: Option<String>,
}

/// Builds the simulation of a configuration.
///
/// # Errors
/// Model, setup, initial-condition and solver errors, each under the configuration key at
/// fault.
///
/// With `ranks`, this rank's share of a distributed run: every rank builds the whole particle
/// set, decomposes it the same way and keeps what it holds (`docs/scaling.md`).
pub(crate) fn build(
    c: &RunConfig,
    warnings: &Warnings,
    ranks: Option<Arc<dyn Communicator>>,
) -> Result<Built> {
    let builder = SimulationBuilder { c, warnings, ranks };
    rsph_models::registry::build(&c.model.name, &c.model.parameters, builder)
        .map_err(model_error)?
}

/// A model error under its key: `model.name`, `model.<parameter>` or `model`.
fn model_error(e: ModelError) -> anyhow::Error {
    // The general model's matrices: `F^k` / `F̃^k` (and their rows, the list of them) are
    // set by `model.flux`, `A0` by `model.symmetriser`.
    let matrix_key = |m: &str| {
        if m.starts_with("A0") {
            "model.symmetriser".to_owned()
        } else if m.starts_with('F') || m.contains("flux") {
            "model.flux".to_owned()
        } else {
            "model".to_owned()
        }
    };
    let key = match &e {
        ModelError::UnknownModel { .. } | ModelError::Dimension { .. } => "model.name".to_owned(),
        ModelError::Unsupported(_) => "initial.solution".to_owned(),
        ModelError::NonSymmetric { matrix, .. }
        | ModelError::NotPositiveDefinite { matrix, .. } => matrix_key(matrix),
        ModelError::WrongSize { what, .. } => matrix_key(what),
        _ => e
            .parameter()
            .map_or_else(|| "model".to_owned(), |p| format!("model.{p}")),
    };
    anyhow::Error::new(e).context(format!("key `{key}`"))
}

struct SimulationBuilder<'a> {
    c: &'a RunConfig,
    warnings: &'a Warnings,
    ranks: Option<Arc<dyn Communicator>>,
}

impl Builder for SimulationBuilder<'_> {
    type Output = Result<Built>;

    fn dimension(&self) -> usize {
        self.c.domain.dimension
    }

    fn lengths<V: Vector>(&self) -> V {
        let l = self.c.domain.length();
        V::from_fn(|a| l[a])
    }

    fn manufactured(&self) -> bool {
        self.c.initial.solution == SolutionChoice::Manufactured
    }

    fn model<V: Vector, M: Model<V, P> + 'static, const P: usize>(
        self,
        model: M,
        manufactured: Option<Waves<P>>,
    ) -> Result<Built> {
        let c = self.c;
        // The memory of the particle set is checked before it is made.
        let shape = Shape {
            dim: V::DIM,
            components: P,
            support: c.kernel.name.support() * c.kernel.eta,
            moving: model.has_transport(),
            skin: c.scheme.skin,
            two_stages: c.time.integrator != Integrator::Euler,
            pair_matrices: model.constant_flux() && !M::CLOSED_FORM && !model.has_transport(),
            slopes: c.scheme.reconstruction != ReconstructionChoice::None,
            consistent: c.scheme.pair_correction != PairCorrectionChoice::None,
            stored_pairs: c.scheme.store_pairs
                && model.constant_flux()
                && M::CLOSED_FORM
                && !model.has_transport(),
        };
        let available = available_memory();
        let estimate = std::cell::Cell::new(MemoryEstimate::new(0.0, shape));
        let admit = |n: f64, key: &str| {
            let e = MemoryEstimate::new(n, shape);
            estimate.set(e);
            e.check(available, key)
        };
        if !model.has_transport() && c.scheme.skin != SchemeConfig::default().skin {
            self.warnings.warn(format!(
                "key `scheme.skin` is ignored: model '{}' does not move the particles",
                model.name()
            ));
        }
        // The box first: the initial condition reads its lengths.
        let s = setup::<V>(c, &admit, self.warnings)?;
        let init = initial(c, &model, manufactured)?;
        let h = s.particles.spacing();
        let bounded = boundary::<V, P>(c, &s.region, init.exact.as_ref())?;
        let geometry = (!s.region.is_box()).then(|| geometry_summary(&s.region, &s.particles, h));
        let u0 = init.u0;
        let abs_mass: f64 = s
            .particles
            .positions()
            .iter()
            .zip(s.particles.volumes())
            .map(|(&x, w)| w * u0.value(x, 0.0).iter().map(|v| v.abs()).sum::<f64>())
            .sum();
        let u0 = |x| u0.value(x, 0.0);
        let sim = match self.ranks {
            None => Simulation::new(model, s.domain, s.kernel, s.particles, u0, s.solver),
            Some(comm) => Simulation::new_distributed(
                model,
                s.domain,
                s.kernel,
                s.particles,
                u0,
                s.solver,
                comm,
            ),
        };
        let mut sim = sim.map_err(with_key).context("setting up the simulation")?;
        if let Some(e) = init.exact {
            let f: ExactSolutionFn<V, P> = Box::new(move |x, t| e.value(x, t));
            sim = sim.with_exact_solution(f);
        }
        if let Some(b) = bounded {
            sim = sim
                .with_boundary(b)
                .map_err(with_key)
                .context("setting up the boundary conditions")?;
        }
        Ok(Built {
            sim: Box::new(sim),
            h,
            abs_mass,
            memory: estimate.get(),
            available,
            geometry,
        })
    }
}

/// The region of `[[shape]]` for `rsph check`: its shapes, the length of each tag's curves
/// (area of its surfaces in 3D), its area (volume) against the particles' volumes, and the
/// smallest distance of a particle to the boundary.
fn geometry_summary<V: Vector>(
    region: &rsph_geometry::Region<V>,
    set: &rsph_geometry::ParticleSet<V>,
    h: f64,
) -> String {
    let tags: Vec<String> = region
        .tags()
        .iter()
        .zip(region.lengths())
        .map(|(t, l)| format!("'{t}' {l:.4e}"))
        .collect();
    let nearest = set
        .positions()
        .iter()
        .filter_map(|&x| region.closest(x).map(|c| c.distance))
        .fold(f64::INFINITY, f64::min);
    let (pieces, piece, measure, boundary) = if V::DIM == 3 {
        (region.surfaces().len(), "surface", "volume", "area")
    } else {
        (region.curves().len(), "curve", "area", "length")
    };
    format!(
        "region: {} shape(s), {pieces} {piece}(s), boundary {boundary} per tag {}; {measure} \
         {:.6e} (volumes add up to {:.6e}); {} particles, the nearest {:.3e} = {:.2} h from a \
         {piece}",
        region.shapes().len(),
        tags.join(", "),
        region.area(),
        set.total_volume(),
        set.len(),
        nearest,
        nearest / h
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_errors_are_reported_under_their_key() {
        let key = |e: ModelError| format!("{:#}", model_error(e));
        assert!(
            key(ModelError::UnknownModel {
                name: "x".into(),
                known: vec!["acoustics"],
            })
            .starts_with("key `model.name`: ")
        );
        assert!(
            key(ModelError::NonPositive {
                name: "c0".into(),
                value: -1.0,
            })
            .starts_with("key `model.c0`: ")
        );
        assert!(
            key(ModelError::NonFinite {
                name: "velocity[1]".into(),
                value: f64::NAN,
            })
            .starts_with("key `model.velocity[1]`: ")
        );
        assert!(key(ModelError::Unsupported("no".into())).starts_with("key `initial.solution`: "));
        assert!(
            key(ModelError::NonSymmetric {
                matrix: "F^1".into(),
                row: 0,
                col: 1,
                upper: 1.0,
                lower: 2.0,
            })
            .starts_with("key `model.flux`: ")
        );
        assert!(
            key(ModelError::NotPositiveDefinite {
                matrix: "A0".into(),
                min_eigenvalue: -1.0,
                max_eigenvalue: 1.0,
            })
            .starts_with("key `model.symmetriser`: ")
        );
        assert!(
            key(ModelError::WrongSize {
                what: "scaled stress".into(),
                expected: 3,
                got: 2,
            })
            .starts_with("key `model`: ")
        );
    }

    /// The estimate made before the build bounds what the built simulation holds, within a
    /// factor that leaves room for what exists only while it is built (the peak resident
    /// memory of `rsph check` is 0.9–1.5 times the estimate on 1e5–2e6 particles).
    #[test]
    fn the_memory_estimate_bounds_what_every_example_holds() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        files.sort();
        assert!(files.len() > 10);
        for file in files {
            let c = RunConfig::from_file(&file, &[]).unwrap();
            let built = build(&c, &Warnings::new(&c, None), None).unwrap();
            let measured = built.sim.memory_bytes() as f64;
            let estimate = built.memory.bytes();
            assert_eq!(built.memory.particles, built.sim.len() as f64, "{file:?}");
            assert!(
                estimate >= measured && estimate <= 2.5 * measured,
                "{file:?}: estimated {estimate}, measured {measured}"
            );
        }
    }
}
