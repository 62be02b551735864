//! A simulation seen without its type parameters. [`DynSimulation`] is implemented by every
//! [`Simulation<V, M, P>`]: an application builds the concrete simulation once per (dimension,
//! model, state size) and drives it, writes it out and restarts it through this trait, with
//! positions and states as flat `f64` arrays. A call through it is one virtual call per step or
//! per frame, none in the pair loops.

use crate::{CorrectionReport, Simulation, SolverError};
use rsph_geometry::{NeighborList, Vector};
use rsph_models::{Model, Variable};
use rsph_operators::RenormalizationReport;

/// [`crate::Diagnostics`] of one state, per component as slices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiagnosticsView<'a> {
    /// Step number.
    pub step: usize,
    /// Time.
    pub time: f64,
    /// `Σ_i w_i u_i` per component.
    pub mass: &'a [f64],
    /// Minimum over particles per component.
    pub min: &'a [f64],
    /// Maximum over particles per component.
    pub max: &'a [f64],
    /// `Σ_i w_i |u_i|²`.
    pub energy: f64,
    /// The discrete L2 error, with an exact solution.
    pub l2_error: Option<f64>,
}

/// [`crate::Snapshot`] with positions and states flattened: `positions` and
/// `reference_positions` hold `N × dimension` values, `states` holds `N × components`.
#[derive(Clone, Debug, PartialEq)]
pub struct FlatSnapshot {
    /// Space dimension.
    pub dimension: usize,
    /// Unknowns per particle.
    pub components: usize,
    /// Time.
    pub time: f64,
    /// Steps taken.
    pub step: usize,
    /// Positions.
    pub positions: Vec<f64>,
    /// Weights.
    pub volumes: Vec<f64>,
    /// States.
    pub states: Vec<f64>,
    /// Positions at the last neighbour-list build.
    pub reference_positions: Vec<f64>,
    /// `Σ_n Δt_n Σ_i w_i |u_i^n − u(x_i^n, t^n)|²` so far.
    pub spacetime_error_squared: f64,
    /// What has left through the faces so far: `components` masses, then the energy (empty
    /// for zero).
    pub boundary_flux: Vec<f64>,
}

/// What an application needs of a [`Simulation`] whatever its dimension, model and state size.
/// Each method is the [`Simulation`] method of the same name, with vectors and states flattened.
pub trait DynSimulation: Send {
    /// The model's name.
    fn model_name(&self) -> &'static str;
    /// The unknowns, in state order.
    fn variables(&self) -> Vec<Variable>;
    /// Space dimension d.
    fn dimension(&self) -> usize;
    /// Unknowns per particle p.
    fn components(&self) -> usize;
    /// Number of particles.
    fn len(&self) -> usize;
    /// Whether there are no particles.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Current time.
    fn time(&self) -> f64;
    /// Steps taken.
    fn steps(&self) -> usize;
    /// Positions, padded to three coordinates with zeros.
    fn positions(&self) -> Vec<[f64; 3]>;
    /// Positions, `N × d` values.
    fn positions_flat(&self) -> Vec<f64>;
    /// Weights `w_i`.
    fn volumes(&self) -> &[f64];
    /// States, `N × p` values.
    fn states(&self) -> &[f64];
    /// The per-particle kernel width factors, if any.
    fn kernel_widths(&self) -> Option<&[f64]>;
    /// The kernel.
    fn kernel(&self) -> &rsph_kernels::Kernel;
    /// The box: lower corner, edge lengths (padded to 3) and periodicity.
    fn domain_box(&self) -> ([f64; 3], [f64; 3], [bool; 3]);
    /// Whether the particles move (the model has a transport field).
    fn moving(&self) -> bool;
    /// `u_i − u(x_i, t)` at the current time, `N × p` values, with an exact solution.
    fn errors(&self) -> Option<Vec<f64>>;
    /// Diagnostics of the current state.
    fn diagnostics(&self) -> DiagnosticsView<'_>;
    /// Diagnostics of the initial state.
    fn initial_diagnostics(&self) -> DiagnosticsView<'_>;
    /// The space–time L2 error so far.
    fn spacetime_l2_error(&self) -> Option<f64>;
    /// The discrete L1 error of the current state.
    fn l1_error(&self) -> Option<f64>;
    /// [`Simulation::boundary_flux`]: what has left through the faces since `t = 0`, the
    /// masses per component then the energy; `None` without boundaries.
    fn boundary_flux(&self) -> Option<Vec<f64>>;
    /// [`Simulation::boundary_points`].
    fn boundary_points(&self) -> Option<crate::BoundaryPoints>;
    /// The time step at the current state.
    fn stable_time_step(&self) -> f64;
    /// [`Simulation::time_step_bounds`].
    fn time_step_bounds(&self) -> crate::TimeStepBounds;
    /// The neighbour lists in use.
    fn neighbors(&self) -> &NeighborList;
    /// What the singular policy of the renormalization did.
    fn renormalization_report(&self) -> RenormalizationReport;
    /// The last build of the consistent pair vectors, if any.
    fn correction_report(&self) -> Option<&CorrectionReport>;
    /// Heap memory held, in bytes.
    fn memory_bytes(&self) -> usize;
    /// [`Simulation::advance_steps`].
    ///
    /// # Errors
    /// As [`Simulation::advance_steps`].
    fn advance_steps(
        &mut self,
        t_end: f64,
        max_steps: usize,
        on_step: &mut dyn FnMut(&dyn DynSimulation),
    ) -> Result<usize, SolverError>;
    /// [`Simulation::snapshot`], flattened.
    fn snapshot(&self) -> FlatSnapshot;
    /// [`Simulation::restore`] from a flattened snapshot.
    ///
    /// # Errors
    /// [`SolverError::InvalidInitialState`] when the dimension, the state size or the
    /// particle count differ from this run's, or a value is not finite.
    fn restore(&mut self, snapshot: FlatSnapshot) -> Result<(), SolverError>;
    /// [`Simulation::part`]: this rank's share of a distributed run.
    fn part(&self) -> Option<&crate::Part>;
}

fn flatten<V: Vector>(xs: &[V]) -> Vec<f64> {
    xs.iter()
        .flat_map(|x| (0..V::DIM).map(move |a| x.get(a)))
        .collect()
}

fn unflatten<V: Vector>(xs: &[f64]) -> Vec<V> {
    xs.chunks_exact(V::DIM)
        .map(|c| V::from_fn(|a| c[a]))
        .collect()
}

fn view<const P: usize>(d: &crate::Diagnostics<P>) -> DiagnosticsView<'_> {
    DiagnosticsView {
        step: d.step,
        time: d.time,
        mass: &d.mass,
        min: &d.min,
        max: &d.max,
        energy: d.energy,
        l2_error: d.l2_error,
    }
}

impl<V: Vector, M: Model<V, P> + 'static, const P: usize> DynSimulation for Simulation<V, M, P> {
    fn model_name(&self) -> &'static str {
        self.model().name()
    }
    fn variables(&self) -> Vec<Variable> {
        self.model().variables()
    }
    fn dimension(&self) -> usize {
        V::DIM
    }
    fn components(&self) -> usize {
        P
    }
    fn len(&self) -> usize {
        Simulation::len(self)
    }
    fn time(&self) -> f64 {
        Simulation::time(self)
    }
    fn steps(&self) -> usize {
        Simulation::steps(self)
    }
    fn positions(&self) -> Vec<[f64; 3]> {
        Simulation::positions(self)
            .iter()
            .map(|x| x.to_array3())
            .collect()
    }
    fn positions_flat(&self) -> Vec<f64> {
        flatten(Simulation::positions(self))
    }
    fn volumes(&self) -> &[f64] {
        Simulation::volumes(self)
    }
    fn states(&self) -> &[f64] {
        Simulation::states(self).as_flattened()
    }
    fn kernel_widths(&self) -> Option<&[f64]> {
        Simulation::kernel_widths(self)
    }
    fn kernel(&self) -> &rsph_kernels::Kernel {
        Simulation::kernel(self)
    }
    fn moving(&self) -> bool {
        Simulation::moving(self)
    }
    fn domain_box(&self) -> ([f64; 3], [f64; 3], [bool; 3]) {
        let d = Simulation::domain(self);
        (
            d.lower().to_array3(),
            d.length().to_array3(),
            d.periodicity(),
        )
    }
    fn errors(&self) -> Option<Vec<f64>> {
        let exact = self.exact_solution()?;
        let t = Simulation::time(self);
        Some(
            Simulation::positions(self)
                .iter()
                .zip(Simulation::states(self))
                .flat_map(|(&x, u)| {
                    let e = exact(x, t);
                    (0..P).map(move |k| u[k] - e[k])
                })
                .collect(),
        )
    }
    fn diagnostics(&self) -> DiagnosticsView<'_> {
        view(Simulation::diagnostics(self))
    }
    fn initial_diagnostics(&self) -> DiagnosticsView<'_> {
        view(Simulation::initial_diagnostics(self))
    }
    fn spacetime_l2_error(&self) -> Option<f64> {
        Simulation::spacetime_l2_error(self)
    }
    fn l1_error(&self) -> Option<f64> {
        Simulation::l1_error(self)
    }
    fn boundary_points(&self) -> Option<crate::BoundaryPoints> {
        Simulation::boundary_points(self)
    }
    fn boundary_flux(&self) -> Option<Vec<f64>> {
        Simulation::boundary_flux(self).map(|f| f.mass.iter().copied().chain([f.energy]).collect())
    }
    fn stable_time_step(&self) -> f64 {
        Simulation::stable_time_step(self)
    }
    fn time_step_bounds(&self) -> crate::TimeStepBounds {
        Simulation::time_step_bounds(self)
    }
    fn neighbors(&self) -> &NeighborList {
        Simulation::neighbors(self)
    }
    fn renormalization_report(&self) -> RenormalizationReport {
        self.renormalization().report()
    }
    fn correction_report(&self) -> Option<&CorrectionReport> {
        Simulation::correction_report(self)
    }
    fn memory_bytes(&self) -> usize {
        Simulation::memory_bytes(self)
    }
    fn advance_steps(
        &mut self,
        t_end: f64,
        max_steps: usize,
        on_step: &mut dyn FnMut(&dyn DynSimulation),
    ) -> Result<usize, SolverError> {
        Simulation::advance_steps(self, t_end, max_steps, |s| on_step(s))
    }
    fn snapshot(&self) -> FlatSnapshot {
        let s = Simulation::snapshot(self);
        FlatSnapshot {
            dimension: V::DIM,
            components: P,
            time: s.time,
            step: s.step,
            positions: flatten(&s.positions),
            volumes: s.volumes,
            states: s.states.as_flattened().to_vec(),
            reference_positions: flatten(&s.reference_positions),
            spacetime_error_squared: s.spacetime_error_squared,
            boundary_flux: if self.boundary_flux().is_some() {
                let f = s.boundary_flux;
                f.mass.iter().copied().chain([f.energy]).collect()
            } else {
                Vec::new()
            },
        }
    }
    fn part(&self) -> Option<&crate::Part> {
        Simulation::part(self)
    }
    fn restore(&mut self, s: FlatSnapshot) -> Result<(), SolverError> {
        // A distributed run restores the whole run's snapshot.
        let n = Simulation::part(self).map_or(Simulation::len(self), |p| p.total());
        if s.dimension != V::DIM || s.components != P || s.volumes.len() != n {
            return Err(SolverError::InvalidInitialState(format!(
                "the snapshot holds {} particles of {} unknowns in {}D; this run has {n} \
                 particles of {P} unknowns in {}D",
                s.volumes.len(),
                s.components,
                s.dimension,
                V::DIM
            )));
        }
        let boundary_flux = match s.boundary_flux.len() {
            0 => crate::BoundaryFlux::default(),
            len if len == P + 1 => crate::BoundaryFlux {
                mass: std::array::from_fn(|k| s.boundary_flux[k]),
                energy: s.boundary_flux[P],
            },
            len => {
                return Err(SolverError::InvalidInitialState(format!(
                    "snapshot boundary flux of {len} values (need 0 or {})",
                    P + 1
                )));
            }
        };
        let lengths = [
            s.positions.len(),
            s.reference_positions.len(),
            s.states.len(),
        ];
        if lengths != [n * V::DIM, n * V::DIM, n * P] {
            return Err(SolverError::InvalidInitialState(format!(
                "snapshot arrays of lengths {lengths:?} for {n} particles"
            )));
        }
        Simulation::restore(
            self,
            crate::Snapshot {
                time: s.time,
                step: s.step,
                positions: unflatten(&s.positions),
                volumes: s.volumes,
                states: s
                    .states
                    .chunks_exact(P)
                    .map(|c| std::array::from_fn(|k| c[k]))
                    .collect(),
                reference_positions: unflatten(&s.reference_positions),
                spacetime_error_squared: s.spacetime_error_squared,
                boundary_flux,
            },
        )
    }
}
