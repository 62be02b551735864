//! What a bounded example's output must show.

use rsph::config::RunConfig;
use std::path::Path;

/// A bounded example: the per-step outflow columns of `diagnostics.csv` add up to the total of
/// `summary.json` (the mass balance itself is `mass_relative_drift`, checked by the caller);
/// rigid walls let no pressure through; faces without data never add energy.
pub fn check_outflow(name: &str, cfg: &RunConfig, s: &rsph::run::RunSummary, csv: &str) {
    let total = s
        .boundary_outflow
        .as_ref()
        .expect("bounded runs report their outflow");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let columns: Vec<usize> = (0..header.len())
        .filter(|&k| header[k].starts_with("outflow_mass_"))
        .collect();
    assert_eq!(
        columns.len(),
        total.mass.len(),
        "{name}: outflow columns {header:?}"
    );
    let mut sums = vec![0.0; columns.len()];
    for line in lines {
        let row: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        for (s, &k) in sums.iter_mut().zip(&columns) {
            *s += row[k];
        }
    }
    let scale = total.mass.iter().fold(1e-3f64, |m, v| m.max(v.abs()));
    for (got, want) in sums.iter().zip(&total.mass) {
        // The rows are differences of the running total, written to 17 digits.
        assert!(
            (got - want).abs() < 1e-12 * scale,
            "{name}: Σ rows {got:e} against {want:e}"
        );
    }
    let conditions: Vec<&str> = cfg.boundary.iter().map(|b| b.condition.as_str()).collect();
    if cfg.model.name == "acoustics" && conditions.iter().all(|&c| c == "wall") {
        assert!(
            total.mass[0].abs() < 1e-15,
            "{name}: pressure through a wall {:e}",
            total.mass[0]
        );
    }
    if !conditions.contains(&"characteristic") {
        assert!(
            total.energy >= 0.0,
            "{name}: the faces added energy {:e}",
            total.energy
        );
    }
}

/// `boundary.vtu` of a bounded example: unit normals, and per face `Σ area · normal` equal to
/// the face's area times its outward normal (the boundary vectors close the discrete divergence
/// theorem, and on a lattice the particles' weights tile the box): to round-off when the
/// tangential axes are periodic (1D, the elastic strip), within 1 % in closed boxes, where the
/// entries of the corner particles point partly along the other face (measured 0.991–0.998).
pub fn check_boundary_points(name: &str, cfg: &RunConfig, out: &Path) {
    let b = rsph::io::read_vtu(out.join("boundary.vtu")).unwrap_or_else(|e| panic!("{name}: {e}"));
    let normal = &b.array("normal").expect("normal").values;
    let area = &b.array("area").expect("area").values;
    let face = &b.array("face").expect("face").values;
    assert!(!b.is_empty() && b.array("condition").is_some() && b.array("particle").is_some());
    let d = cfg.domain.dimension;
    let length = cfg.domain.length();
    let mut sums = [[0.0f64; 3]; 6];
    // The curves (surfaces in 3D) of [[shape]] entries (face 6 + tag): their closed sum and
    // their length (area).
    let (mut curve, mut curve_area) = ([0.0f64; 3], 0.0);
    for k in 0..b.len() {
        let n = &normal[3 * k..3 * k + 3];
        let norm = n.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-12, "{name}: normal {n:?}");
        for a in 0..3 {
            if face[k] >= 6.0 {
                curve[a] += area[k] * n[a];
            } else {
                sums[face[k] as usize][a] += area[k] * n[a];
            }
        }
        if face[k] >= 6.0 {
            curve_area += area[k];
        }
    }
    if curve_area > 0.0 {
        // A closed curve: Σ 2 w_i b_i = ∫ ν dS = 0 for the shared vectors of the consistent
        // coefficients (to round-off), and the areas add up to about its length (the shared
        // vectors are ½ ∫ φ_i ν with Σ_i w_i φ_i = 1 on it; measured 0.13 % short on the disk,
        // where the directions of φ_i ν vary little within a support; at a polygon's corners
        // they do, and |∫ φ_i ν| < ∫ φ_i). The paper's vectors do not close a curve (7 % of the
        // length left over on the polygon room, docs/theory.md §13).
        let perimeter = |v: &[[f64; 2]]| -> f64 {
            (0..v.len())
                .map(|k| {
                    let (a, b) = (v[k], v[(k + 1) % v.len()]);
                    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
                })
                .sum()
        };
        let surface_area = |f: &Path| {
            let m = rsph::io::read_surface(f).unwrap();
            rsph::geometry::Mesh::new(m.vertices, m.triangles)
                .unwrap()
                .area()
        };
        let length: f64 = cfg
            .shape
            .iter()
            .map(
                |s| match (s.radius, s.inner, s.outer, &s.vertices, &s.file) {
                    (Some(r), _, _, _, _) if d == 3 => 2.0 * std::f64::consts::TAU * r * r,
                    (_, _, _, _, Some(f)) if d == 3 => surface_area(f),
                    (Some(r), _, _, _, _) => std::f64::consts::TAU * r,
                    (None, Some(a), Some(b), _, _) => std::f64::consts::TAU * (a + b),
                    (_, _, _, Some(v), _) => {
                        perimeter(&v.iter().map(|p| [p[0], p[1]]).collect::<Vec<_>>())
                    }
                    (_, _, _, _, Some(f)) => perimeter(&rsph::io::read_polygon(f).unwrap()),
                    _ => f64::NAN,
                },
            )
            .sum();
        assert!(
            cfg.scheme.pair_correction == rsph::config::PairCorrectionChoice::Consistent,
            "{name}: the curved examples use the consistent coefficients, whose shared vectors \
             close the boundary"
        );
        let closed = curve.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(
            closed < 1e-12 * curve_area,
            "{name}: Σ area normal over the curves {curve:?}"
        );
        assert!(
            (curve_area / length - 1.0).abs() < 0.05,
            "{name}: curve areas {curve_area} against the length {length}"
        );
    }
    for (f, sum) in sums.iter().enumerate() {
        let axis = f / 2;
        if axis >= d || cfg.domain.periodic()[axis] {
            continue;
        }
        let face_area: f64 = (0..d).filter(|&a| a != axis).map(|a| length[a]).product();
        let sign = if f % 2 == 1 { 1.0 } else { -1.0 };
        let got = sum[axis] * sign / face_area;
        assert!((got - 1.0).abs() < 0.01, "{name}: face {f}: {got}");
    }
}
