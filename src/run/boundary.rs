//! `[[boundary]]` entries become the solver's [`Boundary`]: faces and conditions by name (the
//! error lists what the model accepts), and the data of characteristic conditions (the run's
//! exact solution, or formulas in `x`, `y`, `z`, `t`). Every face of an axis that is not
//! periodic needs a condition: a bounded box without `[[boundary]]` is an error, never a silent
//! default.

use super::initial::Formula;
use crate::config::{BoundaryDataConfig, RunConfig};
use anyhow::{Result, bail};
use rsph_geometry::{Face, Region, Vector};
use rsph_models::{Condition, ExactSolution};
use rsph_solver::{Boundary, BoundaryData};
use std::sync::Arc;

/// The conditions a model accepts, as `rsph models` lists them: the universal ones, then its
/// own.
fn accepted(model: &str) -> Vec<Condition> {
    rsph_models::registry::find_model(model).map_or_else(
        || {
            Condition::ALL
                .into_iter()
                .filter(|c| c.is_universal())
                .collect()
        },
        |m| m.boundary_conditions(),
    )
}

fn names(conditions: &[Condition]) -> String {
    conditions
        .iter()
        .map(|c| c.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The boundary of `c` on `region` (its box's faces and its shapes' tags); `None` for a box
/// periodic on every axis without shapes.
///
/// # Errors
/// Faces, tags, conditions and data that do not exist or do not fit, each under its key
/// (`boundary[k].faces`, `.tags`, `.condition`, `.data`), and a bounded box or a region
/// without `[[boundary]]` (`domain.periodic`, `shape`).
pub(crate) fn boundary<V: Vector, const P: usize>(
    c: &RunConfig,
    region: &Region<V>,
    exact: Option<&Arc<dyn ExactSolution<V, P>>>,
) -> Result<Option<Boundary<V, P>>> {
    let domain = region.domain();
    let faces = domain.faces();
    let tags = region.tags();
    let accepted = accepted(&c.model.name);
    if c.boundary.is_empty() {
        if faces.is_empty() && tags.is_empty() {
            return Ok(None);
        }
        if !faces.is_empty() {
            let listed: Vec<String> = faces.iter().map(Face::to_string).collect();
            bail!(
                "key `domain.periodic`: faces {} are not periodic and have no condition: add \
                 [[boundary]] entries (faces = [\"{}\"], condition = one of {})",
                listed.join(", "),
                listed[0],
                names(&accepted)
            );
        }
        bail!(
            "key `shape`: the tags {} have no condition: add [[boundary]] entries (tags = \
             [\"{}\"], condition = one of {})",
            tags.join(", "),
            tags[0],
            names(&accepted)
        );
    }
    let mut b = Boundary::new();
    if !region.is_box() {
        b = b.in_region(region.clone());
    }
    for (k, entry) in c.boundary.iter().enumerate() {
        let key = format!("boundary[{k}]");
        if !entry.faces.is_empty() && faces.is_empty() {
            bail!(
                "key `{key}.faces`: the box is periodic on every axis, so it has no faces (set \
                 domain.periodic to false on the axes with conditions)"
            );
        }
        if let Some(t) = entry.tags.iter().find(|t| !tags.contains(t)) {
            bail!(
                "key `{key}.tags`: no [[shape]] has the tag '{t}' ({})",
                if tags.is_empty() {
                    "there are no shapes".to_owned()
                } else {
                    format!("the tags are {}", tags.join(", "))
                }
            );
        }
        let condition = Condition::parse(&entry.condition)
            .filter(|c| accepted.contains(c))
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "key `{key}.condition`: model '{}' has no condition '{}' (it has {})",
                    c.model.name,
                    entry.condition,
                    names(&accepted)
                )
            })?;
        let data = || -> Result<Option<BoundaryData<V, P>>> {
            Ok(match (&entry.data, condition.has_data()) {
                (None, false) => None,
                (Some(_), false) => {
                    bail!("key `{key}.data`: condition '{condition}' takes no data")
                }
                (None, true) => bail!(
                    "key `{key}.data`: condition '{condition}' needs data: \"exact\" (the exact \
                     solution of [initial]) or one formula in x, y, z, t per unknown"
                ),
                (Some(BoundaryDataConfig::Keyword(w)), true) if w == "exact" => {
                    let Some(e) = exact else {
                        bail!(
                            "key `{key}.data`: \"exact\" needs an exact solution, and initial \
                             solution '{}' is not one (formulas without t are not)",
                            c.initial.solution.name()
                        );
                    };
                    let e = Arc::clone(e);
                    Some(Box::new(move |x, t| e.value(x, t)))
                }
                (Some(BoundaryDataConfig::Keyword(w)), true) => {
                    bail!("key `{key}.data`: \"{w}\" is not \"exact\" or a list of formulas")
                }
                (Some(BoundaryDataConfig::Formulas(texts)), true) => {
                    let f = Formula::<P>::parse(texts, V::DIM, &format!("{key}.data"))?;
                    Some(Box::new(move |x, t| f.value(x, t)))
                }
            })
        };
        for name in &entry.faces {
            let face =
                Face::parse(name, V::DIM).map_err(|e| anyhow::anyhow!("key `{key}.faces`: {e}"))?;
            b = b.with(face, condition, data()?);
        }
        for tag in &entry.tags {
            b = b.with_tag(tag, condition, data()?);
        }
    }
    Ok(Some(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rsph_geometry::{DVec2, Domain};

    fn config(extra: &str) -> RunConfig {
        let text = format!(
            "[domain]\ndimension = 2\nperiodic = [false, true]\n[particles]\ndistribution = \
             \"lattice\"\nper_side = 8\n[model]\nname = \"acoustics\"\n[initial]\nsolution = \
             \"plane-wave\"\n[time]\nfinal = 0.1\n{extra}"
        );
        RunConfig::from_toml(&text, "test", &[]).unwrap()
    }

    fn error(extra: &str) -> String {
        let c = config(extra);
        let d = Domain::new(DVec2::ZERO, DVec2::ONE, [false, true, true]).unwrap();
        let e = boundary::<DVec2, 3>(&c, &Region::new(d, vec![]).unwrap(), None)
            .err()
            .expect("accepted");
        format!("{e:#}")
    }

    #[test]
    fn bad_entries_name_their_key() {
        let e = error("");
        assert!(
            e.starts_with("key `domain.periodic`") && e.contains("x-, x+"),
            "{e}"
        );
        let e = error("[[boundary]]\nfaces = [\"x-\", \"w+\"]\ncondition = \"wall\"");
        assert!(
            e.starts_with("key `boundary[0].faces`") && e.contains("'w+'"),
            "{e}"
        );
        let e = error("[[boundary]]\nfaces = [\"x-\"]\ncondition = \"pec\"");
        assert!(
            e.starts_with("key `boundary[0].condition`")
                && e.contains("characteristic, absorbing, wall, pressure-release"),
            "{e}"
        );
        let e = error("[[boundary]]\nfaces = [\"x-\"]\ncondition = \"wall\"\ndata = \"exact\"");
        assert!(
            e.starts_with("key `boundary[0].data`") && e.contains("takes no data"),
            "{e}"
        );
        let e = error("[[boundary]]\nfaces = [\"x-\"]\ncondition = \"characteristic\"");
        assert!(e.contains("needs data"), "{e}");
        let e = error("[[boundary]]\nfaces = [\"x-\"]\ncondition = \"inflow\"\ndata = \"exact\"");
        assert!(e.contains("needs an exact solution"), "{e}");
        let e = error(
            "[[boundary]]\nfaces = [\"x-\"]\ncondition = \"characteristic\"\ndata = [\"x\", \"q\", \"0\"]",
        );
        assert!(
            e.starts_with("key `boundary[0].data[1]`") && e.contains("'q'"),
            "{e}"
        );
    }

    #[test]
    fn entries_become_conditions_per_face() {
        let c = config("[[boundary]]\nfaces = [\"x-\", \"x+\"]\ncondition = \"slip-wall\"");
        let d = Domain::new(DVec2::ZERO, DVec2::ONE, [false, true, true]).unwrap();
        let b = boundary::<DVec2, 3>(&c, &Region::new(d, vec![]).unwrap(), None)
            .unwrap()
            .unwrap();
        let got: Vec<(String, Condition)> = b.faces().map(|(f, c)| (f.to_string(), c)).collect();
        assert_eq!(
            got,
            vec![
                ("x-".to_owned(), Condition::Wall),
                ("x+".to_owned(), Condition::Wall)
            ]
        );
        // A periodic box: no boundary.
        let d = Domain::<DVec2>::unit_periodic();
        let c = config("");
        assert!(
            boundary::<DVec2, 3>(&c, &Region::new(d, vec![]).unwrap(), None)
                .unwrap()
                .is_none()
        );
    }
}
