//! `diagnostics.csv`: one row per step — step, time, Δt, mass, minimum and maximum per
//! component, energy and L2 error, and with boundaries what left through the faces during the
//! step (mass per component, energy) — the observer that writes it.

use super::observer::Observer;
use anyhow::{Context, Result};
use rsph_models::Variable;
use rsph_solver::DynSimulation;
use std::path::Path;

/// The diagnostics series of a run.
pub(crate) struct Series {
    writer: rsph_io::CsvSeriesWriter,
    /// With boundaries: the outflow totals at the last row.
    outflow: Option<Vec<f64>>,
}

impl Series {
    /// Creates `diagnostics.csv` in `dir`, or, when `continue_after` gives the step of the
    /// checkpoint a restart continues, keeps its rows up to that step and drops the later ones
    /// (a restart rewrites what followed the checkpoint).
    pub(crate) fn open(
        dir: &Path,
        sim: &dyn DynSimulation,
        variables: &[Variable],
        continue_after: Option<usize>,
    ) -> Result<Self> {
        let path = dir.join("diagnostics.csv");
        let outflow = sim.boundary_flux();
        let columns = columns(variables, outflow.is_some());
        let writer = match continue_after {
            Some(step) => rsph_io::CsvSeriesWriter::resume(&path, &columns, step as f64),
            None => rsph_io::CsvSeriesWriter::create(&path, &columns),
        }
        .with_context(|| format!("opening {}", path.display()))?;
        Ok(Self { writer, outflow })
    }

    fn row(&mut self, sim: &dyn DynSimulation, dt: f64) -> Result<()> {
        let d = sim.diagnostics();
        let mut row = vec![sim.steps() as f64, sim.time(), dt];
        row.extend_from_slice(d.mass);
        row.extend_from_slice(d.min);
        row.extend_from_slice(d.max);
        row.push(d.energy);
        row.push(d.l2_error.unwrap_or(f64::NAN));
        if let (Some(last), Some(now)) = (&mut self.outflow, sim.boundary_flux()) {
            row.extend(now.iter().zip(last.iter()).map(|(n, l)| n - l));
            *last = now;
        }
        self.writer
            .write_row(&row)
            .with_context(|| format!("writing {}", self.writer.path().display()))
    }
}

/// The column names: `step, time, dt`, then `mass_`, `min_`, `max_` per unknown (`_k` for the
/// components of a vector), `energy`, `l2_error`, and with boundaries `outflow_mass_` per
/// unknown and `outflow_energy` (what left during the step).
fn columns(variables: &[Variable], bounded: bool) -> Vec<String> {
    let per_unknown = |what: &str| -> Vec<String> {
        variables
            .iter()
            .flat_map(|v| {
                (0..v.len).map(move |k| {
                    if v.len == 1 {
                        format!("{what}_{}", v.name)
                    } else {
                        format!("{what}_{}_{k}", v.name)
                    }
                })
            })
            .collect()
    };
    let mut columns: Vec<String> = vec!["step".into(), "time".into(), "dt".into()];
    for what in ["mass", "min", "max"] {
        columns.extend(per_unknown(what));
    }
    columns.extend(["energy".into(), "l2_error".into()]);
    if bounded {
        columns.extend(per_unknown("outflow_mass"));
        columns.push("outflow_energy".into());
    }
    columns
}

impl Observer for Series {
    fn start(&mut self, sim: &dyn DynSimulation, restarted: bool) -> Result<()> {
        if restarted {
            return Ok(());
        }
        self.row(sim, 0.0)
    }
    fn step(&mut self, sim: &dyn DynSimulation, dt: f64) -> Result<()> {
        self.row(sim, dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rsph_models::VariableKind;

    #[test]
    fn columns_name_every_component_once() {
        let vars = [
            Variable {
                name: "pressure",
                offset: 0,
                len: 1,
                kind: VariableKind::Scalar,
            },
            Variable {
                name: "velocity",
                offset: 1,
                len: 2,
                kind: VariableKind::Vector,
            },
        ];
        let c = columns(&vars, false);
        assert_eq!(c.len(), 3 + 3 * 3 + 2);
        assert_eq!(
            c[3..6],
            ["mass_pressure", "mass_velocity_0", "mass_velocity_1"]
        );
        assert_eq!(c[c.len() - 2..], ["energy", "l2_error"]);
        let b = columns(&vars, true);
        assert_eq!(b[..c.len()], c[..]);
        assert_eq!(
            b[c.len()..],
            [
                "outflow_mass_pressure",
                "outflow_mass_velocity_0",
                "outflow_mass_velocity_1",
                "outflow_energy"
            ]
        );
    }
}
