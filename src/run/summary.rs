//! What a run reports: [`RunSummary`] (`summary.json`) and the description `rsph check` prints.

use rsph_solver::{CorrectionReport, DynSimulation};
use serde::Serialize;

/// What a finished run reports (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunSummary {
    /// Model name.
    pub model: String,
    /// Space dimension.
    pub dimension: usize,
    /// Number of particles.
    pub particles: usize,
    /// Steps taken (in this run and before a restart).
    pub steps: usize,
    /// Final time reached.
    pub final_time: f64,
    /// Wall time of the time loop in this process, seconds.
    pub wall_seconds: f64,
    /// `particles × steps / wall_seconds` (steps of this process).
    pub particle_steps_per_second: f64,
    /// `max_c |Σ_i w_i u_ic(T) − Σ_i w_i u_ic(0)| / Σ_i w_i Σ_c |u_ic(0)|`; with boundaries,
    /// what left through the faces is added to `Σ_i w_i u_ic(T)` (the accounting identity of
    /// `docs/theory.md` §12).
    pub mass_relative_drift: f64,
    /// `E(T) / E(0)` with `E = Σ_i w_i |u_i|²`.
    pub energy_ratio: f64,
    /// Discrete L2 error at the final time over all components (null without exact solution).
    pub l2_error: Option<f64>,
    /// Space–time L2 error over the run (null without exact solution).
    pub spacetime_l2_error: Option<f64>,
    /// Discrete L1 error `Σ_i w_i Σ_k |u_ik − u_k(x_i, T)|` at the final time.
    pub l1_error: Option<f64>,
    /// Mean number of neighbours per particle.
    pub neighbors_per_particle: f64,
    /// Particles whose `E_i` needed the singular policy.
    pub renormalization_corrected: usize,
    /// Smallest reciprocal condition number of the `E_i`.
    pub renormalization_min_rcond: f64,
    /// With `scheme.pair_correction = "consistent"`: the last build of the consistent pair
    /// vectors (iterations, constraint residuals, size of the correction).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub correction: Option<CorrectionSummary>,
    /// With `[[boundary]]`: what left through the faces over the run (time-integrated
    /// `Σ_i w_i β_i` per component, and the energy).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub boundary_outflow: Option<BoundaryOutflow>,
    /// The first time step.
    pub first_dt: f64,
    /// The characteristic spacing h.
    pub h: f64,
    /// Heap memory of the simulation per particle, bytes.
    pub bytes_per_particle: f64,
    /// Threads of the rayon pool.
    pub threads: usize,
    /// In a distributed run: the decomposition and the halo exchanges (`docs/scaling.md`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distributed: Option<DistributedSummary>,
}

/// The decomposition of a distributed run and what its halo exchanges cost (`docs/scaling.md`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DistributedSummary {
    /// Number of ranks.
    pub ranks: usize,
    /// `max_r work_r / mean_r work_r` of the decomposition (work: `Σ (1 + neighbours)`); for
    /// moving particles, of the last redistribution.
    pub imbalance: f64,
    /// Halo particles of all ranks together, per particle of the run.
    pub halo_per_particle: f64,
    /// Bytes all ranks send per exchange (one exchange per stage).
    pub bytes_per_exchange: usize,
    /// Messages all ranks send per exchange.
    pub messages_per_exchange: usize,
    /// Halo exchanges of each rank in this process.
    pub exchanges: usize,
    /// The largest wall time a rank spent in them, seconds (waiting for its peers included).
    pub exchange_seconds: f64,
    /// Moving particles: the shares formed again around the new positions (one per rebuild
    /// of the neighbour lists).
    pub redistributions: usize,
    /// How many of those cut the Morton ranges again.
    pub repartitions: usize,
    /// The largest wall time a rank spent in them, seconds.
    pub redistribution_seconds: f64,
}

/// What left through the faces of the box (`docs/theory.md` §12).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BoundaryOutflow {
    /// Per component.
    pub mass: Vec<f64>,
    /// Of the energy `Σ_i w_i |u_i|²` (≥ 0 for the dissipative conditions).
    pub energy: f64,
}

/// The last build of the consistent pair vectors (`docs/theory.md` §11).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorrectionSummary {
    /// Conjugate-gradient iterations (refinement steps for Cholesky).
    pub iterations: usize,
    /// `max_i |Σ_j C̃_ij|_∞ / Σ_j |C_ij|`.
    pub zero_order_residual: f64,
    /// `max_i |Σ_j C̃_ij ⊗ (x_j − x_i) − w_i I|_∞ / w_i`.
    pub first_order_residual: f64,
    /// The larger of both measures before the correction.
    pub initial_residual: f64,
    /// `max |δ_ij| / max |C_ij|`.
    pub max_relative_correction: f64,
}

impl From<&CorrectionReport> for CorrectionSummary {
    fn from(r: &CorrectionReport) -> Self {
        Self {
            iterations: r.iterations,
            zero_order_residual: r.zero_order_residual,
            first_order_residual: r.first_order_residual,
            initial_residual: r.initial_residual,
            max_relative_correction: r.max_relative_correction,
        }
    }
}

/// What the time loop of this process measured, beside the simulation itself.
pub(crate) struct Timing {
    /// Wall time of the time loop, seconds.
    pub wall: f64,
    /// Steps taken in this process.
    pub steps: usize,
    /// The first time step of this process.
    pub first_dt: f64,
}

/// The summary of the decomposition of a distributed run: collective (every rank calls it).
fn distributed(sim: &dyn DynSimulation) -> Option<DistributedSummary> {
    let part = sim.part()?;
    let comm = part.communicator();
    let (bytes, messages) = part.halo_traffic(sim.components());
    let halo = part.local().len() - part.local().owned_len();
    let mut sums = [halo as f64, bytes as f64, messages as f64];
    comm.sum(&mut sums);
    let (exchanges, seconds) = part.exchange_time();
    let (redistributions, repartitions, moving) = part.redistributions();
    let mut slowest = [seconds, moving];
    comm.max(&mut slowest);
    Some(DistributedSummary {
        ranks: comm.size(),
        imbalance: part.imbalance(),
        halo_per_particle: sums[0] / part.total() as f64,
        bytes_per_exchange: sums[1] as usize,
        messages_per_exchange: sums[2] as usize,
        exchanges,
        exchange_seconds: slowest[0],
        redistributions,
        repartitions,
        redistribution_seconds: slowest[1],
    })
}

/// The summary of `sim` after its run; `h` is the spacing of the set and `abs_mass` the scale
/// `Σ_i w_i Σ_c |u_ic(0)|` of the mass drift.
pub(crate) fn summarize(
    sim: &dyn DynSimulation,
    h: f64,
    abs_mass: f64,
    timing: &Timing,
) -> RunSummary {
    let (first, last) = (sim.initial_diagnostics(), sim.diagnostics());
    let outflow = sim.boundary_flux();
    let out = |k: usize| outflow.as_ref().map_or(0.0, |f| f[k]);
    let mass_drift = first
        .mass
        .iter()
        .zip(last.mass)
        .enumerate()
        .map(|(k, (a, b))| (b + out(k) - a).abs())
        .fold(0.0, f64::max)
        / if abs_mass > 0.0 { abs_mass } else { 1.0 };
    let report = sim.renormalization_report();
    RunSummary {
        model: sim.model_name().to_owned(),
        dimension: sim.dimension(),
        particles: sim.part().map_or(sim.len(), |p| p.total()),
        steps: sim.steps(),
        final_time: sim.time(),
        wall_seconds: timing.wall,
        particle_steps_per_second: if timing.wall > 0.0 {
            (sim.part().map_or(sim.len(), |p| p.total()) * timing.steps) as f64 / timing.wall
        } else {
            0.0
        },
        mass_relative_drift: mass_drift,
        energy_ratio: if first.energy > 0.0 {
            last.energy / first.energy
        } else {
            1.0
        },
        l2_error: last.l2_error,
        spacetime_l2_error: sim.spacetime_l2_error(),
        l1_error: sim.l1_error(),
        neighbors_per_particle: sim.neighbors().num_pairs() as f64 / sim.len() as f64,
        renormalization_corrected: report.corrected,
        renormalization_min_rcond: report.min_rcond,
        correction: sim.correction_report().map(CorrectionSummary::from),
        boundary_outflow: outflow.map(|f| {
            let p = f.len() - 1;
            BoundaryOutflow {
                mass: f[..p].to_vec(),
                energy: f[p],
            }
        }),
        first_dt: timing.first_dt,
        h,
        bytes_per_particle: sim.memory_bytes() as f64 / sim.len() as f64,
        threads: rayon::current_num_threads(),
        distributed: distributed(sim),
    }
}

/// The restrictions of the time step (`docs/theory.md` §7), as `rsph check` prints them.
fn step_bounds(b: &rsph_solver::TimeStepBounds) -> String {
    let cfl = format!("CFL bound {:.4e}", b.propagation);
    if b.damping_norm > 0.0 {
        let which = if b.damping < b.propagation {
            "set by the damping"
        } else {
            "set by the CFL condition"
        };
        format!(
            "{cfl}, damping bound CFL·2/‖B0‖ = {:.4e} with ‖B0‖ = {:.4e}: {which}",
            b.damping, b.damping_norm
        )
    } else {
        format!("{cfl}; no zero-order term")
    }
}

/// What `rsph check` says of a built simulation.
pub(crate) fn describe(sim: &dyn DynSimulation, h: f64) -> String {
    let r = sim.renormalization_report();
    let msg = format!(
        "{} in {}D: {} particles, h = {h:.4e}, {:.1} neighbours per particle, rcond(E_i) ≥ {:.3e} \
         ({} treated by the singular policy), first Δt = {:.4e} ({})",
        sim.model_name(),
        sim.dimension(),
        sim.len(),
        sim.neighbors().num_pairs() as f64 / sim.len() as f64,
        r.min_rcond,
        r.corrected,
        sim.stable_time_step(),
        step_bounds(&sim.time_step_bounds())
    );
    match sim.correction_report() {
        Some(c) => format!(
            "{msg}; consistent pairs after {} iteration(s): constraint residuals {:.1e} / {:.1e} \
             (from {:.1e}), max |δ|/|C| = {:.2}",
            c.iterations,
            c.zero_order_residual,
            c.first_order_residual,
            c.initial_residual,
            c.max_relative_correction
        ),
        None => msg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_summary_reports_the_state_it_summarises() {
        let mut sim = crate::run::checkpoint::tests::acoustics(64);
        let energy = |s: &dyn DynSimulation| -> f64 {
            s.volumes()
                .iter()
                .zip(s.states().chunks(2))
                .map(|(w, u)| w * (u[0] * u[0] + u[1] * u[1]))
                .sum()
        };
        let e0 = energy(&*sim);
        let m0: f64 = sim
            .volumes()
            .iter()
            .zip(sim.states().chunks(2))
            .map(|(w, u)| w * u[0])
            .sum();
        sim.advance_steps(0.1, usize::MAX, &mut |_| {}).unwrap();
        let timing = Timing {
            wall: 2.0,
            steps: sim.steps(),
            first_dt: 0.01,
        };
        let s = summarize(&*sim, 1.0 / 64.0, 1.0, &timing);
        assert_eq!(
            (s.model.as_str(), s.dimension, s.particles),
            ("acoustics", 1, 64)
        );
        assert_eq!(s.final_time, 0.1);
        assert_eq!(s.particle_steps_per_second, (64 * s.steps) as f64 / 2.0);
        // Energy and mass summed here, independently of the diagnostics: the scheme is
        // conservative (round-off drift) and dissipative.
        assert!(
            (s.energy_ratio - energy(&*sim) / e0).abs() < 1e-14,
            "{}",
            s.energy_ratio
        );
        assert!(s.energy_ratio < 1.0);
        let m1: f64 = sim
            .volumes()
            .iter()
            .zip(sim.states().chunks(2))
            .map(|(w, u)| w * u[0])
            .sum();
        assert!(s.mass_relative_drift < 1e-15 && (m1 - m0).abs() < 1e-15);
        assert_eq!(s.l2_error, None);
        let text = describe(&*sim, 1.0 / 64.0);
        assert!(text.starts_with("acoustics in 1D: 64 particles"), "{text}");
    }
}
