//! Linear acoustics in the symmetric variables `u = (q, v)`, `q = p/(ρ0 c0)`, `p = d + 1`:
//!
//! `∂t q + c0 div v = 0`,  `∂t v + c0 ∇q = 0`   (Lanson & Vila 2005, eq. (1); docs/theory.md §9),
//!
//! i.e. `F̃^α = c0 (e0 e_αᵀ + e_α e0ᵀ)`. For a unit `n`: `M(n) u = c0 (n·v, q n)`, eigenvalues
//! `±c0` (eigenvectors `(1, ±n)/√2`) and `0` (`d − 1` times, `(0, t)` with `t ⊥ n`), hence
//! `|M(n)| u = c0 (q, n (n·v))` and `ρ(M(n)) = c0 |n|`.

use crate::Condition;
use crate::boundary::reflect_normal;
use crate::catalogue::{ModelInfo, WAVES, scalar};
use crate::error::{ModelError, positive};
use crate::exact::{Waves, convergence_wave};
use crate::models::variables;
use crate::parameters::Parameters;
use crate::registry::{Builder, by_dimension};
use crate::{Mat, Model, State, Variable, VariableKind};
use glam::{DVec2, DVec3};
use rsph_geometry::Vector;

/// `acoustics` in the model registry.
pub const INFO: ModelInfo = ModelInfo {
    name: "acoustics",
    pde: "∂t q + c0 div v = 0, ∂t v + c0 ∇q = 0, q = p/(ρ0 c0)",
    dimensions: &[1, 2, 3],
    unknowns: "q (pressure), v (velocity)",
    parameters: &[scalar("c0", 1.0, "sound speed (> 0)")],
    exact_solutions: WAVES,
    conditions: &[Condition::Wall, Condition::PressureRelease],
};

/// [`Acoustics`] from its parameters, `P = d + 1`.
pub fn build<B: Builder>(p: &Parameters<'_>, b: B) -> Result<B::Output, ModelError> {
    let m = Acoustics::new(p.scalar("c0")?)?;
    by_dimension!(b, INFO, |V, P = [2, 3, 4]| Ok(b.model::<V, _, P>(m, None)))
}

/// `F̃^α = c0 (e0 e_αᵀ + e_α e0ᵀ)` of acoustics in `d = V::DIM` dimensions, `P = d + 1`.
#[inline]
pub(crate) fn acoustic_matrix<const P: usize>(c0: f64, axis: usize) -> Mat<P> {
    let mut m = [[0.0; P]; P];
    m[0][1 + axis] = c0;
    m[1 + axis][0] = c0;
    m
}

/// `c0 (n·v, q n)`.
#[inline]
pub(crate) fn acoustic_flux<V: Vector, const P: usize>(c0: f64, n: V, u: &State<P>) -> State<P> {
    let mut out = [0.0; P];
    let mut nv = 0.0;
    for a in 0..V::DIM {
        nv += n.get(a) * u[1 + a];
        out[1 + a] = c0 * u[0] * n.get(a);
    }
    out[0] = c0 * nv;
    out
}

/// `c0 (q, n (n·v))`, valid for a unit `n`.
#[inline]
pub(crate) fn acoustic_flux_abs<V: Vector, const P: usize>(
    c0: f64,
    n: V,
    u: &State<P>,
) -> State<P> {
    let mut out = [0.0; P];
    let mut nv = 0.0;
    for a in 0..V::DIM {
        nv += n.get(a) * u[1 + a];
    }
    out[0] = c0 * u[0];
    for a in 0..V::DIM {
        out[1 + a] = c0 * nv * n.get(a);
    }
    out
}

/// The ghost states of the acoustic conditions on `(q, v)` (`docs/theory.md` §12): rigid wall
/// `q̂ = q`, `v̂ = v − 2(v·n)n`; pressure release `q̂ = −q`, `v̂ = v`.
#[inline]
pub(crate) fn acoustic_ghost<V: Vector, const P: usize>(
    condition: Condition,
    n: V,
    u: &State<P>,
) -> Option<State<P>> {
    let mut g = *u;
    match condition {
        Condition::Wall => reflect_normal(&mut g, 1, &n.to_array3()[..V::DIM]),
        Condition::PressureRelease => g[0] = -g[0],
        _ => return None,
    }
    Some(g)
}

/// The output variables `pressure` (the scaled `q`) and `velocity`.
pub(crate) fn acoustic_variables(d: usize) -> Vec<Variable> {
    variables(&[
        ("pressure", 1, VariableKind::Scalar),
        ("velocity", d, VariableKind::Vector),
    ])
}

/// Linear acoustics with sound speed `c0`; the unknowns are `q = p/(ρ0 c0)` (output as
/// `pressure`) and the velocity `v`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Acoustics {
    c0: f64,
}

impl Acoustics {
    /// Acoustics with sound speed `c0 > 0`.
    pub fn new(c0: f64) -> Result<Self, ModelError> {
        Ok(Self {
            c0: positive("c0", c0)?,
        })
    }

    /// The sound speed `c0`.
    pub fn sound_speed(&self) -> f64 {
        self.c0
    }

    /// The state `(p/(ρ0 c0), v)` of a pressure `p` and velocity `v` for density `ρ0`.
    pub fn state_from_physical<V: Vector, const P: usize>(
        &self,
        rho0: f64,
        pressure: f64,
        velocity: V,
    ) -> Result<State<P>, ModelError>
    where
        Self: Model<V, P>,
    {
        let z = positive("rho0", rho0)? * self.c0;
        let mut u = [0.0; P];
        u[0] = pressure / z;
        for a in 0..V::DIM {
            u[1 + a] = velocity.get(a);
        }
        Ok(u)
    }

    /// The right-going plane wave `(1, k̂)/√2 · sin(k·x − c0|k| t)`, `k = 2π(1/L_1, …, 1/L_d)`.
    pub fn convergence_solution<V: Vector, const P: usize>(
        &self,
        lengths: V,
    ) -> Result<Waves<P>, ModelError>
    where
        Self: Model<V, P>,
    {
        convergence_wave(self, lengths)
    }
}

macro_rules! impl_acoustics {
    ($v:ty, $p:literal) => {
        impl Model<$v, $p> for Acoustics {
            fn name(&self) -> &'static str {
                "acoustics"
            }

            fn ghost_state(&self, c: Condition, n: $v, u: &State<$p>) -> Option<State<$p>> {
                acoustic_ghost(c, n, u)
            }

            fn variables(&self) -> Vec<Variable> {
                acoustic_variables(<$v as Vector>::DIM)
            }

            fn flux_matrix(&self, axis: usize, _x: $v, _t: f64) -> Mat<$p> {
                acoustic_matrix(self.c0, axis)
            }

            /// `M(n) u = c0 (n·v, q n)`.
            #[inline]
            fn normal_flux(&self, _x: $v, _t: f64, n: $v, u: &State<$p>) -> State<$p> {
                acoustic_flux(self.c0, n, u)
            }

            /// `|M(n)| u = c0 (q, n (n·v))` for a unit `n`.
            #[inline]
            fn normal_flux_abs(&self, _x: $v, _t: f64, n: $v, u: &State<$p>) -> State<$p> {
                acoustic_flux_abs(self.c0, n, u)
            }

            /// `c0 (a·v_s − |a| q_d, q_s a − (a·v_d) a/|a|)`.
            #[inline]
            fn pair_flux(
                &self,
                _x: $v,
                _t: f64,
                a: $v,
                len: f64,
                inv: f64,
                sum: &State<$p>,
                jump: &State<$p>,
            ) -> State<$p> {
                let (mut av_s, mut av_d) = (0.0, 0.0);
                for k in 0..<$v as Vector>::DIM {
                    av_s += a.get(k) * sum[1 + k];
                    av_d += a.get(k) * jump[1 + k];
                }
                let (c, g) = (self.c0, av_d * inv);
                let mut out = [0.0; $p];
                out[0] = c * (av_s - len * jump[0]);
                for k in 0..<$v as Vector>::DIM {
                    out[1 + k] = c * (sum[0] - g) * a.get(k);
                }
                out
            }

            /// `ρ(M(n)) = c0 |n|`.
            #[inline]
            fn max_speed(&self, _x: $v, _t: f64, n: $v) -> f64 {
                self.c0 * n.norm()
            }
        }
    };
}

impl_acoustics!(f64, 2);
impl_acoustics!(DVec2, 3);
impl_acoustics!(DVec3, 4);
