//! Radial smoothing kernels `ζ^ε(r) = σ_d ε^{-d} φ(|r|/ε)` for d = 1, 2, 3.
//!
//! Conventions (`docs/theory.md` §3, the usual SPH ones): with `q = |r|/ε`, the Wendland C2, C4,
//! C6 kernels and the cubic (M4) B-spline have support `q < 2`, the quintic (M6) B-spline `q < 3`,
//! and the Gaussian is truncated at `q = 3` (and renormalised so that it still integrates to one).
//! Wendland kernels use their own 1D polynomials: the 2D/3D ones are not positive definite in 1D.
//! `σ_d` makes `∫_{R^d} ζ^ε = 1`.
//!
//! This crate has no dependency on the rest of rsph: the gradient works for any vector type with a
//! scalar product `r * f64`.
//!
//! ```
//! use rsph_kernels::{Kernel, KernelKind};
//!
//! let w = Kernel::new(KernelKind::WendlandC2, 2, 0.1)?;
//! assert_eq!(w.support_radius(), 0.2);
//! assert_eq!(w.value(0.25), 0.0); // outside the support
//! // ∇ζ(r) = F(|r|) r with F = ζ'(|r|)/|r| < 0: the gradient points back towards the centre.
//! let r = [0.03, 0.04];
//! let f = w.gradient_factor(0.05);
//! let g = r.map(|c| c * f);
//! assert!(g[0] < 0.0 && g[1] < 0.0);
//! // A block of distances in one call (the family is dispatched once, the loop vectorises).
//! let mut fs = [1.0; 3];
//! w.gradient_factors(&[0.0, 0.05, 0.3], &mut fs);
//! assert_eq!((fs[1], fs[2]), (f, 0.0));
//! // Any type with `* f64` works directly, e.g. f64 in 1D.
//! let k1 = Kernel::new(KernelKind::CubicSpline, 1, 0.1)?;
//! assert_eq!(k1.gradient(-0.05, 0.05), -0.05 * k1.gradient_factor(0.05));
//! # Ok::<(), rsph_kernels::KernelError>(())
//! ```

use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// The kernel families of `docs/theory.md` §3.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum KernelKind {
    /// Wendland C2, support `q < 2` (the default).
    #[default]
    WendlandC2,
    /// Wendland C4, support `q < 2`.
    WendlandC4,
    /// Wendland C6, support `q < 2`.
    WendlandC6,
    /// Cubic (M4) B-spline, support `q < 2`.
    CubicSpline,
    /// Quintic (M6) B-spline, support `q < 3`.
    QuinticSpline,
    /// `exp(−q²)` truncated at `q = 3` and renormalised.
    Gaussian,
}

impl KernelKind {
    /// Every kernel, in a fixed order.
    pub const ALL: [KernelKind; 6] = [
        KernelKind::WendlandC2,
        KernelKind::WendlandC4,
        KernelKind::WendlandC6,
        KernelKind::CubicSpline,
        KernelKind::QuinticSpline,
        KernelKind::Gaussian,
    ];

    /// The name used in configuration files (`wendland-c2`, …, `gaussian`).
    pub fn name(self) -> &'static str {
        match self {
            KernelKind::WendlandC2 => "wendland-c2",
            KernelKind::WendlandC4 => "wendland-c4",
            KernelKind::WendlandC6 => "wendland-c6",
            KernelKind::CubicSpline => "cubic-spline",
            KernelKind::QuinticSpline => "quintic-spline",
            KernelKind::Gaussian => "gaussian",
        }
    }

    /// The support radius in units of ε, `κ`: 2, or 3 for the quintic spline and the Gaussian.
    pub fn support(self) -> f64 {
        match self {
            KernelKind::QuinticSpline | KernelKind::Gaussian => 3.0,
            _ => 2.0,
        }
    }

    /// Whether `φ ≥ 0` everywhere (true for all of these kernels).
    pub fn is_positive(self) -> bool {
        true
    }
}

impl fmt::Display for KernelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for KernelKind {
    type Err = KernelError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        KernelKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| KernelError::UnknownKernel(s.to_owned()))
    }
}

/// Errors when building a kernel.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KernelError {
    /// A dimension other than 1, 2, 3.
    #[error("kernels exist for dimensions 1, 2 and 3, not {0}")]
    InvalidDimension(usize),
    /// A smoothing length that is not finite and positive.
    #[error("smoothing length ε = {0} is not finite and positive")]
    InvalidSmoothingLength(f64),
    /// An unknown kernel name.
    #[error(
        "unknown kernel '{0}' (known: wendland-c2, wendland-c4, wendland-c6, cubic-spline, quintic-spline, gaussian)"
    )]
    UnknownKernel(String),
}

/// `erf(3)`, for the truncated Gaussian's normalisation (checked by quadrature in the tests).
const ERF_3: f64 = 0.999_977_909_503_001_4;

/// A kernel of a given family, dimension and smoothing length ε.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kernel {
    kind: KernelKind,
    dim: usize,
    eps: f64,
    inv_eps: f64,
    /// `σ_d ε^{-d}`.
    value_scale: f64,
    /// `σ_d ε^{-d-1}`.
    derivative_scale: f64,
    /// `σ_d ε^{-d-2}`.
    factor_scale: f64,
    support_radius: f64,
}

impl Kernel {
    /// The kernel `ζ^ε` of family `kind` in dimension `dim` with smoothing length `eps`.
    ///
    /// # Errors
    /// [`KernelError::InvalidDimension`] unless `dim ∈ {1, 2, 3}`;
    /// [`KernelError::InvalidSmoothingLength`] unless `eps` is finite and positive.
    pub fn new(kind: KernelKind, dim: usize, eps: f64) -> Result<Self, KernelError> {
        if !(1..=3).contains(&dim) {
            return Err(KernelError::InvalidDimension(dim));
        }
        if !(eps.is_finite() && eps > 0.0) {
            return Err(KernelError::InvalidSmoothingLength(eps));
        }
        let sigma = normalisation(kind, dim);
        let value_scale = sigma / eps.powi(dim as i32);
        Ok(Self {
            kind,
            dim,
            eps,
            inv_eps: 1.0 / eps,
            value_scale,
            derivative_scale: value_scale / eps,
            factor_scale: value_scale / (eps * eps),
            support_radius: kind.support() * eps,
        })
    }

    /// The family.
    pub fn kind(&self) -> KernelKind {
        self.kind
    }
    /// The dimension d.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// The smoothing length ε.
    pub fn smoothing_length(&self) -> f64 {
        self.eps
    }
    /// The support radius `κ ε`: `ζ^ε(r) = 0` for `|r| ≥ κ ε`.
    pub fn support_radius(&self) -> f64 {
        self.support_radius
    }

    /// `ζ^ε(r) = σ_d ε^{-d} φ(r/ε)` for a distance `r ≥ 0`.
    #[inline]
    pub fn value(&self, r: f64) -> f64 {
        self.value_scale * shape(self.kind, self.dim, r * self.inv_eps)
    }

    /// The radial derivative `dζ^ε/dr = σ_d ε^{-d-1} φ'(r/ε)` for `r ≥ 0`.
    #[inline]
    pub fn derivative(&self, r: f64) -> f64 {
        self.derivative_scale * shape_derivative(self.kind, self.dim, r * self.inv_eps)
    }

    /// `F(r) = (dζ^ε/dr)(r) / r = σ_d ε^{-d-2} φ'(q)/q`, so that `∇ζ^ε(r) = F(|r|) r`. `φ'(q)/q`
    /// is evaluated in closed form (no division for the Wendland kernels, the Gaussian and the
    /// inner cubic piece); at `r = 0` it is finite, so `∇ζ^ε(0) = F(0) · 0 = 0`.
    #[inline(always)]
    pub fn gradient_factor(&self, r: f64) -> f64 {
        self.factor_scale * shape_derivative_over_q(self.kind, self.dim, r * self.inv_eps)
    }

    /// `out_k = F(r_k)` for every distance of `r` (the pair loops of a solver evaluate the kernel
    /// a block of neighbours at a time). Bitwise the same values as [`Kernel::gradient_factor`];
    /// the family is dispatched once per call, so the loop over `r` is branch-light and
    /// vectorisable. Only the first `min(r.len(), out.len())` entries are written.
    pub fn gradient_factors(&self, r: &[f64], out: &mut [f64]) {
        #[inline(always)]
        fn fill(
            kind: KernelKind,
            dim: usize,
            scale: f64,
            inv_eps: f64,
            r: &[f64],
            out: &mut [f64],
        ) {
            for (o, &r) in out.iter_mut().zip(r) {
                *o = scale * shape_derivative_over_q(kind, dim, r * inv_eps);
            }
        }
        use KernelKind::*;
        let (scale, inv) = (self.factor_scale, self.inv_eps);
        match (self.kind, self.dim) {
            (WendlandC2, 1) => fill(WendlandC2, 1, scale, inv, r, out),
            (WendlandC2, _) => fill(WendlandC2, 2, scale, inv, r, out),
            (WendlandC4, 1) => fill(WendlandC4, 1, scale, inv, r, out),
            (WendlandC4, _) => fill(WendlandC4, 2, scale, inv, r, out),
            (WendlandC6, 1) => fill(WendlandC6, 1, scale, inv, r, out),
            (WendlandC6, _) => fill(WendlandC6, 2, scale, inv, r, out),
            (CubicSpline, d) => fill(CubicSpline, d, scale, inv, r, out),
            (QuinticSpline, d) => fill(QuinticSpline, d, scale, inv, r, out),
            (Gaussian, d) => fill(Gaussian, d, scale, inv, r, out),
        }
    }

    /// [`Kernel::gradient_factor`] of the same family with the smoothing length `s ε`:
    /// `F_{sε}(r) = s^{-d-2} σ_d ε^{-d-2} φ'(q)/q` at `q = r/(s ε)`, for per-particle widths
    /// (`docs/theory.md` §3). Bitwise [`Kernel::gradient_factor`] for `s = 1`.
    #[inline]
    pub fn gradient_factor_widened(&self, r: f64, s: f64) -> f64 {
        self.factor_scale
            * s.powi(-(self.dim as i32) - 2)
            * shape_derivative_over_q(self.kind, self.dim, r * self.inv_eps / s)
    }

    /// [`Kernel::value`] with the smoothing length `s ε`: `s^{-d} σ_d ε^{-d} φ(r/(s ε))`.
    /// Bitwise [`Kernel::value`] for `s = 1`.
    #[inline]
    pub fn value_widened(&self, r: f64, s: f64) -> f64 {
        self.value_scale
            * s.powi(-(self.dim as i32))
            * shape(self.kind, self.dim, r * self.inv_eps / s)
    }

    /// `∇ζ^ε(r) = (dζ^ε/dr)(|r|) r/|r|`, given the vector `r` and its norm `|r|`.
    #[inline(always)]
    pub fn gradient<V: std::ops::Mul<f64, Output = V>>(&self, r: V, norm: f64) -> V {
        r * self.gradient_factor(norm)
    }
}

/// `σ_d` such that `σ_d ∫ φ(|q|) dq = 1` over R^d.
fn normalisation(kind: KernelKind, dim: usize) -> f64 {
    use KernelKind::*;
    match (kind, dim) {
        (WendlandC2, 1) => 5.0 / 8.0,
        (WendlandC2, 2) => 7.0 / (4.0 * PI),
        (WendlandC2, _) => 21.0 / (16.0 * PI),
        (WendlandC4, 1) => 3.0 / 4.0,
        (WendlandC4, 2) => 9.0 / (4.0 * PI),
        (WendlandC4, _) => 495.0 / (256.0 * PI),
        (WendlandC6, 1) => 55.0 / 64.0,
        (WendlandC6, 2) => 78.0 / (28.0 * PI),
        (WendlandC6, _) => 1365.0 / (512.0 * PI),
        (CubicSpline, 1) => 2.0 / 3.0,
        (CubicSpline, 2) => 10.0 / (7.0 * PI),
        (CubicSpline, _) => 1.0 / PI,
        (QuinticSpline, 1) => 1.0 / 120.0,
        (QuinticSpline, 2) => 7.0 / (478.0 * PI),
        (QuinticSpline, _) => 1.0 / (120.0 * PI),
        // ∫_{|q|<3} e^{-q²}: √π erf 3, π (1 − e^{-9}), π^{3/2} erf 3 − 6π e^{-9}.
        (Gaussian, 1) => 1.0 / (PI.sqrt() * ERF_3),
        (Gaussian, 2) => 1.0 / (PI * (1.0 - (-9.0f64).exp())),
        (Gaussian, _) => 1.0 / (PI.powf(1.5) * ERF_3 - 6.0 * PI * (-9.0f64).exp()),
    }
}

/// The shape `φ(q)` (unnormalised).
#[inline]
fn shape(kind: KernelKind, dim: usize, q: f64) -> f64 {
    use KernelKind::*;
    match kind {
        WendlandC2 | WendlandC4 | WendlandC6 => {
            let s = 0.5 * q;
            if s >= 1.0 {
                return 0.0;
            }
            let t = 1.0 - s;
            match (kind, dim) {
                (WendlandC2, 1) => t.powi(3) * (1.0 + 3.0 * s),
                (WendlandC2, _) => t.powi(4) * (1.0 + 4.0 * s),
                (WendlandC4, 1) => t.powi(5) * (1.0 + s * (5.0 + 8.0 * s)),
                (WendlandC4, _) => t.powi(6) * (1.0 + s * (6.0 + s * 35.0 / 3.0)),
                (_, 1) => t.powi(7) * (1.0 + s * (7.0 + s * (19.0 + 21.0 * s))),
                _ => t.powi(8) * (1.0 + s * (8.0 + s * (25.0 + 32.0 * s))),
            }
        }
        CubicSpline => {
            if q < 1.0 {
                1.0 - q * q * (1.5 - 0.75 * q)
            } else if q < 2.0 {
                0.25 * (2.0 - q).powi(3)
            } else {
                0.0
            }
        }
        QuinticSpline => {
            if q >= 3.0 {
                return 0.0;
            }
            let mut v = (3.0 - q).powi(5);
            if q < 2.0 {
                v -= 6.0 * (2.0 - q).powi(5);
            }
            if q < 1.0 {
                v += 15.0 * (1.0 - q).powi(5);
            }
            v
        }
        Gaussian => {
            if q < 3.0 {
                (-q * q).exp()
            } else {
                0.0
            }
        }
    }
}

/// `φ'(q)`.
#[inline]
fn shape_derivative(kind: KernelKind, dim: usize, q: f64) -> f64 {
    use KernelKind::*;
    match kind {
        WendlandC2 | WendlandC4 | WendlandC6 => {
            let s = 0.5 * q;
            if s >= 1.0 {
                return 0.0;
            }
            let t = 1.0 - s;
            // d/dq = ½ d/ds.
            0.5 * match (kind, dim) {
                (WendlandC2, 1) => -12.0 * s * t * t,
                (WendlandC2, _) => -20.0 * s * t.powi(3),
                (WendlandC4, 1) => -14.0 * s * t.powi(4) * (1.0 + 4.0 * s),
                (WendlandC4, _) => -(56.0 / 3.0) * s * t.powi(5) * (1.0 + 5.0 * s),
                (_, 1) => -6.0 * s * t.powi(6) * (3.0 + s * (18.0 + 35.0 * s)),
                _ => -22.0 * s * t.powi(7) * (1.0 + s * (7.0 + 16.0 * s)),
            }
        }
        CubicSpline => {
            if q < 1.0 {
                q * (2.25 * q - 3.0)
            } else if q < 2.0 {
                -0.75 * (2.0 - q).powi(2)
            } else {
                0.0
            }
        }
        QuinticSpline => {
            if q >= 3.0 {
                return 0.0;
            }
            let mut v = -5.0 * (3.0 - q).powi(4);
            if q < 2.0 {
                v += 30.0 * (2.0 - q).powi(4);
            }
            if q < 1.0 {
                v -= 75.0 * (1.0 - q).powi(4);
            }
            v
        }
        Gaussian => {
            if q < 3.0 {
                -2.0 * q * (-q * q).exp()
            } else {
                0.0
            }
        }
    }
}

/// `φ'(q)/q`, finite at `q = 0`.
#[inline(always)]
fn shape_derivative_over_q(kind: KernelKind, dim: usize, q: f64) -> f64 {
    use KernelKind::*;
    match kind {
        WendlandC2 | WendlandC4 | WendlandC6 => {
            let s = 0.5 * q;
            // t = 0 outside the support (s ≥ 1) makes the polynomial vanish without a branch
            // (a select; a NaN distance stays NaN).
            let t = if s >= 1.0 { 0.0 } else { 1.0 - s };
            // φ'(q)/q = ¼ f'(s)/s with f' the s-derivative of the Wendland polynomial.
            match (kind, dim) {
                (WendlandC2, 1) => -3.0 * t * t,
                (WendlandC2, _) => -5.0 * t.powi(3),
                (WendlandC4, 1) => -3.5 * t.powi(4) * (1.0 + 4.0 * s),
                (WendlandC4, _) => -(14.0 / 3.0) * t.powi(5) * (1.0 + 5.0 * s),
                (_, 1) => -1.5 * t.powi(6) * (3.0 + s * (18.0 + 35.0 * s)),
                _ => -5.5 * t.powi(7) * (1.0 + s * (7.0 + 16.0 * s)),
            }
        }
        CubicSpline => {
            if q < 1.0 {
                2.25 * q - 3.0
            } else if q < 2.0 {
                -0.75 * (2.0 - q).powi(2) / q
            } else {
                0.0
            }
        }
        QuinticSpline => {
            // φ'(0) = 0 and φ''(0) = 20·27 − 120·8 + 300 = −120.
            if q > 0.0 {
                shape_derivative(kind, dim, q) / q
            } else {
                -120.0
            }
        }
        Gaussian => {
            if q < 3.0 {
                -2.0 * (-q * q).exp()
            } else {
                0.0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Composite Gauss–Legendre quadrature (5 points per panel) of `f` over `[a, b]`, exact for
    /// polynomials of degree ≤ 9 on each panel.
    fn gauss_legendre(f: impl Fn(f64) -> f64, a: f64, b: f64, panels: usize) -> f64 {
        let nodes = [
            (0.0, 128.0 / 225.0),
            (
                -(5.0 - 2.0 * (10.0f64 / 7.0).sqrt()).sqrt() / 3.0,
                (322.0 + 13.0 * 70f64.sqrt()) / 900.0,
            ),
            (
                (5.0 - 2.0 * (10.0f64 / 7.0).sqrt()).sqrt() / 3.0,
                (322.0 + 13.0 * 70f64.sqrt()) / 900.0,
            ),
            (
                -(5.0 + 2.0 * (10.0f64 / 7.0).sqrt()).sqrt() / 3.0,
                (322.0 - 13.0 * 70f64.sqrt()) / 900.0,
            ),
            (
                (5.0 + 2.0 * (10.0f64 / 7.0).sqrt()).sqrt() / 3.0,
                (322.0 - 13.0 * 70f64.sqrt()) / 900.0,
            ),
        ];
        let h = (b - a) / panels as f64;
        (0..panels)
            .map(|p| {
                let (lo, hi) = (a + p as f64 * h, a + (p + 1) as f64 * h);
                let (m, r) = (0.5 * (lo + hi), 0.5 * (hi - lo));
                nodes
                    .iter()
                    .map(|&(x, w)| w * r * f(m + r * x))
                    .sum::<f64>()
            })
            .sum()
    }

    /// `∫_{R^d} ζ` as a radial integral `∫_0^κε ζ(r) |S^{d−1}| r^{d−1} dr`, with panels aligned on
    /// the spline knots (q = 1, 2) so the piecewise polynomials are integrated exactly; the
    /// Gaussian uses 400 panels. Everything here is computed from `value`, not from `σ_d`.
    fn integral(k: &Kernel) -> f64 {
        let eps = k.smoothing_length();
        let sphere = match k.dim() {
            1 => 2.0,
            2 => 2.0 * PI,
            _ => 4.0 * PI,
        };
        let d = k.dim() as i32;
        let knots = k.kind().support() as usize;
        (0..knots)
            .map(|m| {
                gauss_legendre(
                    |r| sphere * r.powi(d - 1) * k.value(r),
                    m as f64 * eps,
                    (m + 1) as f64 * eps,
                    if k.kind() == KernelKind::Gaussian {
                        400
                    } else {
                        4
                    },
                )
            })
            .sum()
    }

    #[test]
    fn integrates_to_one_in_every_dimension() {
        for kind in KernelKind::ALL {
            for dim in 1..=3 {
                for eps in [0.013, 1.0, 7.5] {
                    let k = Kernel::new(kind, dim, eps).unwrap();
                    let i = integral(&k);
                    assert!((i - 1.0).abs() < 1e-10, "{kind} d={dim} ε={eps}: ∫ζ = {i}");
                }
            }
        }
    }

    #[test]
    fn derivative_matches_central_differences() {
        // Central difference error ≈ (δ²/6) |ζ'''|: with δ = 1e-5 ε and ζ''' = O(ε^{-d-3}),
        // relative error ~1e-10; 1e-6 of the derivative's scale leaves room for round-off
        // (which is ~1e-16 / 1e-5 = 1e-11 relative).
        for kind in KernelKind::ALL {
            for dim in 1..=3 {
                let eps = 0.7;
                let k = Kernel::new(kind, dim, eps).unwrap();
                let scale = k.derivative_scale;
                let kappa = kind.support();
                for step in 1..200 {
                    let q = kappa * step as f64 / 200.0;
                    // Skip the cut of the truncated Gaussian, where ζ jumps.
                    if kind == KernelKind::Gaussian && (q - 3.0).abs() < 0.02 {
                        continue;
                    }
                    let r = q * eps;
                    let dr = 1e-5 * eps;
                    let fd = (k.value(r + dr) - k.value(r - dr)) / (2.0 * dr);
                    let an = k.derivative(r);
                    assert!(
                        (fd - an).abs() < 1e-6 * scale,
                        "{kind} d={dim} q={q}: fd {fd} vs {an}"
                    );
                }
            }
        }
    }

    #[test]
    fn gradient_factor_is_the_derivative_over_r() {
        // The closed forms of φ'(q)/q against the plain quotient, and their limit at 0.
        for kind in KernelKind::ALL {
            for dim in 1..=3 {
                let k = Kernel::new(kind, dim, 0.4).unwrap();
                for step in 1..300 {
                    let r = k.support_radius() * step as f64 / 300.0;
                    let f = k.gradient_factor(r);
                    let expected = k.derivative(r) / r;
                    assert!(
                        (f - expected).abs() <= 1e-13 * k.factor_scale,
                        "{kind} d={dim} r={r}: {f} vs {expected}"
                    );
                }
                let tiny = 1e-7 * k.smoothing_length();
                let limit = k.derivative(tiny) / tiny;
                assert!(
                    (k.gradient_factor(0.0) - limit).abs() <= 1e-6 * k.factor_scale,
                    "{kind} d={dim} at 0"
                );
            }
        }
    }

    #[test]
    fn batch_factors_are_the_scalar_ones() {
        // Inside, on and outside the support, and a NaN distance.
        for kind in KernelKind::ALL {
            for dim in 1..=3 {
                let k = Kernel::new(kind, dim, 0.3).unwrap();
                let mut r: Vec<f64> = (0..=40)
                    .map(|m| 1.2 * k.support_radius() * m as f64 / 40.0)
                    .collect();
                r.push(f64::NAN);
                let mut out = vec![1.0; r.len()];
                k.gradient_factors(&r, &mut out);
                for (&x, &f) in r.iter().zip(&out) {
                    let g = k.gradient_factor(x);
                    assert!(
                        f.to_bits() == g.to_bits() || (f.is_nan() && g.is_nan()),
                        "{kind} d={dim} r={x}: {f} vs {g}"
                    );
                }
                assert_eq!(out[40], 0.0, "{kind} d={dim}: outside the support");
            }
        }
    }

    #[test]
    fn gradient_vanishes_at_zero_and_points_along_r() {
        for kind in KernelKind::ALL {
            for dim in 1..=3 {
                let k = Kernel::new(kind, dim, 0.5).unwrap();
                assert_eq!(k.gradient(V3([0.0; 3]), 0.0), V3([0.0; 3]));
                // ∇ζ(r) = ζ'(|r|) r/|r| for r = (0.3, −0.4, 0), |r| = 0.5.
                let g = k.gradient(V3([0.3, -0.4, 0.0]), 0.5);
                let d = k.derivative(0.5);
                assert!((g.0[0] - d * 0.6).abs() < 1e-15 && (g.0[1] + d * 0.8).abs() < 1e-15);
                assert!(d <= 0.0, "{kind} d={dim}: kernel must decrease");
            }
        }
    }

    #[test]
    fn positive_inside_support_zero_outside() {
        for kind in KernelKind::ALL {
            for dim in 1..=3 {
                let k = Kernel::new(kind, dim, 1.0).unwrap();
                for step in 0..1000 {
                    let r = k.support_radius() * step as f64 / 1000.0;
                    assert!(k.value(r) > 0.0, "{kind} d={dim} r={r}");
                }
                assert_eq!(k.value(k.support_radius()), 0.0);
                assert_eq!(k.value(10.0), 0.0);
                assert_eq!(k.derivative(k.support_radius() * 1.01), 0.0);
            }
        }
    }

    #[test]
    fn names_round_trip_and_bad_input_is_rejected() {
        for kind in KernelKind::ALL {
            assert_eq!(kind.name().parse::<KernelKind>().unwrap(), kind);
        }
        assert!(
            "wendland"
                .parse::<KernelKind>()
                .unwrap_err()
                .to_string()
                .contains("wendland-c2")
        );
        assert_eq!(
            Kernel::new(KernelKind::Gaussian, 4, 1.0),
            Err(KernelError::InvalidDimension(4))
        );
        assert!(Kernel::new(KernelKind::Gaussian, 2, 0.0).is_err());
        assert!(Kernel::new(KernelKind::Gaussian, 2, f64::NAN).is_err());
    }

    #[test]
    fn widened_kernels_are_kernels_of_the_wider_length() {
        // Against kernels built with the length s ε: the same formulas with other roundings of
        // the constants and of q, so they agree to a few ulps of the peak values ζ(0) and
        // |F(0)| (the spline polynomials cancel terms up to 4× their result: 1e-13 leaves a
        // factor 100 of room); s = 1 is bitwise the plain kernel.
        for kind in KernelKind::ALL {
            for dim in 1..=3 {
                let k = Kernel::new(kind, dim, 0.3).unwrap();
                for s in [1.0, 1.37, 4.0] {
                    let wide = Kernel::new(kind, dim, 0.3 * s).unwrap();
                    let (peak_f, peak_v) = (wide.gradient_factor(0.0).abs(), wide.value(0.0));
                    for step in 0..=100 {
                        let r = wide.support_radius() * step as f64 / 90.0;
                        let (f, v) = (k.gradient_factor_widened(r, s), k.value_widened(r, s));
                        if s == 1.0 {
                            assert_eq!(f.to_bits(), k.gradient_factor(r).to_bits());
                            assert_eq!(v.to_bits(), k.value(r).to_bits());
                        }
                        let (fw, vw) = (wide.gradient_factor(r), wide.value(r));
                        assert!(
                            (f - fw).abs() <= 1e-13 * peak_f,
                            "{kind} {dim} {s} {r}: {f} {fw}"
                        );
                        assert!(
                            (v - vw).abs() <= 1e-13 * peak_v,
                            "{kind} {dim} {s} {r}: {v} {vw}"
                        );
                    }
                }
            }
        }
    }

    /// A minimal 3-vector to exercise the generic gradient.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct V3([f64; 3]);
    impl std::ops::Mul<f64> for V3 {
        type Output = V3;
        fn mul(self, s: f64) -> V3 {
            V3(self.0.map(|c| c * s))
        }
    }
}
