//! The one trait through which the solver talks to a Friedrichs system (`docs/theory.md` §1, §6).

use crate::Condition;
use rsph_geometry::Vector;

/// A state `u ∈ R^p`.
pub type State<const P: usize> = [f64; P];
/// A dense `p × p` matrix, row-major: `m[row][col]`.
pub type Mat<const P: usize> = [[f64; P]; P];

/// How a group of unknowns is written to output files.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VariableKind {
    /// One component.
    Scalar,
    /// `d` consecutive components forming a vector of R^d (written as a 3-component array).
    Vector,
    /// Three components forming a vector of R^3 whatever the space dimension (e.g. E or H).
    Vector3,
}

/// A named group of consecutive unknowns (`pressure`, `velocity`, `E`, …).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variable {
    /// Name used in output files.
    pub name: &'static str,
    /// Index of the first component in the state.
    pub offset: usize,
    /// Number of components (1, d or 3).
    pub len: usize,
    /// Grouping.
    pub kind: VariableKind,
}

/// A linear symmetric hyperbolic (Friedrichs) system in d = `V::DIM` dimensions with `P` unknowns,
///
/// `∂t u + Σα ∂α(a^α u) + Σα ∂α(F̃^α u) + B0 u = S`   (Lanson & Vila 2005, eq. (1)),
///
/// with symmetric `F̃^α(x, t)`. Implementations are constructed through checked constructors that
/// reject non-symmetric matrices and non-finite parameters.
///
/// Every method but [`Model::flux_matrix`] has a default; built-in models override
/// [`Model::normal_flux`], [`Model::normal_flux_abs`] and [`Model::max_speed`] with closed forms
/// (acoustics also [`Model::pair_flux`]).
pub trait Model<V: Vector, const P: usize>: Send + Sync {
    /// A short identifier, e.g. `acoustics`.
    fn name(&self) -> &'static str;

    /// The unknowns, in state order.
    fn variables(&self) -> Vec<Variable>;

    /// `F̃^α(x, t)` for `α = axis < d` (symmetric).
    fn flux_matrix(&self, axis: usize, x: V, t: f64) -> Mat<P>;

    /// Whether `F̃^α` is independent of x and t, and `B0` of t (the solver may then cache per
    /// pair, and the time step for fixed particles).
    fn constant_flux(&self) -> bool {
        true
    }

    /// Whether [`Model::normal_flux_abs`] is a cheap closed form (false when it needs a numerical
    /// eigendecomposition; the solver then caches `|M_ij|` per pair where it can). A constant of
    /// the type, so that a solver compiles its cache only for the models that use it.
    const CLOSED_FORM: bool = true;

    /// The transport field `a(x, t)` and its divergence `div a(x, t)`; `None` for the Eulerian
    /// case `a = 0`.
    fn transport(&self, _x: V, _t: f64) -> Option<(V, f64)> {
        None
    }

    /// Whether [`Model::transport`] can return `Some` (particles move).
    fn has_transport(&self) -> bool {
        false
    }

    /// `B0(x, t) u`, or `None` when `B0 = 0`.
    fn damping(&self, _x: V, _t: f64, _u: &State<P>) -> Option<State<P>> {
        None
    }

    /// `‖B0(x, t)‖₂`, the largest singular value of the zero-order matrix (0 when `B0 = 0`):
    /// the rate the explicit time step must resolve (`docs/theory.md` §7, "Damping and the
    /// time step"). The default applies [`Model::damping`] to the unit vectors and takes
    /// `sqrt(ρ(B0ᵀ B0))`; models with a closed form override it. The solver computes it once
    /// for fixed particles when [`Model::constant_flux`] holds (it then assumes `B0` does not
    /// depend on `t` either).
    fn damping_norm(&self, x: V, t: f64) -> f64 {
        let mut b = [[0.0; P]; P];
        for c in 0..P {
            let mut e = [0.0; P];
            e[c] = 1.0;
            match self.damping(x, t, &e) {
                Some(col) => (0..P).for_each(|r| b[r][c] = col[r]),
                None => return 0.0,
            }
        }
        let mut btb = [[0.0; P]; P];
        for r in 0..P {
            for c in 0..P {
                btb[r][c] = (0..P).map(|k| b[k][r] * b[k][c]).sum();
            }
        }
        crate::eigen::spectral_radius(&btb).sqrt()
    }

    /// `S(x, t)`, or `None` when `S = 0`.
    fn source(&self, _x: V, _t: f64) -> Option<State<P>> {
        None
    }

    /// `M(n) = Σα F̃^α(x, t) n^α` (symmetric).
    fn normal_matrix(&self, x: V, t: f64, n: V) -> Mat<P> {
        let mut m = [[0.0; P]; P];
        for axis in 0..V::DIM {
            let f = self.flux_matrix(axis, x, t);
            let na = n.get(axis);
            for r in 0..P {
                for c in 0..P {
                    m[r][c] += f[r][c] * na;
                }
            }
        }
        m
    }

    /// `M(n) u`.
    fn normal_flux(&self, x: V, t: f64, n: V, u: &State<P>) -> State<P> {
        mat_vec(&self.normal_matrix(x, t, n), u)
    }

    /// `|M(n)| u = (M⁺ − M⁻) u` (docs/theory.md §6). The default uses a symmetric
    /// eigendecomposition of `M(n)`.
    fn normal_flux_abs(&self, x: V, t: f64, n: V, u: &State<P>) -> State<P> {
        mat_vec(&crate::eigen::abs_matrix(&self.normal_matrix(x, t, n)), u)
    }

    /// The bracket of the scheme for one pair scaled by `|a|`:
    /// `|a| [M(n) s − |M(n)| d]` with `n = a/|a|`, given `a`, `len = |a|`, `inv = 1/|a|`, the
    /// sum `s` and the jump `d` of the two states (`docs/theory.md` §6). The default combines
    /// [`Model::normal_flux`] and [`Model::normal_flux_abs`]; a closed form can save the
    /// normalisation of `a`.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn pair_flux(
        &self,
        x: V,
        t: f64,
        a: V,
        len: f64,
        inv: f64,
        sum: &State<P>,
        jump: &State<P>,
    ) -> State<P> {
        let n = a * inv;
        let c = self.normal_flux(x, t, n, sum);
        let v = self.normal_flux_abs(x, t, n, jump);
        std::array::from_fn(|k| len * (c[k] - v[k]))
    }

    /// The ghost state `ĝ` of one of this model's own boundary conditions (reflections,
    /// outflow; `docs/theory.md` §12) for the interior state `u` at a boundary point with unit
    /// normal `n`; `None` when the model does not have `condition`. The characteristic and
    /// absorbing conditions exist for every model and are not asked here.
    fn ghost_state(&self, _condition: Condition, _n: V, _u: &State<P>) -> Option<State<P>> {
        None
    }

    /// The spectral radius `ρ(M(n))` (the fastest wave speed along `n` times `|n|`).
    fn max_speed(&self, x: V, t: f64, n: V) -> f64 {
        crate::eigen::spectral_radius(&self.normal_matrix(x, t, n))
    }
}

/// `m u`.
#[inline]
pub fn mat_vec<const P: usize>(m: &Mat<P>, u: &State<P>) -> State<P> {
    std::array::from_fn(|r| (0..P).map(|c| m[r][c] * u[c]).sum())
}
