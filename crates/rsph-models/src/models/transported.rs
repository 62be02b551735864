//! Any model carried by a uniform transport field `a` (`div a = 0`):
//!
//! `∂t u + Σα ∂α(a^α u) + Σα ∂α(F̃^α u) + B0 u = S`   (Lanson & Vila 2005, eq. (1)).
//!
//! The particles move with `a` and the inner model supplies `F̃`, `B0`, `S`; the normal flux, its
//! absolute value and the speed are those of the inner model (the transport is carried by the
//! motion, docs/theory.md §2).

use crate::Condition;
use crate::error::ModelError;
use crate::exact::{Waves, convergence_wave};
use crate::models::finite_vector;
use crate::{Mat, Model, State, Variable};
use rsph_geometry::Vector;

/// `model` in the frame moving with the uniform velocity `a`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transported<M, V> {
    model: M,
    velocity: V,
    name: &'static str,
}

impl<M, V: Vector> Transported<M, V> {
    /// `model` transported by the uniform velocity `a` (every component finite), reported under
    /// `name`.
    pub fn new(model: M, velocity: V, name: &'static str) -> Result<Self, ModelError> {
        Ok(Self {
            model,
            velocity: finite_vector("velocity", velocity)?,
            name,
        })
    }

    /// The inner model.
    pub fn inner(&self) -> &M {
        &self.model
    }

    /// The transport velocity `a`.
    pub fn velocity(&self) -> V {
        self.velocity
    }

    /// The inner model's fastest plane wave, shifted by `a·k̂`: `k = 2π(1/L_1, …, 1/L_d)`.
    pub fn convergence_solution<const P: usize>(&self, lengths: V) -> Result<Waves<P>, ModelError>
    where
        M: Model<V, P>,
    {
        convergence_wave(self, lengths)
    }
}

impl<V: Vector, const P: usize, M: Model<V, P>> Model<V, P> for Transported<M, V> {
    fn name(&self) -> &'static str {
        self.name
    }

    fn ghost_state(&self, c: Condition, n: V, u: &State<P>) -> Option<State<P>> {
        self.model.ghost_state(c, n, u)
    }

    fn variables(&self) -> Vec<Variable> {
        self.model.variables()
    }

    fn flux_matrix(&self, axis: usize, x: V, t: f64) -> Mat<P> {
        self.model.flux_matrix(axis, x, t)
    }

    fn constant_flux(&self) -> bool {
        self.model.constant_flux()
    }

    const CLOSED_FORM: bool = M::CLOSED_FORM;

    /// `a` (uniform), `div a = 0`.
    fn transport(&self, _x: V, _t: f64) -> Option<(V, f64)> {
        Some((self.velocity, 0.0))
    }

    fn has_transport(&self) -> bool {
        true
    }

    fn damping(&self, x: V, t: f64, u: &State<P>) -> Option<State<P>> {
        self.model.damping(x, t, u)
    }

    fn damping_norm(&self, x: V, t: f64) -> f64 {
        self.model.damping_norm(x, t)
    }

    fn source(&self, x: V, t: f64) -> Option<State<P>> {
        self.model.source(x, t)
    }

    fn normal_matrix(&self, x: V, t: f64, n: V) -> Mat<P> {
        self.model.normal_matrix(x, t, n)
    }

    #[inline]
    fn normal_flux(&self, x: V, t: f64, n: V, u: &State<P>) -> State<P> {
        self.model.normal_flux(x, t, n, u)
    }

    #[inline]
    fn normal_flux_abs(&self, x: V, t: f64, n: V, u: &State<P>) -> State<P> {
        self.model.normal_flux_abs(x, t, n, u)
    }

    #[inline]
    fn pair_flux(
        &self,
        x: V,
        t: f64,
        a: V,
        len: f64,
        inv: f64,
        sum: &State<P>,
        jump: &State<P>,
    ) -> State<P> {
        self.model.pair_flux(x, t, a, len, inv, sum, jump)
    }

    #[inline]
    fn max_speed(&self, x: V, t: f64, n: V) -> f64 {
        self.model.max_speed(x, t, n)
    }
}
