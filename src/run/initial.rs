//! The initial condition of `[initial]` and, when it is one, the exact solution it starts: a plane
//! wave or a Gaussian pulse of the model (`rsph_models::exact`), the model's manufactured
//! solution, or formulas in `x`, `y`, `z` and `t`.

use crate::config::{RunConfig, SolutionChoice};
use anyhow::{Context, Result, anyhow, bail};
use rsph_geometry::Vector;
use rsph_models::exact::{box_wave_vector, gaussian_pulse, plane_wave};
use rsph_models::{ExactSolution, Model, State, Waves};
use std::sync::Arc;

/// The initial field and, when known, the exact solution.
pub(crate) struct Initial<V: Vector, const P: usize> {
    pub u0: Arc<dyn ExactSolution<V, P>>,
    pub exact: Option<Arc<dyn ExactSolution<V, P>>>,
}

impl<V: Vector, const P: usize> Initial<V, P> {
    fn exact(field: Arc<dyn ExactSolution<V, P>>) -> Self {
        Self {
            u0: field.clone(),
            exact: Some(field),
        }
    }
}

/// The initial condition of `c` for `model`; `manufactured` is the model's manufactured
/// solution when [`SolutionChoice::Manufactured`] asked for it.
///
/// # Errors
/// A family the model does not have, bad wave numbers, formulas that do not parse; each naming
/// its key under `initial`.
pub(crate) fn initial<V: Vector, M: Model<V, P>, const P: usize>(
    c: &RunConfig,
    model: &M,
    manufactured: Option<Waves<P>>,
) -> Result<Initial<V, P>> {
    let i = &c.initial;
    for (key, v) in [
        ("initial.amplitude", i.amplitude),
        ("initial.phase", i.phase),
        ("initial.center", i.center),
    ] {
        if let Some(v) = v
            && !v.is_finite()
        {
            bail!("key `{key}`: {v} is not finite");
        }
    }
    if let Some(w) = i.width
        && !(w.is_finite() && w > 0.0)
    {
        bail!("key `initial.width`: {w} is not a finite positive width");
    }
    if i.solution != SolutionChoice::Formula
        && let Some(info) = rsph_models::registry::find_model(&c.model.name)
        && !info.has_solution(i.solution.name())
    {
        let known: Vec<&str> = info.exact_solutions.iter().map(|e| e.name).collect();
        bail!(
            "key `initial.solution`: model '{}' has no '{}' solution (it has {}, and any model \
             takes \"formula\")",
            info.name,
            i.solution.name(),
            known.join(", ")
        );
    }
    let lengths = c.domain.length();
    let lengths = V::from_fn(|a| lengths[a]);
    let eigen = i.eigen.unwrap_or(P - 1);
    if eigen >= P {
        bail!("key `initial.eigen`: {eigen} is not an eigenpair index 0..{P}");
    }
    let amplitude = i.amplitude.unwrap_or(1.0);
    let waves: Waves<P> = match i.solution {
        SolutionChoice::Manufactured => manufactured
            .ok_or_else(|| anyhow!("key `initial.solution`: no manufactured solution built"))?,
        SolutionChoice::Formula => return formula(c),
        SolutionChoice::PlaneWave => {
            let modes = i.modes.clone().unwrap_or_else(|| vec![1; V::DIM]);
            let k = box_wave_vector(lengths, &modes).context("key `initial.modes`")?;
            if modes.iter().all(|&m| m == 0) {
                bail!("key `initial.modes`: all zero, the plane wave has no direction");
            }
            if !(k.norm().is_finite() && k.norm() > 0.0) {
                bail!(
                    "key `domain.length`: the wave vector 2π m / L of initial.modes = {modes:?} \
                     has the length {:e} in this box",
                    k.norm()
                );
            }
            plane_wave(model, k, eigen, amplitude, i.phase.unwrap_or(0.0))
                .context("key `initial`")?
        }
        SolutionChoice::GaussianPulse => {
            let modes = i.modes.clone().unwrap_or_else(|| {
                let mut m = vec![0; V::DIM];
                m[0] = 1;
                m
            });
            let dir = V::from_fn(|a| f64::from(modes[a]));
            if dir.norm() == 0.0 {
                bail!("key `initial.modes`: all zero, the pulse has no direction");
            }
            // Periodic along the direction when it is an axis of the box.
            let axis = (0..V::DIM).filter(|&a| modes[a] != 0).collect::<Vec<_>>();
            let period =
                (axis.len() == 1 && c.domain.periodic()[axis[0]]).then(|| lengths.get(axis[0]));
            let l = lengths.get(axis[0]);
            gaussian_pulse(
                model,
                dir,
                eigen,
                amplitude,
                i.center.unwrap_or(0.5 * l),
                i.width.unwrap_or(0.05 * l),
                period,
            )
            .context("key `initial`")?
        }
    };
    Ok(Initial::exact(Arc::new(waves)))
}

/// Initial data from `initial.formula`: one expression per component in `x`, `y`, `z`, `t`
/// (with `t` present in any of them, the formulas are taken as the exact solution).
fn formula<V: Vector, const P: usize>(c: &RunConfig) -> Result<Initial<V, P>> {
    let texts = c
        .initial
        .formula
        .as_ref()
        .ok_or_else(|| anyhow!("key `initial.formula` is required"))?;
    let f = Formula::<P>::parse(texts, V::DIM, "initial.formula")?;
    let has_t = f.has_time;
    let f: Arc<dyn ExactSolution<V, P>> = Arc::new(f);
    Ok(Initial {
        u0: f.clone(),
        exact: has_t.then_some(f),
    })
}

/// The operators of formulas: exmex's floating-point operators and constants (`PI`, `E`),
/// and the Bessel functions `besselj0(x)` … `besselj4(x)` of the first kind
/// (`rsph_models::special::bessel_j`), for the modes of curved cavities.
#[derive(Clone, Debug)]
struct Ops;

impl exmex::MakeOperators<f64> for Ops {
    fn make<'a>() -> Vec<exmex::Operator<'a, f64>> {
        use rsph_models::special::bessel_j;
        let mut ops = exmex::FloatOpsFactory::<f64>::make();
        ops.extend([
            exmex::Operator::make_unary("besselj0", |x| bessel_j(0, x)),
            exmex::Operator::make_unary("besselj1", |x| bessel_j(1, x)),
            exmex::Operator::make_unary("besselj2", |x| bessel_j(2, x)),
            exmex::Operator::make_unary("besselj3", |x| bessel_j(3, x)),
            exmex::Operator::make_unary("besselj4", |x| bessel_j(4, x)),
        ]);
        ops
    }
}

/// Parsed formulas; variables are mapped to `x`, `y`, `z`, `t` by name.
pub(crate) struct Formula<const P: usize> {
    exprs: Vec<(exmex::FlatEx<f64, Ops>, Vec<usize>)>,
    has_time: bool,
}

impl<const P: usize> Formula<P> {
    /// One formula per unknown; errors name `key[k]`.
    pub(crate) fn parse(texts: &[String], dim: usize, key: &str) -> Result<Self> {
        if texts.len() != P {
            bail!(
                "key `{key}`: {} formulas for a model with {P} unknowns",
                texts.len()
            );
        }
        use exmex::Express;
        let names = ["x", "y", "z", "t"];
        let mut has_time = false;
        let exprs = texts
            .iter()
            .enumerate()
            .map(|(k, text)| {
                let e = exmex::FlatEx::<f64, Ops>::parse(text)
                    .map_err(|e| anyhow!("key `{key}[{k}]`: {e}"))?;
                let slots = e
                    .var_names()
                    .iter()
                    .map(|v| match names.iter().position(|n| n == v) {
                        Some(3) => {
                            has_time = true;
                            Ok(3)
                        }
                        Some(a) if a < dim => Ok(a),
                        _ => bail!(
                            "key `{key}[{k}]`: unknown variable '{v}' in \"{text}\" \
                             (use {} and t)",
                            names[..dim].join(", ")
                        ),
                    })
                    .collect::<Result<Vec<_>>>()?;
                Ok((e, slots))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { exprs, has_time })
    }
}

impl<V: Vector, const P: usize> ExactSolution<V, P> for Formula<P> {
    fn value(&self, x: V, t: f64) -> State<P> {
        use exmex::Express;
        let xs = x.to_array3();
        let vars = [xs[0], xs[1], xs[2], t];
        std::array::from_fn(|k| {
            let (e, slots) = &self.exprs[k];
            let mut args = [0.0; 4];
            for (a, &s) in args.iter_mut().zip(slots) {
                *a = vars[s];
            }
            e.eval(&args[..slots.len()]).unwrap_or(f64::NAN)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formulas_map_their_variables_by_name_and_detect_time() {
        let f =
            Formula::<2>::parse(&["x + 10*y".into(), "t*PI".into()], 2, "initial.formula").unwrap();
        assert!(f.has_time);
        let v: State<2> = ExactSolution::<rsph_geometry::DVec2, 2>::value(
            &f,
            rsph_geometry::DVec2::new(0.5, 0.25),
            2.0,
        );
        assert_eq!(v, [3.0, 2.0 * std::f64::consts::PI]);
        let e = Formula::<1>::parse(&["z".into()], 2, "initial.formula")
            .err()
            .unwrap();
        assert!(e.to_string().contains("initial.formula[0]"), "{e}");
        assert!(
            !Formula::<1>::parse(&["sin(x)".into()], 1, "initial.formula")
                .unwrap()
                .has_time
        );
        // The Bessel functions: J_0(2.5) + J_1(1) from their tables (A&S 9.1):
        // −0.048383776468197996 + 0.44005058574493355.
        let b = Formula::<1>::parse(&["besselj0(2.5*x) + besselj1(x)".into()], 1, "f").unwrap();
        let v: State<1> = ExactSolution::<f64, 1>::value(&b, 1.0, 0.0);
        assert!((v[0] - (-0.048_383_776_468_198 + 0.440_050_585_744_933_6)).abs() < 1e-14);
    }
}
