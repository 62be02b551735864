//! The built-in models by name. Every model file holds its description (a [`ModelInfo`]: name,
//! dimensions, parameters with defaults, exact-solution families) and a `build` function that
//! makes the model from its [`Parameters`] in the dimension a [`Builder`] asks for, then hands
//! it to the builder. The list at the end of this file is the only place that names them all:
//! adding a model is a new file in `models/` and its line here.
//!
//! The builder is the caller's generic continuation: `Builder::model` is instantiated once per
//! (dimension, model, state size), which is where a solver turns the model into a concrete
//! simulation; everything above it can stay free of those type parameters.

use crate::catalogue::ModelInfo;
use crate::exact::Waves;
use crate::models;
use crate::parameters::{ParameterValue, Parameters};
use crate::{Model, ModelError};
use rsph_geometry::Vector;
use std::collections::BTreeMap;

/// What a model's `build` needs to know beyond its parameters, and what it hands the model to.
pub trait Builder {
    /// What [`Builder::model`] returns.
    type Output;

    /// The space dimension, 1, 2 or 3 (one the model exists in: [`build`] checks it).
    fn dimension(&self) -> usize;

    /// The edge lengths of the box, for manufactured solutions that fit it.
    fn lengths<V: Vector>(&self) -> V;

    /// Whether the model's manufactured solution is asked for (its source is then part of the
    /// model).
    fn manufactured(&self) -> bool;

    /// Takes the built model, with its manufactured solution when one was asked for.
    fn model<V: Vector, M: Model<V, P> + 'static, const P: usize>(
        self,
        model: M,
        manufactured: Option<Waves<P>>,
    ) -> Self::Output;
}

/// Every built-in model, in the order `rsph models` lists them.
pub fn catalogue() -> &'static [&'static ModelInfo] {
    INFOS
}

/// The built-in model called `name`, if any.
pub fn find_model(name: &str) -> Option<&'static ModelInfo> {
    INFOS.iter().copied().find(|m| m.name == name)
}

/// Builds the model `name` from its parameter `values` and hands it to `builder`.
///
/// # Errors
/// [`ModelError::UnknownModel`], [`ModelError::Dimension`] (the model does not exist in the
/// builder's dimension), [`ModelError::UnknownParameter`], [`ModelError::Parameter`] (a value of
/// the wrong kind), [`ModelError::Unsupported`] (a manufactured solution asked of a model
/// without one), and the checks of the model's constructor.
pub fn build<B: Builder>(
    name: &str,
    values: &BTreeMap<String, ParameterValue>,
    builder: B,
) -> Result<B::Output, ModelError> {
    let info = find_model(name).ok_or_else(|| ModelError::UnknownModel {
        name: name.to_owned(),
        known: INFOS.iter().map(|m| m.name).collect(),
    })?;
    let d = builder.dimension();
    if !info.dimensions.contains(&d) {
        return Err(ModelError::Dimension {
            model: name.to_owned(),
            dimensions: info.dimensions,
            dimension: d,
        });
    }
    let p = Parameters::new(info, values)?;
    if builder.manufactured() && !info.has_solution("manufactured") {
        return Err(ModelError::Unsupported(format!(
            "model '{name}' has no manufactured solution (models with one: {})",
            INFOS
                .iter()
                .filter(|m| m.has_solution("manufactured"))
                .map(|m| m.name)
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    dispatch(name, &p, builder)
}

/// The dimension of a builder as an error for a model that does not exist in it (for the
/// `build` functions, after [`build`] has checked the dimension against the description).
pub(crate) fn no_dimension(info: &ModelInfo, dimension: usize) -> ModelError {
    ModelError::Dimension {
        model: info.name.to_owned(),
        dimensions: info.dimensions,
        dimension,
    }
}

macro_rules! registry {
    ($($info:path => $build:path,)*) => {
        static INFOS: &[&ModelInfo] = &[$(&$info),*];

        fn dispatch<B: Builder>(
            name: &str,
            p: &Parameters<'_>,
            builder: B,
        ) -> Result<B::Output, ModelError> {
            $(
                if name == $info.name {
                    return $build(p, builder);
                }
            )*
            Err(ModelError::UnknownModel {
                name: name.to_owned(),
                known: INFOS.iter().map(|m| m.name).collect(),
            })
        }
    };
}

registry! {
    models::advection::INFO => models::advection::build,
    models::advection::LAGRANGIAN_INFO => models::advection::build_lagrangian,
    models::compressive_advection::INFO => models::compressive_advection::build,
    models::acoustics::INFO => models::acoustics::build,
    models::maxwell::INFO => models::maxwell::build,
    models::maxwell::TE_INFO => models::maxwell::build_te,
    models::maxwell::TM_INFO => models::maxwell::build_tm,
    models::elastodynamics::INFO => models::elastodynamics::build,
    models::linearized_euler::INFO => models::linearized_euler::build,
    models::general::INFO => models::general::build,
    models::variable_acoustics::INFO => models::variable_acoustics::build,
}

/// Evaluates `$body` with the vector type `$v` (and, when given, the state size `$p`) of the
/// builder's dimension: `f64`, `DVec2` or `DVec3`, for the `build` functions of the models.
macro_rules! by_dimension {
    ($b:expr, $info:expr, |$v:ident $(, $p:ident = [$p1:expr, $p2:expr, $p3:expr])?| $body:expr) => {
        match $b.dimension() {
            1 => {
                type $v = f64;
                $(const $p: usize = $p1;)?
                $body
            }
            2 => {
                type $v = glam::DVec2;
                $(const $p: usize = $p2;)?
                $body
            }
            3 => {
                type $v = glam::DVec3;
                $(const $p: usize = $p3;)?
                $body
            }
            d => Err($crate::registry::no_dimension(&$info, d)),
        }
    };
}
pub(crate) use by_dimension;
