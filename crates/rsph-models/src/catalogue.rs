//! The list of built-in models for the command line: names, dimensions, parameters with defaults
//! and meaning, and exact-solution families. Plain data, no I/O.

use std::f64::consts::TAU;

/// The default of a model parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParameterDefault {
    /// A number.
    Scalar(f64),
    /// A vector of R^d: the first `d` entries are used.
    Vector(&'static [f64]),
    /// One of a list of keywords.
    Choice {
        /// The default keyword.
        default: &'static str,
        /// Every accepted keyword.
        options: &'static [&'static str],
    },
    /// No default: the user must give it.
    Required,
    /// Optional with no default value: absent means the feature is off.
    Optional,
}

/// One parameter of a model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParameterInfo {
    /// Name on the command line.
    pub name: &'static str,
    /// Default value.
    pub default: ParameterDefault,
    /// Meaning and admissible range.
    pub meaning: &'static str,
}

/// A family of exact solutions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExactFamily {
    /// Name on the command line.
    pub name: &'static str,
    /// What it is.
    pub description: &'static str,
}

/// One built-in model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelInfo {
    /// Name on the command line (and [`crate::Model::name`]).
    pub name: &'static str,
    /// The PDE in one line.
    pub pde: &'static str,
    /// The space dimensions in which the model exists.
    pub dimensions: &'static [usize],
    /// The unknowns, in state order.
    pub unknowns: &'static str,
    /// The parameters.
    pub parameters: &'static [ParameterInfo],
    /// The exact-solution families.
    pub exact_solutions: &'static [ExactFamily],
}

const PLANE_WAVE: ExactFamily = ExactFamily {
    name: "plane-wave",
    description: "r sin(k·x − λ|k|t + φ) for an eigenpair (λ, r) of M(k̂), k = 2π(m_1/L_1, …); \
                  superpositions are exact too",
};
const GAUSSIAN: ExactFamily = ExactFamily {
    name: "gaussian-pulse",
    description: "r exp(−(k̂·x − λt − s0)²/(2w²)), periodised along k̂ (1D pulse; planar in 2D/3D)",
};
const MANUFACTURED: ExactFamily = ExactFamily {
    name: "manufactured",
    description: "a chosen trigonometric field u*, the source S = ∂t u* + Σ ∂α(F̃^α u*) + B0 u* \
                  computed by automatic differentiation",
};
const WAVES: &[ExactFamily] = &[PLANE_WAVE, GAUSSIAN];

const fn scalar(name: &'static str, value: f64, meaning: &'static str) -> ParameterInfo {
    ParameterInfo {
        name,
        default: ParameterDefault::Scalar(value),
        meaning,
    }
}

const fn vector(name: &'static str, value: &'static [f64], meaning: &'static str) -> ParameterInfo {
    ParameterInfo {
        name,
        default: ParameterDefault::Vector(value),
        meaning,
    }
}

static CATALOGUE: [ModelInfo; 11] = [
    ModelInfo {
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
    },
    ModelInfo {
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
    },
    ModelInfo {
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
            ParameterInfo {
                name: "frame",
                default: ParameterDefault::Choice {
                    default: "moving",
                    options: &["moving", "eulerian"],
                },
                meaning: "moving: particles follow a, div a ≠ 0; eulerian: particles fixed, \
                          F̃ = c",
            },
        ],
        exact_solutions: &[ExactFamily {
            name: "manufactured",
            description: "u* = sin(k·x − (c·k)t/2), k = 2π(1/L_1, …), with the source \
                          S = ∂t u* + c·∇u* computed by automatic differentiation",
        }],
    },
    ModelInfo {
        name: "acoustics",
        pde: "∂t q + c0 div v = 0, ∂t v + c0 ∇q = 0, q = p/(ρ0 c0)",
        dimensions: &[1, 2, 3],
        unknowns: "q (pressure), v (velocity)",
        parameters: &[scalar("c0", 1.0, "sound speed (> 0)")],
        exact_solutions: WAVES,
    },
    ModelInfo {
        name: "maxwell",
        pde: "∂t e − c curl h = 0, ∂t h + c curl e = 0, (e, h) = (√ε E, √μ H), c = 1/√(εμ)",
        dimensions: &[3],
        unknowns: "e (E, 3 components), h (H, 3 components)",
        parameters: &[
            scalar("epsilon", 1.0, "permittivity ε (> 0)"),
            scalar("mu", 1.0, "permeability μ (> 0)"),
        ],
        exact_solutions: WAVES,
    },
    ModelInfo {
        name: "maxwell-te",
        pde: "2D transverse electric Maxwell, fields independent of z",
        dimensions: &[2],
        unknowns: "e_x, e_y (E), h_z (Hz)",
        parameters: &[
            scalar("epsilon", 1.0, "permittivity ε (> 0)"),
            scalar("mu", 1.0, "permeability μ (> 0)"),
        ],
        exact_solutions: WAVES,
    },
    ModelInfo {
        name: "maxwell-tm",
        pde: "2D transverse magnetic Maxwell, fields independent of z",
        dimensions: &[2],
        unknowns: "h_x, h_y (H), e_z (Ez)",
        parameters: &[
            scalar("epsilon", 1.0, "permittivity ε (> 0)"),
            scalar("mu", 1.0, "permeability μ (> 0)"),
        ],
        exact_solutions: WAVES,
    },
    ModelInfo {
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
    },
    ModelInfo {
        name: "linearized-euler",
        pde: "∂t q + U0·∇q + c0 div v = 0, ∂t v + (U0·∇)v + c0 ∇q = 0",
        dimensions: &[1, 2, 3],
        unknowns: "q (pressure), v (velocity)",
        parameters: &[
            scalar("c0", 1.0, "sound speed (> 0)"),
            vector("flow", &[0.5, 0.25, 0.125], "background flow U0 (finite)"),
            ParameterInfo {
                name: "frame",
                default: ParameterDefault::Choice {
                    default: "eulerian",
                    options: &["eulerian", "lagrangian"],
                },
                meaning: "eulerian: F̃ = U0 I + acoustics; lagrangian: acoustics with particles \
                          moving with a = U0",
            },
        ],
        exact_solutions: WAVES,
    },
    ModelInfo {
        name: "general",
        pde: "A0 ∂t u + Σα ∂α(F^α u) = 0, evolved as w = A0^{1/2} u with F̃ = A0^{-1/2} F A0^{-1/2}",
        dimensions: &[1, 2, 3],
        unknowns: "u0, u1, … (p given by the matrices)",
        parameters: &[
            ParameterInfo {
                name: "flux",
                default: ParameterDefault::Required,
                meaning: "d symmetric p × p matrices F^α",
            },
            ParameterInfo {
                name: "symmetriser",
                default: ParameterDefault::Optional,
                meaning: "symmetriser A0, a symmetric positive definite p × p matrix (absent: \
                          A0 = I)",
            },
        ],
        exact_solutions: WAVES,
    },
    ModelInfo {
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
            ParameterInfo {
                name: "damping",
                default: ParameterDefault::Choice {
                    default: "all",
                    options: &["none", "all", "velocity"],
                },
                meaning: "B0 = 0, σ I, or σ diag(0, I_d)",
            },
        ],
        exact_solutions: &[MANUFACTURED],
    },
];

/// Every built-in model.
pub fn catalogue() -> &'static [ModelInfo] {
    &CATALOGUE
}

/// The built-in model called `name`, if any.
pub fn find_model(name: &str) -> Option<&'static ModelInfo> {
    CATALOGUE.iter().find(|m| m.name == name)
}
