//! `[[probe]]`: the state at points after every step (`probes.csv`), against the exact solution
//! and a constant state, and the errors of probes that cannot be measured.

use super::*;
use rsph::config::ProbeConfig;

fn probe(name: &str, point: [f64; 2]) -> ProbeConfig {
    ProbeConfig {
        name: name.into(),
        point: point.to_vec(),
    }
}

/// The rows of a CSV file as numbers, with its header.
fn table(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn probes_follow_the_exact_solution_and_keep_constants() {
    // The rigid disk's mode at the centre and off it: the quadratic fit over a stencil of
    // radius R ≈ 0.15–0.2 misses the cubic and quartic terms of J0(kr) (k = 4.79), about
    // (kR)⁴ / 64 ≈ 0.01 at most, on top of the run's own error (L2 3.7e-2 over the disk); the
    // bound 0.05 holds both with a margin.
    let mut cfg = example("acoustics-2d-rigid-disk", &[]);
    cfg.probe = vec![probe("centre", [0.0, 0.0]), probe("off", [0.4, -0.2])];
    let dir = scratch("probes-mode");
    let r = run_into(&cfg, &dir, How::default()).unwrap();
    let (header, rows) = table(&dir.join("probes.csv"));
    assert_eq!(
        header,
        [
            "step",
            "time",
            "centre_pressure",
            "centre_velocity_0",
            "centre_velocity_1",
            "off_pressure",
            "off_velocity_0",
            "off_velocity_1"
        ]
    );
    assert_eq!(rows.len(), r.summary.steps + 1);
    let k = 3.831_705_970_207_512 / 0.8;
    let j = |n: u32, x: f64| rsph::models::special::bessel_j(n, x);
    for row in [&rows[0], rows.last().unwrap()] {
        let t = row[1];
        for (p, [x, y]) in [(0usize, [0.0f64, 0.0]), (1, [0.4, -0.2])] {
            let rr = (x * x + y * y).sqrt();
            let q = j(0, k * rr) * (k * t).cos();
            let v = j(1, k * rr) * (k * t).sin();
            let e = if rr > 0.0 {
                [x / rr, y / rr]
            } else {
                [0.0, 0.0]
            };
            let exact = [q, v * e[0], v * e[1]];
            for c in 0..3 {
                let got = row[2 + 3 * p + c];
                assert!(
                    (got - exact[c]).abs() < 0.05,
                    "t {t} probe {p} component {c}: {got} against {}",
                    exact[c]
                );
            }
        }
    }
    // A constant state at rest between walls: the interpolation is exact for constants.
    let mut cfg = example(
        "acoustics-2d-rigid-disk",
        &[
            "initial.formula=[\"1.25\", \"0\", \"0\"]",
            "time.final=0.05",
        ],
    );
    cfg.probe = vec![probe("off", [0.4, -0.2])];
    let dir = scratch("probes-constant");
    run_into(&cfg, &dir, How::default()).unwrap();
    let (_, rows) = table(&dir.join("probes.csv"));
    // At t = 0 the interpolation alone: exact to round-off (the coefficients sum to 1 up to
    // the round-off of a 6 × 6 solve). Later the state itself drifts by the constraint residual
    // of the consistent coefficients (1e-12 relative per step, measured 1.3e-13 after 5 steps),
    // which bounds the later rows.
    for (k, row) in rows.iter().enumerate() {
        let tol = if k == 0 { 1e-13 } else { 1e-11 };
        assert!(
            (row[2] - 1.25).abs() < tol && row[3].abs() < tol && row[4].abs() < tol,
            "{row:?}"
        );
    }
}

#[test]
fn probes_are_exact_for_quadratic_fields() {
    // A quadratic pressure at t = 0, at a point inside and at one 0.05 from the wall (a
    // one-sided stencil): the fit reproduces polynomials of degree 2, so only round-off
    // remains (the 6 × 6 solve on coordinates scaled to the stencil: 1e-12 is 1e4 ulps).
    let q = |x: f64, y: f64| 1.0 + x - 2.0 * y + 3.0 * x * x - x * y + 0.5 * y * y;
    let mut cfg = example(
        "acoustics-2d-rigid-disk",
        &[
            "initial.formula=[\"1 + x - 2*y + 3*x^2 - x*y + 0.5*y^2\", \"0\", \"0\"]",
            "time.final=0.01",
        ],
    );
    let points = [[0.4, -0.2], [0.0, 0.745], [-0.52, -0.52]];
    cfg.probe = points
        .iter()
        .enumerate()
        .map(|(k, &p)| probe(&format!("p{k}"), p))
        .collect();
    let dir = scratch("probes-quadratic");
    run_into(&cfg, &dir, How::default()).unwrap();
    let (_, rows) = table(&dir.join("probes.csv"));
    for (k, [x, y]) in points.iter().enumerate() {
        let got = rows[0][2 + 3 * k];
        assert!(
            (got - q(*x, *y)).abs() < 1e-12,
            "probe {k}: {got} against {}",
            q(*x, *y)
        );
    }
}

#[test]
fn probes_that_cannot_be_measured_are_refused_with_their_key() {
    // Outside the disk, farther than a support from every particle.
    let mut cfg = example("acoustics-2d-rigid-disk", &[]);
    cfg.probe = vec![probe("corner", [0.95, 0.95])];
    let e = failure(run_into(&cfg, &scratch("probes-outside"), How::default()));
    assert!(
        e.contains("probe[0]") && e.contains("'corner'") && e.contains("no particle"),
        "{e}"
    );
    // Two probes with one name, and a point of the wrong dimension, in the configuration.
    let text = std::fs::read_to_string(example_path("acoustics-2d-rigid-disk")).unwrap();
    let twice = format!(
        "{text}\n[[probe]]\nname = \"a\"\npoint = [0, 0]\n[[probe]]\nname = \"a\"\npoint = [0.1, 0]\n"
    );
    let e = RunConfig::from_toml(&twice, "test", &[])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("probe[1].name") && e.contains("used twice"),
        "{e}"
    );
    let flat = format!("{text}\n[[probe]]\nname = \"a\"\npoint = [0, 0, 0]\n");
    let e = RunConfig::from_toml(&flat, "test", &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("probe[0].point"), "{e}");
}
