//! The faces of the computational box: the planar pieces of its boundary on the axes that are
//! not periodic (`docs/theory.md` §12).

use crate::{Domain, GeometryError, Vector};
use std::fmt;

/// One face of an axis-aligned box: the plane `x^axis = lower^axis` (`upper = false`, outward
/// normal `−e_axis`) or `x^axis = lower^axis + L^axis` (`upper = true`, normal `+e_axis`).
/// Named `x-`, `x+`, `y-`, `y+`, `z-`, `z+`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Face {
    /// The axis the face is normal to.
    pub axis: usize,
    /// Whether it is the face at the upper end of the axis.
    pub upper: bool,
}

const AXES: [char; 3] = ['x', 'y', 'z'];

impl Face {
    /// The `2d` faces of a `d`-dimensional box, in the order `x-, x+, y-, y+, z-, z+`.
    pub fn all(dim: usize) -> impl Iterator<Item = Face> {
        (0..dim).flat_map(|axis| [false, true].map(|upper| Face { axis, upper }))
    }

    /// The face called `name` (`x-`, …, `z+`) in dimension `dim`.
    ///
    /// # Errors
    /// [`GeometryError::InvalidDomain`] naming the faces of the dimension when `name` is not
    /// one of them.
    pub fn parse(name: &str, dim: usize) -> Result<Face, GeometryError> {
        Face::all(dim)
            .find(|f| f.to_string() == name)
            .ok_or_else(|| {
                let known: Vec<String> = Face::all(dim).map(|f| f.to_string()).collect();
                GeometryError::InvalidDomain(format!(
                    "no face '{name}' in {dim}D (faces: {})",
                    known.join(", ")
                ))
            })
    }

    /// The outward unit normal `±e_axis`.
    pub fn normal<V: Vector>(self) -> V {
        let s = if self.upper { 1.0 } else { -1.0 };
        V::from_fn(|a| if a == self.axis { s } else { 0.0 })
    }

    /// The coordinate of the face's plane along its axis.
    pub fn offset<V: Vector>(self, domain: &Domain<V>) -> f64 {
        let lo = domain.lower().get(self.axis);
        if self.upper {
            lo + domain.length().get(self.axis)
        } else {
            lo
        }
    }

    /// The distance from `x` to the face's plane, positive inside the box.
    pub fn distance<V: Vector>(self, domain: &Domain<V>, x: V) -> f64 {
        let d = x.get(self.axis) - self.offset(domain);
        if self.upper { -d } else { d }
    }

    /// The foot of the perpendicular from `x` on the face's plane.
    pub fn foot<V: Vector>(self, domain: &Domain<V>, x: V) -> V {
        let c = self.offset(domain);
        V::from_fn(|a| if a == self.axis { c } else { x.get(a) })
    }
}

impl fmt::Display for Face {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}{}",
            AXES[self.axis],
            if self.upper { '+' } else { '-' }
        )
    }
}

impl<V: Vector> Domain<V> {
    /// The faces on the axes that are not periodic, in the order of [`Face::all`].
    pub fn faces(&self) -> Vec<Face> {
        Face::all(V::DIM)
            .filter(|f| !self.is_periodic(f.axis))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DVec2;

    #[test]
    fn names_normals_and_distances() {
        let d = Domain::new(
            DVec2::new(1.0, -1.0),
            DVec2::new(2.0, 4.0),
            [false, true, true],
        )
        .unwrap();
        assert_eq!(
            d.faces(),
            vec![
                Face {
                    axis: 0,
                    upper: false
                },
                Face {
                    axis: 0,
                    upper: true
                }
            ]
        );
        let f = Face::parse("x+", 2).unwrap();
        assert_eq!(f.to_string(), "x+");
        assert_eq!(f.normal::<DVec2>(), DVec2::new(1.0, 0.0));
        let x = DVec2::new(2.5, 0.7);
        // Upper x face at 1 + 2 = 3: distance 0.5 inside, foot (3, 0.7).
        assert_eq!(f.distance(&d, x), 0.5);
        assert_eq!(f.foot(&d, x), DVec2::new(3.0, 0.7));
        assert_eq!(Face::parse("y-", 2).unwrap().distance(&d, x), 1.7);
        let e = Face::parse("z-", 2).unwrap_err().to_string();
        assert!(e.contains("'z-'") && e.contains("x-, x+, y-, y+"), "{e}");
    }
}
