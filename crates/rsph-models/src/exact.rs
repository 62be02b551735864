//! Exact solutions: plane waves of constant-coefficient models, Gaussian pulses and manufactured
//! fields, written once for any scalar type so that the same code gives values (`f64`) and exact
//! derivatives (forward-mode automatic differentiation with [`Dual64`]).
//!
//! Every constant-coefficient model has the plane waves (docs/theory.md §9)
//!
//! `u(x, t) = r g(k·x − λ|k| t)`,   `M(k̂) r = λ r`,  `k̂ = k/|k|`,
//!
//! for any profile `g`: indeed `∂t u + Σα F^α ∂α u = (M(k̂) r − λ r)|k| g' = 0`. A uniform
//! transport `a` adds `a·k̂` to `λ`. Superpositions of such waves with `k` on the lattice
//! `2π(m_1/L_1, …, m_d/L_d)` are exact on the periodic box `Π [0, L_α)`.

use crate::eigen::SymmetricEigen;
use crate::error::{ModelError, finite, finite_components, positive};
use crate::{Model, State};
use num_dual::{Dual64, DualNum};
use rsph_geometry::Vector;

/// A real scalar type for which derivatives can be carried: `f64`, or a dual number of `f64`
/// such as [`Dual64`]. Exact fields are written once against this trait.
pub trait Scalar: DualNum<Primitive = f64> + Copy + Send + Sync {}
impl<T: DualNum<Primitive = f64> + Copy + Send + Sync> Scalar for T {}

/// A reference solution `u(x, t)` of a model, used by the solver to measure errors.
pub trait ExactSolution<V: Vector, const P: usize>: Send + Sync {
    /// `u(x, t)`.
    fn value(&self, x: V, t: f64) -> State<P>;
}

/// A smooth field `u(x, t) ∈ R^p` evaluated on any [`Scalar`], with `x` given by its `d`
/// components. Every `SmoothField` is an [`ExactSolution`] in every dimension, and [`jet`] gives
/// its exact first derivatives.
pub trait SmoothField<const P: usize>: Send + Sync {
    /// `u(x, t)` for `x = (x[0], …, x[d − 1])`.
    fn eval<S: Scalar>(&self, x: &[S], t: S) -> [S; P];
}

impl<V: Vector, const P: usize, F: SmoothField<P>> ExactSolution<V, P> for F {
    #[inline]
    fn value(&self, x: V, t: f64) -> State<P> {
        let xs = x.to_array3();
        self.eval(&xs[..V::DIM], t)
    }
}

/// A field and its exact first derivatives at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet<const P: usize> {
    /// `u(x, t)`.
    pub value: State<P>,
    /// `∂t u(x, t)`.
    pub time: State<P>,
    /// `∂α u(x, t)` for `α < d` (entries `α ≥ d` are zero).
    pub space: [State<P>; 3],
}

/// The point `x` as dual numbers, with unit seed on `axis` (none for `None`).
fn seeded<V: Vector>(x: V, axis: Option<usize>) -> [Dual64; 3] {
    let xs = x.to_array3();
    std::array::from_fn(|a| Dual64::new(xs[a], if axis == Some(a) { 1.0 } else { 0.0 }))
}

/// `u`, `∂t u` and `∇u` at `(x, t)` by forward-mode automatic differentiation (d + 1 dual
/// evaluations; exact to round-off, no finite differences).
pub fn jet<V: Vector, const P: usize, F: SmoothField<P> + ?Sized>(
    field: &F,
    x: V,
    t: f64,
) -> Jet<P> {
    let d = V::DIM;
    let xr = seeded(x, None);
    let ut = field.eval(&xr[..d], Dual64::new(t, 1.0));
    let mut space = [[0.0; P]; 3];
    for (a, s) in space.iter_mut().enumerate().take(d) {
        let xa = seeded(x, Some(a));
        let ua = field.eval(&xa[..d], Dual64::new(t, 0.0));
        *s = ua.map(|v| v.eps);
    }
    Jet {
        value: ut.map(|v| v.re),
        time: ut.map(|v| v.eps),
        space,
    }
}

/// The residual `∂t u + Σα F̃^α ∂α u + Σα ∂α(a^α u) + B0 u − S` of a field for a model with
/// constant `F̃^α` (derivatives by automatic differentiation; `∂α(a^α u)` is expanded as
/// `a·∇u + (div a) u`). Zero for an exact solution.
///
/// Fails for a model with variable `F̃` (whose residual needs `∂α F̃^α`, not available through
/// [`Model`]).
pub fn residual<V, const P: usize, M, F>(
    model: &M,
    field: &F,
    x: V,
    t: f64,
) -> Result<State<P>, ModelError>
where
    V: Vector,
    M: Model<V, P> + ?Sized,
    F: SmoothField<P> + ?Sized,
{
    if !model.constant_flux() {
        return Err(ModelError::Unsupported(format!(
            "the residual of `{}` needs the derivatives of its variable flux matrices",
            model.name()
        )));
    }
    let j = jet(field, x, t);
    let mut r = j.time;
    for a in 0..V::DIM {
        let f = model.flux_matrix(a, x, t);
        let fu = crate::mat_vec(&f, &j.space[a]);
        for i in 0..P {
            r[i] += fu[i];
        }
    }
    if let Some((adv, div)) = model.transport(x, t) {
        for (i, ri) in r.iter_mut().enumerate() {
            *ri += div * j.value[i];
            for a in 0..V::DIM {
                *ri += adv.get(a) * j.space[a][i];
            }
        }
    }
    if let Some(b) = model.damping(x, t, &j.value) {
        for i in 0..P {
            r[i] += b[i];
        }
    }
    if let Some(s) = model.source(x, t) {
        for i in 0..P {
            r[i] -= s[i];
        }
    }
    Ok(r)
}

/// The shape `g` of one travelling mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Profile {
    /// `g(θ) = sin θ`.
    Sine,
    /// `g(θ) = exp(−θ²/(2 w²))`, with `θ` wrapped to `[−L/2, L/2)` when a period `L` is given
    /// (exact on a periodic box up to `exp(−L²/(8w²))`).
    Gaussian {
        /// Width `w > 0`.
        width: f64,
        /// Period `L > 0` of the box along the direction of travel, if any.
        period: Option<f64>,
    },
}

/// One travelling mode `r g(k·x − ω t + φ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaveMode<const P: usize> {
    /// The vector amplitude `r` (eigenvector times amplitude for a plane wave).
    pub amplitude: State<P>,
    /// The wave vector `k` (components beyond `d` are ignored; zero-padded to 3).
    pub wave_vector: [f64; 3],
    /// The angular frequency `ω` (`λ|k|` for a plane wave).
    pub frequency: f64,
    /// The phase `φ`.
    pub phase: f64,
    /// The profile `g`.
    pub profile: Profile,
}

/// A sum of travelling modes, `u(x, t) = ū + Σ_m r_m g_m(k_m·x − ω_m t + φ_m)`.
///
/// With `(ω_m/|k_m|, r_m/|r_m|)` eigenpairs of `M(k̂_m)` it is an exact solution of a
/// constant-coefficient model ([`plane_wave`], [`gaussian_pulse`]); with arbitrary `(ω, r)` it is
/// a manufactured field (see [`crate::VariableAcoustics::with_manufactured_source`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Waves<const P: usize> {
    /// The constant part `ū`.
    pub mean: State<P>,
    /// The modes.
    pub modes: Vec<WaveMode<P>>,
}

impl<const P: usize> Waves<P> {
    /// `ū + Σ modes`, checking that every number is finite and every width/period positive.
    pub fn new(mean: State<P>, modes: Vec<WaveMode<P>>) -> Result<Self, ModelError> {
        finite_components("mean", &mean)?;
        for m in &modes {
            finite_components("amplitude", &m.amplitude)?;
            finite_components("wave_vector", &m.wave_vector)?;
            finite("frequency", m.frequency)?;
            finite("phase", m.phase)?;
            if let Profile::Gaussian { width, period } = m.profile {
                positive("width", width)?;
                if let Some(l) = period {
                    positive("period", l)?;
                }
            }
        }
        Ok(Self { mean, modes })
    }

    /// The superposition `self + other` (exact if both are, by linearity).
    pub fn superpose(mut self, other: Self) -> Self {
        for i in 0..P {
            self.mean[i] += other.mean[i];
        }
        self.modes.extend(other.modes);
        self
    }
}

impl<const P: usize> SmoothField<P> for Waves<P> {
    fn eval<S: Scalar>(&self, x: &[S], t: S) -> [S; P] {
        let mut u: [S; P] = self.mean.map(S::from);
        for m in &self.modes {
            let mut theta = S::from(m.phase) - t * m.frequency;
            for (xa, ka) in x.iter().zip(m.wave_vector) {
                theta += *xa * ka;
            }
            let g = match m.profile {
                Profile::Sine => theta.sin(),
                Profile::Gaussian { width, period } => {
                    let th = match period {
                        // Subtracting a constant multiple of L keeps the derivative exact.
                        Some(l) => theta - l * (theta.re() / l).round(),
                        None => theta,
                    };
                    (-(th * th) * (0.5 / (width * width))).exp()
                }
            };
            for (ui, ri) in u.iter_mut().zip(m.amplitude) {
                *ui += g * ri;
            }
        }
        u
    }
}

/// The wave vector `k = 2π (m_1/L_1, …, m_d/L_d)` of mode `m` on the periodic box of side
/// lengths `L`.
pub fn box_wave_vector<V: Vector>(lengths: V, modes: &[i32]) -> Result<V, ModelError> {
    if modes.len() != V::DIM {
        return Err(ModelError::WrongSize {
            what: "list of box modes".to_string(),
            expected: V::DIM,
            got: modes.len(),
        });
    }
    for a in 0..V::DIM {
        positive(&format!("lengths[{a}]"), lengths.get(a))?;
    }
    Ok(V::from_fn(|a| {
        2.0 * std::f64::consts::PI * f64::from(modes[a]) / lengths.get(a)
    }))
}

/// The eigenpair `(λ_k + a·k̂, r_k)` of `M(k̂)` (index `k` in increasing order of `λ`), with the
/// uniform transport speed `a·k̂` added and `r_k` signed so that its largest entry is positive.
pub fn characteristic<V, const P: usize, M>(
    model: &M,
    direction: V,
    eigen_index: usize,
) -> Result<(f64, State<P>), ModelError>
where
    V: Vector,
    M: Model<V, P> + ?Sized,
{
    if !model.constant_flux() {
        return Err(ModelError::Unsupported(format!(
            "`{}` has variable coefficients and no plane waves; use a manufactured solution",
            model.name()
        )));
    }
    if eigen_index >= P {
        return Err(ModelError::OutOfRange {
            name: "eigen_index".to_string(),
            value: eigen_index as f64,
            reason: format!("the model has {P} eigenvalues, indices 0..{P}"),
        });
    }
    for a in 0..V::DIM {
        finite(&format!("direction[{a}]"), direction.get(a))?;
    }
    let norm = direction.norm();
    positive("|direction|", norm)?;
    let khat = direction * (1.0 / norm);
    let e = SymmetricEigen::new(&model.normal_matrix(V::ZERO, 0.0, khat));
    let mut r = e.vector(eigen_index);
    let big = r.iter().copied().fold(
        0.0_f64,
        |b, v| if v.abs() > b.abs() + 1e-12 { v } else { b },
    );
    if big < 0.0 {
        r = r.map(|v| -v);
    }
    let drift = match model.transport(V::ZERO, 0.0) {
        Some((a, _)) => a.dot(khat),
        None => 0.0,
    };
    Ok((e.values[eigen_index] + drift, r))
}

/// The plane wave `u = A r sin(k·x − λ|k| t + φ)` of eigenpair `eigen_index` of `M(k̂)`.
pub fn plane_wave<V, const P: usize, M>(
    model: &M,
    wave_vector: V,
    eigen_index: usize,
    amplitude: f64,
    phase: f64,
) -> Result<Waves<P>, ModelError>
where
    V: Vector,
    M: Model<V, P> + ?Sized,
{
    finite("amplitude", amplitude)?;
    let (lambda, r) = characteristic(model, wave_vector, eigen_index)?;
    Waves::new(
        [0.0; P],
        vec![WaveMode {
            amplitude: r.map(|v| amplitude * v),
            wave_vector: wave_vector.to_array3(),
            frequency: lambda * wave_vector.norm(),
            phase,
            profile: Profile::Sine,
        }],
    )
}

/// The Gaussian pulse `u = A r exp(−(k̂·x − λt − s0)²/(2w²))` travelling along `direction`
/// (in 1D, `direction = ±1`), optionally wrapped with period `L` along `k̂`.
pub fn gaussian_pulse<V, const P: usize, M>(
    model: &M,
    direction: V,
    eigen_index: usize,
    amplitude: f64,
    center: f64,
    width: f64,
    period: Option<f64>,
) -> Result<Waves<P>, ModelError>
where
    V: Vector,
    M: Model<V, P> + ?Sized,
{
    finite("amplitude", amplitude)?;
    finite("center", center)?;
    let (lambda, r) = characteristic(model, direction, eigen_index)?;
    let khat = direction * (1.0 / direction.norm());
    Waves::new(
        [0.0; P],
        vec![WaveMode {
            amplitude: r.map(|v| amplitude * v),
            wave_vector: khat.to_array3(),
            frequency: lambda,
            phase: -center,
            profile: Profile::Gaussian { width, period },
        }],
    )
}

/// The standard convergence-test solution of a constant-coefficient model on the box of side
/// lengths `L`: the unit-amplitude plane wave of the largest eigenvalue of `M(k̂)` with
/// `k = 2π(1/L_1, …, 1/L_d)`.
pub fn convergence_wave<V, const P: usize, M>(model: &M, lengths: V) -> Result<Waves<P>, ModelError>
where
    V: Vector,
    M: Model<V, P> + ?Sized,
{
    let k = box_wave_vector(lengths, &[1; 3][..V::DIM])?;
    plane_wave(model, k, P - 1, 1.0, 0.0)
}
