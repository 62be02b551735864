//! The parameters of a built-in model as a configuration gives them (the `[model]` table of an
//! rsph run), read against the model's description in the [`crate::catalogue`]: a parameter the
//! model does not have is an error, an absent one takes the described default.

use crate::ModelError;
use crate::catalogue::{ModelInfo, ParameterDefault};
use rsph_geometry::Vector;
use std::collections::BTreeMap;
use std::fmt;

/// One parameter value: a number, a keyword, or a list of values (vectors, matrices, lists of
/// matrices). With the `serde` feature it reads from any self-describing format (TOML integers
/// are numbers too) and writes back the same.
#[derive(Clone, Debug, PartialEq)]
pub enum ParameterValue {
    /// A number.
    Number(f64),
    /// A keyword, e.g. `"lagrangian"`.
    Text(String),
    /// A list: `[1.0, 0.5]`, `[[1, 0], [0, 1]]`, ….
    List(Vec<ParameterValue>),
}

impl fmt::Display for ParameterValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Number(x) => write!(f, "{x}"),
            Self::Text(s) => write!(f, "\"{s}\""),
            Self::List(l) => {
                f.write_str("[")?;
                for (k, v) in l.iter().enumerate() {
                    if k > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{v}")?;
                }
                f.write_str("]")
            }
        }
    }
}

impl ParameterValue {
    fn numbers(&self) -> Option<Vec<f64>> {
        match self {
            Self::List(l) => l
                .iter()
                .map(|v| match v {
                    Self::Number(x) => Some(*x),
                    _ => None,
                })
                .collect(),
            _ => None,
        }
    }

    fn rows(&self) -> Option<Vec<Vec<f64>>> {
        match self {
            Self::List(l) => l.iter().map(Self::numbers).collect(),
            _ => None,
        }
    }
}

#[cfg(feature = "serde")]
mod serde_impl {
    use super::ParameterValue;
    use serde::de::{self, SeqAccess, Visitor};
    use serde::ser::SerializeSeq;
    use std::fmt;

    impl serde::Serialize for ParameterValue {
        fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            match self {
                Self::Number(x) => s.serialize_f64(*x),
                Self::Text(t) => s.serialize_str(t),
                Self::List(l) => {
                    let mut seq = s.serialize_seq(Some(l.len()))?;
                    for v in l {
                        seq.serialize_element(v)?;
                    }
                    seq.end()
                }
            }
        }
    }

    struct ValueVisitor;

    impl<'de> Visitor<'de> for ValueVisitor {
        type Value = ParameterValue;

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("a number, a keyword in quotes, or a list of numbers")
        }
        fn visit_f64<E: de::Error>(self, v: f64) -> Result<Self::Value, E> {
            Ok(ParameterValue::Number(v))
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
            Ok(ParameterValue::Number(v as f64))
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
            Ok(ParameterValue::Number(v as f64))
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
            Ok(ParameterValue::Text(v.to_owned()))
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some(v) = seq.next_element()? {
                out.push(v);
            }
            Ok(ParameterValue::List(out))
        }
    }

    impl<'de> serde::Deserialize<'de> for ParameterValue {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            d.deserialize_any(ValueVisitor)
        }
    }
}

/// Largest magnitude of a model parameter: the models square their coefficients (eigenvalues,
/// energies) and multiply them by wave numbers and time steps, which must stay finite.
pub const MAX_MAGNITUDE: f64 = 1e100;

/// Checks every number of `value` (named `name`, with `[k]` indices inside lists) against
/// [`MAX_MAGNITUDE`].
fn check_magnitudes(name: &str, value: &ParameterValue) -> Result<(), ModelError> {
    match value {
        ParameterValue::Number(x) if x.is_finite() && x.abs() > MAX_MAGNITUDE => {
            Err(ModelError::Parameter {
                name: name.to_owned(),
                message: format!(
                    "{x:e} is out of range: magnitudes above {MAX_MAGNITUDE:e} overflow in the \
                     products the scheme forms"
                ),
            })
        }
        ParameterValue::List(items) => items
            .iter()
            .enumerate()
            .try_for_each(|(k, v)| check_magnitudes(&format!("{name}[{k}]"), v)),
        _ => Ok(()),
    }
}

/// The parameters of one model: the values given by name, checked against the model's
/// [`ModelInfo`], with the described defaults for the others.
#[derive(Clone, Copy, Debug)]
pub struct Parameters<'a> {
    info: &'static ModelInfo,
    values: &'a BTreeMap<String, ParameterValue>,
}

impl<'a> Parameters<'a> {
    /// The given `values` of the model described by `info`.
    ///
    /// # Errors
    /// [`ModelError::UnknownParameter`] for a name the model does not have;
    /// [`ModelError::Parameter`] naming the entry (`flux[0][1][0]`) for a number whose
    /// magnitude exceeds [`MAX_MAGNITUDE`].
    pub fn new(
        info: &'static ModelInfo,
        values: &'a BTreeMap<String, ParameterValue>,
    ) -> Result<Self, ModelError> {
        if let Some(name) = values
            .keys()
            .find(|k| !info.parameters.iter().any(|p| p.name == k.as_str()))
        {
            return Err(ModelError::UnknownParameter {
                model: info.name.to_owned(),
                name: name.clone(),
                known: info.parameters.iter().map(|p| p.name).collect(),
            });
        }
        for (name, value) in values {
            check_magnitudes(name, value)?;
        }
        Ok(Self { info, values })
    }

    /// The model these parameters belong to.
    pub fn info(&self) -> &'static ModelInfo {
        self.info
    }

    fn default(&self, name: &str) -> ParameterDefault {
        self.info
            .parameters
            .iter()
            .find(|p| p.name == name)
            .map_or(ParameterDefault::Required, |p| p.default)
    }

    fn bad(name: &str, message: impl Into<String>) -> ModelError {
        ModelError::Parameter {
            name: name.to_owned(),
            message: message.into(),
        }
    }

    fn missing(name: &str) -> ModelError {
        Self::bad(name, "is required")
    }

    /// A number.
    ///
    /// # Errors
    /// [`ModelError::Parameter`] when the value is not a number, or absent without default.
    pub fn scalar(&self, name: &str) -> Result<f64, ModelError> {
        match self.values.get(name) {
            Some(ParameterValue::Number(x)) => Ok(*x),
            Some(v) => Err(Self::bad(name, format!("expected a number, found {v}"))),
            None => match self.default(name) {
                ParameterDefault::Scalar(x) => Ok(x),
                _ => Err(Self::missing(name)),
            },
        }
    }

    /// A vector of R^d: `d` numbers (in 1D a single number is accepted too); the default takes
    /// the first `d` entries of the described one.
    ///
    /// # Errors
    /// [`ModelError::Parameter`] for anything else.
    pub fn vector<V: Vector>(&self, name: &str) -> Result<V, ModelError> {
        let values = match self.values.get(name) {
            Some(ParameterValue::Number(x)) if V::DIM == 1 => vec![*x],
            Some(v) => v.numbers().ok_or_else(|| {
                Self::bad(
                    name,
                    format!("expected an array of {} numbers, found {v}", V::DIM),
                )
            })?,
            None => match self.default(name) {
                ParameterDefault::Vector(v) => v[..V::DIM].to_vec(),
                _ => return Err(Self::missing(name)),
            },
        };
        if values.len() != V::DIM {
            return Err(Self::bad(
                name,
                format!("{} entries for a {}D domain", values.len(), V::DIM),
            ));
        }
        Ok(V::from_fn(|a| values[a]))
    }

    /// One of the described keywords.
    ///
    /// # Errors
    /// [`ModelError::Parameter`] for another value.
    pub fn choice(&self, name: &str) -> Result<&'static str, ModelError> {
        let ParameterDefault::Choice { default, options } = self.default(name) else {
            return Err(Self::bad(name, "is not a keyword parameter"));
        };
        match self.values.get(name) {
            None => Ok(default),
            Some(v) => match v {
                ParameterValue::Text(s) => options.iter().find(|o| **o == s.as_str()).copied(),
                _ => None,
            }
            .ok_or_else(|| Self::bad(name, format!("{v} is not one of {}", options.join(", ")))),
        }
    }

    /// A matrix (an array of rows of numbers), `None` when absent.
    ///
    /// # Errors
    /// [`ModelError::Parameter`] for another shape.
    pub fn matrix(&self, name: &str) -> Result<Option<Vec<Vec<f64>>>, ModelError> {
        self.values
            .get(name)
            .map(|v| {
                v.rows().ok_or_else(|| {
                    Self::bad(
                        name,
                        format!("expected a matrix (array of arrays of numbers), found {v}"),
                    )
                })
            })
            .transpose()
    }

    /// A list of matrices, `None` when absent.
    ///
    /// # Errors
    /// [`ModelError::Parameter`] for another shape.
    pub fn matrices(&self, name: &str) -> Result<Option<Vec<Vec<Vec<f64>>>>, ModelError> {
        let bad = |v: &ParameterValue| {
            Self::bad(
                name,
                format!("expected a list of matrices (arrays of arrays of numbers), found {v}"),
            )
        };
        match self.values.get(name) {
            None => Ok(None),
            Some(v @ ParameterValue::List(l)) => l
                .iter()
                .map(|m| m.rows().ok_or_else(|| bad(v)))
                .collect::<Result<_, _>>()
                .map(Some),
            Some(v) => Err(bad(v)),
        }
    }
}
