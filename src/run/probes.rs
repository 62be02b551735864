//! `probes.csv`: the state at the `[[probe]]` points after every step (and at the start), by the
//! kernel's Shepard interpolation `u(y) = Σ_j w_j ζ(y − x_j) u_j / Σ_j w_j ζ(y − x_j)` over the
//! particles within the support of `y` (`docs/io.md`, "Probes"): exact for constant fields, and
//! a smoothing of width ε otherwise (an `O(h²)`-accurate average on a lattice).

use super::observer::Observer;
use crate::config::ProbeConfig;
use anyhow::{Context, Result, bail};
use rsph_models::Variable;
use rsph_solver::DynSimulation;
use std::path::Path;

/// The probes of a run.
pub(crate) struct Probes {
    writer: rsph_io::CsvSeriesWriter,
    points: Vec<(String, [f64; 3])>,
}

impl Probes {
    /// Creates `probes.csv` in `dir` (kept up to the checkpoint's step on a restart, as
    /// `diagnostics.csv`); `None` without probes.
    ///
    /// # Errors
    /// The file cannot be written; a probe whose support holds no particle (naming it).
    pub(crate) fn open(
        dir: &Path,
        probes: &[ProbeConfig],
        sim: &dyn DynSimulation,
        variables: &[Variable],
        continue_after: Option<usize>,
    ) -> Result<Option<Self>> {
        if probes.is_empty() {
            return Ok(None);
        }
        let points: Vec<(String, [f64; 3])> = probes
            .iter()
            .map(|p| {
                let mut x = [0.0; 3];
                x[..p.point.len()].copy_from_slice(&p.point);
                (p.name.clone(), x)
            })
            .collect();
        for (k, (name, y)) in points.iter().enumerate() {
            if interpolate(sim, *y).is_none() {
                bail!(
                    "key `probe[{k}]`: probe '{name}' at {y:?} has no particle within a kernel \
                     support (ε κ = {:.4e})",
                    sim.kernel().support_radius()
                );
            }
        }
        let mut columns = vec!["step".to_owned(), "time".to_owned()];
        for (name, _) in &points {
            for v in variables {
                for c in 0..v.len {
                    columns.push(if v.len == 1 {
                        format!("{name}_{}", v.name)
                    } else {
                        format!("{name}_{}_{c}", v.name)
                    });
                }
            }
        }
        let path = dir.join("probes.csv");
        let writer = match continue_after {
            Some(step) => rsph_io::CsvSeriesWriter::resume(&path, &columns, step as f64),
            None => rsph_io::CsvSeriesWriter::create(&path, &columns),
        }
        .with_context(|| format!("opening {}", path.display()))?;
        Ok(Some(Self { writer, points }))
    }

    fn row(&mut self, sim: &dyn DynSimulation) -> Result<()> {
        let mut row = vec![sim.steps() as f64, sim.time()];
        for (_, y) in &self.points {
            let u = interpolate(sim, *y).unwrap_or_else(|| vec![f64::NAN; sim.components()]);
            row.extend(u);
        }
        self.writer
            .write_row(&row)
            .with_context(|| format!("writing {}", self.writer.path().display()))
    }
}

/// The Shepard interpolation of the states at `y` (`None` when no particle's support reaches
/// it): one pass over the particles, which costs less than a step.
pub(crate) fn interpolate(sim: &dyn DynSimulation, y: [f64; 3]) -> Option<Vec<f64>> {
    let (_, length, periodic) = sim.domain_box();
    let d = sim.dimension();
    let p = sim.components();
    let kernel = sim.kernel();
    let radius = kernel.support_radius();
    let x = sim.positions_flat();
    let (w, u) = (sim.volumes(), sim.states());
    let mut sum = 0.0;
    let mut acc = vec![0.0; p];
    for j in 0..sim.len() {
        let mut r2 = 0.0;
        for a in 0..d {
            let mut r = y[a] - x[j * d + a];
            if periodic[a] {
                r -= length[a] * (r / length[a]).round();
            }
            r2 += r * r;
        }
        if r2 < radius * radius {
            let z = w[j] * kernel.value(r2.sqrt());
            sum += z;
            for c in 0..p {
                acc[c] += z * u[j * p + c];
            }
        }
    }
    (sum > 0.0).then(|| acc.into_iter().map(|a| a / sum).collect())
}

impl Observer for Probes {
    fn start(&mut self, sim: &dyn DynSimulation, restarted: bool) -> Result<()> {
        if restarted {
            return Ok(());
        }
        self.row(sim)
    }
    fn step(&mut self, sim: &dyn DynSimulation, _dt: f64) -> Result<()> {
        self.row(sim)
    }
}
