//! Scalar advection at constant velocity `c`, `p = 1`, in 1D/2D/3D:
//!
//! `∂t u + Σα ∂α(c^α u) = 0`   (Lanson & Vila 2005, eq. (1); docs/theory.md §9),
//!
//! exact solution `u(x, t) = u0(x − c t)`. Two formulations of the same PDE:
//! - [`Advection`] (Eulerian): `a = 0`, `F̃^α = c^α`, `M(n) = c·n`, `|M(n)| = |c·n|`;
//! - [`LagrangianAdvection`]: `a = c`, `div a = 0`, `F̃ = 0`; the particles carry `u` exactly.

use crate::Condition;
use crate::catalogue::{ModelInfo, WAVES, vector};
use crate::error::ModelError;
use crate::exact::{Waves, convergence_wave};
use crate::models::{finite_vector, variables};
use crate::parameters::Parameters;
use crate::registry::{Builder, by_dimension};
use crate::{Mat, Model, State, Variable, VariableKind};
use rsph_geometry::Vector;

/// `advection` in the model registry.
pub const INFO: ModelInfo = ModelInfo {
    name: "advection",
    pde: "∂t u + Σα ∂α(c^α u) = 0, Eulerian: F̃^α = c^α",
    dimensions: &[1, 2, 3],
    unknowns: "u",
    parameters: &[vector(
        "velocity",
        &[1.0, 0.5, 0.25],
        "advection velocity c (finite)",
    )],
    exact_solutions: WAVES,
    conditions: &[Condition::Outflow],
};

/// [`Advection`] from its parameters.
pub fn build<B: Builder>(p: &Parameters<'_>, b: B) -> Result<B::Output, ModelError> {
    by_dimension!(b, INFO, |V| Ok(
        b.model(Advection::<V>::new(p.vector("velocity")?)?, None)
    ))
}

/// `advection-lagrangian` in the model registry.
pub const LAGRANGIAN_INFO: ModelInfo = ModelInfo {
    name: "advection-lagrangian",
    pde: "∂t u + Σα ∂α(a^α u) = 0, particles moving with a = c, F̃ = 0",
    dimensions: &[1, 2, 3],
    unknowns: "u",
    parameters: &[vector(
        "velocity",
        &[1.0, 0.5, 0.25],
        "transport velocity a = c (finite)",
    )],
    exact_solutions: WAVES,
    conditions: &[],
};

/// [`LagrangianAdvection`] from its parameters.
pub fn build_lagrangian<B: Builder>(p: &Parameters<'_>, b: B) -> Result<B::Output, ModelError> {
    by_dimension!(b, LAGRANGIAN_INFO, |V| Ok(
        b.model(LagrangianAdvection::<V>::new(p.vector("velocity")?)?, None)
    ))
}

/// Eulerian scalar advection, `F̃^α = c^α` (a 1 × 1 matrix), wave speed `c·n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Advection<V> {
    velocity: V,
}

impl<V: Vector> Advection<V> {
    /// Advection at velocity `c` (every component finite).
    pub fn new(velocity: V) -> Result<Self, ModelError> {
        Ok(Self {
            velocity: finite_vector("velocity", velocity)?,
        })
    }

    /// The advection velocity `c`.
    pub fn velocity(&self) -> V {
        self.velocity
    }

    /// `u = sin(k·x − (c·k) t)` with `k = 2π(1/L_1, …, 1/L_d)`.
    pub fn convergence_solution(&self, lengths: V) -> Result<Waves<1>, ModelError> {
        convergence_wave(self, lengths)
    }
}

impl<V: Vector> Model<V, 1> for Advection<V> {
    fn name(&self) -> &'static str {
        "advection"
    }

    /// Outflow: `ĝ = u`.
    fn ghost_state(&self, c: Condition, _n: V, u: &State<1>) -> Option<State<1>> {
        (c == Condition::Outflow).then_some(*u)
    }

    fn variables(&self) -> Vec<Variable> {
        variables(&[("u", 1, VariableKind::Scalar)])
    }

    fn flux_matrix(&self, axis: usize, _x: V, _t: f64) -> Mat<1> {
        [[self.velocity.get(axis)]]
    }

    /// `M(n) u = (c·n) u`.
    #[inline]
    fn normal_flux(&self, _x: V, _t: f64, n: V, u: &State<1>) -> State<1> {
        [self.velocity.dot(n) * u[0]]
    }

    /// `|M(n)| u = |c·n| u`.
    #[inline]
    fn normal_flux_abs(&self, _x: V, _t: f64, n: V, u: &State<1>) -> State<1> {
        [self.velocity.dot(n).abs() * u[0]]
    }

    /// `ρ(M(n)) = |c·n|`.
    #[inline]
    fn max_speed(&self, _x: V, _t: f64, n: V) -> f64 {
        self.velocity.dot(n).abs()
    }
}

/// Lagrangian scalar advection: the particles move with `a = c` (`div a = 0`) and `F̃ = 0`, so
/// `M(n) = 0` and the scheme reduces to exact transport. [`Model::max_speed`] is 0: the flux
/// puts no bound on the time step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LagrangianAdvection<V> {
    velocity: V,
}

impl<V: Vector> LagrangianAdvection<V> {
    /// Transport at velocity `c` (every component finite).
    pub fn new(velocity: V) -> Result<Self, ModelError> {
        Ok(Self {
            velocity: finite_vector("velocity", velocity)?,
        })
    }

    /// The transport velocity `a = c`.
    pub fn velocity(&self) -> V {
        self.velocity
    }

    /// `u = sin(k·x − (c·k) t)` with `k = 2π(1/L_1, …, 1/L_d)`.
    pub fn convergence_solution(&self, lengths: V) -> Result<Waves<1>, ModelError> {
        convergence_wave(self, lengths)
    }
}

impl<V: Vector> Model<V, 1> for LagrangianAdvection<V> {
    fn name(&self) -> &'static str {
        "advection-lagrangian"
    }

    fn variables(&self) -> Vec<Variable> {
        variables(&[("u", 1, VariableKind::Scalar)])
    }

    fn flux_matrix(&self, _axis: usize, _x: V, _t: f64) -> Mat<1> {
        [[0.0]]
    }

    /// `a = c`, `div a = 0`.
    fn transport(&self, _x: V, _t: f64) -> Option<(V, f64)> {
        Some((self.velocity, 0.0))
    }

    fn has_transport(&self) -> bool {
        true
    }

    /// `M(n) u = 0`.
    #[inline]
    fn normal_flux(&self, _x: V, _t: f64, _n: V, _u: &State<1>) -> State<1> {
        [0.0]
    }

    /// `|M(n)| u = 0`.
    #[inline]
    fn normal_flux_abs(&self, _x: V, _t: f64, _n: V, _u: &State<1>) -> State<1> {
        [0.0]
    }

    /// `ρ(M(n)) = 0`.
    #[inline]
    fn max_speed(&self, _x: V, _t: f64, _n: V) -> f64 {
        0.0
    }
}
