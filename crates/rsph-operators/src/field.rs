//! Values a particle field can take: a scalar `f64` or a state `[f64; P]`.

use rsph_geometry::Vector;

/// A field value `f(x_i)`: a scalar or a p-component state. Its derivative along d axes is a
/// [`Field::Grad`]: a vector of R^d for a scalar, `P` vectors for a state.
pub trait Field: Copy + Send + Sync + 'static {
    /// `∇f` (one vector of R^d per component).
    type Grad<V: Vector>: Copy + Send + Sync + std::fmt::Debug;
    /// The zero gradient.
    fn zero_grad<V: Vector>() -> Self::Grad<V>;
    /// `self − other`.
    fn minus(self, other: Self) -> Self;
    /// `self + other`.
    fn plus(self, other: Self) -> Self;
    /// `acc += a ⊗ (s · self)`: adds `s self_k a` to component k of the gradient.
    fn accumulate<V: Vector>(self, s: f64, a: V, acc: &mut Self::Grad<V>);
    /// `acc += v ⊗ self`: adds `v self_k` to component k of the gradient.
    fn add_outer<V: Vector>(self, v: V, acc: &mut Self::Grad<V>);
    /// `m` applied to the vector of every component.
    fn map_grad<V: Vector>(g: Self::Grad<V>, m: impl Fn(V) -> V) -> Self::Grad<V>;
}

impl Field for f64 {
    type Grad<V: Vector> = V;
    #[inline]
    fn zero_grad<V: Vector>() -> V {
        V::ZERO
    }
    #[inline]
    fn minus(self, other: Self) -> Self {
        self - other
    }
    #[inline]
    fn plus(self, other: Self) -> Self {
        self + other
    }
    #[inline]
    fn accumulate<V: Vector>(self, s: f64, a: V, acc: &mut V) {
        *acc += a * (s * self);
    }
    #[inline(always)]
    fn add_outer<V: Vector>(self, v: V, acc: &mut V) {
        *acc += v * self;
    }
    #[inline(always)]
    fn map_grad<V: Vector>(g: V, m: impl Fn(V) -> V) -> V {
        m(g)
    }
}

impl<const P: usize> Field for [f64; P] {
    type Grad<V: Vector> = [V; P];
    #[inline]
    fn zero_grad<V: Vector>() -> [V; P] {
        [V::ZERO; P]
    }
    #[inline]
    fn minus(self, other: Self) -> Self {
        std::array::from_fn(|k| self[k] - other[k])
    }
    #[inline]
    fn plus(self, other: Self) -> Self {
        std::array::from_fn(|k| self[k] + other[k])
    }
    #[inline]
    fn accumulate<V: Vector>(self, s: f64, a: V, acc: &mut [V; P]) {
        for k in 0..P {
            acc[k] += a * (s * self[k]);
        }
    }
    #[inline(always)]
    fn add_outer<V: Vector>(self, v: V, acc: &mut [V; P]) {
        for k in 0..P {
            acc[k] += v * self[k];
        }
    }
    #[inline(always)]
    fn map_grad<V: Vector>(g: [V; P], m: impl Fn(V) -> V) -> [V; P] {
        g.map(m)
    }
}
