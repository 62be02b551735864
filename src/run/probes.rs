//! `probes.csv`: the state at the `[[probe]]` points after every step (and at the start), by a
//! kernel-weighted least-squares fit of a quadratic polynomial to the particles around each
//! point (`docs/io.md`, "Probes"): exact for polynomials of degree 2, so the interpolation error
//! is `O(R³)` for a stencil of radius `R` (a Shepard average would smooth the field by `O(ε²)`).
//! The stencil and its weights are computed once for fixed particles.

use super::observer::Observer;
use crate::config::ProbeConfig;
use anyhow::{Context, Result, bail};
use rsph_models::Variable;
use rsph_solver::DynSimulation;
use std::path::Path;

/// The probes of a run. In a distributed run every rank computes its owned particles' share
/// of each probe's sum and rank 0, which holds the writer, writes the total.
pub(crate) struct Probes {
    writer: Option<rsph_io::CsvSeriesWriter>,
    points: Vec<(String, [f64; 3])>,
    /// The stencils, kept when the particles do not move.
    stencils: Option<Vec<Stencil>>,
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
        let mut stencils = Vec::with_capacity(points.len());
        for (k, (name, y)) in points.iter().enumerate() {
            match Stencil::new(sim, *y) {
                Some(s) => stencils.push(s),
                None => bail!(
                    "key `probe[{k}]`: probe '{name}' at {y:?} has no particle within {:.4e} \
                     ({GROWTH_STEPS} times 1.25 the kernel's support ε κ = {:.4e})",
                    sim.kernel().support_radius() * 1.25f64.powi(GROWTH_STEPS),
                    sim.kernel().support_radius()
                ),
            }
        }
        let stencils = (!sim.moving()).then_some(stencils);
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
        let writer = match (sim.part().is_none_or(|p| p.is_root()), continue_after) {
            (false, _) => None,
            (true, Some(step)) => Some(
                rsph_io::CsvSeriesWriter::resume(&path, &columns, step as f64)
                    .with_context(|| format!("opening {}", path.display()))?,
            ),
            (true, None) => Some(
                rsph_io::CsvSeriesWriter::create(&path, &columns)
                    .with_context(|| format!("opening {}", path.display()))?,
            ),
        };
        Ok(Some(Self {
            writer,
            points,
            stencils,
        }))
    }

    fn row(&mut self, sim: &dyn DynSimulation) -> Result<()> {
        let u = sim.states();
        let p = sim.components();
        let mut values = Vec::with_capacity(self.points.len() * p);
        let mut missing = vec![false; self.points.len()];
        for (k, (_, y)) in self.points.iter().enumerate() {
            let fresh;
            let stencil = match &self.stencils {
                Some(s) => Some(&s[k]),
                None => {
                    fresh = Stencil::new(sim, *y);
                    fresh.as_ref()
                }
            };
            match stencil {
                Some(s) => values.extend((0..p).map(|c| s.apply(u, p, c))),
                None => {
                    missing[k] = true;
                    values.extend(std::iter::repeat_n(0.0, p));
                }
            }
        }
        reduce(sim, &mut values);
        let Some(writer) = self.writer.as_mut() else {
            return Ok(());
        };
        let mut row = vec![sim.steps() as f64, sim.time()];
        for (k, v) in values.chunks_exact(p).enumerate() {
            match missing[k] {
                true => row.extend(std::iter::repeat_n(f64::NAN, p)),
                false => row.extend_from_slice(v),
            }
        }
        writer
            .write_row(&row)
            .with_context(|| format!("writing {}", writer.path().display()))
    }
}

/// The sum over the ranks of a distributed run, entry by entry (nothing in a serial run).
fn reduce(sim: &dyn DynSimulation, values: &mut [f64]) {
    if let Some(part) = sim.part() {
        part.communicator().sum(values);
    }
}

/// How many times a stencil's radius may grow by 1.25 from the kernel's support to hold
/// [`NEIGHBOURS_PER_TERM`] particles per polynomial coefficient.
const GROWTH_STEPS: i32 = 3;

/// Particles per coefficient of the fitted polynomial (6 in 2D, 10 in 3D) that a stencil
/// gathers before it stops growing.
const NEIGHBOURS_PER_TERM: usize = 3;

/// The interpolation at one point `y`: `u(y) = Σ_k c_k u_{j_k}`, from the weighted
/// least-squares fit of `u_j ≈ q(x_j − y)` over the polynomials `q` of degree ≤ 2 with weights
/// `w_j ζ(|x_j − y| ε κ / R)` (the kernel stretched to the stencil's radius `R`):
/// `c_k = ω_k p(δ_k)ᵀ M⁻¹ e_0`, `M = Σ_k ω_k p(δ_k) p(δ_k)ᵀ`, `δ_k = (x_{j_k} − y)/R`, with the
/// monomials `p = (1, δ_a, δ_a δ_b)`. Where the neighbours cannot determine a quadratic (too
/// few, or on a line), the fit falls back to degree 1, then to the Shepard average (degree 0).
pub(crate) struct Stencil {
    particles: Vec<usize>,
    coefficients: Vec<f64>,
}

impl Stencil {
    /// The stencil at `y`; `None` when no particle lies within the largest radius. In a
    /// distributed run it is collective: each rank's stencil holds its owned particles, with
    /// the coefficients of the fit over every rank's (the counts and the moment matrices are
    /// summed over the ranks, so the fit is the serial one up to the order of its sums).
    pub(crate) fn new(sim: &dyn DynSimulation, y: [f64; 3]) -> Option<Self> {
        let (_, length, periodic) = sim.domain_box();
        let d = sim.dimension();
        let kernel = sim.kernel();
        let support = kernel.support_radius();
        let x = sim.positions_flat();
        let owned = sim.part().map(|p| p.owned());
        let mut radii = [support; GROWTH_STEPS as usize + 1];
        for k in 1..radii.len() {
            radii[k] = radii[k - 1] * 1.25;
        }
        let reach = support * 1.25f64.powi(GROWTH_STEPS);
        let offsets: Vec<(usize, [f64; 3], f64)> = (0..sim.len())
            .filter(|&j| owned.is_none_or(|o| o[j]))
            .filter_map(|j| {
                let mut r = [0.0; 3];
                for a in 0..d {
                    r[a] = x[j * d + a] - y[a];
                    if periodic[a] {
                        r[a] -= length[a] * (r[a] / length[a]).round();
                    }
                }
                let r2: f64 = r.iter().map(|v| v * v).sum();
                (r2 < reach * reach).then_some((j, r, r2.sqrt()))
            })
            .collect();
        // The particles within each radius, and within reach, over every rank.
        let mut counts: Vec<f64> = radii
            .iter()
            .map(|&r| offsets.iter().filter(|o| o.2 < r).count() as f64)
            .chain([offsets.len() as f64])
            .collect();
        reduce(sim, &mut counts);
        if counts[radii.len()] == 0.0 {
            return None;
        }
        let terms = |degree: usize| match degree {
            0 => 1,
            1 => 1 + d,
            _ => 1 + d + d * (d + 1) / 2,
        };
        let grown = (0..GROWTH_STEPS as usize)
            .find(|&k| counts[k] >= (NEIGHBOURS_PER_TERM * terms(2)) as f64)
            .unwrap_or(GROWTH_STEPS as usize);
        let radius = radii[grown];
        let w = sim.volumes();
        let near: Vec<(usize, [f64; 3], f64)> = offsets
            .into_iter()
            .filter(|o| o.2 < radius)
            .map(|(j, r, len)| {
                (
                    j,
                    r.map(|v| v / radius),
                    w[j] * kernel.value(len * support / radius),
                )
            })
            .filter(|o| o.2 > 0.0)
            .collect();
        let basis = |degree: usize, r: &[f64; 3]| -> Vec<f64> {
            let mut b = Vec::with_capacity(terms(degree));
            b.push(1.0);
            if degree >= 1 {
                b.extend_from_slice(&r[..d]);
            }
            if degree >= 2 {
                for a in 0..d {
                    for c in a..d {
                        b.push(r[a] * r[c]);
                    }
                }
            }
            b
        };
        // The number of particles of the fit and its moment matrices of degree 2, 1 and 0,
        // summed over the ranks in one reduction.
        let mut moments = vec![near.len() as f64];
        for degree in (0..=2).rev() {
            let m = terms(degree);
            let mut gram = vec![0.0; m * m];
            for (_, r, omega) in &near {
                let b = basis(degree, r);
                for i in 0..m {
                    for k in 0..m {
                        gram[i * m + k] += omega * b[i] * b[k];
                    }
                }
            }
            moments.extend(gram);
        }
        reduce(sim, &mut moments);
        if moments[0] == 0.0 {
            return None;
        }
        let mut at = 1;
        (0..=2).rev().find_map(|degree| {
            let m = terms(degree);
            let gram = &mut moments[at..at + m * m];
            at += m * m;
            let z = solve_first_column(gram, m)?;
            let coefficients = near
                .iter()
                .map(|(_, r, omega)| {
                    omega
                        * basis(degree, r)
                            .iter()
                            .zip(&z)
                            .map(|(b, z)| b * z)
                            .sum::<f64>()
                })
                .collect();
            Some(Self {
                particles: near.iter().map(|o| o.0).collect(),
                coefficients,
            })
        })
    }

    /// `Σ_k c_k u_{j_k, c}` for component `c` of states with `p` components per particle.
    fn apply(&self, u: &[f64], p: usize, c: usize) -> f64 {
        self.particles
            .iter()
            .zip(&self.coefficients)
            .map(|(&j, &k)| k * u[j * p + c])
            .sum()
    }
}

/// `M⁻¹ e_0` for the symmetric positive semi-definite `m × m` matrix `M` (overwritten) by
/// Cholesky factorisation; `None` when a pivot falls below `1e-10` of the largest diagonal
/// entry (the neighbours do not determine the polynomial).
fn solve_first_column(a: &mut [f64], m: usize) -> Option<Vec<f64>> {
    let scale = (0..m).map(|i| a[i * m + i]).fold(0.0, f64::max);
    for j in 0..m {
        let pivot = a[j * m + j] - (0..j).map(|k| a[j * m + k] * a[j * m + k]).sum::<f64>();
        if !(pivot > 1e-10 * scale) {
            return None;
        }
        let l = pivot.sqrt();
        a[j * m + j] = l;
        for i in j + 1..m {
            let s = a[i * m + j] - (0..j).map(|k| a[i * m + k] * a[j * m + k]).sum::<f64>();
            a[i * m + j] = s / l;
        }
    }
    let mut z = vec![0.0; m];
    z[0] = 1.0;
    for i in 0..m {
        let s = z[i] - (0..i).map(|k| a[i * m + k] * z[k]).sum::<f64>();
        z[i] = s / a[i * m + i];
    }
    for i in (0..m).rev() {
        let s = z[i] - (i + 1..m).map(|k| a[k * m + i] * z[k]).sum::<f64>();
        z[i] = s / a[i * m + i];
    }
    Some(z)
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
