//! Maxwell's equations in the scaled variables `u = (e, h) = (√ε E, √μ H)`, `c = 1/√(εμ)`:
//!
//! `∂t e − c curl h = 0`,  `∂t h + c curl e = 0`   (Lanson & Vila 2005, eq. (1); docs/theory.md §9),
//!
//! i.e. `F^α = c [[0, −C^α], [C^α, 0]]` with `(C^α)_{βγ} = ε_{βαγ}` (Levi-Civita), so that
//! `C(n) w = n × w`. For a unit `n`: `M(n)(e, h) = c (−n × h, n × e)`, `M(n)² = c² diag(Π, Π)`
//! with `Π = I − n nᵀ`, hence eigenvalues `±c` (twice each) and `0` (twice: the longitudinal
//! fields), and `|M(n)| (e, h) = c (Π e, Π h)`.
//!
//! - [`Maxwell`]: 3D, `p = 6`, unknowns `(e_x, e_y, e_z, h_x, h_y, h_z)`;
//! - [`MaxwellTe`]: 2D transverse electric, `p = 3`, unknowns `(e_x, e_y, h_z)`;
//! - [`MaxwellTm`]: 2D transverse magnetic, `p = 3`, unknowns `(h_x, h_y, e_z)`.
//!
//! The 2D reductions are the 3D system for fields independent of `z` restricted to the
//! invariant subspaces; their flux matrices are the corresponding sub-blocks of the 3D ones.
//! `MaxwellTe` is acoustics under `(q, v_x, v_y) = (h_z, e_y, −e_x)` (docs/theory.md §9).

use crate::Condition;
use crate::boundary::reflect_normal;
use crate::catalogue::{ModelInfo, WAVES, scalar};
use crate::error::{ModelError, positive};
use crate::exact::{Waves, convergence_wave};
use crate::models::variables;
use crate::parameters::Parameters;
use crate::registry::{Builder, no_dimension};
use crate::{Mat, Model, State, Variable, VariableKind};
use glam::{DVec2, DVec3};

/// `maxwell` in the model registry.
pub const INFO: ModelInfo = ModelInfo {
    name: "maxwell",
    pde: "∂t e − c curl h = 0, ∂t h + c curl e = 0, (e, h) = (√ε E, √μ H), c = 1/√(εμ)",
    dimensions: &[3],
    unknowns: "e (E, 3 components), h (H, 3 components)",
    parameters: MATERIAL,
    exact_solutions: WAVES,
    conditions: &[Condition::Pec, Condition::Pmc],
};

/// `maxwell-te` in the model registry.
pub const TE_INFO: ModelInfo = ModelInfo {
    name: "maxwell-te",
    pde: "2D transverse electric Maxwell, fields independent of z",
    dimensions: &[2],
    unknowns: "e_x, e_y (E), h_z (Hz)",
    parameters: MATERIAL,
    exact_solutions: WAVES,
    conditions: &[Condition::Pec, Condition::Pmc],
};

/// `maxwell-tm` in the model registry.
pub const TM_INFO: ModelInfo = ModelInfo {
    name: "maxwell-tm",
    pde: "2D transverse magnetic Maxwell, fields independent of z",
    dimensions: &[2],
    unknowns: "h_x, h_y (H), e_z (Ez)",
    parameters: MATERIAL,
    exact_solutions: WAVES,
    conditions: &[Condition::Pec, Condition::Pmc],
};

/// The parameters of the three Maxwell models.
const MATERIAL: &[crate::catalogue::ParameterInfo] = &[
    scalar("epsilon", 1.0, "permittivity ε (> 0)"),
    scalar("mu", 1.0, "permeability μ (> 0)"),
];

/// [`Maxwell`] from its parameters (3D).
pub fn build<B: Builder>(p: &Parameters<'_>, b: B) -> Result<B::Output, ModelError> {
    match b.dimension() {
        3 => Ok(b.model::<DVec3, _, 6>(Maxwell::new(p.scalar("epsilon")?, p.scalar("mu")?)?, None)),
        d => Err(no_dimension(&INFO, d)),
    }
}

/// [`MaxwellTe`] from its parameters (2D).
pub fn build_te<B: Builder>(p: &Parameters<'_>, b: B) -> Result<B::Output, ModelError> {
    match b.dimension() {
        2 => Ok(
            b.model::<DVec2, _, 3>(MaxwellTe::new(p.scalar("epsilon")?, p.scalar("mu")?)?, None)
        ),
        d => Err(no_dimension(&TE_INFO, d)),
    }
}

/// [`MaxwellTm`] from its parameters (2D).
pub fn build_tm<B: Builder>(p: &Parameters<'_>, b: B) -> Result<B::Output, ModelError> {
    match b.dimension() {
        2 => Ok(
            b.model::<DVec2, _, 3>(MaxwellTm::new(p.scalar("epsilon")?, p.scalar("mu")?)?, None)
        ),
        d => Err(no_dimension(&TM_INFO, d)),
    }
}

/// The Levi-Civita symbol `ε_{ijk}`.
#[inline]
fn levi_civita(i: usize, j: usize, k: usize) -> f64 {
    match (i, j, k) {
        (0, 1, 2) | (1, 2, 0) | (2, 0, 1) => 1.0,
        (0, 2, 1) | (2, 1, 0) | (1, 0, 2) => -1.0,
        _ => 0.0,
    }
}

/// Entry `(r, c)` of the 3D `F^α = c [[0, −C^α], [C^α, 0]]`, indices in `(e, h)` order `0..6`.
#[inline]
fn maxwell_entry(speed: f64, axis: usize, r: usize, c: usize) -> f64 {
    match (r < 3, c < 3) {
        (true, false) => -speed * levi_civita(r, axis, c - 3),
        (false, true) => speed * levi_civita(r - 3, axis, c),
        _ => 0.0,
    }
}

/// The 3D flux matrix restricted to the components `idx` of `(e, h)`.
fn sub_flux<const P: usize>(speed: f64, axis: usize, idx: [usize; P]) -> Mat<P> {
    std::array::from_fn(|r| std::array::from_fn(|c| maxwell_entry(speed, axis, idx[r], idx[c])))
}

/// `c = 1/√(εμ)` after checking `ε, μ > 0`.
fn light_speed(epsilon: f64, mu: f64) -> Result<f64, ModelError> {
    Ok(1.0 / (positive("epsilon", epsilon)? * positive("mu", mu)?).sqrt())
}

/// Components of the TE state `(e_x, e_y, h_z)` in the 3D ordering.
const TE: [usize; 3] = [0, 1, 5];
/// Components of the TM state `(h_x, h_y, e_z)` in the 3D ordering.
const TM: [usize; 3] = [3, 4, 2];

macro_rules! maxwell_common {
    ($t:ident) => {
        impl $t {
            /// Maxwell with permittivity `ε > 0` and permeability `μ > 0`, `c = 1/√(εμ)`.
            pub fn new(epsilon: f64, mu: f64) -> Result<Self, ModelError> {
                Ok(Self {
                    epsilon,
                    mu,
                    c: light_speed(epsilon, mu)?,
                })
            }

            /// The speed of light `c = 1/√(εμ)`.
            pub fn speed(&self) -> f64 {
                self.c
            }

            /// The permittivity `ε`.
            pub fn epsilon(&self) -> f64 {
                self.epsilon
            }

            /// The permeability `μ`.
            pub fn mu(&self) -> f64 {
                self.mu
            }
        }
    };
}

/// 3D Maxwell, `p = 6`, state `(√ε E, √μ H)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Maxwell {
    epsilon: f64,
    mu: f64,
    c: f64,
}
maxwell_common!(Maxwell);

impl Maxwell {
    /// The state `(√ε E, √μ H)` of physical fields `E`, `H`.
    pub fn state_from_fields(&self, e: DVec3, h: DVec3) -> State<6> {
        let (se, sm) = (self.epsilon.sqrt(), self.mu.sqrt());
        [se * e.x, se * e.y, se * e.z, sm * h.x, sm * h.y, sm * h.z]
    }

    /// A plane wave of speed `+c` with `k = 2π(1/L_1, 1/L_2, 1/L_3)`.
    pub fn convergence_solution(&self, lengths: DVec3) -> Result<Waves<6>, ModelError> {
        convergence_wave(self, lengths)
    }
}

impl Model<DVec3, 6> for Maxwell {
    fn name(&self) -> &'static str {
        "maxwell"
    }

    /// PEC `Ê = −E + 2(E·n)n`, `Ĥ = H − 2(H·n)n`; PMC the dual.
    fn ghost_state(&self, c: Condition, n: DVec3, u: &State<6>) -> Option<State<6>> {
        let n = n.to_array();
        let mut g = *u;
        let (flip, reflect) = match c {
            Condition::Pec => (0, 3),
            Condition::Pmc => (3, 0),
            _ => return None,
        };
        // The field whose tangential part vanishes: −u + 2(u·n)n = −(u − 2(u·n)n).
        reflect_normal(&mut g, flip, &n);
        for k in flip..flip + 3 {
            g[k] = -g[k];
        }
        reflect_normal(&mut g, reflect, &n);
        Some(g)
    }

    fn variables(&self) -> Vec<Variable> {
        variables(&[
            ("E", 3, VariableKind::Vector3),
            ("H", 3, VariableKind::Vector3),
        ])
    }

    fn flux_matrix(&self, axis: usize, _x: DVec3, _t: f64) -> Mat<6> {
        sub_flux(self.c, axis, [0, 1, 2, 3, 4, 5])
    }

    /// `M(n)(e, h) = c (−n × h, n × e)`.
    #[inline]
    fn normal_flux(&self, _x: DVec3, _t: f64, n: DVec3, u: &State<6>) -> State<6> {
        let e = DVec3::new(u[0], u[1], u[2]);
        let h = DVec3::new(u[3], u[4], u[5]);
        let a = -self.c * n.cross(h);
        let b = self.c * n.cross(e);
        [a.x, a.y, a.z, b.x, b.y, b.z]
    }

    /// `|M(n)|(e, h) = c (e − n (n·e), h − n (n·h))` for a unit `n`.
    #[inline]
    fn normal_flux_abs(&self, _x: DVec3, _t: f64, n: DVec3, u: &State<6>) -> State<6> {
        let e = DVec3::new(u[0], u[1], u[2]);
        let h = DVec3::new(u[3], u[4], u[5]);
        let a = self.c * (e - n * n.dot(e));
        let b = self.c * (h - n * n.dot(h));
        [a.x, a.y, a.z, b.x, b.y, b.z]
    }

    /// `ρ(M(n)) = c |n|`.
    #[inline]
    fn max_speed(&self, _x: DVec3, _t: f64, n: DVec3) -> f64 {
        self.c * n.length()
    }
}

/// 2D transverse-electric Maxwell, `p = 3`, state `(√ε E_x, √ε E_y, √μ H_z)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaxwellTe {
    epsilon: f64,
    mu: f64,
    c: f64,
}
maxwell_common!(MaxwellTe);

impl MaxwellTe {
    /// A plane wave of speed `+c` with `k = 2π(1/L_1, 1/L_2)`.
    pub fn convergence_solution(&self, lengths: DVec2) -> Result<Waves<3>, ModelError> {
        convergence_wave(self, lengths)
    }
}

impl Model<DVec2, 3> for MaxwellTe {
    fn name(&self) -> &'static str {
        "maxwell-te"
    }

    /// On `(E_x, E_y, H_z)`: PEC `Ê = −E + 2(E·n)n`, `Ĥ_z = H_z`; PMC `Ê = E − 2(E·n)n`,
    /// `Ĥ_z = −H_z`.
    fn ghost_state(&self, c: Condition, n: DVec2, u: &State<3>) -> Option<State<3>> {
        let mut g = *u;
        reflect_normal(&mut g, 0, &n.to_array());
        match c {
            Condition::Pec => {
                g[0] = -g[0];
                g[1] = -g[1];
            }
            Condition::Pmc => g[2] = -g[2],
            _ => return None,
        }
        Some(g)
    }

    fn variables(&self) -> Vec<Variable> {
        variables(&[
            ("E", 2, VariableKind::Vector),
            ("Hz", 1, VariableKind::Scalar),
        ])
    }

    fn flux_matrix(&self, axis: usize, _x: DVec2, _t: f64) -> Mat<3> {
        sub_flux(self.c, axis, TE)
    }

    /// `M(n)(e_x, e_y, h_z) = c (−n_y h_z, n_x h_z, n_x e_y − n_y e_x)`.
    #[inline]
    fn normal_flux(&self, _x: DVec2, _t: f64, n: DVec2, u: &State<3>) -> State<3> {
        let c = self.c;
        [
            -c * n.y * u[2],
            c * n.x * u[2],
            c * (n.x * u[1] - n.y * u[0]),
        ]
    }

    /// `|M(n)|(e, h_z) = c (e − n (n·e), h_z)` for a unit `n`.
    #[inline]
    fn normal_flux_abs(&self, _x: DVec2, _t: f64, n: DVec2, u: &State<3>) -> State<3> {
        let c = self.c;
        let ne = n.x * u[0] + n.y * u[1];
        [c * (u[0] - n.x * ne), c * (u[1] - n.y * ne), c * u[2]]
    }

    /// `ρ(M(n)) = c |n|`.
    #[inline]
    fn max_speed(&self, _x: DVec2, _t: f64, n: DVec2) -> f64 {
        self.c * n.length()
    }
}

/// 2D transverse-magnetic Maxwell, `p = 3`, state `(√μ H_x, √μ H_y, √ε E_z)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaxwellTm {
    epsilon: f64,
    mu: f64,
    c: f64,
}
maxwell_common!(MaxwellTm);

impl MaxwellTm {
    /// A plane wave of speed `+c` with `k = 2π(1/L_1, 1/L_2)`.
    pub fn convergence_solution(&self, lengths: DVec2) -> Result<Waves<3>, ModelError> {
        convergence_wave(self, lengths)
    }
}

impl Model<DVec2, 3> for MaxwellTm {
    fn name(&self) -> &'static str {
        "maxwell-tm"
    }

    /// On `(H_x, H_y, E_z)`: PEC `Ê_z = −E_z`, `Ĥ = H − 2(H·n)n`; PMC `Ê_z = E_z`,
    /// `Ĥ = −H + 2(H·n)n`.
    fn ghost_state(&self, c: Condition, n: DVec2, u: &State<3>) -> Option<State<3>> {
        let mut g = *u;
        reflect_normal(&mut g, 0, &n.to_array());
        match c {
            Condition::Pec => g[2] = -g[2],
            Condition::Pmc => {
                g[0] = -g[0];
                g[1] = -g[1];
            }
            _ => return None,
        }
        Some(g)
    }

    fn variables(&self) -> Vec<Variable> {
        variables(&[
            ("H", 2, VariableKind::Vector),
            ("Ez", 1, VariableKind::Scalar),
        ])
    }

    fn flux_matrix(&self, axis: usize, _x: DVec2, _t: f64) -> Mat<3> {
        sub_flux(self.c, axis, TM)
    }

    /// `M(n)(h_x, h_y, e_z) = c (n_y e_z, −n_x e_z, n_y h_x − n_x h_y)`.
    #[inline]
    fn normal_flux(&self, _x: DVec2, _t: f64, n: DVec2, u: &State<3>) -> State<3> {
        let c = self.c;
        [
            c * n.y * u[2],
            -c * n.x * u[2],
            c * (n.y * u[0] - n.x * u[1]),
        ]
    }

    /// `|M(n)|(h, e_z) = c (h − n (n·h), e_z)` for a unit `n`.
    #[inline]
    fn normal_flux_abs(&self, _x: DVec2, _t: f64, n: DVec2, u: &State<3>) -> State<3> {
        let c = self.c;
        let nh = n.x * u[0] + n.y * u[1];
        [c * (u[0] - n.x * nh), c * (u[1] - n.y * nh), c * u[2]]
    }

    /// `ρ(M(n)) = c |n|`.
    #[inline]
    fn max_speed(&self, _x: DVec2, _t: f64, n: DVec2) -> f64 {
        self.c * n.length()
    }
}
