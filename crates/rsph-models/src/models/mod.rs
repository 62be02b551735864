//! The built-in Friedrichs systems, one file each with the same set of items: a checked `new`,
//! the model's parameters, `convergence_solution` (an exact solution for convergence studies),
//! the [`crate::Model`] implementation(s) with closed-form `M(n) u`, `|M(n)| u` and `ρ(M(n))`,
//! and the model's entry in the registry: its description `INFO` (a
//! [`crate::catalogue::ModelInfo`]) and `build`, its constructor from [`crate::Parameters`]
//! for the dimension a [`crate::registry::Builder`] asks for.

pub mod acoustics;
pub mod advection;
pub mod compressive_advection;
pub mod elastodynamics;
pub mod general;
pub mod linearized_euler;
pub mod maxwell;
pub mod transported;
pub mod variable_acoustics;

use crate::{Variable, VariableKind};

/// Consecutive variable groups `(name, len, kind)` with their offsets.
pub(crate) fn variables(groups: &[(&'static str, usize, VariableKind)]) -> Vec<Variable> {
    let mut offset = 0;
    groups
        .iter()
        .map(|&(name, len, kind)| {
            let v = Variable {
                name,
                offset,
                len,
                kind,
            };
            offset += len;
            v
        })
        .collect()
}

/// Checks that every component of a vector parameter is finite.
pub(crate) fn finite_vector<V: rsph_geometry::Vector>(
    name: &str,
    v: V,
) -> Result<V, crate::ModelError> {
    for a in 0..V::DIM {
        crate::error::finite(&format!("{name}[{a}]"), v.get(a))?;
    }
    Ok(v)
}
