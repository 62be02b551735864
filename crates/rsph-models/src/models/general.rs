//! A general constant-coefficient Friedrichs system given by its matrices:
//!
//! `∂t u + Σα ∂α(F̃^α u) = 0`   (Lanson & Vila 2005, eq. (1)),
//!
//! with symmetric `F̃^α`, or, given a symmetric positive definite symmetriser `A0`,
//!
//! `A0 ∂t u + Σα ∂α(F^α u) = 0`,  `F^α` symmetric   (docs/theory.md §9).
//!
//! The second form is brought to the first by the change of variables `w = A0^{1/2} u`:
//! multiplying by `A0^{−1/2}` gives `∂t w + Σα ∂α(F̃^α w) = 0` with
//! `F̃^α = A0^{−1/2} F^α A0^{−1/2}`, symmetric, and similar to `A0^{−1} F^α`
//! (`A0^{−1} F = A0^{−1/2} F̃ A0^{1/2}`), so the wave speeds are the eigenvalues of `A0^{−1} F(n)`.
//! The solver then evolves `w`; [`General::to_symmetric_variables`] and
//! [`General::from_symmetric_variables`] convert states. `|M(n)|` has no closed form here and
//! comes from the symmetric eigendecomposition of [`crate::eigen`].

use crate::catalogue::{ModelInfo, ParameterDefault, ParameterInfo, WAVES};
use crate::eigen::SymmetricEigen;
use crate::error::{ModelError, check_symmetric};
use crate::exact::{Waves, convergence_wave};
use crate::parameters::Parameters;
use crate::registry::{Builder, by_dimension};
use crate::{Mat, Model, State, Variable, VariableKind, mat_vec};
use rsph_geometry::Vector;
use std::marker::PhantomData;

/// `general` in the model registry.
pub const INFO: ModelInfo = ModelInfo {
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
    conditions: &[],
};

/// Largest state size of the general system that is built in.
pub const MAX_UNKNOWNS: usize = 6;

/// [`General`] from its matrices; the state size `P` (1 to [`MAX_UNKNOWNS`]) is the size of the
/// flux matrices.
pub fn build<B: Builder>(p: &Parameters<'_>, b: B) -> Result<B::Output, ModelError> {
    let flux = p.matrices("flux")?.ok_or_else(|| ModelError::Parameter {
        name: "flux".to_owned(),
        message: "is required for the general model".to_owned(),
    })?;
    let sym = p.matrix("symmetriser")?;
    let size = flux.first().map_or(0, Vec::len);
    macro_rules! with_size {
        ($($n:literal),*) => {
            match size {
                $($n => by_dimension!(b, INFO, |V| Ok(b.model(
                    General::<V, $n>::new(&flux, sym.as_deref())?,
                    None
                ))),)*
                other => Err(ModelError::Parameter {
                    name: "flux".to_owned(),
                    message: format!(
                        "systems of {other} unknowns are not built in (1 to {MAX_UNKNOWNS} are)"
                    ),
                }),
            }
        };
    }
    with_size!(1, 2, 3, 4, 5, 6)
}

/// Names of the unknowns `u0, u1, …` (single-component groups).
const NAMES: [&str; 16] = [
    "u0", "u1", "u2", "u3", "u4", "u5", "u6", "u7", "u8", "u9", "u10", "u11", "u12", "u13", "u14",
    "u15",
];

/// `A0^{1/2}` and `A0^{−1/2}`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Symmetriser<const P: usize> {
    sqrt: Mat<P>,
    inv_sqrt: Mat<P>,
}

/// A constant-coefficient system with `P` unknowns in `d = V::DIM` dimensions.
#[derive(Clone, Debug, PartialEq)]
pub struct General<V, const P: usize> {
    flux: Vec<Mat<P>>,
    symmetriser: Option<Symmetriser<P>>,
    _dim: PhantomData<fn() -> V>,
}

/// A `P × P` matrix from nested rows, checking the sizes.
fn to_mat<const P: usize>(what: &str, rows: &[Vec<f64>]) -> Result<Mat<P>, ModelError> {
    if rows.len() != P {
        return Err(ModelError::WrongSize {
            what: format!("{what} (rows)"),
            expected: P,
            got: rows.len(),
        });
    }
    let mut m = [[0.0; P]; P];
    for (r, row) in rows.iter().enumerate() {
        if row.len() != P {
            return Err(ModelError::WrongSize {
                what: format!("{what} row {r}"),
                expected: P,
                got: row.len(),
            });
        }
        m[r].copy_from_slice(row);
    }
    Ok(m)
}

/// `a b`.
fn mat_mul<const P: usize>(a: &Mat<P>, b: &Mat<P>) -> Mat<P> {
    std::array::from_fn(|r| std::array::from_fn(|c| (0..P).map(|k| a[r][k] * b[k][c]).sum()))
}

impl<V: Vector, const P: usize> General<V, P> {
    /// The system with flux matrices `flux[α]` (`d` matrices of `P` rows of `P` entries), and,
    /// if given, the symmetriser `A0` (then `flux[α]` are the `F^α` of `A0 ∂t u + Σ ∂α(F^α u)`).
    ///
    /// Fails on wrong sizes, non-finite entries, non-symmetric matrices or an `A0` that is not
    /// positive definite (smallest eigenvalue `≤ 1e-12` times the largest).
    pub fn new(
        flux: &[Vec<Vec<f64>>],
        symmetriser: Option<&[Vec<f64>]>,
    ) -> Result<Self, ModelError> {
        let mats = flux
            .iter()
            .enumerate()
            .map(|(a, rows)| to_mat(&format!("F^{}", a + 1), rows))
            .collect::<Result<Vec<_>, _>>()?;
        let a0 = symmetriser.map(|rows| to_mat("A0", rows)).transpose()?;
        Self::from_matrices(&mats, a0.as_ref())
    }

    /// As [`General::new`], from fixed-size matrices.
    pub fn from_matrices(
        flux: &[Mat<P>],
        symmetriser: Option<&Mat<P>>,
    ) -> Result<Self, ModelError> {
        if flux.len() != V::DIM {
            return Err(ModelError::WrongSize {
                what: "list of flux matrices".to_string(),
                expected: V::DIM,
                got: flux.len(),
            });
        }
        let name = if symmetriser.is_some() { "F" } else { "F̃" };
        let mut mats = flux
            .iter()
            .enumerate()
            .map(|(a, m)| check_symmetric(&format!("{name}^{}", a + 1), m))
            .collect::<Result<Vec<_>, _>>()?;
        let sym = match symmetriser {
            None => None,
            Some(a0) => {
                let a0 = check_symmetric("A0", a0)?;
                let e = SymmetricEigen::new(&a0);
                let (lo, hi) = (e.values[0], e.values[P - 1]);
                if lo.is_nan() || lo <= 1e-12 * hi {
                    return Err(ModelError::NotPositiveDefinite {
                        matrix: "A0".to_string(),
                        min_eigenvalue: lo,
                        max_eigenvalue: hi,
                    });
                }
                let s = Symmetriser {
                    sqrt: e.map(f64::sqrt),
                    inv_sqrt: e.map(|l| 1.0 / l.sqrt()),
                };
                for m in mats.iter_mut() {
                    let t = mat_mul(&s.inv_sqrt, &mat_mul(m, &s.inv_sqrt));
                    // Exactly symmetric (the product is, up to round-off).
                    *m =
                        std::array::from_fn(|r| std::array::from_fn(|c| 0.5 * (t[r][c] + t[c][r])));
                }
                Some(s)
            }
        };
        Ok(Self {
            flux: mats,
            symmetriser: sym,
            _dim: PhantomData,
        })
    }

    /// `w = A0^{1/2} u` (the identity without symmetriser).
    pub fn to_symmetric_variables(&self, u: &State<P>) -> State<P> {
        match &self.symmetriser {
            Some(s) => mat_vec(&s.sqrt, u),
            None => *u,
        }
    }

    /// `u = A0^{−1/2} w` (the identity without symmetriser).
    pub fn from_symmetric_variables(&self, w: &State<P>) -> State<P> {
        match &self.symmetriser {
            Some(s) => mat_vec(&s.inv_sqrt, w),
            None => *w,
        }
    }

    /// The plane wave of the largest eigenvalue of `M(k̂)`, `k = 2π(1/L_1, …, 1/L_d)`, in the
    /// evolved (symmetric) variables `w`.
    pub fn convergence_solution(&self, lengths: V) -> Result<Waves<P>, ModelError> {
        convergence_wave(self, lengths)
    }
}

impl<V: Vector, const P: usize> Model<V, P> for General<V, P> {
    fn name(&self) -> &'static str {
        "general"
    }

    fn variables(&self) -> Vec<Variable> {
        (0..P)
            .map(|i| Variable {
                name: NAMES.get(i).copied().unwrap_or("u"),
                offset: i,
                len: 1,
                kind: VariableKind::Scalar,
            })
            .collect()
    }

    fn flux_matrix(&self, axis: usize, _x: V, _t: f64) -> Mat<P> {
        self.flux[axis]
    }

    /// `|M(n)|` needs a numerical eigendecomposition.
    const CLOSED_FORM: bool = false;

    /// `M(n) u = Σα n^α F̃^α u`.
    #[inline]
    fn normal_flux(&self, _x: V, _t: f64, n: V, u: &State<P>) -> State<P> {
        let mut out = [0.0; P];
        for (a, f) in self.flux.iter().enumerate() {
            let na = n.get(a);
            for (o, row) in out.iter_mut().zip(f) {
                *o += na * row.iter().zip(u).map(|(m, v)| m * v).sum::<f64>();
            }
        }
        out
    }
}
