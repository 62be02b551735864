//! Friedrichs systems for rsph: the linear symmetric hyperbolic PDEs
//!
//! `∂t u + Σα ∂α(a^α u) + Σα ∂α(F̃^α u) + B0 u = S`   (Lanson & Vila 2005, eq. (1)),
//!
//! `u(x, t) ∈ R^p`, `F̃^α` symmetric, that the renormalized particle scheme solves.
//!
//! - [`Model`] is everything the scheme needs from a system: `F̃^α(x, t)`, the transport field
//!   `a`, `B0`, `S`, and the normal flux `M(n) = Σα F̃^α n^α` applied to a state, `|M(n)|`
//!   applied to a state and `ρ(M(n))`.
//! - The built-in models ([`Advection`], [`LagrangianAdvection`], [`CompressiveAdvection`],
//!   [`Acoustics`], [`Maxwell`], [`MaxwellTe`], [`MaxwellTm`], [`Elastodynamics`],
//!   [`LinearizedEuler`], [`General`], [`VariableAcoustics`], and the [`Transported`] wrapper)
//!   give `M(n) u` and `|M(n)| u` in closed form, except [`General`], which uses the symmetric
//!   eigendecomposition of [`eigen`].
//! - [`exact`] holds the exact solutions: plane waves `r g(k·x − λ|k| t)` from the eigenpairs of
//!   `M(k̂)`, Gaussian pulses and manufactured fields whose source is computed by automatic
//!   differentiation.
//! - [`registry`] lists the built-in models by name and builds one from its [`Parameters`]
//!   (each model file describes itself in the [`catalogue`] format: parameters with defaults,
//!   exact-solution families).
//!
//! Every constructor is checked and returns [`ModelError`] on bad input (non-finite or
//! non-positive parameters, non-symmetric matrices), naming the parameter or entry.
//!
//! # Example
//!
//! ```
//! use glam::DVec2;
//! use rsph_models::{Acoustics, ExactSolution, Model};
//!
//! let model = Acoustics::new(2.0)?;
//! let n = DVec2::new(0.6, 0.8); // unit normal
//! let u = [1.0, 0.5, -0.5];     // (q, v_x, v_y)
//! // M(n) u = c0 (n·v, q n) and |M(n)| u = c0 (q, n (n·v)).
//! let flux = model.normal_flux(DVec2::ZERO, 0.0, n, &u);
//! let abs = model.normal_flux_abs(DVec2::ZERO, 0.0, n, &u);
//! for (computed, expected) in flux.iter().chain(&abs).zip([-0.2, 1.2, 1.6, 2.0, -0.12, -0.16]) {
//!     assert!((computed - expected).abs() < 1e-15);
//! }
//! assert_eq!(model.max_speed(DVec2::ZERO, 0.0, n), 2.0);
//!
//! // A plane wave of speed +c0 on the unit box is an exact solution.
//! let wave = model.convergence_solution(DVec2::new(1.0, 1.0))?;
//! let x = DVec2::new(0.3, 0.1);
//! let period = 1.0 / (2.0 * 2f64.sqrt()); // |k| = 2π√2, ω = c0 |k|
//! let (a, b) = (wave.value(x, 0.0), wave.value(x, period));
//! assert!((a[0] - b[0]).abs() < 1e-12);
//!
//! // Bad input is an error, not a panic.
//! assert!(Acoustics::new(-1.0).is_err());
//! # Ok::<(), rsph_models::ModelError>(())
//! ```

// Dense p × p matrix code reads best with explicit indices.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod boundary;
pub mod catalogue;
pub mod eigen;
mod error;
pub mod exact;
mod model;
pub mod models;
pub mod parameters;
pub mod registry;
pub mod special;

pub use boundary::Condition;
pub use error::{ModelError, SYMMETRY_TOL, check_symmetric};
pub use exact::{ExactSolution, Scalar, SmoothField, Waves};
pub use model::{Mat, Model, State, Variable, VariableKind, mat_vec};
pub use models::acoustics::Acoustics;
pub use models::advection::{Advection, LagrangianAdvection};
pub use models::compressive_advection::CompressiveAdvection;
pub use models::elastodynamics::Elastodynamics;
pub use models::general::General;
pub use models::linearized_euler::LinearizedEuler;
pub use models::maxwell::{Maxwell, MaxwellTe, MaxwellTm};
pub use models::transported::Transported;
pub use models::variable_acoustics::{Damping, VariableAcoustics};
pub use num_dual::{Dual64, DualNum};
pub use parameters::{ParameterValue, Parameters};
