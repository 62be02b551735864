//! Linear acoustics with a spatially varying sound speed, damping and a source, `p = d + 1`:
//!
//! `∂t q + div(c0(x) v) + B0 q = S_q`,  `∂t v + ∇(c0(x) q) + B0 v = S_v`
//! (Lanson & Vila 2005, eq. (1); docs/theory.md §9),
//!
//! i.e. `F̃^α(x) = c0(x) (e0 e_αᵀ + e_α e0ᵀ)` (symmetric at every `x`, not constant), with
//!
//! `c0(x) = c̄ (1 + δ sin(κ·x))`,  `0 ≤ δ < 1`,
//!
//! and `B0 = σ I` ([`Damping::All`]) or `B0 = σ diag(0, I_d)` ([`Damping::Velocity`]), `σ ≥ 0`.
//! For a unit `n` the closed forms of acoustics hold pointwise: `M(n) u = c0(x) (n·v, q n)`,
//! `|M(n)| u = c0(x) (q, n (n·v))`, `ρ(M(n)) = c0(x)|n|`.
//!
//! The source is manufactured from a chosen field `u*`:
//! `S = ∂t u* + Σα ∂α(F̃^α u*) + B0 u*`, evaluated exactly by forward-mode automatic
//! differentiation of `c0(x) u*(x, t)` (num-dual), so `u*` is an exact solution.

use crate::Condition;
use crate::catalogue::{MANUFACTURED, ModelInfo, choice, scalar, vector};
use crate::error::{ModelError, non_negative, positive};
use crate::exact::{Profile, Scalar, SmoothField, WaveMode, Waves, box_wave_vector};
use crate::models::acoustics::{
    acoustic_flux, acoustic_flux_abs, acoustic_ghost, acoustic_matrix, acoustic_variables,
};
use crate::models::finite_vector;
use crate::parameters::Parameters;
use crate::registry::{Builder, by_dimension};
use crate::{Mat, Model, State, Variable};
use glam::{DVec2, DVec3};
use num_dual::Dual64;
use rsph_geometry::Vector;
use std::f64::consts::TAU;

/// `variable-acoustics` in the model registry.
pub const INFO: ModelInfo = ModelInfo {
    name: "variable-acoustics",
    pde: "∂t q + div(c0(x) v) + B0 q = S_q, ∂t v + ∇(c0(x) q) + B0 v = S_v, \
          c0(x) = c̄ (1 + δ sin(κ·x))",
    dimensions: &[1, 2, 3],
    unknowns: "q (pressure), v (velocity)",
    parameters: &[
        scalar("mean_speed", 1.0, "mean sound speed c̄ (> 0)"),
        scalar(
            "amplitude",
            0.25,
            "relative variation δ of the sound speed (0 ≤ δ < 1)",
        ),
        vector(
            "wave_vector",
            &[TAU, TAU, TAU],
            "wave vector κ of the sound-speed variation (2π(1, 1, 1) fits the unit box)",
        ),
        scalar("sigma", 0.5, "damping rate σ (≥ 0)"),
        choice(
            "damping",
            "all",
            &["none", "all", "velocity"],
            "B0 = 0, σ I, or σ diag(0, I_d)",
        ),
    ],
    exact_solutions: &[MANUFACTURED],
    conditions: &[Condition::Wall, Condition::PressureRelease],
};

/// [`VariableAcoustics`] from its parameters, `P = d + 1`; with its manufactured solution when
/// asked for, the source that makes it exact.
pub fn build<B: Builder>(p: &Parameters<'_>, b: B) -> Result<B::Output, ModelError> {
    let sigma = p.scalar("sigma")?;
    let damping = match p.choice("damping")? {
        "none" => Damping::None,
        "velocity" => Damping::Velocity(sigma),
        _ => Damping::All(sigma),
    };
    by_dimension!(b, INFO, |V, P = [2, 3, 4]| {
        let m = VariableAcoustics::<V, P>::new(
            p.scalar("mean_speed")?,
            p.scalar("amplitude")?,
            p.vector("wave_vector")?,
            damping,
        )?;
        if b.manufactured() {
            let field = m.convergence_solution(b.lengths::<V>())?;
            Ok(b.model(m.with_manufactured_source(field.clone()), Some(field)))
        } else {
            Ok(b.model(m, None))
        }
    })
}

/// The damping term `B0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Damping {
    /// `B0 = 0`.
    None,
    /// `B0 = σ I`.
    All(f64),
    /// `B0 = σ diag(0, I_d)` (only the velocity is damped).
    Velocity(f64),
}

/// Acoustics with sound speed `c0(x) = c̄ (1 + δ sin(κ·x))`, damping and a manufactured source,
/// in `d = V::DIM` dimensions with `P = d + 1` unknowns.
#[derive(Clone, Debug, PartialEq)]
pub struct VariableAcoustics<V, const P: usize> {
    mean_speed: f64,
    amplitude: f64,
    wave_vector: V,
    damping: Damping,
    manufactured: Option<Waves<P>>,
}

impl<V: Vector, const P: usize> VariableAcoustics<V, P> {
    /// `c̄ > 0`, `0 ≤ δ < 1`, `κ` finite, damping `σ ≥ 0`; no source.
    pub fn new(
        mean_speed: f64,
        amplitude: f64,
        wave_vector: V,
        damping: Damping,
    ) -> Result<Self, ModelError> {
        if P != V::DIM + 1 {
            return Err(ModelError::WrongSize {
                what: format!("state of variable acoustics in {}D", V::DIM),
                expected: V::DIM + 1,
                got: P,
            });
        }
        let mean_speed = positive("mean_speed", mean_speed)?;
        let amplitude = non_negative("amplitude", amplitude)?;
        if amplitude >= 1.0 {
            return Err(ModelError::OutOfRange {
                name: "amplitude".to_string(),
                value: amplitude,
                reason: "must be below 1 so that c0(x) > 0".to_string(),
            });
        }
        match damping {
            Damping::None => {}
            Damping::All(s) | Damping::Velocity(s) => {
                non_negative("sigma", s)?;
            }
        }
        Ok(Self {
            mean_speed,
            amplitude,
            wave_vector: finite_vector("wave_vector", wave_vector)?,
            damping,
            manufactured: None,
        })
    }

    /// The same model with the source `S = ∂t u* + Σα ∂α(F̃^α u*) + B0 u*` that makes `u*` an
    /// exact solution.
    pub fn with_manufactured_source(mut self, field: Waves<P>) -> Self {
        self.manufactured = Some(field);
        self
    }

    /// The field `u*` the source was manufactured from, if any.
    pub fn manufactured(&self) -> Option<&Waves<P>> {
        self.manufactured.as_ref()
    }

    /// `c0(x) = c̄ (1 + δ sin(κ·x))` on any scalar type (for automatic differentiation).
    pub fn sound_speed_at<S: Scalar>(&self, x: &[S]) -> S {
        let mut arg = S::from(0.0);
        for (a, xa) in x.iter().enumerate().take(V::DIM) {
            arg += *xa * self.wave_vector.get(a);
        }
        (arg.sin() * self.amplitude + 1.0) * self.mean_speed
    }

    /// `c0(x)`.
    pub fn sound_speed(&self, x: V) -> f64 {
        let xs = x.to_array3();
        self.sound_speed_at(&xs[..V::DIM])
    }

    /// `B0 u`, or `None` when `B0 = 0`.
    fn apply_damping(&self, u: &State<P>) -> Option<State<P>> {
        match self.damping {
            Damping::None => None,
            Damping::All(s) => Some(u.map(|v| s * v)),
            Damping::Velocity(s) => {
                let mut out = u.map(|v| s * v);
                out[0] = 0.0;
                Some(out)
            }
        }
    }

    /// `S(x, t)` of the manufactured field, by forward-mode automatic differentiation.
    fn manufactured_source(&self, field: &Waves<P>, x: V, t: f64) -> State<P> {
        let d = V::DIM;
        let xs = x.to_array3();
        let real: [Dual64; 3] = xs.map(Dual64::from);
        // ∂t u*.
        let ut = field.eval(&real[..d], Dual64::new(t, 1.0));
        let mut s: State<P> = ut.map(|v| v.eps);
        // ∂α(F̃^α(x) u*(x, t)) with x^α seeded.
        for a in 0..d {
            let mut xa = real;
            xa[a] = Dual64::new(xs[a], 1.0);
            let u = field.eval(&xa[..d], Dual64::from(t));
            let c = self.sound_speed_at(&xa[..d]);
            // F̃^α u = c0 (v_α, q e_α).
            s[0] += (c * u[1 + a]).eps;
            s[1 + a] += (c * u[0]).eps;
        }
        if let Some(b) = self.apply_damping(&field.eval(&xs[..d], t)) {
            for i in 0..P {
                s[i] += b[i];
            }
        }
        s
    }

    /// A manufactured field on the box of side lengths `L`:
    /// `u*_i = r_i sin(k·x − ω t + φ_i)`, `k = 2π(1/L_1, …, 1/L_d)`, `ω = c̄|k|`,
    /// `r = (1, 1/2, −1/3, …)`, `φ_i = i/2` (not an eigenvector, so every term of `S` is active).
    /// Use it with [`VariableAcoustics::with_manufactured_source`].
    pub fn convergence_solution(&self, lengths: V) -> Result<Waves<P>, ModelError> {
        let k = box_wave_vector(lengths, &[1; 3][..V::DIM])?;
        let omega = self.mean_speed * k.norm();
        let modes = (0..P)
            .map(|i| {
                let mut amplitude = [0.0; P];
                amplitude[i] = if i == 0 {
                    1.0
                } else {
                    (if i % 2 == 1 { 1.0 } else { -1.0 }) / (i as f64 + 1.0)
                };
                WaveMode {
                    amplitude,
                    wave_vector: k.to_array3(),
                    frequency: omega,
                    phase: 0.5 * i as f64,
                    profile: Profile::Sine,
                }
            })
            .collect();
        Waves::new([0.0; P], modes)
    }
}

macro_rules! impl_variable_acoustics {
    ($v:ty, $p:literal) => {
        impl Model<$v, $p> for VariableAcoustics<$v, $p> {
            fn name(&self) -> &'static str {
                "variable-acoustics"
            }

            fn ghost_state(&self, c: Condition, n: $v, u: &State<$p>) -> Option<State<$p>> {
                acoustic_ghost(c, n, u)
            }

            fn variables(&self) -> Vec<Variable> {
                acoustic_variables(<$v as Vector>::DIM)
            }

            /// `F̃^α(x) = c0(x) (e0 e_αᵀ + e_α e0ᵀ)`.
            fn flux_matrix(&self, axis: usize, x: $v, _t: f64) -> Mat<$p> {
                acoustic_matrix(self.sound_speed(x), axis)
            }

            fn constant_flux(&self) -> bool {
                false
            }

            fn damping(&self, _x: $v, _t: f64, u: &State<$p>) -> Option<State<$p>> {
                self.apply_damping(u)
            }

            /// `‖σ I‖ = ‖σ diag(0, I_d)‖ = σ`.
            fn damping_norm(&self, _x: $v, _t: f64) -> f64 {
                match self.damping {
                    Damping::None => 0.0,
                    Damping::All(s) | Damping::Velocity(s) => s,
                }
            }

            fn source(&self, x: $v, t: f64) -> Option<State<$p>> {
                self.manufactured
                    .as_ref()
                    .map(|f| self.manufactured_source(f, x, t))
            }

            /// `M(n) u = c0(x) (n·v, q n)`.
            #[inline]
            fn normal_flux(&self, x: $v, _t: f64, n: $v, u: &State<$p>) -> State<$p> {
                acoustic_flux(self.sound_speed(x), n, u)
            }

            /// `|M(n)| u = c0(x) (q, n (n·v))` for a unit `n`.
            #[inline]
            fn normal_flux_abs(&self, x: $v, _t: f64, n: $v, u: &State<$p>) -> State<$p> {
                acoustic_flux_abs(self.sound_speed(x), n, u)
            }

            /// `ρ(M(n)) = c0(x) |n|`.
            #[inline]
            fn max_speed(&self, x: $v, _t: f64, n: $v) -> f64 {
                self.sound_speed(x) * n.norm()
            }
        }
    };
}

impl_variable_acoustics!(f64, 2);
impl_variable_acoustics!(DVec2, 3);
impl_variable_acoustics!(DVec3, 4);
