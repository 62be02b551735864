//! How a model describes itself for the command line and for configurations: its name, the
//! dimensions it exists in, its parameters with defaults and meaning, and its exact-solution
//! families. Plain data, no I/O; every model file holds its own description, and
//! [`crate::registry`] lists them all.

use crate::boundary::Condition;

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
    /// The model's own boundary conditions (reflections, outflow), besides the characteristic
    /// and absorbing conditions every model has (`docs/theory.md` §12).
    pub conditions: &'static [Condition],
}

pub(crate) const PLANE_WAVE: ExactFamily = ExactFamily {
    name: "plane-wave",
    description: "r sin(k·x − λ|k|t + φ) for an eigenpair (λ, r) of M(k̂), k = 2π(m_1/L_1, …); \
                  superpositions are exact too",
};
pub(crate) const GAUSSIAN: ExactFamily = ExactFamily {
    name: "gaussian-pulse",
    description: "r exp(−(k̂·x − λt − s0)²/(2w²)), periodised along k̂ (1D pulse; planar in 2D/3D)",
};
pub(crate) const MANUFACTURED: ExactFamily = ExactFamily {
    name: "manufactured",
    description: "a chosen trigonometric field u*, the source S = ∂t u* + Σ ∂α(F̃^α u*) + B0 u* \
                  computed by automatic differentiation",
};
pub(crate) const WAVES: &[ExactFamily] = &[PLANE_WAVE, GAUSSIAN];

pub(crate) const fn scalar(name: &'static str, value: f64, meaning: &'static str) -> ParameterInfo {
    ParameterInfo {
        name,
        default: ParameterDefault::Scalar(value),
        meaning,
    }
}

pub(crate) const fn vector(
    name: &'static str,
    value: &'static [f64],
    meaning: &'static str,
) -> ParameterInfo {
    ParameterInfo {
        name,
        default: ParameterDefault::Vector(value),
        meaning,
    }
}

/// A keyword parameter with its accepted values, the first being the default.
pub(crate) const fn choice(
    name: &'static str,
    default: &'static str,
    options: &'static [&'static str],
    meaning: &'static str,
) -> ParameterInfo {
    ParameterInfo {
        name,
        default: ParameterDefault::Choice { default, options },
        meaning,
    }
}

impl ModelInfo {
    /// Every boundary condition the model accepts: the universal ones (characteristic,
    /// absorbing) and its own, in the order of [`Condition::ALL`].
    pub fn boundary_conditions(&self) -> Vec<Condition> {
        Condition::ALL
            .into_iter()
            .filter(|c| c.is_universal() || self.conditions.contains(c))
            .collect()
    }

    /// Whether `family` is one of the model's exact-solution families.
    pub fn has_solution(&self, family: &str) -> bool {
        self.exact_solutions.iter().any(|e| e.name == family)
    }
}
