//! Errors raised by the checked model constructors.

use crate::Mat;

/// Why a model, a symmetriser or an exact solution could not be built.
///
/// Every variant names the offending parameter or matrix entry so that a command-line user can
/// fix the input.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter is NaN or infinite.
    #[error("parameter `{name}` must be finite, got {value}")]
    NonFinite {
        /// Parameter name.
        name: String,
        /// Offending value.
        value: f64,
    },
    /// A parameter that must be `> 0` is not.
    #[error("parameter `{name}` must be positive, got {value}")]
    NonPositive {
        /// Parameter name.
        name: String,
        /// Offending value.
        value: f64,
    },
    /// A parameter lies outside its admissible range.
    #[error("parameter `{name}` = {value} is out of range: {reason}")]
    OutOfRange {
        /// Parameter name.
        name: String,
        /// Offending value.
        value: f64,
        /// The admissible range, in words.
        reason: String,
    },
    /// A matrix that must be symmetric is not.
    #[error(
        "matrix {matrix} is not symmetric: entry ({row}, {col}) = {upper} but ({col}, {row}) = {lower}"
    )]
    NonSymmetric {
        /// Which matrix (`F̃^1`, `A0`, …).
        matrix: String,
        /// Row of the offending entry.
        row: usize,
        /// Column of the offending entry.
        col: usize,
        /// `m[row][col]`.
        upper: f64,
        /// `m[col][row]`.
        lower: f64,
    },
    /// A symmetric matrix that must be positive definite is not.
    #[error(
        "matrix {matrix} is not positive definite: its smallest eigenvalue is {min_eigenvalue} \
         (largest {max_eigenvalue})"
    )]
    NotPositiveDefinite {
        /// Which matrix.
        matrix: String,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
        /// Its largest eigenvalue.
        max_eigenvalue: f64,
    },
    /// An input has the wrong number of entries.
    #[error("{what} has {got} entries, expected {expected}")]
    WrongSize {
        /// What was being read (`F̃^2 row 0`, `list of flux matrices`, …).
        what: String,
        /// Expected count.
        expected: usize,
        /// Actual count.
        got: usize,
    },
    /// The requested operation needs a property the model lacks.
    #[error("{0}")]
    Unsupported(String),
    /// No built-in model has this name.
    #[error("unknown model '{name}' (known: {})", known.join(", "))]
    UnknownModel {
        /// The name asked for.
        name: String,
        /// The built-in models.
        known: Vec<&'static str>,
    },
    /// The model exists, but not in this space dimension.
    #[error("model '{model}' exists in {dimensions:?}D, not in {dimension}D")]
    Dimension {
        /// The model.
        model: String,
        /// Where it exists.
        dimensions: &'static [usize],
        /// The dimension asked for.
        dimension: usize,
    },
    /// A parameter the model does not have.
    #[error("model '{model}' has no parameter `{name}` (known: {})", known.join(", "))]
    UnknownParameter {
        /// The model.
        model: String,
        /// The parameter given.
        name: String,
        /// The model's parameters.
        known: Vec<&'static str>,
    },
    /// A parameter value of the wrong kind, or a required parameter missing.
    #[error("parameter `{name}`: {message}")]
    Parameter {
        /// The parameter.
        name: String,
        /// What is wrong.
        message: String,
    },
}

impl ModelError {
    /// The parameter at fault, when the error is about one (`velocity[1]` for an entry of a
    /// vector): what a configuration layer names as the key.
    pub fn parameter(&self) -> Option<&str> {
        match self {
            Self::NonFinite { name, .. }
            | Self::NonPositive { name, .. }
            | Self::OutOfRange { name, .. }
            | Self::UnknownParameter { name, .. }
            | Self::Parameter { name, .. } => Some(name),
            _ => None,
        }
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(name: &str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ModelError::NonFinite {
            name: name.to_string(),
            value,
        })
    }
}

/// Checks that `value` is finite and `> 0`.
pub(crate) fn positive(name: &str, value: f64) -> Result<f64, ModelError> {
    finite(name, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(ModelError::NonPositive {
            name: name.to_string(),
            value,
        })
    }
}

/// Checks that `value` is finite and `≥ 0`.
pub(crate) fn non_negative(name: &str, value: f64) -> Result<f64, ModelError> {
    finite(name, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(ModelError::OutOfRange {
            name: name.to_string(),
            value,
            reason: "must be non-negative".to_string(),
        })
    }
}

/// Checks that every entry of a vector parameter is finite (entries named `name[α]`).
pub(crate) fn finite_components(name: &str, values: &[f64]) -> Result<(), ModelError> {
    for (a, &v) in values.iter().enumerate() {
        finite(&format!("{name}[{a}]"), v)?;
    }
    Ok(())
}

/// Relative tolerance of the symmetry test: `|m_rc − m_cr| ≤ SYMMETRY_TOL · max_ij |m_ij|`.
///
/// Matrices typed by hand are exactly symmetric; matrices computed elsewhere (products, inverses)
/// carry round-off of a few ulps, which this tolerance accepts. Accepted matrices are then
/// symmetrised exactly by averaging, so `M(n)` is always exactly symmetric.
pub const SYMMETRY_TOL: f64 = 1e-12;

/// Checks that `m` is finite and symmetric, and returns its exact symmetric part `(m + mᵀ)/2`.
pub fn check_symmetric<const P: usize>(matrix: &str, m: &Mat<P>) -> Result<Mat<P>, ModelError> {
    let mut scale = 0.0_f64;
    for (r, row) in m.iter().enumerate() {
        for (c, &v) in row.iter().enumerate() {
            finite(&format!("{matrix}[{r}][{c}]"), v)?;
            scale = scale.max(v.abs());
        }
    }
    for r in 0..P {
        for c in r + 1..P {
            if (m[r][c] - m[c][r]).abs() > SYMMETRY_TOL * scale {
                return Err(ModelError::NonSymmetric {
                    matrix: matrix.to_string(),
                    row: r,
                    col: c,
                    upper: m[r][c],
                    lower: m[c][r],
                });
            }
        }
    }
    Ok(std::array::from_fn(|r| {
        std::array::from_fn(|c| 0.5 * (m[r][c] + m[c][r]))
    }))
}
