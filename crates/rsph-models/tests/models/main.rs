//! Physics tests of the built-in models, each against an independent expectation, one binary:
//! wave speeds and closed forms (`speeds`), exact solutions (`solutions`), input checks and the
//! registry (`input`), boundary conditions (`boundary`).
//!
//! Tolerances: all test data have entries of order one (speeds ≤ 3, |u| ≤ 1, |k| ≤ 25). The
//! closed forms and the Jacobi fallback are backward stable, so they agree to a few p·ε ≈ 1e-15;
//! the bound 1e-12 leaves three orders of margin while any wrong formula is off by O(1).
//! PDE residuals combine terms of size |k|·speed ≈ 60 computed to ε each (≈ 1e-14); 1e-10 is
//! the bound required of exact solutions.

#![allow(clippy::needless_range_loop)]

use glam::{DMat3, DVec2, DVec3};
use rsph_geometry::Vector;
use rsph_models::eigen::{SymmetricEigen, abs_matrix, spectral_radius};
use rsph_models::exact::{
    self, ExactSolution, SmoothField, box_wave_vector, gaussian_pulse, jet, plane_wave,
};
use rsph_models::models::elastodynamics::stress_basis;
use rsph_models::{
    Acoustics, Advection, CompressiveAdvection, Damping, Dual64, Elastodynamics, General,
    LagrangianAdvection, LinearizedEuler, Mat, Maxwell, MaxwellTe, MaxwellTm, Model, ModelError,
    State, Transported, VariableAcoustics, mat_vec,
};

/// splitmix64: a seeded, reproducible generator.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }

    fn vector<V: Vector>(&mut self, lo: f64, hi: f64) -> V {
        V::from_fn(|_| self.uniform(lo, hi))
    }

    fn unit<V: Vector>(&mut self) -> V {
        loop {
            let v: V = self.vector(-1.0, 1.0);
            let n = v.norm();
            if n > 0.1 {
                return v * (1.0 / n);
            }
        }
    }

    fn state<const P: usize>(&mut self) -> State<P> {
        std::array::from_fn(|_| self.uniform(-1.0, 1.0))
    }
}

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{what}: component {i}: {x} vs {y}");
    }
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

mod boundary;
mod input;
mod solutions;
mod speeds;
