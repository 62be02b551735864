//! The isentropic Euler equations linearised about a uniform state `(ρ0, U0, p0)`, in the
//! symmetric variables `u = (q, v)`, `q = p'/(ρ0 c0)`, `p = d + 1`:
//!
//! `∂t q + U0·∇q + c0 div v = 0`,  `∂t v + (U0·∇) v + c0 ∇q = 0`   (Lanson & Vila 2005, eq. (1);
//! docs/theory.md §9),
//!
//! i.e. `F̃^α = U0^α I + c0 (e0 e_αᵀ + e_α e0ᵀ)`: acoustics plus advection by `U0` (the entropy
//! mode decouples and is omitted). For a unit `n`, with `s = U0·n`, the eigenvalues of `M(n)` are
//! `s ± c0` (eigenvectors `(1, ±n)/√2`) and `s` (`d − 1` times, `(0, t)`, `t ⊥ n`), so
//!
//! `|M(n)| u = |s + c0| P₊u + |s − c0| P₋u + |s| P₀u`,
//! `P±u = ½ (q ± n·v)(1, ±n)`, `P₀u = (0, v − n (n·v))`.
//!
//! [`LinearizedEuler::lagrangian`] gives the same PDE as acoustics carried by `a = U0`.

use crate::Condition;
use crate::catalogue::{ModelInfo, WAVES, choice, scalar, vector};
use crate::error::{ModelError, positive};
use crate::exact::{Waves, convergence_wave};
use crate::models::acoustics::{
    acoustic_flux, acoustic_ghost, acoustic_matrix, acoustic_variables,
};
use crate::models::finite_vector;
use crate::models::transported::Transported;
use crate::parameters::Parameters;
use crate::registry::{Builder, by_dimension};
use crate::{Acoustics, Mat, Model, State, Variable};
use glam::{DVec2, DVec3};
use rsph_geometry::Vector;

/// `linearized-euler` in the model registry.
pub const INFO: ModelInfo = ModelInfo {
    name: "linearized-euler",
    pde: "∂t q + U0·∇q + c0 div v = 0, ∂t v + (U0·∇)v + c0 ∇q = 0",
    dimensions: &[1, 2, 3],
    unknowns: "q (pressure), v (velocity)",
    parameters: &[
        scalar("c0", 1.0, "sound speed (> 0)"),
        vector("flow", &[0.5, 0.25, 0.125], "background flow U0 (finite)"),
        choice(
            "frame",
            "eulerian",
            &["eulerian", "lagrangian"],
            "eulerian: F̃ = U0 I + acoustics; lagrangian: acoustics with particles moving with \
             a = U0",
        ),
    ],
    exact_solutions: WAVES,
    conditions: &[Condition::Wall],
};

/// [`LinearizedEuler`] from its parameters, or in the Lagrangian frame acoustics carried by the
/// flow; `P = d + 1`.
pub fn build<B: Builder>(p: &Parameters<'_>, b: B) -> Result<B::Output, ModelError> {
    let lagrangian = p.choice("frame")? == "lagrangian";
    by_dimension!(b, INFO, |V, P = [2, 3, 4]| {
        let m = LinearizedEuler::<V>::new(p.scalar("c0")?, p.vector("flow")?)?;
        if lagrangian {
            Ok(b.model::<V, _, P>(m.lagrangian()?, None))
        } else {
            Ok(b.model::<V, _, P>(m, None))
        }
    })
}

/// Linearised Euler with sound speed `c0` about the uniform flow `U0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearizedEuler<V> {
    c0: f64,
    flow: V,
}

impl<V: Vector> LinearizedEuler<V> {
    /// Sound speed `c0 > 0`, background flow `U0` (finite).
    pub fn new(c0: f64, flow: V) -> Result<Self, ModelError> {
        Ok(Self {
            c0: positive("c0", c0)?,
            flow: finite_vector("flow", flow)?,
        })
    }

    /// The sound speed `c0`.
    pub fn sound_speed(&self) -> f64 {
        self.c0
    }

    /// The background flow `U0`.
    pub fn flow(&self) -> V {
        self.flow
    }

    /// The same PDE in the Lagrangian frame: acoustics with the particles moving with `a = U0`.
    pub fn lagrangian(&self) -> Result<Transported<Acoustics, V>, ModelError> {
        Transported::new(
            Acoustics::new(self.c0)?,
            self.flow,
            "linearized-euler-lagrangian",
        )
    }

    /// The downstream acoustic plane wave (speed `U0·k̂ + c0`), `k = 2π(1/L_1, …, 1/L_d)`.
    pub fn convergence_solution<const P: usize>(&self, lengths: V) -> Result<Waves<P>, ModelError>
    where
        Self: Model<V, P>,
    {
        convergence_wave(self, lengths)
    }

    /// `|M(n)| u` for a unit `n`.
    #[inline]
    fn abs_flux<const P: usize>(&self, n: V, u: &State<P>) -> State<P> {
        let s = self.flow.dot(n);
        let (lp, lm, l0) = ((s + self.c0).abs(), (s - self.c0).abs(), s.abs());
        let nv: f64 = (0..V::DIM).map(|a| n.get(a) * u[1 + a]).sum();
        let wp = 0.5 * lp * (u[0] + nv);
        let wm = 0.5 * lm * (u[0] - nv);
        let mut out = [0.0; P];
        out[0] = wp + wm;
        for a in 0..V::DIM {
            let na = n.get(a);
            out[1 + a] = na * (wp - wm) + l0 * (u[1 + a] - na * nv);
        }
        out
    }
}

macro_rules! impl_linearized_euler {
    ($v:ty, $p:literal) => {
        impl Model<$v, $p> for LinearizedEuler<$v> {
            fn name(&self) -> &'static str {
                "linearized-euler"
            }

            /// The slip wall: the acoustic rigid wall on the perturbation velocity.
            fn ghost_state(&self, c: Condition, n: $v, u: &State<$p>) -> Option<State<$p>> {
                match c {
                    Condition::Wall => acoustic_ghost(c, n, u),
                    _ => None,
                }
            }

            fn variables(&self) -> Vec<Variable> {
                acoustic_variables(<$v as Vector>::DIM)
            }

            fn flux_matrix(&self, axis: usize, _x: $v, _t: f64) -> Mat<$p> {
                let mut m: Mat<$p> = acoustic_matrix(self.c0, axis);
                for (i, row) in m.iter_mut().enumerate() {
                    row[i] += self.flow.get(axis);
                }
                m
            }

            /// `M(n) u = (U0·n) u + c0 (n·v, q n)`.
            #[inline]
            fn normal_flux(&self, _x: $v, _t: f64, n: $v, u: &State<$p>) -> State<$p> {
                let s = self.flow.dot(n);
                let mut out = acoustic_flux(self.c0, n, u);
                for (o, ui) in out.iter_mut().zip(u) {
                    *o += s * ui;
                }
                out
            }

            /// `|M(n)| u = |s + c0| P₊u + |s − c0| P₋u + |s| P₀u` for a unit `n`.
            #[inline]
            fn normal_flux_abs(&self, _x: $v, _t: f64, n: $v, u: &State<$p>) -> State<$p> {
                self.abs_flux(n, u)
            }

            /// `ρ(M(n)) = |U0·n| + c0 |n|`.
            #[inline]
            fn max_speed(&self, _x: $v, _t: f64, n: $v) -> f64 {
                self.flow.dot(n).abs() + self.c0 * n.norm()
            }
        }
    };
}

impl_linearized_euler!(f64, 2);
impl_linearized_euler!(DVec2, 3);
impl_linearized_euler!(DVec3, 4);
