//! Scalar advection at constant velocity `c` solved on particles that move with a non-uniform,
//! compressive transport field, with a manufactured source, `p = 1`, in 1D/2D/3D.
//!
//! The PDE is `∂t u + Σα ∂α(c^α u) = S` (Lanson & Vila 2005, eq. (1)). In the moving frame the
//! particles follow (docs/theory.md §2)
//!
//! `a^α(x) = A sin(κ^α x^α)`,   `div a(x) = A Σα κ^α cos(κ^α x^α)`,
//!
//! and the flux left to the scheme is the total flux minus the transport,
//! `F̃^α(x) = c^α − a^α(x)` (docs/theory.md §1: `F^α = a^α I + F̃^α`), so that
//! `∂α(a^α u) + ∂α(F̃^α u) = ∂α(c^α u)`. `F̃` varies in space and is evaluated at the pair
//! midpoints (docs/theory.md §6): `M(n) = (c − a(x))·n`, `|M(n)| = |(c − a(x))·n|`. The weak
//! scheme `d/dt(w_i u_i) = w_i (−Σα D*_α(F̃^α u)_i + S_i)`, `dx_i/dt = a`, `dw_i/dt = w_i div a`
//! (docs/theory.md §5) is consistent with this PDE because `d/dt(w u) = w (∂t u + div(a u))` along
//! the particle paths.
//!
//! Each component of `a` depends on its own coordinate only, so the motion separates by axis:
//! spacings grow where `∂α a^α > 0` (near `κ^α x^α = 0`) and shrink where it is negative, by at
//! most `exp(±A κ^α t)`. In the Eulerian frame ([`CompressiveAdvection::eulerian`]) the particles
//! stay fixed (`a = 0`) and `F̃^α = c^α`: the same PDE, for comparison.
//!
//! The source is manufactured from a chosen field `u*`: `S = ∂t u* + Σα c^α ∂α u*`, evaluated
//! exactly by forward-mode automatic differentiation (num-dual), so `u*` is an exact solution in
//! both frames.

use crate::Condition;
use crate::catalogue::{ExactFamily, ModelInfo, choice, scalar, vector};
use crate::error::{ModelError, finite};
use crate::exact::{Profile, Scalar, WaveMode, Waves, box_wave_vector, jet};
use crate::models::{finite_vector, variables};
use crate::parameters::Parameters;
use crate::registry::{Builder, by_dimension};
use crate::{Mat, Model, State, Variable, VariableKind};
use rsph_geometry::Vector;
use std::f64::consts::TAU;

/// `advection-compressive` in the model registry.
pub const INFO: ModelInfo = ModelInfo {
    name: "advection-compressive",
    pde: "∂t u + Σα ∂α(c^α u) = S, particles moving with a^α = A sin(κ^α x^α), \
          F̃^α = c^α − a^α(x)",
    dimensions: &[1, 2, 3],
    unknowns: "u",
    parameters: &[
        vector(
            "velocity",
            &[1.0, 0.5, 0.25],
            "advection velocity c of the PDE (finite)",
        ),
        scalar(
            "amplitude",
            0.2,
            "amplitude A of the transport field (finite; spacings change by up to \
             exp(±A κ^α t))",
        ),
        vector(
            "wave_vector",
            &[TAU, TAU, TAU],
            "wave vector κ of the transport field (2π(1, 1, 1) fits the unit box)",
        ),
        choice(
            "frame",
            "moving",
            &["moving", "eulerian"],
            "moving: particles follow a, div a ≠ 0; eulerian: particles fixed, F̃ = c",
        ),
    ],
    exact_solutions: &[ExactFamily {
        name: "manufactured",
        description: "u* = sin(k·x − (c·k)t/2), k = 2π(1/L_1, …), with the source \
                      S = ∂t u* + c·∇u* computed by automatic differentiation",
    }],
    conditions: &[Condition::Outflow],
};

/// [`CompressiveAdvection`] from its parameters; with its manufactured solution when asked
/// for, the source that makes it exact.
pub fn build<B: Builder>(p: &Parameters<'_>, b: B) -> Result<B::Output, ModelError> {
    by_dimension!(b, INFO, |V| {
        let m = CompressiveAdvection::<V>::new(
            p.vector("velocity")?,
            p.scalar("amplitude")?,
            p.vector("wave_vector")?,
        )?;
        let m = if p.choice("frame")? == "eulerian" {
            m.eulerian()
        } else {
            m
        };
        if b.manufactured() {
            let field = m.convergence_solution(b.lengths::<V>())?;
            Ok(b.model(m.with_manufactured_source(field.clone()), Some(field)))
        } else {
            Ok(b.model(m, None))
        }
    })
}

/// Advection at velocity `c` on particles moving with `a^α(x) = A sin(κ^α x^α)` (or fixed, in
/// the Eulerian frame), with an optional manufactured source.
#[derive(Clone, Debug, PartialEq)]
pub struct CompressiveAdvection<V> {
    velocity: V,
    amplitude: f64,
    wave_vector: V,
    moving: bool,
    manufactured: Option<Waves<1>>,
}

impl<V: Vector> CompressiveAdvection<V> {
    /// Advection at velocity `c`, particles moving with `a^α = A sin(κ^α x^α)` (`c`, `A`, `κ`
    /// finite); no source.
    pub fn new(velocity: V, amplitude: f64, wave_vector: V) -> Result<Self, ModelError> {
        Ok(Self {
            velocity: finite_vector("velocity", velocity)?,
            amplitude: finite("amplitude", amplitude)?,
            wave_vector: finite_vector("wave_vector", wave_vector)?,
            moving: true,
            manufactured: None,
        })
    }

    /// The same PDE and source in the Eulerian frame: particles fixed (`a = 0`), `F̃^α = c^α`.
    pub fn eulerian(mut self) -> Self {
        self.moving = false;
        self
    }

    /// The same model with the source `S = ∂t u* + Σα c^α ∂α u*` that makes `u*` exact.
    pub fn with_manufactured_source(mut self, field: Waves<1>) -> Self {
        self.manufactured = Some(field);
        self
    }

    /// The advection velocity `c` of the PDE.
    pub fn velocity(&self) -> V {
        self.velocity
    }

    /// The amplitude `A` of the transport field.
    pub fn amplitude(&self) -> f64 {
        self.amplitude
    }

    /// The wave vector `κ` of the transport field.
    pub fn wave_vector(&self) -> V {
        self.wave_vector
    }

    /// Whether the particles move (`false` in the Eulerian frame).
    pub fn is_moving(&self) -> bool {
        self.moving
    }

    /// The field `u*` the source was manufactured from, if any.
    pub fn manufactured(&self) -> Option<&Waves<1>> {
        self.manufactured.as_ref()
    }

    /// The moving frame's `a^α(x) = A sin(κ^α x^α)` for `α < d` on any scalar type (entries
    /// `α ≥ d` are zero), in either frame; with dual numbers it gives `∂α a^α` exactly.
    pub fn transport_at<S: Scalar>(&self, x: &[S]) -> [S; 3] {
        std::array::from_fn(|a| {
            if a < V::DIM {
                (x[a] * self.wave_vector.get(a)).sin() * self.amplitude
            } else {
                S::from(0.0)
            }
        })
    }

    /// `(a(x), div a(x))` of the moving frame, `div a = A Σα κ^α cos(κ^α x^α)`.
    pub fn transport_field(&self, x: V) -> (V, f64) {
        let mut div = 0.0;
        let a = V::from_fn(|al| {
            let k = self.wave_vector.get(al);
            let (s, c) = (k * x.get(al)).sin_cos();
            div += self.amplitude * k * c;
            self.amplitude * s
        });
        (a, div)
    }

    /// `c − a(x)` (moving frame) or `c` (Eulerian frame): the velocity of `F̃`.
    #[inline]
    fn relative_velocity(&self, x: V) -> V {
        if self.moving {
            let (a, _) = self.transport_field(x);
            V::from_fn(|al| self.velocity.get(al) - a.get(al))
        } else {
            self.velocity
        }
    }

    /// `S = ∂t u* + Σα c^α ∂α u*` by forward-mode automatic differentiation.
    fn manufactured_source(&self, field: &Waves<1>, x: V, t: f64) -> State<1> {
        let j = jet(field, x, t);
        let mut s = j.time[0];
        for a in 0..V::DIM {
            s += self.velocity.get(a) * j.space[a][0];
        }
        [s]
    }

    /// A manufactured field on the box of side lengths `L`: `u* = sin(k·x − ω t)`,
    /// `k = 2π(1/L_1, …, 1/L_d)`, `ω = (c·k)/2` (half the advection frequency, so that
    /// `S = ((c·k)/2) cos(k·x − ω t)` is not zero). Use it with
    /// [`CompressiveAdvection::with_manufactured_source`].
    pub fn convergence_solution(&self, lengths: V) -> Result<Waves<1>, ModelError> {
        let k = box_wave_vector(lengths, &[1; 3][..V::DIM])?;
        Waves::new(
            [0.0],
            vec![WaveMode {
                amplitude: [1.0],
                wave_vector: k.to_array3(),
                frequency: 0.5 * self.velocity.dot(k),
                phase: 0.0,
                profile: Profile::Sine,
            }],
        )
    }
}

impl<V: Vector> Model<V, 1> for CompressiveAdvection<V> {
    /// Outflow: `ĝ = u`.
    fn ghost_state(&self, c: Condition, _n: V, u: &State<1>) -> Option<State<1>> {
        (c == Condition::Outflow).then_some(*u)
    }

    fn name(&self) -> &'static str {
        if self.moving {
            "advection-compressive"
        } else {
            "advection-compressive-eulerian"
        }
    }

    fn variables(&self) -> Vec<Variable> {
        variables(&[("u", 1, VariableKind::Scalar)])
    }

    /// `F̃^α(x) = c^α − a^α(x)` (moving frame) or `c^α` (Eulerian frame).
    fn flux_matrix(&self, axis: usize, x: V, _t: f64) -> Mat<1> {
        [[self.relative_velocity(x).get(axis)]]
    }

    fn constant_flux(&self) -> bool {
        !self.moving || self.amplitude == 0.0
    }

    /// `a^α(x) = A sin(κ^α x^α)`, `div a = A Σα κ^α cos(κ^α x^α)`; `None` in the Eulerian frame.
    fn transport(&self, x: V, _t: f64) -> Option<(V, f64)> {
        self.moving.then(|| self.transport_field(x))
    }

    fn has_transport(&self) -> bool {
        self.moving
    }

    fn source(&self, x: V, t: f64) -> Option<State<1>> {
        self.manufactured
            .as_ref()
            .map(|f| self.manufactured_source(f, x, t))
    }

    /// `M(n) u = ((c − a(x))·n) u`.
    #[inline]
    fn normal_flux(&self, x: V, _t: f64, n: V, u: &State<1>) -> State<1> {
        [self.relative_velocity(x).dot(n) * u[0]]
    }

    /// `|M(n)| u = |(c − a(x))·n| u`.
    #[inline]
    fn normal_flux_abs(&self, x: V, _t: f64, n: V, u: &State<1>) -> State<1> {
        [self.relative_velocity(x).dot(n).abs() * u[0]]
    }

    /// `ρ(M(n)) = |(c − a(x))·n|`.
    #[inline]
    fn max_speed(&self, x: V, _t: f64, n: V) -> f64 {
        self.relative_velocity(x).dot(n).abs()
    }
}
