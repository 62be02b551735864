//! Regions: a box cut by shapes (`docs/theory.md` §13).
//!
//! A [`Region`] is the box of a [`Domain`] intersected with the union of its
//! [`Role::Inside`] shapes (the whole box when there are none) minus its [`Role::Outside`]
//! shapes: `Ω = box ∩ (∪ I_k) ∖ (∪ O_k)`. Each shape's boundary carries a tag, and the
//! conditions of a run are given per tag. The boundary is a set of closed curves (segments of
//! polygons, full circles) oriented with `Ω` on their left, so that the right-hand normal of the
//! tangent is the outward normal `ν`. The curves may not touch each other or the box's edges
//! (checked), which keeps every curve whole on `∂Ω` and the algebra of the region exact:
//! `|Ω ∩ C| = Σ_I |I ∩ C| − Σ_O |O ∩ C|` for any convex cell `C` inside the box.
//!
//! The boundary is integrated by [`Region::surface`]: composite 4-point Gauss–Legendre rules on
//! panels no longer than a given length, in arc length on segments and in angle on circles
//! (exact arcs), so that `Σ_q ω_q ν_q = 0` and `Σ_q ω_q ν_q ⊗ y_q = |Ω| I` hold to round-off on
//! polygons and to the rule's accuracy on circles.
//!
//! In 3D the shapes are balls and closed triangulated surfaces ([`Mesh`]), their boundaries
//! [`Surface`]s integrated as `surface` describes, with the same algebra of kept and removed
//! shapes and the same rule that boundaries may be nested or apart, never touching.

use crate::{Domain, GeometryError, ParticleSet, Vector};
use std::f64::consts::PI;
use std::sync::Arc;

mod mesh;
mod surface;

pub use mesh::{Mesh, MeshPoint};
pub use surface::Surface;

/// A shape of the plane (disk, annulus, rectangle, polygon) or of space (ball, surface).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// The disk `|x − c| < r`.
    Disk {
        /// Its centre `c`.
        center: [f64; 2],
        /// Its radius `r > 0`.
        radius: f64,
    },
    /// The annulus `r_1 < |x − c| < r_2`.
    Annulus {
        /// Its centre `c`.
        center: [f64; 2],
        /// The inner radius `r_1 > 0`.
        inner: f64,
        /// The outer radius `r_2 > r_1`.
        outer: f64,
    },
    /// The rectangle `lower < x < upper` (component-wise).
    Rectangle {
        /// The lower corner.
        lower: [f64; 2],
        /// The upper corner.
        upper: [f64; 2],
    },
    /// A simple polygon, its vertices in either orientation (the closing edge is implied).
    Polygon {
        /// At least three vertices.
        vertices: Vec<[f64; 2]>,
    },
    /// The ball `|x − c| < r` (3D).
    Ball {
        /// Its centre `c`.
        center: [f64; 3],
        /// Its radius `r > 0`.
        radius: f64,
    },
    /// The solid enclosed by a closed triangulated surface (3D).
    Solid {
        /// The checked surface.
        mesh: Arc<Mesh>,
    },
}

/// Whether a shape is kept or removed from the box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The region is inside the union of these shapes.
    Inside,
    /// The region excludes this shape (a hole, a scatterer).
    Outside,
}

/// A shape, its role and the tag of its boundary.
#[derive(Clone, Debug, PartialEq)]
pub struct TaggedShape {
    /// The shape.
    pub shape: Shape,
    /// Kept or removed.
    pub role: Role,
    /// The tag of its boundary (conditions are given per tag).
    pub tag: String,
}

/// One closed curve of the boundary, oriented with `Ω` on its left.
#[derive(Clone, Debug, PartialEq)]
pub enum Curve {
    /// A closed polygonal line `v_0, v_1, …, v_{n−1}, v_0`.
    Polyline(Vec<[f64; 2]>),
    /// A full circle, counter-clockwise when `counter_clockwise` (`Ω` inside it).
    Circle {
        /// Its centre.
        center: [f64; 2],
        /// Its radius.
        radius: f64,
        /// The orientation.
        counter_clockwise: bool,
    },
}

/// A quadrature node of the boundary: `∫_Γ f dS ≈ Σ_q ω_q f(y_q)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceNode<V: Vector> {
    /// The point `y_q`.
    pub y: V,
    /// The outward unit normal `ν(y_q)`.
    pub normal: V,
    /// The weight `ω_q` (arc length).
    pub weight: f64,
    /// The index of the tag of its curve ([`Region::tags`]).
    pub tag: u16,
}

/// The closest boundary point to a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest<V: Vector> {
    /// The distance.
    pub distance: f64,
    /// The boundary point.
    pub point: V,
    /// The outward unit normal there (on a polygon's vertex, that of the nearer edge's
    /// interior, or of the first edge when both are as near).
    pub normal: V,
    /// The tag index of the curve.
    pub tag: u16,
}

/// A box cut by shapes (module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct Region<V: Vector> {
    domain: Domain<V>,
    shapes: Vec<TaggedShape>,
    tags: Vec<String>,
    /// The curves with the tag index of each (2D).
    curves: Vec<(Curve, u16)>,
    /// The surfaces with the tag index of each (3D).
    surfaces: Vec<(Surface, u16)>,
}

/// Nodes and weights of the 4-point Gauss–Legendre rule on `[−1, 1]`.
const GAUSS: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
];

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn norm(a: [f64; 2]) -> f64 {
    dot(a, a).sqrt()
}

/// The signed area `½ Σ_k v_k × v_{k+1}` (shoelace), positive counter-clockwise.
pub fn polygon_area(poly: &[[f64; 2]]) -> f64 {
    let Some(&last) = poly.last() else {
        return 0.0;
    };
    let mut a = last;
    let mut twice = 0.0;
    for &b in poly {
        twice += cross(a, b);
        a = b;
    }
    0.5 * twice
}

/// Whether the closed segments `[a, b]` and `[c, d]` share a point.
fn segments_meet(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let o = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| cross(sub(q, p), sub(r, p));
    let on = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
        r[0] >= p[0].min(q[0])
            && r[0] <= p[0].max(q[0])
            && r[1] >= p[1].min(q[1])
            && r[1] <= p[1].max(q[1])
    };
    let (d1, d2, d3, d4) = (o(c, d, a), o(c, d, b), o(a, b, c), o(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on(c, d, a))
        || (d2 == 0.0 && on(c, d, b))
        || (d3 == 0.0 && on(a, b, c))
        || (d4 == 0.0 && on(a, b, d))
}

/// The crossing point of the segments `[a, b]` and `[c, d]` when they cross at one point.
fn segment_crossing(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> Option<[f64; 2]> {
    let (e, f) = (sub(b, a), sub(d, c));
    let den = cross(e, f);
    if den == 0.0 {
        return None;
    }
    let t = cross(sub(c, a), f) / den;
    let u = cross(sub(c, a), e) / den;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u))
        .then(|| [a[0] + t * e[0], a[1] + t * e[1]])
}

/// The distance from `x` to the segment `[a, b]` and the closest point.
fn segment_closest(x: [f64; 2], a: [f64; 2], b: [f64; 2]) -> (f64, [f64; 2]) {
    let e = sub(b, a);
    let t = (dot(sub(x, a), e) / dot(e, e)).clamp(0.0, 1.0);
    let p = [a[0] + t * e[0], a[1] + t * e[1]];
    (norm(sub(x, p)), p)
}

/// Whether the closed segment `[a, b]` meets the circle `|x − c| = r`.
fn segment_meets_circle(a: [f64; 2], b: [f64; 2], c: [f64; 2], r: f64) -> bool {
    let (near, _) = segment_closest(c, a, b);
    let far = norm(sub(a, c)).max(norm(sub(b, c)));
    near <= r && r <= far
}

/// The edges of a closed polyline.
fn edges(v: &[[f64; 2]]) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
    (0..v.len()).map(move |k| (v[k], v[(k + 1) % v.len()]))
}

/// Whether `x` is inside the closed polyline `v` (crossing number, half-open in y).
fn inside_polyline(v: &[[f64; 2]], x: [f64; 2]) -> bool {
    let mut inside = false;
    for (a, b) in edges(v) {
        if (a[1] > x[1]) != (b[1] > x[1]) {
            let t = (x[1] - a[1]) / (b[1] - a[1]);
            if x[0] < a[0] + t * (b[0] - a[0]) {
                inside = !inside;
            }
        }
    }
    inside
}

/// The convex polygon `c` without the vertices within `1e-12` of its size of the previous
/// one: a cell clipped by half-planes through its vertices can keep two copies of a vertex a
/// round-off apart, whose edge, pointing backwards, would stand for a wrong half-plane.
fn without_slivers(c: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let size = c
        .iter()
        .flat_map(|p| p.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    let tol = 1e-12 * size;
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(c.len());
    for &p in c {
        if out.last().is_none_or(|&q| norm(sub(p, q)) > tol) {
            out.push(p);
        }
    }
    while out.len() > 1 && norm(sub(out[0], out[out.len() - 1])) <= tol {
        out.pop();
    }
    out
}

/// `|C ∩ disk(c, r)|` for a polygon `C` listed counter-clockwise: the sum over its edges of the
/// signed areas of the triangles `(c, a, b)` cut by the disk (triangles inside, sectors
/// outside).
fn disk_polygon_area(c: [f64; 2], r: f64, poly: &[[f64; 2]]) -> f64 {
    let r2 = r * r;
    let piece = |p: [f64; 2], q: [f64; 2]| -> f64 {
        // p, q relative to the centre, both on one side of the circle: a triangle or a sector.
        let m = [0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])];
        if dot(m, m) <= r2 {
            0.5 * cross(p, q)
        } else {
            0.5 * r2 * cross(p, q).atan2(dot(p, q))
        }
    };
    let mut total = 0.0;
    for (a, b) in edges(poly) {
        let (p, q) = (sub(a, c), sub(b, c));
        let e = sub(q, p);
        // |p + t e|² = r²: t² |e|² + 2 t p·e + |p|² − r² = 0.
        let (aa, bb, cc) = (dot(e, e), dot(p, e), dot(p, p) - r2);
        let disc = bb * bb - aa * cc;
        let mut cuts = [0.0, 1.0, 1.0, 1.0];
        let mut n = 1;
        if aa > 0.0 && disc > 0.0 {
            let s = disc.sqrt();
            for t in [(-bb - s) / aa, (-bb + s) / aa] {
                if t > 0.0 && t < 1.0 {
                    cuts[n] = t;
                    n += 1;
                }
            }
        }
        cuts[n] = 1.0;
        for k in 0..n {
            let (t0, t1) = (cuts[k], cuts[k + 1]);
            let u = [p[0] + t0 * e[0], p[1] + t0 * e[1]];
            let v = [p[0] + t1 * e[0], p[1] + t1 * e[1]];
            total += piece(u, v);
        }
    }
    total
}

/// `|S ∩ C|` for a simple polygon `S` (either orientation; the area is positive) and a convex
/// polygon `C` listed counter-clockwise: `S` clipped by the half-planes of `C`'s edges
/// (Sutherland–Hodgman; for a non-convex `S` the result may have degenerate edges along `C`'s
/// boundary, which add no area).
fn polygon_polygon_area(s: &[[f64; 2]], c: &[[f64; 2]]) -> f64 {
    let mut poly: Vec<[f64; 2]> = if polygon_area(s) < 0.0 {
        s.iter().rev().copied().collect()
    } else {
        s.to_vec()
    };
    let mut out = Vec::with_capacity(poly.len() + 4);
    for (a, b) in edges(c) {
        let e = sub(b, a);
        let side = |x: [f64; 2]| cross(e, sub(x, a));
        out.clear();
        let Some(&last) = poly.last() else {
            return 0.0;
        };
        let (mut p, mut fp) = (last, side(last));
        for &q in &poly {
            let fq = side(q);
            if (fp >= 0.0) != (fq >= 0.0) {
                let t = fp / (fp - fq);
                out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
            if fq >= 0.0 {
                out.push(q);
            }
            (p, fp) = (q, fq);
        }
        std::mem::swap(&mut poly, &mut out);
    }
    polygon_area(&poly)
}

impl Shape {
    fn name(&self) -> &'static str {
        match self {
            Shape::Disk { .. } => "disk",
            Shape::Annulus { .. } => "annulus",
            Shape::Rectangle { .. } => "rectangle",
            Shape::Polygon { .. } => "polygon",
            Shape::Ball { .. } => "ball",
            Shape::Solid { .. } => "surface",
        }
    }

    /// The dimension of the space the shape lives in.
    pub fn dim(&self) -> usize {
        match self {
            Shape::Ball { .. } | Shape::Solid { .. } => 3,
            _ => 2,
        }
    }

    fn check(&self) -> Result<(), String> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match self {
            Shape::Disk { center, radius } => {
                if !(finite(center) && *radius > 0.0 && radius.is_finite()) {
                    return Err(format!(
                        "a disk needs a finite centre and a positive radius (centre {center:?}, radius {radius})"
                    ));
                }
            }
            Shape::Annulus {
                center,
                inner,
                outer,
            } => {
                if !(finite(center) && *inner > 0.0 && inner < outer && outer.is_finite()) {
                    return Err(format!(
                        "an annulus needs a finite centre and radii 0 < inner < outer (centre {center:?}, inner {inner}, outer {outer})"
                    ));
                }
            }
            Shape::Rectangle { lower, upper } => {
                if !(finite(lower) && finite(upper) && lower[0] < upper[0] && lower[1] < upper[1]) {
                    return Err(format!(
                        "a rectangle needs finite corners with lower < upper on both axes (lower {lower:?}, upper {upper:?})"
                    ));
                }
            }
            Shape::Polygon { vertices } => check_polygon(vertices)?,
            Shape::Ball { center, radius } => {
                if !(finite(center) && *radius > 0.0 && radius.is_finite()) {
                    return Err(format!(
                        "a ball needs a finite centre and a positive radius (centre {center:?}, radius {radius})"
                    ));
                }
            }
            Shape::Solid { .. } => {}
        }
        Ok(())
    }

    /// Whether `x` is inside (open set); 2D shapes ignore `x[2]`.
    fn contains(&self, x3: [f64; 3]) -> bool {
        let x = [x3[0], x3[1]];
        match self {
            Shape::Disk { center, radius } => norm(sub(x, *center)) < *radius,
            Shape::Annulus {
                center,
                inner,
                outer,
            } => {
                let d = norm(sub(x, *center));
                *inner < d && d < *outer
            }
            Shape::Rectangle { lower, upper } => {
                lower[0] < x[0] && x[0] < upper[0] && lower[1] < x[1] && x[1] < upper[1]
            }
            Shape::Polygon { vertices } => inside_polyline(vertices, x),
            Shape::Ball { center, radius } => {
                let r = [0, 1, 2].map(|k| x3[k] - center[k]);
                mesh::dot(r, r) < radius * radius
            }
            Shape::Solid { mesh } => mesh.closest(x3).inside,
        }
    }

    /// The area of the shape (its volume in 3D).
    fn area(&self) -> f64 {
        match self {
            Shape::Disk { radius, .. } => PI * radius * radius,
            Shape::Annulus { inner, outer, .. } => PI * (outer * outer - inner * inner),
            Shape::Rectangle { lower, upper } => (upper[0] - lower[0]) * (upper[1] - lower[1]),
            Shape::Polygon { vertices } => polygon_area(vertices).abs(),
            Shape::Ball { radius, .. } => 4.0 / 3.0 * PI * radius.powi(3),
            Shape::Solid { mesh } => mesh.volume(),
        }
    }

    /// `|shape ∩ C|` for a convex polygon `C` listed counter-clockwise.
    fn area_in(&self, c: &[[f64; 2]]) -> f64 {
        match self {
            Shape::Disk { center, radius } => disk_polygon_area(*center, *radius, c),
            Shape::Annulus {
                center,
                inner,
                outer,
            } => disk_polygon_area(*center, *outer, c) - disk_polygon_area(*center, *inner, c),
            Shape::Rectangle { lower, upper } => polygon_polygon_area(
                &[*lower, [upper[0], lower[1]], *upper, [lower[0], upper[1]]],
                c,
            ),
            Shape::Polygon { vertices } => polygon_polygon_area(vertices, c),
            Shape::Ball { .. } | Shape::Solid { .. } => 0.0,
        }
    }

    /// The boundary curves with the shape's interior on their left.
    fn curves(&self) -> Vec<Curve> {
        match self {
            Shape::Disk { center, radius } => vec![Curve::Circle {
                center: *center,
                radius: *radius,
                counter_clockwise: true,
            }],
            Shape::Annulus {
                center,
                inner,
                outer,
            } => vec![
                Curve::Circle {
                    center: *center,
                    radius: *outer,
                    counter_clockwise: true,
                },
                Curve::Circle {
                    center: *center,
                    radius: *inner,
                    counter_clockwise: false,
                },
            ],
            Shape::Rectangle { lower, upper } => vec![Curve::Polyline(vec![
                *lower,
                [upper[0], lower[1]],
                *upper,
                [lower[0], upper[1]],
            ])],
            Shape::Polygon { vertices } => {
                let mut v = vertices.clone();
                if polygon_area(&v) < 0.0 {
                    v.reverse();
                }
                vec![Curve::Polyline(v)]
            }
            Shape::Ball { .. } | Shape::Solid { .. } => Vec::new(),
        }
    }

    /// The boundary surfaces of a 3D shape with its interior on their inner side.
    fn surfaces(&self) -> Vec<Surface> {
        match self {
            Shape::Ball { center, radius } => vec![Surface::Sphere {
                center: *center,
                radius: *radius,
                outward: true,
            }],
            Shape::Solid { mesh } => vec![Surface::Mesh {
                mesh: mesh.clone(),
                outward: true,
            }],
            _ => Vec::new(),
        }
    }
}

/// A simple polygon: at least three finite vertices, no repeated vertex, no edge that meets
/// another except its neighbours at their shared vertex, no zero area.
fn check_polygon(v: &[[f64; 2]]) -> Result<(), String> {
    if v.len() < 3 {
        return Err(format!(
            "a polygon needs at least 3 vertices, not {}",
            v.len()
        ));
    }
    if let Some(k) = v
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(format!(
            "vertex {k} of the polygon is not finite: {:?}",
            v[k]
        ));
    }
    let n = v.len();
    for k in 0..n {
        if v[k] == v[(k + 1) % n] {
            return Err(format!(
                "vertices {k} and {} of the polygon coincide at {:?}",
                (k + 1) % n,
                v[k]
            ));
        }
    }
    for k in 0..n {
        let (a, b) = (v[k], v[(k + 1) % n]);
        // The next edge folds back onto this one.
        let c = v[(k + 2) % n];
        if cross(sub(b, a), sub(c, b)) == 0.0 && dot(sub(b, a), sub(c, b)) < 0.0 {
            return Err(format!(
                "edges {k} and {} of the polygon fold back onto each other at vertex {} {b:?}",
                (k + 1) % n,
                (k + 1) % n
            ));
        }
        for l in k + 2..n {
            if k == 0 && l == n - 1 {
                continue;
            }
            let (c, d) = (v[l], v[(l + 1) % n]);
            if segments_meet(a, b, c, d) {
                return Err(format!(
                    "the polygon intersects itself: edge {k} ({a:?} to {b:?}) meets edge {l} ({c:?} to {d:?})"
                ));
            }
        }
    }
    if polygon_area(v) == 0.0 {
        return Err("the polygon has zero area".into());
    }
    Ok(())
}

/// The distinct tags and the boundary pieces with the index of each one's tag.
type Tagged<P> = (Vec<String>, Vec<(P, u16)>);

/// A closed boundary piece of a region: a curve (2D) or a surface (3D), points padded to 3D.
trait Piece: Sized {
    /// The pieces of a shape, its interior on their inner side.
    fn of(shape: &Shape) -> Vec<Self>;
    /// The same piece with `Ω` on its other side.
    fn flipped(self) -> Self;
    /// The bounding box `(lower, upper)`.
    fn bounds3(&self) -> ([f64; 3], [f64; 3]);
    /// Whether two pieces share a point.
    fn meets(&self, other: &Self) -> bool;
    /// A point on the piece, `Ω`'s outward normal there, and the piece's size (for the side
    /// test).
    fn sample3(&self) -> ([f64; 3], [f64; 3], f64);
    /// The closest point to `x`, its distance and `Ω`'s outward normal there.
    fn closest3(&self, x: [f64; 3]) -> (f64, [f64; 3], [f64; 3]);
}

impl Piece for Curve {
    fn of(shape: &Shape) -> Vec<Self> {
        shape.curves()
    }

    fn flipped(self) -> Self {
        match self {
            Curve::Polyline(mut v) => {
                v.reverse();
                Curve::Polyline(v)
            }
            Curve::Circle {
                center,
                radius,
                counter_clockwise,
            } => Curve::Circle {
                center,
                radius,
                counter_clockwise: !counter_clockwise,
            },
        }
    }

    fn bounds3(&self) -> ([f64; 3], [f64; 3]) {
        let (a, b) = self.bounds();
        ([a[0], a[1], 0.0], [b[0], b[1], 0.0])
    }

    fn meets(&self, other: &Self) -> bool {
        Curve::meets(self, other)
    }

    fn sample3(&self) -> ([f64; 3], [f64; 3], f64) {
        let (x, n) = self.sample();
        ([x[0], x[1], 0.0], [n[0], n[1], 0.0], self.length())
    }

    fn closest3(&self, x: [f64; 3]) -> (f64, [f64; 3], [f64; 3]) {
        let (d, y, n) = self.closest([x[0], x[1]]);
        (d, [y[0], y[1], 0.0], [n[0], n[1], 0.0])
    }
}

impl Piece for Surface {
    fn of(shape: &Shape) -> Vec<Self> {
        shape.surfaces()
    }

    fn flipped(self) -> Self {
        Surface::flipped(self)
    }

    fn bounds3(&self) -> ([f64; 3], [f64; 3]) {
        self.bounds()
    }

    fn meets(&self, other: &Self) -> bool {
        Surface::meets(self, other)
    }

    fn sample3(&self) -> ([f64; 3], [f64; 3], f64) {
        let (x, n) = self.sample();
        let (a, b) = self.bounds();
        (x, n, mesh::norm([b[0] - a[0], b[1] - a[1], b[2] - a[2]]))
    }

    fn closest3(&self, x: [f64; 3]) -> (f64, [f64; 3], [f64; 3]) {
        self.closest(x)
    }
}

impl Curve {
    /// The vertices of the closed polyline that traces the curve in its orientation: a
    /// polyline's own, a circle's `segments` equally spaced points from its rightmost one.
    pub fn vertices(&self, segments: usize) -> Vec<[f64; 2]> {
        match self {
            Curve::Polyline(v) => v.clone(),
            Curve::Circle {
                center,
                radius,
                counter_clockwise,
            } => {
                let s = if *counter_clockwise { 1.0 } else { -1.0 };
                (0..segments)
                    .map(|k| {
                        let a = s * 2.0 * PI * k as f64 / segments as f64;
                        [center[0] + radius * a.cos(), center[1] + radius * a.sin()]
                    })
                    .collect()
            }
        }
    }

    /// A point on the curve and the outward normal there (for the side test).
    fn sample(&self) -> ([f64; 2], [f64; 2]) {
        match self {
            Curve::Polyline(v) => {
                let (a, b) = (v[0], v[1]);
                let e = sub(b, a);
                let l = norm(e);
                (
                    [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])],
                    [e[1] / l, -e[0] / l],
                )
            }
            Curve::Circle {
                center,
                radius,
                counter_clockwise,
            } => {
                let s = if *counter_clockwise { 1.0 } else { -1.0 };
                ([center[0] + radius, center[1]], [s, 0.0])
            }
        }
    }

    /// The bounding box `(lower, upper)`.
    fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        match self {
            Curve::Polyline(v) => v.iter().fold(
                ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
                |(lo, hi), p| {
                    (
                        [lo[0].min(p[0]), lo[1].min(p[1])],
                        [hi[0].max(p[0]), hi[1].max(p[1])],
                    )
                },
            ),
            Curve::Circle { center, radius, .. } => (
                [center[0] - radius, center[1] - radius],
                [center[0] + radius, center[1] + radius],
            ),
        }
    }

    /// Whether two curves share a point.
    fn meets(&self, other: &Curve) -> bool {
        match (self, other) {
            (Curve::Polyline(u), Curve::Polyline(v)) => {
                edges(u).any(|(a, b)| edges(v).any(|(c, d)| segments_meet(a, b, c, d)))
            }
            (Curve::Polyline(u), Curve::Circle { center, radius, .. })
            | (Curve::Circle { center, radius, .. }, Curve::Polyline(u)) => {
                edges(u).any(|(a, b)| segment_meets_circle(a, b, *center, *radius))
            }
            (
                Curve::Circle {
                    center: c1,
                    radius: r1,
                    ..
                },
                Curve::Circle {
                    center: c2,
                    radius: r2,
                    ..
                },
            ) => {
                let d = norm(sub(*c1, *c2));
                (r1 - r2).abs() <= d && d <= r1 + r2
            }
        }
    }

    /// The closest point, its distance and the outward normal there.
    fn closest(&self, x: [f64; 2]) -> (f64, [f64; 2], [f64; 2]) {
        match self {
            Curve::Polyline(v) => {
                let mut best = (f64::INFINITY, x, [0.0; 2]);
                for (a, b) in edges(v) {
                    let (d, p) = segment_closest(x, a, b);
                    if d < best.0 {
                        let e = sub(b, a);
                        let l = norm(e);
                        best = (d, p, [e[1] / l, -e[0] / l]);
                    }
                }
                best
            }
            Curve::Circle {
                center,
                radius,
                counter_clockwise,
            } => {
                let r = sub(x, *center);
                let d = norm(r);
                let u = if d > 0.0 {
                    [r[0] / d, r[1] / d]
                } else {
                    [1.0, 0.0]
                };
                let s = if *counter_clockwise { 1.0 } else { -1.0 };
                (
                    (d - radius).abs(),
                    [center[0] + radius * u[0], center[1] + radius * u[1]],
                    [s * u[0], s * u[1]],
                )
            }
        }
    }

    /// The length of the curve.
    fn length(&self) -> f64 {
        match self {
            Curve::Polyline(v) => edges(v).map(|(a, b)| norm(sub(b, a))).sum(),
            Curve::Circle { radius, .. } => 2.0 * PI * radius,
        }
    }

    /// Quadrature nodes `(y, ν, ω)` on panels no longer than `panel`.
    fn nodes(&self, panel: f64, out: &mut Vec<([f64; 2], [f64; 2], f64)>) {
        match self {
            Curve::Polyline(v) => {
                for (a, b) in edges(v) {
                    let e = sub(b, a);
                    let l = norm(e);
                    let nu = [e[1] / l, -e[0] / l];
                    let m = (l / panel).ceil().max(1.0) as usize;
                    for k in 0..m {
                        for (g, w) in GAUSS {
                            let t = (k as f64 + 0.5 + 0.5 * g) / m as f64;
                            out.push((
                                [a[0] + t * e[0], a[1] + t * e[1]],
                                nu,
                                0.5 * w * l / m as f64,
                            ));
                        }
                    }
                }
            }
            Curve::Circle {
                center,
                radius,
                counter_clockwise,
            } => {
                let s = if *counter_clockwise { 1.0 } else { -1.0 };
                let m = ((2.0 * PI * radius / panel).ceil() as usize).max(8);
                let dt = 2.0 * PI / m as f64;
                for k in 0..m {
                    for (g, w) in GAUSS {
                        let t = (k as f64 + 0.5 + 0.5 * g) * dt;
                        let u = [t.cos(), t.sin()];
                        out.push((
                            [center[0] + radius * u[0], center[1] + radius * u[1]],
                            [s * u[0], s * u[1]],
                            0.5 * w * dt * radius,
                        ));
                    }
                }
            }
        }
    }
}

impl<V: Vector> Region<V> {
    /// The box of `domain` cut by `shapes` (module documentation).
    ///
    /// # Errors
    /// [`GeometryError::InvalidRegion`] naming the shape (by its tag and position in the list)
    /// for: a shape of another dimension than the box (disk, annulus, rectangle and polygon
    /// are 2D, ball and surface 3D; none in 1D); a shape with bad parameters (a
    /// self-intersecting polygon names the two edges that meet); a curve or surface that
    /// touches the box's faces; two curves or surfaces that meet;
    /// a curve that does not bound the region (a hole outside every kept shape, a shape inside
    /// another shape of its role); an empty tag.
    pub fn new(domain: Domain<V>, shapes: Vec<TaggedShape>) -> Result<Self, GeometryError> {
        let bad = |m: String| Err(GeometryError::InvalidRegion(m));
        if shapes.is_empty() {
            return Ok(Self {
                domain,
                shapes,
                tags: Vec::new(),
                curves: Vec::new(),
                surfaces: Vec::new(),
            });
        }
        let name =
            |k: usize, s: &TaggedShape| format!("shape {k} ({}, tag '{}')", s.shape.name(), s.tag);
        if let Some((k, s)) = shapes
            .iter()
            .enumerate()
            .find(|(_, s)| s.shape.dim() != V::DIM)
        {
            return bad(format!(
                "{} is {}D; this box is {}D (disk, annulus, rectangle and polygon cut 2D boxes, ball and surface 3D ones)",
                name(k, s),
                s.shape.dim(),
                V::DIM
            ));
        }
        let mut region = Self {
            domain,
            shapes,
            tags: Vec::new(),
            curves: Vec::new(),
            surfaces: Vec::new(),
        };
        if V::DIM == 3 {
            (region.tags, region.surfaces) = region.pieces::<Surface>()?;
        } else {
            (region.tags, region.curves) = region.pieces::<Curve>()?;
        }
        Ok(region)
    }

    /// The tags and the boundary pieces of the shapes, checked ([`Region::new`]): each shape's
    /// pieces oriented with `Ω` inside (flipped for removed shapes), strictly inside the box,
    /// meeting no other shape's pieces, and bounding the region.
    fn pieces<P: Piece>(&self) -> Result<Tagged<P>, GeometryError> {
        let bad = |m: String| Err(GeometryError::InvalidRegion(m));
        let name =
            |k: usize, s: &TaggedShape| format!("shape {k} ({}, tag '{}')", s.shape.name(), s.tag);
        let d = V::DIM;
        let (lo, hi) = (
            self.domain.lower().to_array3(),
            self.domain.upper().to_array3(),
        );
        let mut tags: Vec<String> = Vec::new();
        let mut pieces: Vec<(P, u16, usize)> = Vec::new();
        for (k, s) in self.shapes.iter().enumerate() {
            if s.tag.trim().is_empty() {
                return bad(format!("{} has an empty tag", name(k, s)));
            }
            if let Err(m) = s.shape.check() {
                return bad(format!("{}: {m}", name(k, s)));
            }
            let t = match tags.iter().position(|t| *t == s.tag) {
                Some(t) => t,
                None => {
                    tags.push(s.tag.clone());
                    tags.len() - 1
                }
            };
            for mut piece in P::of(&s.shape) {
                if s.role == Role::Outside {
                    piece = piece.flipped();
                }
                let (a, b) = piece.bounds3();
                if (0..d).any(|ax| !(a[ax] > lo[ax] && b[ax] < hi[ax])) {
                    return bad(format!(
                        "{} reaches the {} of the box [{:?}, {:?}] (its boundary spans {:?} to {:?}): shapes must lie strictly inside the box",
                        name(k, s),
                        if d == 3 { "faces" } else { "edges" },
                        &lo[..d],
                        &hi[..d],
                        &a[..d],
                        &b[..d]
                    ));
                }
                pieces.push((piece, t as u16, k));
            }
        }
        for a in 0..pieces.len() {
            for b in a + 1..pieces.len() {
                if pieces[a].2 != pieces[b].2 && pieces[a].0.meets(&pieces[b].0) {
                    let (ka, kb) = (pieces[a].2, pieces[b].2);
                    return bad(format!(
                        "the boundaries of {} and {} meet: shapes may be nested or apart, not crossing or touching",
                        name(ka, &self.shapes[ka]),
                        name(kb, &self.shapes[kb])
                    ));
                }
            }
        }
        for (piece, _, k) in &pieces {
            let (x, n, size) = piece.sample3();
            let scale = size * 1e-7;
            let inner = V::from_fn(|a| x[a] - scale * n[a]);
            let outer = V::from_fn(|a| x[a] + scale * n[a]);
            if !self.contains(inner) || self.contains(outer) {
                return bad(format!(
                    "the boundary of {} does not bound the region: it lies inside a removed shape, outside every kept shape, or inside another kept shape",
                    name(*k, &self.shapes[*k])
                ));
            }
        }
        Ok((tags, pieces.into_iter().map(|(c, t, _)| (c, t)).collect()))
    }

    /// The box.
    pub fn domain(&self) -> &Domain<V> {
        &self.domain
    }

    /// The shapes, in the order given.
    pub fn shapes(&self) -> &[TaggedShape] {
        &self.shapes
    }

    /// The distinct tags, in order of first appearance.
    pub fn tags(&self) -> &[String] {
        &self.tags
    }

    /// The boundary curves (`Ω` on their left) with their tag indices (2D).
    pub fn curves(&self) -> &[(Curve, u16)] {
        &self.curves
    }

    /// The boundary surfaces (normals out of `Ω`) with their tag indices (3D).
    pub fn surfaces(&self) -> &[(Surface, u16)] {
        &self.surfaces
    }

    /// Whether the region is the whole box (no shapes).
    pub fn is_box(&self) -> bool {
        self.shapes.is_empty()
    }

    /// Whether `x` is in the (open) region; the box itself is taken closed on its faces.
    pub fn contains(&self, x: V) -> bool {
        if !self.domain.contains(x) {
            return false;
        }
        if V::DIM == 1 {
            return true;
        }
        let p = x.to_array3();
        let mut kept = true;
        let mut any_inside = false;
        for s in &self.shapes {
            match s.role {
                Role::Inside => {
                    if !any_inside {
                        kept = false;
                        any_inside = true;
                    }
                    if s.shape.contains(p) {
                        kept = true;
                    }
                }
                Role::Outside => {}
            }
        }
        kept && !self
            .shapes
            .iter()
            .any(|s| s.role == Role::Outside && s.shape.contains(p))
    }

    /// The area `|Ω|` (the volume in 3D).
    pub fn area(&self) -> f64 {
        let inside: Vec<&TaggedShape> = self
            .shapes
            .iter()
            .filter(|s| s.role == Role::Inside)
            .collect();
        let outside: f64 = self
            .shapes
            .iter()
            .filter(|s| s.role == Role::Outside)
            .map(|s| s.shape.area())
            .sum();
        if inside.is_empty() {
            self.domain.volume() - outside
        } else {
            inside.iter().map(|s| s.shape.area()).sum::<f64>() - outside
        }
    }

    /// `|Ω ∩ C|` for a convex polygon `C` inside the box, listed counter-clockwise (a clipped
    /// Voronoi cell): exact for disks, annuli and polygons (module documentation).
    pub fn area_in(&self, c: &[[f64; 2]]) -> f64 {
        let c = &without_slivers(c);
        let cell = polygon_area(c);
        let mut any_inside = false;
        let mut kept = 0.0;
        let mut removed = 0.0;
        for s in &self.shapes {
            match s.role {
                Role::Inside => {
                    any_inside = true;
                    kept += s.shape.area_in(c);
                }
                Role::Outside => removed += s.shape.area_in(c),
            }
        }
        (if any_inside { kept } else { cell }) - removed
    }

    /// `max |y − x|²` over `y ∈ Ω ∩ C` for a convex polygon `C` listed counter-clockwise
    /// (0 when they do not meet): the reach of a clipped Voronoi cell. The farthest point is a
    /// vertex of `C` in `Ω`, a crossing of an edge of `C` with a curve, a polygon vertex of the
    /// boundary inside `C`, or the point of a circle farthest from `x` when it lies in `C`
    /// (the distance to `x` along a circle has one maximum).
    pub fn reach_squared_in(&self, c: &[[f64; 2]], x: [f64; 2]) -> f64 {
        let c = &without_slivers(c);
        let d2 = |y: [f64; 2]| {
            let r = sub(y, x);
            dot(r, r)
        };
        let inside_cell = |y: [f64; 2]| edges(c).all(|(a, b)| cross(sub(b, a), sub(y, a)) >= 0.0);
        let mut best = 0.0f64;
        for &v in c {
            if self.contains(V::from_fn(|a| v[a])) {
                best = best.max(d2(v));
            }
        }
        for (curve, _) in &self.curves {
            match curve {
                Curve::Polyline(w) => {
                    for &v in w {
                        if inside_cell(v) {
                            best = best.max(d2(v));
                        }
                    }
                    for (a, b) in edges(c) {
                        for (p, q) in edges(w) {
                            if let Some(y) = segment_crossing(a, b, p, q) {
                                best = best.max(d2(y));
                            }
                        }
                    }
                }
                Curve::Circle { center, radius, .. } => {
                    let r = sub(*center, x);
                    let l = norm(r);
                    let far = if l > 0.0 {
                        [center[0] + radius * r[0] / l, center[1] + radius * r[1] / l]
                    } else {
                        [center[0] + radius, center[1]]
                    };
                    if inside_cell(far) {
                        best = best.max(d2(far));
                    }
                    for (a, b) in edges(c) {
                        let (p, e) = (sub(a, *center), sub(b, a));
                        let (aa, bb, cc) = (dot(e, e), dot(p, e), dot(p, p) - radius * radius);
                        let disc = bb * bb - aa * cc;
                        if aa > 0.0 && disc >= 0.0 {
                            let s = disc.sqrt();
                            for t in [(-bb - s) / aa, (-bb + s) / aa] {
                                if (0.0..=1.0).contains(&t) {
                                    best = best.max(d2([a[0] + t * e[0], a[1] + t * e[1]]));
                                }
                            }
                        }
                    }
                }
            }
        }
        best
    }

    /// The closest point of the curved boundary to `x` (`None` without shapes).
    pub fn closest(&self, x: V) -> Option<Closest<V>> {
        self.nearest(x, None)
    }

    /// The closest point on the curves (surfaces in 3D) of tag `tag` to `x`.
    pub fn closest_on(&self, x: V, tag: u16) -> Option<Closest<V>> {
        self.nearest(x, Some(tag))
    }

    /// The closest point of the pieces (of tag `tag` when given) to `x`.
    fn nearest(&self, x: V, tag: Option<u16>) -> Option<Closest<V>> {
        /// Distance, point, normal and tag.
        type Found = (f64, [f64; 3], [f64; 3], u16);
        fn among<P: Piece>(pieces: &[(P, u16)], x: [f64; 3], tag: Option<u16>) -> Option<Found> {
            pieces
                .iter()
                .filter(|(_, t)| tag.is_none_or(|g| g == *t))
                .map(|(c, t)| {
                    let (d, y, n) = c.closest3(x);
                    (d, y, n, *t)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0))
        }
        let p = x.to_array3();
        let found = if V::DIM == 3 {
            among(&self.surfaces, p, tag)
        } else {
            among(&self.curves, p, tag)
        };
        found.map(|(distance, y, n, tag)| Closest {
            distance,
            point: V::from_fn(|a| y[a]),
            normal: V::from_fn(|a| n[a]),
            tag,
        })
    }

    /// The length of the boundary of each tag (its area in 3D), in the order of
    /// [`Region::tags`].
    pub fn lengths(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.tags.len()];
        for (c, t) in &self.curves {
            out[*t as usize] += c.length();
        }
        for (s, t) in &self.surfaces {
            out[*t as usize] += s.area();
        }
        out
    }

    /// The quadrature of the curved boundary on panels no longer than `panel` (4 nodes each;
    /// in 3D the rules of [`Surface`]).
    pub fn surface(&self, panel: f64) -> Vec<SurfaceNode<V>> {
        let mut raw = Vec::new();
        let mut out = Vec::new();
        for (s, t) in &self.surfaces {
            let mut raw3 = Vec::new();
            s.nodes(panel, &mut raw3);
            out.extend(raw3.iter().map(|&(y, n, w)| SurfaceNode {
                y: V::from_fn(|a| y[a]),
                normal: V::from_fn(|a| n[a]),
                weight: w,
                tag: *t,
            }));
        }
        for (c, t) in &self.curves {
            raw.clear();
            c.nodes(panel, &mut raw);
            out.extend(raw.iter().map(|&(y, n, w)| SurfaceNode {
                y: V::from_fn(|a| y[a]),
                normal: V::from_fn(|a| n[a]),
                weight: w,
                tag: *t,
            }));
        }
        out
    }

    /// Keeps the particles of `set` inside the region at distance at least `gap` from the
    /// curved boundary (`docs/theory.md` §13, "Filling"), with their volumes.
    ///
    /// # Errors
    /// [`GeometryError::InvalidParticles`] when no particle is left.
    pub fn clip(&self, set: ParticleSet<V>, gap: f64) -> Result<ParticleSet<V>, GeometryError> {
        if self.is_box() {
            return Ok(set);
        }
        let (x, w) = set.into_parts();
        let (x, w): (Vec<V>, Vec<f64>) = x
            .into_iter()
            .zip(w)
            .filter(|(p, _)| {
                self.contains(*p) && self.closest(*p).is_none_or(|c| c.distance >= gap)
            })
            .unzip();
        if x.is_empty() {
            return Err(GeometryError::InvalidParticles(format!(
                "no particle of the set lies in the region (area {:.6e}): refine the set or check the shapes",
                self.area()
            )));
        }
        ParticleSet::new(x, w)
    }
}

#[cfg(test)]
mod tests;
