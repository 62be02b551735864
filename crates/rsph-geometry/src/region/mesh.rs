//! Closed triangulated surfaces: the boundaries of 3D shapes read from STL or VTK files
//! (`docs/theory.md` §13, "Surfaces in 3D").
//!
//! A [`Mesh`] is checked when it is built: its vertices are welded (equal coordinates, one
//! vertex), every edge is shared by exactly two triangles that traverse it in opposite
//! directions (watertight and consistently oriented: the error names the first open edge), no
//! two triangles meet except along their shared edges and vertices, and each closed component
//! encloses a positive volume once oriented outward (components are flipped as needed;
//! nested components are refused). Points are classified by the angle-weighted pseudonormal
//! at their closest boundary point (the sign of `(x − p)·n` is exact for a closed mesh away
//! from round-off), found with an R*-tree of the triangles.

use rstar::{AABB, PointDistance, RTree, RTreeObject};
use std::collections::HashMap;
use std::fmt;

type P3 = [f64; 3];

fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: P3, b: P3) -> P3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(s: f64, a: P3) -> P3 {
    [s * a[0], s * a[1], s * a[2]]
}
pub(super) fn dot(a: P3, b: P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: P3, b: P3) -> P3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub(super) fn norm(a: P3) -> f64 {
    dot(a, a).sqrt()
}
fn unit(a: P3) -> P3 {
    scale(1.0 / norm(a), a)
}

/// The part of a triangle that holds the closest point to a point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Feature {
    Face,
    /// The edge from vertex `k` to vertex `k + 1` (mod 3).
    Edge(usize),
    Vertex(usize),
}

/// The closest point of triangle `(a, b, c)` to `p`, and the feature it lies on (the
/// Voronoi regions of the triangle's vertices, edges and face, in barycentric form).
fn closest_on_triangle(p: P3, [a, b, c]: [P3; 3]) -> (P3, Feature) {
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Feature::Vertex(0));
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(ab, bp), dot(ac, bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (add(a, scale(v, ab)), Feature::Edge(0));
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(ab, cp), dot(ac, cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (add(a, scale(w, ac)), Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (add(b, scale(w, sub(c, b))), Feature::Edge(1));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (add(a, add(scale(v, ab), scale(w, ac))), Feature::Face)
}

/// Whether the closed segment `p q` meets the closed triangle `t` (a transversal crossing;
/// a segment in the triangle's plane is not detected).
fn segment_meets_triangle(p: P3, q: P3, [a, b, c]: [P3; 3]) -> bool {
    let (e1, e2, d) = (sub(b, a), sub(c, a), sub(q, p));
    let h = cross(d, e2);
    let det = dot(e1, h);
    let size = norm(e1) * norm(e2) * norm(d);
    if det.abs() <= 1e-14 * size {
        return false;
    }
    let s = sub(p, a);
    let u = dot(s, h) / det;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let qv = cross(s, e1);
    let v = dot(d, qv) / det;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    let t = dot(e2, qv) / det;
    (0.0..=1.0).contains(&t)
}

/// Whether triangles `s` and `t` with `shared` common vertices meet elsewhere than along
/// what they share: the edges of each that do not contain a shared vertex against the other.
fn triangles_meet(s: [P3; 3], t: [P3; 3], s_shared: [bool; 3], t_shared: [bool; 3]) -> bool {
    let edges_of = |u: [P3; 3], sh: [bool; 3], other: [P3; 3]| {
        (0..3).any(|k| {
            let (i, j) = (k, (k + 1) % 3);
            !(sh[i] || sh[j]) && segment_meets_triangle(u[i], u[j], other)
        })
    };
    // Triangles that share an edge meet only along it (or fold over, which the
    // orientation check of the edge's other triangles does not see: not detected).
    s_shared.iter().filter(|&&x| x).count() < 2
        && (edges_of(s, s_shared, t) || edges_of(t, t_shared, s))
}

/// The solid angle of triangle `(a, b, c)` seen from the origin (Van Oosterom & Strackee),
/// signed by the orientation.
fn solid_angle(a: P3, b: P3, c: P3) -> f64 {
    let (la, lb, lc) = (norm(a), norm(b), norm(c));
    let num = dot(a, cross(b, c));
    let den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
    2.0 * num.atan2(den)
}

/// The unit octahedron `|x| + |y| + |z| = 1`, its triangles oriented outward.
fn octahedron() -> (Vec<P3>, Vec<[u32; 3]>) {
    (
        vec![
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ],
        vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ],
    )
}

/// A triangle in the R*-tree: its index and corners.
#[derive(Clone, Debug)]
struct Leaf {
    index: u32,
    corners: [P3; 3],
}

impl RTreeObject for Leaf {
    type Envelope = AABB<P3>;
    fn envelope(&self) -> Self::Envelope {
        let [a, b, c] = self.corners;
        AABB::from_corners(
            [0, 1, 2].map(|k| a[k].min(b[k]).min(c[k])),
            [0, 1, 2].map(|k| a[k].max(b[k]).max(c[k])),
        )
    }
}

impl PointDistance for Leaf {
    fn distance_2(&self, p: &P3) -> f64 {
        let (q, _) = closest_on_triangle(*p, self.corners);
        let d = sub(*p, q);
        dot(d, d)
    }
}

/// The closest point of a mesh to a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshPoint {
    /// The distance.
    pub distance: f64,
    /// The closest point.
    pub point: P3,
    /// The outward unit normal of the triangle that holds it.
    pub normal: P3,
    /// Whether the point is inside the enclosed solid (open set).
    pub inside: bool,
}

/// A closed, consistently oriented, non-self-intersecting triangulated surface (module
/// documentation), its triangles oriented with the enclosed solid on the side opposite to
/// their normals `(b − a) × (c − a)`.
#[derive(Clone)]
pub struct Mesh {
    vertices: Vec<P3>,
    triangles: Vec<[u32; 3]>,
    normals: Vec<P3>,
    areas: Vec<f64>,
    /// Per triangle and edge `k` (from vertex `k` to `k + 1`), the sum of the normals of the
    /// two triangles that share it.
    edge_normals: Vec<[P3; 3]>,
    /// Per vertex, the angle-weighted sum of the normals of its triangles.
    vertex_normals: Vec<P3>,
    volume: f64,
    tree: RTree<Leaf>,
}

impl PartialEq for Mesh {
    fn eq(&self, other: &Self) -> bool {
        self.vertices == other.vertices && self.triangles == other.triangles
    }
}

impl fmt::Debug for Mesh {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "Mesh {{ {} vertices, {} triangles, volume {:e} }}",
            self.vertices.len(),
            self.triangles.len(),
            self.volume
        )
    }
}

impl Mesh {
    /// Builds and checks a closed surface from its vertices and triangles (indices into
    /// `vertices`, either orientation as long as it is consistent).
    ///
    /// # Errors
    /// A message naming the triangle, edge or vertex at fault: fewer than 4 triangles, a
    /// non-finite vertex, an index out of range, a degenerate triangle (zero area), an open
    /// edge (in one triangle only), an edge shared by more than two triangles, two triangles
    /// that traverse an edge in the same direction, two triangles that meet elsewhere than
    /// along their shared edges and vertices, a component that encloses no volume, a
    /// component nested inside another.
    pub fn new(vertices: Vec<P3>, triangles: Vec<[u32; 3]>) -> Result<Self, String> {
        if triangles.len() < 4 {
            return Err(format!(
                "a closed surface needs at least 4 triangles, not {}",
                triangles.len()
            ));
        }
        if let Some(k) = vertices
            .iter()
            .position(|v| v.iter().any(|x| !x.is_finite()))
        {
            return Err(format!("vertex {k} {:?} is not finite", vertices[k]));
        }
        if let Some(t) = triangles
            .iter()
            .position(|t| t.iter().any(|&i| i as usize >= vertices.len()))
        {
            return Err(format!(
                "triangle {t} {:?} refers to a vertex beyond the {} given",
                triangles[t],
                vertices.len()
            ));
        }
        // Weld equal vertices (files list each triangle's corners separately).
        let mut first: HashMap<[u64; 3], u32> = HashMap::new();
        let mut welded: Vec<P3> = Vec::new();
        let map: Vec<u32> = vertices
            .iter()
            .map(|v| {
                *first
                    .entry(v.map(|x| (x + 0.0).to_bits()))
                    .or_insert_with(|| {
                        welded.push(*v);
                        (welded.len() - 1) as u32
                    })
            })
            .collect();
        let mut triangles: Vec<[u32; 3]> = triangles
            .iter()
            .map(|t| t.map(|i| map[i as usize]))
            .collect();
        let vertices = welded;
        let corners = |t: &[u32; 3]| t.map(|i| vertices[i as usize]);
        for (k, t) in triangles.iter().enumerate() {
            let [a, b, c] = corners(t);
            let longest = norm(sub(b, a)).max(norm(sub(c, b))).max(norm(sub(a, c)));
            if t[0] == t[1] || t[1] == t[2] || t[2] == t[0] {
                return Err(format!(
                    "triangle {k} has a repeated vertex ({a:?}, {b:?}, {c:?})"
                ));
            }
            if norm(cross(sub(b, a), sub(c, a))) <= 1e-12 * longest * longest {
                return Err(format!("triangle {k} ({a:?}, {b:?}, {c:?}) has zero area"));
            }
        }
        let mut edges: HashMap<(u32, u32), Vec<(usize, bool)>> = HashMap::new();
        for (k, t) in triangles.iter().enumerate() {
            for e in 0..3 {
                let (i, j) = (t[e], t[(e + 1) % 3]);
                edges
                    .entry((i.min(j), i.max(j)))
                    .or_default()
                    .push((k, i < j));
            }
        }
        let at = |i: u32| vertices[i as usize];
        for (k, t) in triangles.iter().enumerate() {
            for e in 0..3 {
                let (i, j) = (t[e], t[(e + 1) % 3]);
                let users = &edges[&(i.min(j), i.max(j))];
                match users.as_slice() {
                    [_] => {
                        return Err(format!(
                            "the surface is not closed: the edge from vertex {i} {:?} to vertex {j} {:?} of triangle {k} belongs to no other triangle",
                            at(i),
                            at(j)
                        ));
                    }
                    [(s, ds), (u, du)] => {
                        if ds == du {
                            return Err(format!(
                                "triangles {s} and {u} traverse the edge from {:?} to {:?} in the same direction: the orientation is not consistent",
                                at(i),
                                at(j)
                            ));
                        }
                    }
                    many => {
                        return Err(format!(
                            "the edge from vertex {i} {:?} to vertex {j} {:?} is shared by {} triangles ({:?}): the surface is not a manifold",
                            at(i),
                            at(j),
                            many.len(),
                            many.iter().map(|u| u.0).collect::<Vec<_>>()
                        ));
                    }
                }
            }
        }
        // Components through shared edges, each oriented outward.
        let mut component: Vec<usize> = (0..triangles.len()).collect();
        fn root(c: &mut [usize], mut k: usize) -> usize {
            while c[k] != k {
                c[k] = c[c[k]];
                k = c[k];
            }
            k
        }
        for users in edges.values() {
            let (a, b) = (
                root(&mut component, users[0].0),
                root(&mut component, users[1].0),
            );
            if a != b {
                component[a.max(b)] = a.min(b);
            }
        }
        let roots: Vec<usize> = (0..triangles.len())
            .map(|k| root(&mut component, k))
            .collect();
        let mut volumes: HashMap<usize, f64> = HashMap::new();
        for (k, t) in triangles.iter().enumerate() {
            let [a, b, c] = corners(t);
            *volumes.entry(roots[k]).or_default() += dot(a, cross(b, c)) / 6.0;
        }
        let (lo, hi) = vertices.iter().fold(
            ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
            |(lo, hi), v| {
                (
                    [0, 1, 2].map(|k| lo[k].min(v[k])),
                    [0, 1, 2].map(|k| hi[k].max(v[k])),
                )
            },
        );
        let size = norm(sub(hi, lo));
        let mut components: Vec<usize> = volumes.keys().copied().collect();
        components.sort_unstable();
        for &c in &components {
            if volumes[&c].abs() <= 1e-12 * size * size * size {
                return Err(format!(
                    "the component of triangle {c} encloses no volume ({:e})",
                    volumes[&c]
                ));
            }
        }
        for (k, t) in triangles.iter_mut().enumerate() {
            if volumes[&roots[k]] < 0.0 {
                t.swap(1, 2);
            }
        }
        let volume = volumes.values().map(|v| v.abs()).sum();
        let normals: Vec<P3> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = corners(t);
                unit(cross(sub(b, a), sub(c, a)))
            })
            .collect();
        let areas: Vec<f64> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = corners(t);
                0.5 * norm(cross(sub(b, a), sub(c, a)))
            })
            .collect();
        let mut vertex_normals = vec![[0.0; 3]; vertices.len()];
        for (k, t) in triangles.iter().enumerate() {
            let p = corners(t);
            for v in 0..3 {
                let (u, w) = (sub(p[(v + 1) % 3], p[v]), sub(p[(v + 2) % 3], p[v]));
                let angle = (dot(u, w) / (norm(u) * norm(w))).clamp(-1.0, 1.0).acos();
                let n = &mut vertex_normals[t[v] as usize];
                *n = add(*n, scale(angle, normals[k]));
            }
        }
        let edge_normals: Vec<[P3; 3]> = triangles
            .iter()
            .map(|t| {
                [0, 1, 2].map(|e| {
                    let (i, j) = (t[e], t[(e + 1) % 3]);
                    let users = &edges[&(i.min(j), i.max(j))];
                    add(normals[users[0].0], normals[users[1].0])
                })
            })
            .collect();
        let leaves: Vec<Leaf> = triangles
            .iter()
            .enumerate()
            .map(|(k, t)| Leaf {
                index: k as u32,
                corners: corners(t),
            })
            .collect();
        let tree = RTree::bulk_load(leaves);
        let mesh = Self {
            vertices,
            triangles,
            normals,
            areas,
            edge_normals,
            vertex_normals,
            volume,
            tree,
        };
        if let Some((s, t)) = mesh.crossing(&mesh) {
            return Err(format!(
                "triangles {s} and {t} meet elsewhere than along a shared edge or vertex: the surface intersects itself"
            ));
        }
        for &a in &components {
            for &b in &components {
                let p = mesh.vertices[mesh.triangles[a][0] as usize];
                if a != b && mesh.winding(p, Some((&roots, b))).abs() > 0.5 {
                    return Err(format!(
                        "the component of triangle {a} lies inside the component of triangle {b}: give nested surfaces as separate shapes"
                    ));
                }
            }
        }
        Ok(mesh)
    }

    /// A polyhedron inscribed in the sphere `|x − c| = r`: the octahedron with each triangle
    /// split into `4^levels` by repeated midpoint subdivision, every vertex projected onto the
    /// sphere (`8 · 4^levels` triangles).
    pub fn sphere(center: P3, radius: f64, levels: u32) -> Result<Self, String> {
        let (mut v, mut t) = octahedron();
        for _ in 0..levels {
            let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
            let mut next = Vec::with_capacity(4 * t.len());
            for tri in &t {
                let mut m = [0u32; 3];
                for e in 0..3 {
                    let (i, j) = (tri[e], tri[(e + 1) % 3]);
                    m[e] = *mid.entry((i.min(j), i.max(j))).or_insert_with(|| {
                        v.push(unit(add(v[i as usize], v[j as usize])));
                        (v.len() - 1) as u32
                    });
                }
                next.push([tri[0], m[0], m[2]]);
                next.push([m[0], tri[1], m[1]]);
                next.push([m[2], m[1], tri[2]]);
                next.push([m[0], m[1], m[2]]);
            }
            t = next;
        }
        let v = v
            .iter()
            .map(|p| [0, 1, 2].map(|k| center[k] + radius * p[k]))
            .collect();
        Self::new(v, t)
    }

    /// The first pair of triangles (one of `self`, one of `other`) that meet elsewhere than
    /// along the vertices they share (shared vertices are those of one mesh: pass the same
    /// mesh for its self-intersections).
    pub(super) fn crossing(&self, other: &Mesh) -> Option<(usize, usize)> {
        let same = std::ptr::eq(self, other);
        for (s, ts) in self.triangles.iter().enumerate() {
            let cs = self.corners(s);
            let env = Leaf {
                index: 0,
                corners: cs,
            }
            .envelope();
            let mut hits: Vec<usize> = other
                .tree
                .locate_in_envelope_intersecting(env)
                .map(|l| l.index as usize)
                .filter(|&t| !same || t > s)
                .collect();
            hits.sort_unstable();
            for t in hits {
                let tt = other.triangles[t];
                let (sh_s, sh_t) = if same {
                    (ts.map(|i| tt.contains(&i)), tt.map(|i| ts.contains(&i)))
                } else {
                    ([false; 3], [false; 3])
                };
                if triangles_meet(cs, other.corners(t), sh_s, sh_t) {
                    return Some((s, t));
                }
            }
        }
        None
    }

    /// The generalised winding number of the surface (or of one component, given the
    /// component roots and the root) around `p`: 1 inside, 0 outside (brute force).
    fn winding(&self, p: P3, only: Option<(&[usize], usize)>) -> f64 {
        let total: f64 = (0..self.triangles.len())
            .filter(|&t| only.is_none_or(|(roots, r)| roots[t] == r))
            .map(|t| {
                let [a, b, c] = self.corners(t);
                solid_angle(sub(a, p), sub(b, p), sub(c, p))
            })
            .sum();
        total / (4.0 * std::f64::consts::PI)
    }

    /// The generalised winding number around `p` (1 inside, 0 outside, brute force over the
    /// triangles): an independent inside test.
    pub fn winding_number(&self, p: P3) -> f64 {
        self.winding(p, None)
    }

    /// The welded vertices.
    pub fn vertices(&self) -> &[P3] {
        &self.vertices
    }

    /// The triangles, oriented outward (normal `(b − a) × (c − a)` out of the solid).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// The corners of triangle `t`.
    pub fn corners(&self, t: usize) -> [P3; 3] {
        self.triangles[t].map(|i| self.vertices[i as usize])
    }

    /// The outward unit normal of triangle `t`.
    pub fn normal(&self, t: usize) -> P3 {
        self.normals[t]
    }

    /// The enclosed volume `⅙ Σ_t a·(b × c)`.
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// The surface area.
    pub fn area(&self) -> f64 {
        self.areas.iter().sum()
    }

    /// The bounding box `(lower, upper)` of the vertices.
    pub fn bounds(&self) -> (P3, P3) {
        let e = self.tree.root().envelope();
        (e.lower(), e.upper())
    }

    /// The closest point of the surface to `p` and whether `p` is inside: the sign of
    /// `(p − q)·n` with the angle-weighted pseudonormal `n` of the face, edge or vertex that
    /// holds the closest point `q` (Bærentzen & Aanæs 2005).
    pub fn closest(&self, p: P3) -> MeshPoint {
        let leaf = self
            .tree
            .nearest_neighbor(p)
            .expect("a mesh has at least 4 triangles");
        let t = leaf.index as usize;
        let (q, feature) = closest_on_triangle(p, leaf.corners);
        let pseudo = match feature {
            Feature::Face => self.normals[t],
            Feature::Edge(e) => self.edge_normals[t][e],
            Feature::Vertex(v) => self.vertex_normals[self.triangles[t][v] as usize],
        };
        let d = sub(p, q);
        MeshPoint {
            distance: norm(d),
            point: q,
            normal: self.normals[t],
            inside: dot(d, pseudo) < 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The octahedron `|x| + |y| + |z| = r`, its triangles reversed when `flip`.
    pub(crate) fn octahedron(r: f64, flip: bool) -> (Vec<P3>, Vec<[u32; 3]>) {
        let (v, mut t) = super::octahedron();
        if flip {
            for x in &mut t {
                x.swap(0, 1);
            }
        }
        (v.iter().map(|p| p.map(|c| r * c)).collect(), t)
    }

    #[test]
    fn octahedron_volume_area_and_orientation() {
        for flip in [false, true] {
            let (v, t) = octahedron(1.0, flip);
            let m = Mesh::new(v, t).unwrap();
            // |x|+|y|+|z| < 1: volume 4/3, area 8 · (√3/2)(√2)²/2 = 4√3.
            assert!((m.volume() - 4.0 / 3.0).abs() < 1e-14);
            assert!((m.area() - 4.0 * 3f64.sqrt()).abs() < 1e-14);
            let n = m.normal(0);
            let c = m.corners(0);
            let mid = scale(1.0 / 3.0, add(add(c[0], c[1]), c[2]));
            assert!(dot(n, mid) > 0.0, "normals point out");
        }
    }

    #[test]
    fn closest_points_and_sides_match_brute_force() {
        let (v, t) = octahedron(1.0, false);
        let m = Mesh::new(v, t).unwrap();
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 3.0 - 1.5
        };
        for _ in 0..2000 {
            let p = [next(), next(), next()];
            let q = m.closest(p);
            let brute = (0..8)
                .map(|k| {
                    let (c, _) = closest_on_triangle(p, m.corners(k));
                    norm(sub(p, c))
                })
                .fold(f64::INFINITY, f64::min);
            assert!((q.distance - brute).abs() < 1e-14);
            let l1 = p[0].abs() + p[1].abs() + p[2].abs();
            if (l1 - 1.0).abs() > 1e-9 {
                assert_eq!(q.inside, l1 < 1.0, "{p:?}");
                assert_eq!(m.winding_number(p).round() == 1.0, l1 < 1.0);
            }
        }
        // On vertices, edges and faces: the open solid does not contain them.
        for p in [[1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.25, 0.25, 0.5]] {
            assert!(!m.closest(p).inside);
        }
        // Just inside and outside a vertex and an edge, along the axis and the diagonal.
        for (p, inside) in [
            ([1.0 - 1e-9, 0.0, 0.0], true),
            ([1.0 + 1e-9, 0.0, 0.0], false),
            ([0.5 - 1e-9, 0.5 - 1e-9, 0.0], true),
            ([0.5 + 1e-9, 0.5 + 1e-9, 0.0], false),
        ] {
            assert_eq!(m.closest(p).inside, inside, "{p:?}");
        }
    }

    #[test]
    fn open_inconsistent_and_crossing_surfaces_are_named() {
        let (v, mut t) = octahedron(1.0, false);
        t.remove(3);
        let e = Mesh::new(v.clone(), t).unwrap_err();
        assert!(
            e.contains("not closed") && e.contains("of triangle 0"),
            "{e}"
        );
        let (_, mut t) = octahedron(1.0, false);
        t[5].swap(0, 1);
        let e = Mesh::new(v.clone(), t).unwrap_err();
        assert!(e.contains("same direction"), "{e}");
        // Two octahedra that overlap, in one mesh.
        let (mut v2, mut t2) = octahedron(1.0, false);
        let (w, u) = octahedron(1.0, false);
        v2.extend(w.iter().map(|p| [p[0] + 0.5, p[1], p[2]]));
        t2.extend(u.iter().map(|x| x.map(|i| i + 6)));
        let e = Mesh::new(v2, t2).unwrap_err();
        assert!(e.contains("intersects itself"), "{e}");
        // One inside the other.
        let (mut v3, mut t3) = octahedron(1.0, false);
        let (w, u) = octahedron(0.5, false);
        v3.extend(w);
        t3.extend(u.iter().map(|x| x.map(|i| i + 6)));
        let e = Mesh::new(v3, t3).unwrap_err();
        assert!(e.contains("lies inside"), "{e}");
        // Apart: fine, both outward.
        let (mut v4, mut t4) = octahedron(1.0, false);
        let (w, u) = octahedron(1.0, true);
        v4.extend(w.iter().map(|p| [p[0] + 3.0, p[1], p[2]]));
        t4.extend(u.iter().map(|x| x.map(|i| i + 6)));
        let m = Mesh::new(v4, t4).unwrap();
        assert!((m.volume() - 8.0 / 3.0).abs() < 1e-14);
        assert!(m.closest([3.0, 0.0, 0.1]).inside);
        let e = Mesh::new(v, vec![[0, 2, 4], [2, 1, 4], [1, 3, 4]]).unwrap_err();
        assert!(e.contains("at least 4"), "{e}");
    }
}
