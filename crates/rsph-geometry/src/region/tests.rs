use super::*;
use crate::{DVec2, Distribution};

fn square(lo: f64, hi: f64) -> Domain<DVec2> {
    Domain::new(DVec2::splat(lo), DVec2::splat(hi - lo), [true, true, true]).unwrap()
}

fn shape(shape: Shape, role: Role, tag: &str) -> TaggedShape {
    TaggedShape {
        shape,
        role,
        tag: tag.into(),
    }
}

fn cell(lo: [f64; 2], hi: [f64; 2]) -> Vec<[f64; 2]> {
    vec![lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]]
}

#[test]
fn disk_areas_in_cells_are_the_exact_circular_pieces() {
    let disk = |c: [f64; 2]| Shape::Disk {
        center: c,
        radius: 1.0,
    };
    // Whole disk, half, quarter and a segment at distance 0.5: πr², π/2, π/4 and
    // acos(d) − d √(1 − d²).
    let d: f64 = 0.5;
    let cases = [
        (cell([-2.0, -2.0], [2.0, 2.0]), PI),
        (cell([0.0, -2.0], [2.0, 2.0]), PI / 2.0),
        (cell([0.0, 0.0], [2.0, 2.0]), PI / 4.0),
        (
            cell([d, -2.0], [2.0, 2.0]),
            d.acos() - d * (1.0 - d * d).sqrt(),
        ),
        (cell([-0.3, -0.2], [0.4, 0.1]), 0.7 * 0.3),
    ];
    for (c, exact) in cases {
        let a = disk([0.0, 0.0]).area_in(&c);
        assert!((a - exact).abs() < 1e-14, "{c:?}: {a} against {exact}");
        // The same shifted: the area does not depend on where the disk is.
        let shifted: Vec<[f64; 2]> = c.iter().map(|p| [p[0] + 3.0, p[1] - 1.0]).collect();
        let b = disk([3.0, -1.0]).area_in(&shifted);
        assert!((b - exact).abs() < 1e-13);
    }
}

#[test]
fn round_off_copies_of_a_vertex_do_not_empty_a_cell() {
    // A Voronoi cell as the bisector clipping leaves it: its top-left vertex twice, 1e-16
    // apart, the second to the right of the first (a backward sliver edge). Its part inside
    // the room below y = 0.1 ... 0.1667: the strip [0.75, 0.7917] × [0.1, 0.1667].
    let room = Shape::Polygon {
        vertices: vec![
            [0.1, 0.1],
            [1.9, 0.1],
            [1.9, 0.9],
            [1.0, 0.9],
            [1.0, 1.9],
            [0.1, 1.9],
        ],
    };
    let region = Region::new(square(0.0, 2.0), vec![shape(room, Role::Inside, "walls")]).unwrap();
    let (top, bottom) = (0.166_666_666_666_666_66, -0.023_197_517_612_370_017);
    let cell = vec![
        [0.749_999_999_999_999_9, top],
        [0.75, top],
        [0.749_999_999_999_999_9, bottom],
        [0.791_666_666_666_666_6, bottom],
        [0.791_666_666_666_666_6, top],
    ];
    let exact = (0.791_666_666_666_666_6 - 0.75) * (top - 0.1);
    let a = region.area_in(&cell);
    assert!((a - exact).abs() < 1e-15, "{a} against {exact}");
    let reach = region.reach_squared_in(&cell, [0.770_833_333_333_333_3, 0.145_833_333_333_333_3]);
    assert!(reach > 0.0);
}

#[test]
fn a_non_convex_polygon_clipped_by_a_cell_has_the_area_of_the_intersection() {
    // The L-shape [0,2]² ∖ [1,2]² (area 3) in the cell [0.5, 1.5] × [0, 2]: the strip
    // [0.5, 1.5] × [0, 1] (area 1) plus [0.5, 1] × [1, 2] (area 0.5).
    let l = vec![
        [0.0, 0.0],
        [2.0, 0.0],
        [2.0, 1.0],
        [1.0, 1.0],
        [1.0, 2.0],
        [0.0, 2.0],
    ];
    let s = Shape::Polygon {
        vertices: l.clone(),
    };
    assert!((s.area() - 3.0).abs() < 1e-15);
    let a = s.area_in(&cell([0.5, 0.0], [1.5, 2.0]));
    assert!((a - 1.5).abs() < 1e-14, "{a}");
    // Clockwise vertices give the same.
    let r = Shape::Polygon {
        vertices: l.into_iter().rev().collect(),
    };
    assert!((r.area_in(&cell([0.5, 0.0], [1.5, 2.0])) - 1.5).abs() < 1e-14);
}

#[test]
fn the_quadrature_closes_the_boundary_and_gives_the_area() {
    // Σ ω ν = 0 and Σ ω ν ⊗ y = |Ω| I (divergence theorem for x ↦ x), per region; exact
    // for polygons, to the rule's accuracy on circles (panels of 0.05 on radii ≥ 0.3: far
    // below 1e-12).
    let regions = [
        vec![shape(
            Shape::Disk {
                center: [0.1, -0.2],
                radius: 0.7,
            },
            Role::Outside,
            "cylinder",
        )],
        vec![shape(
            Shape::Annulus {
                center: [0.0, 0.0],
                inner: 0.3,
                outer: 0.9,
            },
            Role::Inside,
            "rings",
        )],
        vec![
            shape(
                Shape::Polygon {
                    vertices: vec![
                        [-0.9, -0.9],
                        [0.9, -0.8],
                        [0.2, 0.1],
                        [0.8, 0.9],
                        [-0.7, 0.6],
                    ],
                },
                Role::Inside,
                "room",
            ),
            shape(
                Shape::Rectangle {
                    lower: [-0.5, -0.5],
                    upper: [-0.2, -0.1],
                },
                Role::Outside,
                "pillar",
            ),
        ],
    ];
    for shapes in regions {
        let region = Region::new(square(-1.0, 1.0), shapes).unwrap();
        let nodes = region.surface(0.05);
        let mut sum = DVec2::ZERO;
        let mut moment = [[0.0; 2]; 2];
        let mut length = 0.0;
        for q in &nodes {
            sum += q.normal * q.weight;
            length += q.weight;
            for a in 0..2 {
                for b in 0..2 {
                    moment[a][b] += q.weight * q.normal.get(a) * q.y.get(b);
                }
            }
        }
        // Without kept shapes the box's faces close the boundary: the curves enclose
        // |Ω| − |box| (a hole's area, negative).
        let kept = region.shapes().iter().any(|s| s.role == Role::Inside);
        let area = if kept {
            region.area()
        } else {
            region.area() - region.domain().volume()
        };
        assert!(sum.norm() < 1e-13, "Σ ω ν = {sum:?}");
        let total: f64 = region.lengths().iter().sum();
        assert!((length - total).abs() < 1e-12 * total);
        for a in 0..2 {
            for b in 0..2 {
                let exact = if a == b { area } else { 0.0 };
                assert!(
                    (moment[a][b] - exact).abs() < 1e-12,
                    "moment {a}{b}: {} against {exact}",
                    moment[a][b]
                );
            }
        }
    }
}

#[test]
fn points_normals_and_the_area_of_a_box_with_a_hole() {
    let region = Region::new(
        square(-1.0, 1.0),
        vec![shape(
            Shape::Disk {
                center: [0.0, 0.0],
                radius: 0.5,
            },
            Role::Outside,
            "cylinder",
        )],
    )
    .unwrap();
    assert!((region.area() - (4.0 - PI * 0.25)).abs() < 1e-15);
    assert!(!region.contains(DVec2::new(0.1, 0.1)));
    assert!(region.contains(DVec2::new(0.6, 0.0)));
    let c = region.closest(DVec2::new(0.0, 0.8)).unwrap();
    assert!((c.distance - 0.3).abs() < 1e-15);
    assert!((c.point - DVec2::new(0.0, 0.5)).norm() < 1e-15);
    // Outward from Ω is into the cylinder.
    assert!((c.normal - DVec2::new(0.0, -1.0)).norm() < 1e-15);
    assert_eq!(region.tags(), ["cylinder"]);
    // A cell astride the cylinder: its area minus the disk's share.
    let a = region.area_in(&cell([0.0, -1.0], [1.0, 1.0]));
    assert!((a - (2.0 - PI * 0.125)).abs() < 1e-14);
}

#[test]
fn clipping_keeps_the_particles_inside_and_away_from_the_boundary() {
    let domain = square(-1.0, 1.0);
    let region = Region::new(
        domain,
        vec![shape(
            Shape::Disk {
                center: [0.0, 0.0],
                radius: 0.8,
            },
            Role::Inside,
            "wall",
        )],
    )
    .unwrap();
    let set = Distribution::Jittered {
        amplitude: 0.3,
        seed: 3,
    }
    .generate(&domain, &[40, 40])
    .unwrap();
    let gap = 0.25 * set.spacing();
    let all = set.positions().to_vec();
    let kept = region.clip(set, gap).unwrap();
    let expected = all.iter().filter(|x| x.norm() < 0.8 - gap).count();
    assert_eq!(kept.len(), expected);
    assert!(kept.positions().iter().all(|x| x.norm() < 0.8 - gap));
}

#[test]
fn bad_regions_are_refused_with_the_shape_named() {
    let domain = square(-1.0, 1.0);
    let err = |shapes: Vec<TaggedShape>| Region::new(domain, shapes).unwrap_err().to_string();
    let bowtie = shape(
        Shape::Polygon {
            vertices: vec![[-0.5, -0.5], [0.5, 0.5], [0.5, -0.5], [-0.5, 0.5]],
        },
        Role::Inside,
        "room",
    );
    let e = err(vec![bowtie]);
    assert!(
        e.contains("shape 0 (polygon, tag 'room')") && e.contains("intersects itself"),
        "{e}"
    );
    assert!(e.contains("edge 0") && e.contains("edge 2"), "{e}");
    let disk = |c: [f64; 2], r: f64, role, tag: &str| {
        shape(
            Shape::Disk {
                center: c,
                radius: r,
            },
            role,
            tag,
        )
    };
    let e = err(vec![
        disk([0.0, 0.0], 0.3, Role::Outside, "a"),
        disk([0.4, 0.0], 0.3, Role::Outside, "b"),
    ]);
    assert!(
        e.contains("shape 0 (disk, tag 'a')")
            && e.contains("shape 1 (disk, tag 'b')")
            && e.contains("meet"),
        "{e}"
    );
    let e = err(vec![disk([0.8, 0.0], 0.3, Role::Outside, "a")]);
    assert!(e.contains("edges of the box"), "{e}");
    // A hole outside the kept disk bounds nothing.
    let e = err(vec![
        disk([-0.5, 0.0], 0.3, Role::Inside, "wall"),
        disk([0.5, 0.0], 0.2, Role::Outside, "hole"),
    ]);
    assert!(
        e.contains("shape 1 (disk, tag 'hole')") && e.contains("does not bound"),
        "{e}"
    );
    let e = err(vec![disk([0.0, 0.0], -0.3, Role::Inside, "wall")]);
    assert!(e.contains("positive radius"), "{e}");
    let e = err(vec![disk([0.0, 0.0], 0.3, Role::Inside, " ")]);
    assert!(e.contains("empty tag"), "{e}");
    let three = Domain::<crate::DVec3>::unit_periodic();
    let e = Region::new(three, vec![disk([0.5, 0.5], 0.2, Role::Inside, "wall")])
        .unwrap_err()
        .to_string();
    assert!(e.contains("2D") && e.contains("3D"), "{e}");
}

fn cube(lo: f64, hi: f64) -> Domain<crate::DVec3> {
    Domain::new(
        crate::DVec3::splat(lo),
        crate::DVec3::splat(hi - lo),
        [true; 3],
    )
    .unwrap()
}

fn sum_nodes(nodes: &[SurfaceNode<crate::DVec3>]) -> (f64, [f64; 3], [[f64; 3]; 3]) {
    let mut area = 0.0;
    let mut flux = [0.0; 3];
    let mut moment = [[0.0; 3]; 3];
    for q in nodes {
        area += q.weight;
        for a in 0..3 {
            flux[a] += q.weight * q.normal.get(a);
            for b in 0..3 {
                moment[a][b] += q.weight * q.normal.get(a) * q.y.get(b);
            }
        }
    }
    (area, flux, moment)
}

#[test]
fn surfaces_in_3d_close_and_enclose_their_volume() {
    // Σ ω = the area, Σ ω ν = 0 and Σ ω ν ⊗ y = ±|V| I (divergence theorem for x ↦ x, the
    // sign − for a removed shape, whose normals point into it). On the sphere the rule is
    // exact for these integrands (Gauss in z of degree 7, trapezoid in φ on ≥ 8 points); on a
    // mesh the triangles are flat and the rule integrates constants and linears exactly:
    // round-off only: 1e-12 relative on sums of ~2e4 terms of one sign, 1e-13 absolute on
    // the cancelling ones.
    let r = 0.45;
    let mesh = Arc::new(Mesh::sphere([0.1, 0.0, -0.05], 0.6, 2).unwrap());
    for (shape3, role, volume, area) in [
        (
            Shape::Ball {
                center: [0.05, -0.1, 0.0],
                radius: r,
            },
            Role::Outside,
            4.0 / 3.0 * PI * r * r * r,
            4.0 * PI * r * r,
        ),
        (
            Shape::Solid { mesh: mesh.clone() },
            Role::Inside,
            mesh.volume(),
            mesh.area(),
        ),
    ] {
        let region = Region::new(cube(-1.0, 1.0), vec![shape(shape3, role, "s")]).unwrap();
        let nodes = region.surface(0.05);
        assert!(nodes.len() > 1000);
        let (a, flux, moment) = sum_nodes(&nodes);
        let sign = if role == Role::Inside { 1.0 } else { -1.0 };
        assert!((a - area).abs() < 1e-12 * area, "{a} {area}");
        assert!((region.lengths()[0] - area).abs() < 1e-12 * area);
        for x in 0..3 {
            assert!(flux[x].abs() < 1e-13, "{flux:?}");
            for y in 0..3 {
                let expected = if x == y { sign * volume } else { 0.0 };
                assert!(
                    (moment[x][y] - expected).abs() < 1e-13,
                    "{moment:?} {volume}"
                );
            }
        }
        let box_volume = 8.0;
        let omega = if role == Role::Inside {
            volume
        } else {
            box_volume - volume
        };
        assert!((region.area() - omega).abs() < 1e-13);
    }
    // The inscribed polyhedron: its volume below the ball's by O(h²) (2 levels: 32 triangles
    // per octant, volume within 7 % of 4πr³/3; the sum of the octahedron's is 4r³/3).
    let ball = 4.0 / 3.0 * PI * 0.6f64.powi(3);
    assert!(mesh.volume() < ball && mesh.volume() > 0.9 * ball);
}

#[test]
fn points_in_3d_regions_match_independent_tests() {
    // Inside tests and closest points against the winding number (a sum of solid angles,
    // independent of the pseudonormal test) and brute-force distances, on random points.
    let mesh = Arc::new(Mesh::sphere([-0.4, 0.0, 0.0], 0.3, 2).unwrap());
    let region = Region::new(
        cube(-1.0, 1.0),
        vec![
            shape(
                Shape::Ball {
                    center: [0.4, 0.1, 0.0],
                    radius: 0.25,
                },
                Role::Outside,
                "ball",
            ),
            shape(Shape::Solid { mesh: mesh.clone() }, Role::Outside, "part"),
        ],
    )
    .unwrap();
    assert_eq!(region.tags(), ["ball", "part"]);
    let expected = 8.0 - 4.0 / 3.0 * PI * 0.25f64.powi(3) - mesh.volume();
    assert!((region.area() - expected).abs() < 1e-13);
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 1.6 - 0.8
    };
    let mut counted = [0usize; 2];
    for _ in 0..3000 {
        let p = [next(), next(), next()];
        let x = crate::DVec3::from_array(p);
        let to_ball = ((p[0] - 0.4).powi(2) + (p[1] - 0.1).powi(2) + p[2] * p[2]).sqrt();
        let in_mesh = mesh.winding_number(p) > 0.5;
        let inside = to_ball > 0.25 && !in_mesh;
        assert_eq!(region.contains(x), inside, "{p:?}");
        counted[usize::from(inside)] += 1;
        let to_mesh = (0..mesh.triangles().len())
            .map(|t| {
                let [a, b, c] = mesh.corners(t);
                brute_triangle_distance(p, a, b, c)
            })
            .fold(f64::INFINITY, f64::min);
        let c = region.closest(x).unwrap();
        let d = (to_ball - 0.25).abs().min(to_mesh);
        assert!((c.distance - d).abs() < 1e-12, "{p:?}: {} {d}", c.distance);
        assert!((c.point - x).length() - c.distance < 1e-12);
        let on = region.closest_on(x, 1).unwrap();
        assert!((on.distance - to_mesh).abs() < 1e-12);
        // The normal points out of Ω: into the removed shapes.
        if c.tag == 0 {
            let into = crate::DVec3::new(0.4, 0.1, 0.0) - c.point;
            assert!(c.normal.dot(into) > 0.0 && (c.normal.length() - 1.0).abs() < 1e-12);
        }
    }
    assert!(counted[0] > 100 && counted[1] > 100, "{counted:?}");
}

/// The distance from `p` to triangle `(a, b, c)` by minimising over a fine barycentric grid
/// refined around its best point (independent of the Voronoi-region formula).
fn brute_triangle_distance(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let at = |u: f64, v: f64| {
        let w = 1.0 - u - v;
        let q = [0, 1, 2].map(|k| w * a[k] + u * b[k] + v * c[k]);
        ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt()
    };
    // The distance is convex in (u, v): projected coordinate descent with shrinking steps.
    let (mut u, mut v) = (1.0 / 3.0, 1.0 / 3.0);
    let mut step = 0.25;
    let clamp = |u: f64, v: f64| {
        let (u, v) = (u.max(0.0), v.max(0.0));
        let s = u + v;
        if s > 1.0 { (u / s, v / s) } else { (u, v) }
    };
    while step > 1e-15 {
        let mut moved = false;
        for (du, dv) in [
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.0, 1.0),
            (0.0, -1.0),
            (1.0, -1.0),
            (-1.0, 1.0),
        ] {
            let (nu, nv) = clamp(u + step * du, v + step * dv);
            if at(nu, nv) < at(u, v) {
                (u, v) = (nu, nv);
                moved = true;
            }
        }
        if !moved {
            step *= 0.5;
        }
    }
    at(u, v)
}

#[test]
fn bad_3d_regions_are_refused_with_the_shape_named() {
    let ball = |c: [f64; 3], r: f64, role: Role| {
        shape(
            Shape::Ball {
                center: c,
                radius: r,
            },
            role,
            "b",
        )
    };
    let err = |shapes: Vec<TaggedShape>| {
        Region::new(cube(-1.0, 1.0), shapes)
            .unwrap_err()
            .to_string()
    };
    let e = err(vec![shape(
        Shape::Disk {
            center: [0.0, 0.0],
            radius: 0.5,
        },
        Role::Outside,
        "d",
    )]);
    assert!(
        e.contains("shape 0 (disk") && e.contains("2D; this box is 3D"),
        "{e}"
    );
    let e = Region::new(square(-1.0, 1.0), vec![ball([0.0; 3], 0.5, Role::Outside)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("3D; this box is 2D"), "{e}");
    let e = err(vec![ball([0.7, 0.0, 0.0], 0.5, Role::Outside)]);
    assert!(e.contains("reaches the faces"), "{e}");
    let e = err(vec![
        ball([0.0; 3], 0.3, Role::Outside),
        ball([0.4, 0.0, 0.0], 0.3, Role::Outside),
    ]);
    assert!(
        e.contains("shape 0 (ball") && e.contains("shape 1 (ball") && e.contains("meet"),
        "{e}"
    );
    let mesh = Arc::new(Mesh::sphere([0.0; 3], 0.5, 1).unwrap());
    let e = err(vec![
        ball([0.5, 0.0, 0.0], 0.2, Role::Outside),
        shape(Shape::Solid { mesh: mesh.clone() }, Role::Outside, "m"),
    ]);
    assert!(e.contains("shape 1 (surface") && e.contains("meet"), "{e}");
    let e = err(vec![
        ball([0.0; 3], 0.2, Role::Outside),
        shape(Shape::Solid { mesh }, Role::Outside, "m"),
    ]);
    assert!(e.contains("does not bound"), "{e}");
    let e = err(vec![ball([0.0; 3], -0.2, Role::Outside)]);
    assert!(e.contains("positive radius"), "{e}");
}

#[test]
fn clipping_in_3d_keeps_the_particles_inside_and_away_from_the_boundary() {
    let domain = cube(-1.0, 1.0);
    let mesh = Arc::new(Mesh::sphere([0.0; 3], 0.5, 2).unwrap());
    let region = Region::new(
        domain,
        vec![shape(
            Shape::Solid { mesh: mesh.clone() },
            Role::Outside,
            "part",
        )],
    )
    .unwrap();
    let set = Distribution::Jittered {
        amplitude: 0.3,
        seed: 3,
    }
    .generate(&domain, &[16, 16, 16])
    .unwrap();
    let gap = 0.25 * set.spacing();
    let all = set.positions().to_vec();
    let kept = region.clip(set, gap).unwrap();
    let far = |x: &crate::DVec3| {
        let p = x.to_array();
        mesh.winding_number(p) < 0.5 && mesh.closest(p).distance >= gap
    };
    assert_eq!(kept.len(), all.iter().filter(|x| far(x)).count());
    assert!(kept.len() < all.len());
}
