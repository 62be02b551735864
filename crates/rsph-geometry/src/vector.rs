//! The dimension abstraction: one trait for points/vectors of R^d and one for d × d matrices.
//!
//! `f64` is the 1D vector (and the 1 × 1 matrix), glam's `DVec2`/`DVec3` the 2D/3D vectors and
//! `DMat2`/`DMat3` the matrices. Every algorithm of rsph is written once against [`Vector`] and
//! monomorphised for d = 1, 2, 3; nothing is boxed or dynamically sized.

use glam::{DMat2, DMat3, DVec2, DVec3};
use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// A vector of R^d, d = [`Vector::DIM`] ∈ {1, 2, 3}.
pub trait Vector:
    Copy
    + Debug
    + Default
    + PartialEq
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
    + AddAssign
    + SubAssign
{
    /// The space dimension d.
    const DIM: usize;
    /// The zero vector.
    const ZERO: Self;
    /// The d × d matrix type acting on this vector type.
    type Matrix: Matrix<Self>;

    /// The vector whose components are `f(0), …, f(d − 1)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// Component `axis` (`axis < d`; panics otherwise, as slice indexing does).
    fn get(self, axis: usize) -> f64;
    /// Sets component `axis`.
    fn set(&mut self, axis: usize, value: f64);
    /// Euclidean inner product `a · b`.
    fn dot(self, other: Self) -> f64;
    /// Outer product `a bᵀ`, the matrix with entries `a^α b^β`.
    fn outer(self, other: Self) -> Self::Matrix;

    /// `|a|²`.
    #[inline]
    fn norm_squared(self) -> f64 {
        self.dot(self)
    }
    /// Euclidean norm `|a|`.
    #[inline]
    fn norm(self) -> f64 {
        self.norm_squared().sqrt()
    }
    /// The vector with every component equal to `value`.
    #[inline]
    fn splat(value: f64) -> Self {
        Self::from_fn(|_| value)
    }
    /// The components padded with zeros to three (for output formats that always store 3D points).
    #[inline]
    fn to_array3(self) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (axis, o) in out.iter_mut().enumerate().take(Self::DIM) {
            *o = self.get(axis);
        }
        out
    }
    /// Component-wise product.
    #[inline]
    fn component_mul(self, other: Self) -> Self {
        Self::from_fn(|a| self.get(a) * other.get(a))
    }
    /// True when every component is finite.
    #[inline]
    fn is_finite_vector(self) -> bool {
        (0..Self::DIM).all(|a| self.get(a).is_finite())
    }
}

/// A d × d real matrix acting on the vector type `V`.
pub trait Matrix<V>:
    Copy
    + Debug
    + PartialEq
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Mul<f64, Output = Self>
    + AddAssign
{
    /// The dimension d.
    const DIM: usize;
    /// The zero matrix.
    const ZERO: Self;
    /// The identity matrix.
    const IDENTITY: Self;

    /// The matrix with entries `f(row, col)`.
    fn from_fn(f: impl FnMut(usize, usize) -> f64) -> Self;
    /// Entry `(row, col)`.
    fn get(&self, row: usize, col: usize) -> f64;
    /// Matrix–vector product `M v`.
    fn mul_vec(&self, v: V) -> V;
    /// Determinant.
    fn determinant(&self) -> f64;
    /// Inverse by the adjugate formula. The caller checks invertibility first
    /// (see [`Matrix::reciprocal_condition`]); a singular matrix gives non-finite entries.
    fn inverse(&self) -> Self;
    /// Transpose.
    fn transpose(&self) -> Self;

    /// Induced 1-norm `max_col Σ_row |m_row,col|`.
    fn norm_one(&self) -> f64 {
        let d = Self::DIM;
        (0..d)
            .map(|c| (0..d).map(|r| self.get(r, c).abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// Reciprocal condition number in the 1-norm, `1 / (‖M‖₁ ‖M⁻¹‖₁)` ∈ [0, 1].
    ///
    /// Returns 0 for a matrix with a zero or non-finite determinant, so a singular matrix is never
    /// inverted: the test `rcond < threshold` is the invertibility criterion used by rsph.
    fn reciprocal_condition(&self) -> f64 {
        let det = self.determinant();
        if det == 0.0 || !det.is_finite() {
            return 0.0;
        }
        let n = self.norm_one();
        let ni = self.inverse().norm_one();
        let r = 1.0 / (n * ni);
        if r.is_finite() { r } else { 0.0 }
    }
}

impl Vector for f64 {
    const DIM: usize = 1;
    const ZERO: Self = 0.0;
    type Matrix = f64;

    #[inline]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline]
    fn get(self, axis: usize) -> f64 {
        assert!(axis == 0, "axis {axis} out of range for d = 1");
        self
    }
    #[inline]
    fn set(&mut self, axis: usize, value: f64) {
        assert!(axis == 0, "axis {axis} out of range for d = 1");
        *self = value;
    }
    #[inline]
    fn dot(self, other: Self) -> f64 {
        self * other
    }
    #[inline]
    fn outer(self, other: Self) -> f64 {
        self * other
    }
    #[inline]
    fn norm(self) -> f64 {
        self.abs()
    }
}

impl Matrix<f64> for f64 {
    const DIM: usize = 1;
    const ZERO: Self = 0.0;
    const IDENTITY: Self = 1.0;

    #[inline]
    fn from_fn(mut f: impl FnMut(usize, usize) -> f64) -> Self {
        f(0, 0)
    }
    #[inline]
    fn get(&self, row: usize, col: usize) -> f64 {
        assert!(
            row == 0 && col == 0,
            "index ({row}, {col}) out of range for d = 1"
        );
        *self
    }
    #[inline]
    fn mul_vec(&self, v: f64) -> f64 {
        self * v
    }
    #[inline]
    fn determinant(&self) -> f64 {
        *self
    }
    #[inline]
    fn inverse(&self) -> Self {
        1.0 / self
    }
    #[inline]
    fn transpose(&self) -> Self {
        *self
    }
}

macro_rules! glam_vector {
    ($v:ty, $m:ty, $d:expr, $mulvec:ident) => {
        impl Vector for $v {
            const DIM: usize = $d;
            const ZERO: Self = <$v>::ZERO;
            type Matrix = $m;

            #[inline]
            fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
                let a: [f64; $d] = std::array::from_fn(f);
                <$v>::from_array(a)
            }
            #[inline]
            fn get(self, axis: usize) -> f64 {
                self[axis]
            }
            #[inline]
            fn set(&mut self, axis: usize, value: f64) {
                self[axis] = value;
            }
            #[inline]
            fn dot(self, other: Self) -> f64 {
                <$v>::dot(self, other)
            }
            #[inline]
            fn outer(self, other: Self) -> $m {
                // Column β of a bᵀ is a b^β.
                let cols: [$v; $d] = std::array::from_fn(|c| self * other[c]);
                <$m>::from_cols_array_2d(&cols.map(|c| c.to_array()))
            }
        }

        impl Matrix<$v> for $m {
            const DIM: usize = $d;
            const ZERO: Self = <$m>::ZERO;
            const IDENTITY: Self = <$m>::IDENTITY;

            #[inline]
            fn from_fn(mut f: impl FnMut(usize, usize) -> f64) -> Self {
                let cols: [[f64; $d]; $d] =
                    std::array::from_fn(|c| std::array::from_fn(|r| f(r, c)));
                <$m>::from_cols_array_2d(&cols)
            }
            #[inline]
            fn get(&self, row: usize, col: usize) -> f64 {
                self.col(col)[row]
            }
            #[inline]
            fn mul_vec(&self, v: $v) -> $v {
                self.$mulvec(v)
            }
            #[inline]
            fn determinant(&self) -> f64 {
                <$m>::determinant(self)
            }
            #[inline]
            fn inverse(&self) -> Self {
                <$m>::inverse(self)
            }
            #[inline]
            fn transpose(&self) -> Self {
                <$m>::transpose(self)
            }
        }
    };
}

glam_vector!(DVec2, DMat2, 2, mul_vec2);
glam_vector!(DVec3, DMat3, 3, mul_vec3);

#[cfg(test)]
mod tests {
    use super::*;

    fn check_matrix_ops<V: Vector>() {
        // A fixed, well-conditioned matrix with entries chosen by hand.
        let m = V::Matrix::from_fn(|r, c| {
            if r == c {
                2.0 + r as f64
            } else {
                0.25 * (r + 2 * c) as f64
            }
        });
        let v = V::from_fn(|a| 1.0 - 0.5 * a as f64);
        // (M v)_r = Σ_c m_rc v_c, computed by hand from the entries.
        let mv = m.mul_vec(v);
        for r in 0..V::DIM {
            let expected: f64 = (0..V::DIM).map(|c| m.get(r, c) * v.get(c)).sum();
            assert!((mv.get(r) - expected).abs() < 1e-15);
        }
        // M M⁻¹ = I.
        let inv = m.inverse();
        for r in 0..V::DIM {
            for c in 0..V::DIM {
                let prod: f64 = (0..V::DIM).map(|k| m.get(r, k) * inv.get(k, c)).sum();
                let id = if r == c { 1.0 } else { 0.0 };
                assert!((prod - id).abs() < 1e-14, "({r},{c}): {prod}");
            }
        }
        // Outer product entries.
        let o = v.outer(V::from_fn(|a| 3.0 + a as f64));
        for r in 0..V::DIM {
            for c in 0..V::DIM {
                assert_eq!(o.get(r, c), v.get(r) * (3.0 + c as f64));
            }
        }
        assert_eq!(V::Matrix::ZERO.reciprocal_condition(), 0.0);
        assert!((V::Matrix::IDENTITY.reciprocal_condition() - 1.0).abs() < 1e-15);
        assert_eq!(m.transpose().get(0, V::DIM - 1), m.get(V::DIM - 1, 0));
    }

    #[test]
    fn matrix_ops_all_dimensions() {
        check_matrix_ops::<f64>();
        check_matrix_ops::<DVec2>();
        check_matrix_ops::<DVec3>();
    }

    #[test]
    fn reciprocal_condition_of_diagonal_matrix() {
        // diag(1, 1e-9): ‖M‖₁ = 1, ‖M⁻¹‖₁ = 1e9, so rcond = 1e-9 exactly.
        let m = DMat2::from_diagonal(DVec2::new(1.0, 1e-9));
        assert!((Matrix::<DVec2>::reciprocal_condition(&m) - 1e-9).abs() < 1e-22);
        let singular = DMat2::from_cols(DVec2::new(1.0, 2.0), DVec2::new(2.0, 4.0));
        assert_eq!(Matrix::<DVec2>::reciprocal_condition(&singular), 0.0);
    }

    #[test]
    fn array3_padding() {
        assert_eq!(Vector::to_array3(2.5f64), [2.5, 0.0, 0.0]);
        assert_eq!(DVec2::new(1.0, 2.0).to_array3(), [1.0, 2.0, 0.0]);
    }
}
