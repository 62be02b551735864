//! The boundary pieces of a 3D region: spheres and closed triangulated surfaces, oriented
//! with `Ω` on the side opposite to their normals (`docs/theory.md` §13, "Surfaces in 3D").
//!
//! Quadrature: on a sphere, Gauss–Legendre in `z = cos θ` on panels of equal polar angle
//! (4 nodes each) times the trapezoidal rule in the azimuth on every ring (exact for
//! trigonometric polynomials), so that `Σ ω ν = 0` and `Σ ω ν ⊗ y = (4π r³/3) I` hold to
//! round-off; on a triangle, the 6-point degree-4 rule on the `n²` congruent sub-triangles
//! of a uniform subdivision with edges no longer than the panel length (exact for the
//! constant normal: `Σ ω ν = 0` and `Σ ω ν ⊗ y = |V| I` to round-off on a closed mesh).

use super::mesh::{Mesh, norm};
use std::f64::consts::PI;
use std::sync::Arc;

type P3 = [f64; 3];

/// Gauss–Legendre nodes and weights on `[−1, 1]`, 4 points.
const GAUSS: [(f64, f64); 4] = super::GAUSS;

/// The symmetric 6-point rule of degree 4 on the reference triangle: barycentric orbits
/// `(a, a, 1 − 2a)` with their weights (fractions of the area).
const TRIANGLE: [(f64, f64); 2] = [
    (0.445_948_490_915_965, 0.223_381_589_678_011),
    (0.091_576_213_509_771, 0.109_951_743_655_322),
];

/// One closed surface of the boundary of a 3D region.
#[derive(Clone, Debug, PartialEq)]
pub enum Surface {
    /// The sphere `|x − c| = r`.
    Sphere {
        /// Its centre.
        center: P3,
        /// Its radius.
        radius: f64,
        /// Whether `Ω` is inside it (its outward normal is then `Ω`'s).
        outward: bool,
    },
    /// A closed triangulated surface.
    Mesh {
        /// The mesh (triangles oriented out of the solid they enclose).
        mesh: Arc<Mesh>,
        /// Whether `Ω` is inside the solid.
        outward: bool,
    },
}

impl Surface {
    fn sign(&self) -> f64 {
        let outward = match self {
            Surface::Sphere { outward, .. } | Surface::Mesh { outward, .. } => *outward,
        };
        if outward { 1.0 } else { -1.0 }
    }

    /// The same surface with `Ω` on its other side.
    pub(super) fn flipped(self) -> Self {
        match self {
            Surface::Sphere {
                center,
                radius,
                outward,
            } => Surface::Sphere {
                center,
                radius,
                outward: !outward,
            },
            Surface::Mesh { mesh, outward } => Surface::Mesh {
                mesh,
                outward: !outward,
            },
        }
    }

    /// A point on the surface and `Ω`'s outward normal there.
    pub(super) fn sample(&self) -> (P3, P3) {
        let s = self.sign();
        match self {
            Surface::Sphere { center, radius, .. } => {
                ([center[0] + radius, center[1], center[2]], [s, 0.0, 0.0])
            }
            Surface::Mesh { mesh, .. } => {
                let [a, b, c] = mesh.corners(0);
                let n = mesh.normal(0);
                (
                    [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0),
                    n.map(|x| s * x),
                )
            }
        }
    }

    /// The bounding box `(lower, upper)`.
    pub(super) fn bounds(&self) -> (P3, P3) {
        match self {
            Surface::Sphere { center, radius, .. } => {
                (center.map(|c| c - radius), center.map(|c| c + radius))
            }
            Surface::Mesh { mesh, .. } => mesh.bounds(),
        }
    }

    /// Whether two surfaces share a point (a sphere and a mesh: whether the mesh has points
    /// both inside and outside the sphere, or on it).
    pub(super) fn meets(&self, other: &Surface) -> bool {
        match (self, other) {
            (
                Surface::Sphere {
                    center: c1,
                    radius: r1,
                    ..
                },
                Surface::Sphere {
                    center: c2,
                    radius: r2,
                    ..
                },
            ) => {
                let d = norm([c1[0] - c2[0], c1[1] - c2[1], c1[2] - c2[2]]);
                (r1 - r2).abs() <= d && d <= r1 + r2
            }
            (Surface::Sphere { center, radius, .. }, Surface::Mesh { mesh, .. })
            | (Surface::Mesh { mesh, .. }, Surface::Sphere { center, radius, .. }) => {
                let near = mesh.closest(*center).distance;
                let far = mesh
                    .vertices()
                    .iter()
                    .map(|v| norm([v[0] - center[0], v[1] - center[1], v[2] - center[2]]))
                    .fold(0.0, f64::max);
                near <= *radius && *radius <= far
            }
            (Surface::Mesh { mesh: a, .. }, Surface::Mesh { mesh: b, .. }) => {
                a.crossing(b).is_some()
            }
        }
    }

    /// The closest point, its distance and `Ω`'s outward normal there.
    pub(super) fn closest(&self, x: P3) -> (f64, P3, P3) {
        let s = self.sign();
        match self {
            Surface::Sphere { center, radius, .. } => {
                let r = [x[0] - center[0], x[1] - center[1], x[2] - center[2]];
                let d = norm(r);
                let u = if d > 0.0 {
                    r.map(|c| c / d)
                } else {
                    [1.0, 0.0, 0.0]
                };
                (
                    (d - radius).abs(),
                    [0, 1, 2].map(|k| center[k] + radius * u[k]),
                    u.map(|c| s * c),
                )
            }
            Surface::Mesh { mesh, .. } => {
                let q = mesh.closest(x);
                (q.distance, q.point, q.normal.map(|c| s * c))
            }
        }
    }

    /// The surface area.
    pub(super) fn area(&self) -> f64 {
        match self {
            Surface::Sphere { radius, .. } => 4.0 * PI * radius * radius,
            Surface::Mesh { mesh, .. } => mesh.area(),
        }
    }

    /// Quadrature nodes `(y, ν, ω)` with panels no longer than `panel` (module documentation).
    pub(super) fn nodes(&self, panel: f64, out: &mut Vec<(P3, P3, f64)>) {
        let s = self.sign();
        match self {
            Surface::Sphere { center, radius, .. } => {
                let m = ((PI * radius / panel).ceil() as usize).max(4);
                for k in 0..m {
                    let (z0, z1) = (
                        (PI * (k + 1) as f64 / m as f64).cos(),
                        (PI * k as f64 / m as f64).cos(),
                    );
                    for (g, w) in GAUSS {
                        let z = 0.5 * (z0 + z1) + 0.5 * (z1 - z0) * g;
                        let rho = (1.0 - z * z).max(0.0).sqrt();
                        let n = ((2.0 * PI * radius * rho / panel).ceil() as usize * 4).max(8);
                        let weight = 0.5 * (z1 - z0) * w * 2.0 * PI / n as f64 * radius * radius;
                        for j in 0..n {
                            let phi = 2.0 * PI * (j as f64 + 0.5) / n as f64;
                            let u = [rho * phi.cos(), rho * phi.sin(), z];
                            out.push((
                                [0, 1, 2].map(|a| center[a] + radius * u[a]),
                                u.map(|c| s * c),
                                weight,
                            ));
                        }
                    }
                }
            }
            Surface::Mesh { mesh, .. } => {
                for t in 0..mesh.triangles().len() {
                    let [a, b, c] = mesh.corners(t);
                    let nu = mesh.normal(t).map(|x| s * x);
                    let (ab, ac) = (
                        [0, 1, 2].map(|k| b[k] - a[k]),
                        [0, 1, 2].map(|k| c[k] - a[k]),
                    );
                    let bc = [0, 1, 2].map(|k| c[k] - b[k]);
                    let longest = norm(ab).max(norm(ac)).max(norm(bc));
                    let n = (longest / panel).ceil().max(1.0) as usize;
                    let nf = n as f64;
                    let cr = [
                        ab[1] * ac[2] - ab[2] * ac[1],
                        ab[2] * ac[0] - ab[0] * ac[2],
                        ab[0] * ac[1] - ab[1] * ac[0],
                    ];
                    let sub_area = 0.5 * norm(cr) / (nf * nf);
                    let point = |u: f64, v: f64| [0, 1, 2].map(|k| a[k] + u * ab[k] + v * ac[k]);
                    let mut emit = |p: [(f64, f64); 3]| {
                        for (alpha, w) in TRIANGLE {
                            let beta = 1.0 - 2.0 * alpha;
                            for bary in [
                                [alpha, alpha, beta],
                                [alpha, beta, alpha],
                                [beta, alpha, alpha],
                            ] {
                                let u = bary[0] * p[0].0 + bary[1] * p[1].0 + bary[2] * p[2].0;
                                let v = bary[0] * p[0].1 + bary[1] * p[1].1 + bary[2] * p[2].1;
                                out.push((point(u, v), nu, w * sub_area));
                            }
                        }
                    };
                    for i in 0..n {
                        for j in 0..n - i {
                            let (u, v) = (i as f64 / nf, j as f64 / nf);
                            let d = 1.0 / nf;
                            emit([(u, v), (u + d, v), (u, v + d)]);
                            if i + j + 1 < n {
                                emit([(u + d, v), (u + d, v + d), (u, v + d)]);
                            }
                        }
                    }
                }
            }
        }
    }

    /// A triangulation of the surface for output, its triangles oriented along `Ω`'s
    /// outward normal: a mesh's own; a sphere's by `rings` polar rings of `2 rings` points.
    pub fn triangulation(&self, rings: usize) -> (Vec<P3>, Vec<[u32; 3]>) {
        let outward = self.sign() > 0.0;
        let (v, mut t) = match self {
            Surface::Mesh { mesh, .. } => (mesh.vertices().to_vec(), mesh.triangles().to_vec()),
            Surface::Sphere { center, radius, .. } => {
                let rings = rings.max(2);
                let per = 2 * rings;
                let mut v = vec![[center[0], center[1], center[2] + radius]];
                for k in 1..rings {
                    let theta = PI * k as f64 / rings as f64;
                    for j in 0..per {
                        let phi = 2.0 * PI * j as f64 / per as f64;
                        v.push([
                            center[0] + radius * theta.sin() * phi.cos(),
                            center[1] + radius * theta.sin() * phi.sin(),
                            center[2] + radius * theta.cos(),
                        ]);
                    }
                }
                v.push([center[0], center[1], center[2] - radius]);
                let south = (v.len() - 1) as u32;
                let at = |k: usize, j: usize| (1 + (k - 1) * per + j % per) as u32;
                let mut t = Vec::new();
                for j in 0..per {
                    t.push([0, at(1, j), at(1, j + 1)]);
                    t.push([south, at(rings - 1, j + 1), at(rings - 1, j)]);
                }
                for k in 1..rings - 1 {
                    for j in 0..per {
                        t.push([at(k, j), at(k + 1, j), at(k + 1, j + 1)]);
                        t.push([at(k, j), at(k + 1, j + 1), at(k, j + 1)]);
                    }
                }
                (v, t)
            }
        };
        if !outward {
            for x in &mut t {
                x.swap(1, 2);
            }
        }
        (v, t)
    }
}
