//! The computational box: an axis-aligned box with per-axis periodicity.

use crate::{GeometryError, Vector};

/// An axis-aligned box `[lower, lower + length)` with per-axis periodicity.
///
/// On a periodic axis the box is a torus: positions are wrapped into `[lower, lower + length)` and
/// displacements use the minimum image, `r^α − L^α round(r^α / L^α)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain<V: Vector> {
    lower: V,
    length: V,
    inv_length: V,
    periodic: [bool; 3],
}

impl<V: Vector> Domain<V> {
    /// A box with corner `lower`, edge lengths `length` and per-axis periodicity
    /// (only the first d flags are read).
    ///
    /// # Errors
    /// [`GeometryError::InvalidDomain`] when an edge length is not finite and positive or a corner
    /// coordinate is not finite.
    pub fn new(lower: V, length: V, periodic: [bool; 3]) -> Result<Self, GeometryError> {
        for axis in 0..V::DIM {
            let (lo, len) = (lower.get(axis), length.get(axis));
            if !lo.is_finite() || !len.is_finite() || len <= 0.0 {
                return Err(GeometryError::InvalidDomain(format!(
                    "axis {axis}: lower = {lo}, length = {len} (need a finite corner and a finite length > 0)"
                )));
            }
        }
        Ok(Self {
            lower,
            length,
            inv_length: V::from_fn(|a| 1.0 / length.get(a)),
            periodic,
        })
    }

    /// The unit box `[0, 1)^d`, periodic on every axis.
    pub fn unit_periodic() -> Self {
        Self {
            lower: V::ZERO,
            length: V::splat(1.0),
            inv_length: V::splat(1.0),
            periodic: [true; 3],
        }
    }

    /// Lower corner.
    pub fn lower(&self) -> V {
        self.lower
    }
    /// Edge lengths.
    pub fn length(&self) -> V {
        self.length
    }
    /// Upper corner `lower + length`.
    pub fn upper(&self) -> V {
        self.lower + self.length
    }
    /// Whether `axis` is periodic.
    pub fn is_periodic(&self, axis: usize) -> bool {
        self.periodic[axis]
    }
    /// The periodicity flags (the first d are meaningful).
    pub fn periodicity(&self) -> [bool; 3] {
        self.periodic
    }
    /// Volume `Π_α L^α`.
    pub fn volume(&self) -> f64 {
        (0..V::DIM).map(|a| self.length.get(a)).product()
    }

    /// Minimum-image displacement: on periodic axes `r^α − L^α round(r^α / L^α)`, so that
    /// `|r^α| ≤ L^α / 2`; other axes are left as they are. The result is odd in `r` bitwise,
    /// which keeps pair quantities exactly antisymmetric. Differences of wrapped positions
    /// (`|r^α| < L^α`) take a branch with one subtraction; larger ones the general rounding.
    #[inline]
    pub fn minimum_image(&self, mut r: V) -> V {
        for axis in 0..V::DIM {
            if self.periodic[axis] {
                let c = r.get(axis);
                let l = self.length.get(axis);
                let half = 0.5 * l;
                let m = if c > half {
                    if c < l + half {
                        c - l
                    } else {
                        c - l * (c * self.inv_length.get(axis)).round()
                    }
                } else if c < -half {
                    if c > -l - half {
                        c + l
                    } else {
                        c - l * (c * self.inv_length.get(axis)).round()
                    }
                } else {
                    c
                };
                r.set(axis, m);
            }
        }
        r
    }

    /// Whether `x` lies at least `radius` inside the box on every periodic axis. Then for any
    /// `y` of the box within `radius` of `x` (minimum-image distance) the plain difference `x − y`
    /// is the minimum image, bitwise, and for any other `y` of the box `|x − y| ≥ radius` as
    /// well: pair loops over a compactly supported kernel of that radius may skip the
    /// minimum image for such `x`.
    #[inline]
    pub fn is_far_from_seams(&self, x: V, radius: f64) -> bool {
        (0..V::DIM).all(|axis| {
            !self.periodic[axis] || {
                let (lo, c) = (self.lower.get(axis), x.get(axis));
                c - lo >= radius && lo + self.length.get(axis) - c >= radius
            }
        })
    }

    /// Displacement `x − y`, minimum image on periodic axes.
    #[inline]
    pub fn displacement(&self, x: V, y: V) -> V {
        self.minimum_image(x - y)
    }

    /// Wraps a position into the box on periodic axes (`[lower, lower + L)`); other axes are
    /// left as they are.
    #[inline]
    pub fn wrap(&self, mut x: V) -> V {
        for axis in 0..V::DIM {
            if self.periodic[axis] {
                let (lo, l) = (self.lower.get(axis), self.length.get(axis));
                let mut s = (x.get(axis) - lo).rem_euclid(l);
                // rem_euclid can return l itself for tiny negative inputs.
                if s >= l {
                    s = 0.0;
                }
                x.set(axis, lo + s);
            }
        }
        x
    }

    /// Midpoint of `x` and `y` along the minimum-image segment, wrapped into the box.
    #[inline]
    pub fn midpoint(&self, x: V, y: V) -> V {
        self.wrap(y + self.displacement(x, y) * 0.5)
    }

    /// Whether `x` lies in the closed box on every non-periodic axis (periodic axes always contain
    /// the wrapped point).
    pub fn contains(&self, x: V) -> bool {
        (0..V::DIM).all(|a| {
            let c = x.get(a);
            c.is_finite()
                && (self.periodic[a]
                    || (c >= self.lower.get(a) && c <= self.lower.get(a) + self.length.get(a)))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    #[test]
    fn minimum_image_and_wrap() {
        let d = Domain::new(
            DVec2::new(-1.0, 0.0),
            DVec2::new(2.0, 3.0),
            [true, false, false],
        )
        .unwrap();
        // x periodic with L = 2: 1.7 → −0.3; y not periodic: unchanged.
        let r = d.minimum_image(DVec2::new(1.7, 2.9));
        assert!((r.x + 0.3).abs() < 1e-15 && r.y == 2.9);
        let w = d.wrap(DVec2::new(1.5, 7.0));
        assert!((w.x + 0.5).abs() < 1e-15 && w.y == 7.0);
        assert_eq!(d.wrap(DVec2::new(-1.0 - 1e-18, 0.0)).x, -1.0);
        assert_eq!(d.volume(), 6.0);
        let m = d.midpoint(DVec2::new(0.9, 1.0), DVec2::new(-0.9, 2.0));
        assert!((m.x - 1.0).abs() < 1e-15 || (m.x + 1.0).abs() < 1e-15);
        assert!((m.y - 1.5).abs() < 1e-15);
    }

    #[test]
    fn far_from_the_seams_the_plain_difference_is_the_minimum_image() {
        // x periodic (L = 2), y closed: points on a grid over the box, radius 0.35.
        let d = Domain::new(
            DVec2::new(-1.0, 0.0),
            DVec2::new(2.0, 3.0),
            [true, false, false],
        )
        .unwrap();
        let radius = 0.35;
        let grid: Vec<DVec2> = (0..40)
            .flat_map(|a| (0..30).map(move |b| DVec2::new(-1.0 + 0.05 * a as f64, 0.1 * b as f64)))
            .collect();
        let mut far = 0;
        for &x in &grid {
            if !d.is_far_from_seams(x, radius) {
                assert!(x.x < -1.0 + radius || x.x > 1.0 - radius, "{x}");
                continue;
            }
            far += 1;
            for &y in &grid {
                let (plain, image) = (x - y, d.displacement(x, y));
                if image.length() < radius {
                    assert_eq!(plain, image, "{x} {y}");
                } else {
                    assert!(plain.length() >= radius, "{x} {y}");
                }
            }
        }
        assert!(far > 500, "{far} points far from the seam");
    }

    #[test]
    fn rejects_bad_boxes() {
        assert!(Domain::new(0.0, 0.0, [true; 3]).is_err());
        assert!(Domain::new(0.0, f64::NAN, [true; 3]).is_err());
        assert!(Domain::new(f64::INFINITY, 1.0, [true; 3]).is_err());
    }
}
