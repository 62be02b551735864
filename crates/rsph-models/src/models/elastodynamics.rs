//! Isotropic linear elastodynamics in velocity–stress form, symmetrised, in 1D/2D/3D:
//!
//! `ρ ∂t v = div σ`,  `∂t σ = λ (div v) I + μ (∇v + ∇vᵀ)`   (Lanson & Vila 2005, eq. (1);
//! docs/theory.md §9).
//!
//! **Symmetriser.** With the stiffness `C ε = λ tr(ε) I + 2μ ε`, the system
//! `A0 ∂t (v, σ) − (div σ, sym ∇v) = 0` with `A0 = diag(ρ I, C⁻¹)` is symmetric, and the change of
//! variables `w = A0^{1/2} (v, σ)/√ρ` gives the spec's form `∂t w + Σβ ∂β(F^β w) = 0`. In an
//! orthonormal (Frobenius) basis `E_0 = I/√d, E_1, …` of symmetric `d × d` tensors, `E_k` with
//! `k ≥ 1` traceless, `C` is diagonal: `C E_0 = (dλ + 2μ) E_0`, `C E_k = 2μ E_k`. Writing
//! `γ_0 = √((dλ + 2μ)/ρ)`, `γ_k = √(2μ/ρ)`, the unknowns are
//!
//! `w = (v, τ)`,  `τ_k = ⟨E_k, σ⟩ / (ρ γ_k)`   (stress in velocity units, like `q = p/(ρ0 c0)`),
//!
//! `p = d + d(d + 1)/2` (2, 5, 9), and `F^β = −[[0, B_β], [B_βᵀ, 0]]`, `(B_β)_{αk} = γ_k (E_k)_{αβ}`.
//! For a unit `n`, `B(n) B(n)ᵀ = c_p² n nᵀ + c_s² (I − n nᵀ)`, so the eigenvalues of `M(n)` are
//! `±c_p` (P waves), `±c_s` (S waves, `d − 1` times each) and `0` (`d(d − 1)/2` times), with
//! `c_p = √((λ + 2μ)/ρ)`, `c_s = √(μ/ρ)`, and
//!
//! `|M(n)| (v, τ) = ( (B Bᵀ)^{1/2} v, Bᵀ (B Bᵀ)^{−1/2} B τ )`,
//! `(B Bᵀ)^{±1/2} = c_{p}^{±1} n nᵀ + c_{s}^{±1} (I − n nᵀ)`.
//!
//! Basis: 1D `E_0 = [1]`; 2D `E_0 = I/√2`, `E_1 = (e_x e_xᵀ − e_y e_yᵀ)/√2`,
//! `E_2 = (e_x e_yᵀ + e_y e_xᵀ)/√2`; 3D `E_0 = I/√3`, `E_1 = diag(1, −1, 0)/√2`,
//! `E_2 = diag(1, 1, −2)/√6`, then the shears `xy`, `xz`, `yz` normalised by `1/√2`.

use crate::Condition;
use crate::catalogue::{ModelInfo, WAVES, scalar};
use crate::error::{ModelError, positive};
use crate::exact::{Waves, convergence_wave};
use crate::parameters::Parameters;
use crate::registry::{Builder, by_dimension};
use crate::{Mat, Model, State, Variable, VariableKind};
use glam::{DVec2, DVec3};
use rsph_geometry::Vector;
use std::f64::consts::FRAC_1_SQRT_2 as S2;

/// `elastodynamics` in the model registry.
pub const INFO: ModelInfo = ModelInfo {
    name: "elastodynamics",
    pde: "ρ ∂t v = div σ, ∂t σ = λ (div v) I + μ (∇v + ∇vᵀ), symmetrised",
    dimensions: &[1, 2, 3],
    unknowns: "v (velocity), τ (scaled stress, d(d+1)/2 components)",
    parameters: &[
        scalar("rho", 1.0, "density ρ (> 0)"),
        scalar("lambda", 2.0, "first Lamé parameter λ (λ + 2μ/3 > 0)"),
        scalar("mu", 1.0, "shear modulus μ (> 0)"),
    ],
    exact_solutions: WAVES,
    conditions: &[Condition::TractionFree, Condition::Clamped],
};

/// [`Elastodynamics`] from its parameters, `P = d + d(d + 1)/2`.
pub fn build<B: Builder>(p: &Parameters<'_>, b: B) -> Result<B::Output, ModelError> {
    let m = Elastodynamics::new(p.scalar("rho")?, p.scalar("lambda")?, p.scalar("mu")?)?;
    by_dimension!(b, INFO, |V, P = [2, 5, 9]| Ok(b.model::<V, _, P>(m, None)))
}

/// `1/√3`.
const S3: f64 = 0.577_350_269_189_625_8;
/// `1/√6`.
const S6: f64 = 0.408_248_290_463_863;

/// The stress basis of `d = 1`.
static BASIS_1: [[[f64; 3]; 3]; 1] = [[[1.0, 0.0, 0.0], [0.0; 3], [0.0; 3]]];
/// The stress basis of `d = 2`.
static BASIS_2: [[[f64; 3]; 3]; 3] = [
    [[S2, 0.0, 0.0], [0.0, S2, 0.0], [0.0; 3]],
    [[S2, 0.0, 0.0], [0.0, -S2, 0.0], [0.0; 3]],
    [[0.0, S2, 0.0], [S2, 0.0, 0.0], [0.0; 3]],
];
/// The stress basis of `d = 3`.
static BASIS_3: [[[f64; 3]; 3]; 6] = [
    [[S3, 0.0, 0.0], [0.0, S3, 0.0], [0.0, 0.0, S3]],
    [[S2, 0.0, 0.0], [0.0, -S2, 0.0], [0.0; 3]],
    [[S6, 0.0, 0.0], [0.0, S6, 0.0], [0.0, 0.0, -2.0 * S6]],
    [[0.0, S2, 0.0], [S2, 0.0, 0.0], [0.0; 3]],
    [[0.0, 0.0, S2], [0.0; 3], [S2, 0.0, 0.0]],
    [[0.0; 3], [0.0, 0.0, S2], [0.0, S2, 0.0]],
];

/// The orthonormal basis `E_0, E_1, …` of symmetric `d × d` tensors (zero-padded to 3 × 3).
pub fn stress_basis(d: usize) -> &'static [[[f64; 3]; 3]] {
    match d {
        1 => &BASIS_1,
        2 => &BASIS_2,
        _ => &BASIS_3,
    }
}

/// Isotropic elastodynamics with density `ρ` and Lamé parameters `λ`, `μ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Elastodynamics {
    rho: f64,
    lambda: f64,
    mu: f64,
    cp: f64,
    cs: f64,
    /// `γ_0 = √((dλ + 2μ)/ρ)` for d = 1, 2, 3.
    gamma_trace: [f64; 3],
    /// `γ_k = √(2μ/ρ)`, `k ≥ 1`.
    gamma_dev: f64,
}

impl Elastodynamics {
    /// Elastodynamics with density `ρ > 0`, shear modulus `μ > 0` and first Lamé parameter `λ`
    /// with a positive bulk modulus `λ + 2μ/3 > 0` (so `C` is positive definite in every
    /// dimension).
    pub fn new(rho: f64, lambda: f64, mu: f64) -> Result<Self, ModelError> {
        let rho = positive("rho", rho)?;
        let mu = positive("mu", mu)?;
        let lambda = crate::error::finite("lambda", lambda)?;
        if 3.0 * lambda + 2.0 * mu <= 0.0 {
            return Err(ModelError::OutOfRange {
                name: "lambda".to_string(),
                value: lambda,
                reason: format!("the bulk modulus lambda + 2 mu / 3 must be positive (mu = {mu})"),
            });
        }
        Ok(Self {
            rho,
            lambda,
            mu,
            cp: ((lambda + 2.0 * mu) / rho).sqrt(),
            cs: (mu / rho).sqrt(),
            gamma_trace: [1.0, 2.0, 3.0].map(|d| ((d * lambda + 2.0 * mu) / rho).sqrt()),
            gamma_dev: (2.0 * mu / rho).sqrt(),
        })
    }

    /// The P-wave speed `c_p = √((λ + 2μ)/ρ)`.
    pub fn p_speed(&self) -> f64 {
        self.cp
    }

    /// The S-wave speed `c_s = √(μ/ρ)`.
    pub fn s_speed(&self) -> f64 {
        self.cs
    }

    /// `(ρ, λ, μ)`.
    pub fn parameters(&self) -> (f64, f64, f64) {
        (self.rho, self.lambda, self.mu)
    }

    /// `γ_k`: `√((dλ + 2μ)/ρ)` for `k = 0`, `√(2μ/ρ)` otherwise.
    #[inline]
    fn gamma(&self, d: usize, k: usize) -> f64 {
        if k == 0 {
            self.gamma_trace[d - 1]
        } else {
            self.gamma_dev
        }
    }

    /// The physical stress `σ = ρ Σ_k γ_k τ_k E_k` (3 × 3, zero-padded) of the scaled stress
    /// `τ` of a `d`-dimensional state.
    pub fn stress_from_state(&self, d: usize, tau: &[f64]) -> Result<[[f64; 3]; 3], ModelError> {
        let basis = checked_basis(d, tau.len())?;
        let mut s = [[0.0; 3]; 3];
        for (k, (e, &t)) in basis.iter().zip(tau).enumerate() {
            let f = self.rho * self.gamma(d, k) * t;
            for r in 0..3 {
                for c in 0..3 {
                    s[r][c] += f * e[r][c];
                }
            }
        }
        Ok(s)
    }

    /// The scaled stress `τ_k = ⟨E_k, σ⟩/(ρ γ_k)` of a physical stress tensor in `d` dimensions.
    pub fn state_from_stress(
        &self,
        d: usize,
        sigma: &[[f64; 3]; 3],
    ) -> Result<Vec<f64>, ModelError> {
        let basis = checked_basis(d, d * (d + 1) / 2)?;
        Ok(basis
            .iter()
            .enumerate()
            .map(|(k, e)| {
                let inner: f64 = (0..3)
                    .flat_map(|r| (0..3).map(move |c| (r, c)))
                    .map(|(r, c)| e[r][c] * sigma[r][c])
                    .sum();
                inner / (self.rho * self.gamma(d, k))
            })
            .collect())
    }

    /// The P plane wave (speed `+c_p`) with `k = 2π(1/L_1, …, 1/L_d)`.
    pub fn convergence_solution<V: Vector, const P: usize>(
        &self,
        lengths: V,
    ) -> Result<Waves<P>, ModelError>
    where
        Self: Model<V, P>,
    {
        convergence_wave(self, lengths)
    }

    /// `F^β` for `d = V::DIM`.
    fn flux<V: Vector, const P: usize>(&self, beta: usize) -> Mat<P> {
        let d = V::DIM;
        let mut m = [[0.0; P]; P];
        for (k, e) in stress_basis(d).iter().enumerate() {
            let g = self.gamma(d, k);
            for alpha in 0..d {
                let b = -g * e[alpha][beta];
                m[alpha][d + k] = b;
                m[d + k][alpha] = b;
            }
        }
        m
    }

    /// `E_k n` for every basis tensor.
    #[inline]
    fn basis_times<V: Vector, const NS: usize>(n: V) -> [[f64; 3]; NS] {
        let basis = stress_basis(V::DIM);
        std::array::from_fn(|k| {
            std::array::from_fn(|a| {
                if a < V::DIM {
                    (0..V::DIM).map(|b| basis[k][a][b] * n.get(b)).sum()
                } else {
                    0.0
                }
            })
        })
    }

    /// `M(n) u = −(B(n) τ, B(n)ᵀ v)`.
    #[inline]
    fn apply<V: Vector, const P: usize, const NS: usize>(&self, n: V, u: &State<P>) -> State<P> {
        let d = V::DIM;
        let en = Self::basis_times::<V, NS>(n);
        let mut out = [0.0; P];
        for k in 0..NS {
            let g = self.gamma(d, k);
            let tk = u[d + k];
            let mut env = 0.0;
            for a in 0..d {
                out[a] -= g * tk * en[k][a];
                env += en[k][a] * u[a];
            }
            out[d + k] = -g * env;
        }
        out
    }

    /// `|M(n)| u = ((B Bᵀ)^{1/2} v, Bᵀ (B Bᵀ)^{−1/2} B τ)` for a unit `n`.
    #[inline]
    fn apply_abs<V: Vector, const P: usize, const NS: usize>(
        &self,
        n: V,
        u: &State<P>,
    ) -> State<P> {
        let d = V::DIM;
        let en = Self::basis_times::<V, NS>(n);
        let mut out = [0.0; P];
        // Velocity block: c_s v + (c_p − c_s) n (n·v).
        let nv: f64 = (0..d).map(|a| n.get(a) * u[a]).sum();
        for a in 0..d {
            out[a] = self.cs * u[a] + (self.cp - self.cs) * n.get(a) * nv;
        }
        // Stress block: y = B τ, z = (B Bᵀ)^{−1/2} y, out_τ = Bᵀ z.
        let mut y = [0.0; 3];
        for k in 0..NS {
            let g = self.gamma(d, k) * u[d + k];
            for a in 0..d {
                y[a] += g * en[k][a];
            }
        }
        let ny: f64 = (0..d).map(|a| n.get(a) * y[a]).sum();
        let mut z = [0.0; 3];
        for a in 0..d {
            z[a] = (y[a] - n.get(a) * ny) / self.cs + n.get(a) * ny / self.cp;
        }
        for k in 0..NS {
            let g = self.gamma(d, k);
            out[d + k] = g * (0..d).map(|a| en[k][a] * z[a]).sum::<f64>();
        }
        out
    }
}

/// The basis of dimension `d` after checking `len` against its size.
impl Elastodynamics {
    /// Clamped `v̂ = −v`, `τ̂ = τ`; traction free `v̂ = v`, `τ̂ = τ − 2 Bᵀ(B Bᵀ)^{-1} B τ`: the
    /// traction `B(n) τ = σn/ρ` reflected (`σ̂n = −σn`) and the stresses without traction kept
    /// (`docs/theory.md` §12), with `(B Bᵀ)^{-1} = c_p^{-2} n nᵀ + c_s^{-2} (I − n nᵀ)`.
    fn ghost<V: Vector, const P: usize, const NS: usize>(
        &self,
        c: Condition,
        n: V,
        u: &State<P>,
    ) -> Option<State<P>> {
        let d = V::DIM;
        let mut g = *u;
        match c {
            Condition::Clamped => {
                for a in 0..d {
                    g[a] = -g[a];
                }
            }
            Condition::TractionFree => {
                let en = Self::basis_times::<V, NS>(n);
                // t = B τ, (B)_{αk} = γ_k (E_k n)_α.
                let mut t = [0.0; 3];
                for k in 0..NS {
                    let gk = self.gamma(d, k) * u[d + k];
                    for a in 0..d {
                        t[a] += en[k][a] * gk;
                    }
                }
                // y = (B Bᵀ)^{-1} t.
                let tn: f64 = (0..d).map(|a| t[a] * n.get(a)).sum();
                let (ip, is) = (1.0 / (self.cp * self.cp), 1.0 / (self.cs * self.cs));
                let y: [f64; 3] = std::array::from_fn(|a| {
                    if a < d {
                        is * t[a] + (ip - is) * tn * n.get(a)
                    } else {
                        0.0
                    }
                });
                for k in 0..NS {
                    let bty: f64 = (0..d).map(|a| en[k][a] * y[a]).sum();
                    g[d + k] -= 2.0 * self.gamma(d, k) * bty;
                }
            }
            _ => return None,
        }
        Some(g)
    }
}

fn checked_basis(d: usize, len: usize) -> Result<&'static [[[f64; 3]; 3]], ModelError> {
    if !(1..=3).contains(&d) {
        return Err(ModelError::OutOfRange {
            name: "dimension".to_string(),
            value: d as f64,
            reason: "must be 1, 2 or 3".to_string(),
        });
    }
    let basis = stress_basis(d);
    if basis.len() != len {
        return Err(ModelError::WrongSize {
            what: "scaled stress".to_string(),
            expected: basis.len(),
            got: len,
        });
    }
    Ok(basis)
}

macro_rules! impl_elastodynamics {
    ($v:ty, $p:literal, $ns:literal, $names:expr) => {
        impl Model<$v, $p> for Elastodynamics {
            fn name(&self) -> &'static str {
                "elastodynamics"
            }

            fn ghost_state(&self, c: Condition, n: $v, u: &State<$p>) -> Option<State<$p>> {
                self.ghost::<$v, $p, $ns>(c, n, u)
            }

            fn variables(&self) -> Vec<Variable> {
                let mut groups = vec![("velocity", <$v as Vector>::DIM, VariableKind::Vector)];
                groups.extend($names.iter().map(|&s| (s, 1, VariableKind::Scalar)));
                crate::models::variables(&groups)
            }

            fn flux_matrix(&self, axis: usize, _x: $v, _t: f64) -> Mat<$p> {
                self.flux::<$v, $p>(axis)
            }

            /// `M(n) u = −(B(n) τ, B(n)ᵀ v)`.
            #[inline]
            fn normal_flux(&self, _x: $v, _t: f64, n: $v, u: &State<$p>) -> State<$p> {
                self.apply::<$v, $p, $ns>(n, u)
            }

            /// `|M(n)| u = ((B Bᵀ)^{1/2} v, Bᵀ (B Bᵀ)^{−1/2} B τ)` for a unit `n`.
            #[inline]
            fn normal_flux_abs(&self, _x: $v, _t: f64, n: $v, u: &State<$p>) -> State<$p> {
                self.apply_abs::<$v, $p, $ns>(n, u)
            }

            /// `ρ(M(n)) = c_p |n|`.
            #[inline]
            fn max_speed(&self, _x: $v, _t: f64, n: $v) -> f64 {
                self.cp * n.norm()
            }
        }
    };
}

impl_elastodynamics!(f64, 2, 1, ["stress"]);
impl_elastodynamics!(DVec2, 5, 3, ["stress_trace", "stress_diff", "stress_xy"]);
impl_elastodynamics!(
    DVec3,
    9,
    6,
    [
        "stress_trace",
        "stress_xx_yy",
        "stress_zz",
        "stress_xy",
        "stress_xz",
        "stress_yz"
    ]
);
