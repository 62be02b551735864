//! `cargo xtask cylinder`: the benchmark of pulse scattering by a rigid cylinder (Second
//! Computational Aeroacoustics Workshop, Tam & Hardin eds., NASA CP-3352, 1997, Category 1
//! Problem 1; `docs/convergence.md`, "The rigid-cylinder benchmark").
//!
//! Runs `xtask/cylinder/cylinder.toml` at several `particles.per_side`, reads the pressure
//! histories of its probes A, B, C from `probes.csv`, and compares them over `6 ≤ t ≤ 10` with
//! the exact histories of `xtask/cylinder/exact.csv` (computed by `xtask/cylinder/exact.py`
//! from the eigenfunction expansion, independently of the solver): the L2 (root mean square over
//! the window) and largest errors, relative to the largest |p| of each exact history.

use crate::convergence::plot::{COLORS, FAMILY, font};
use anyhow::{Context, Result, anyhow, bail};
use plotters::prelude::*;
use rsph::config::RunConfig;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

const CONFIG: &str = "xtask/cylinder/cylinder.toml";
const EXACT: &str = "xtask/cylinder/exact.csv";
const PROBES: [&str; 3] = ["A", "B", "C"];
/// The comparison window of the workshop.
const WINDOW: (f64, f64) = (6.0, 10.0);
/// The target: the largest error of each history at most this fraction of its largest |p|.
const TARGET: f64 = 0.02;
const DEFAULT_LEVELS: [usize; 3] = [200, 400, 800];

struct Args {
    levels: Vec<usize>,
    out: PathBuf,
    doc: bool,
    extra: Vec<String>,
}

fn parse(args: &[String]) -> Result<Args> {
    let mut a = Args {
        levels: Vec::new(),
        out: PathBuf::from("target/cylinder"),
        doc: false,
        extra: Vec::new(),
    };
    let mut it = args.iter();
    while let Some(arg) = it.next() {
        let mut value = |name: &str| {
            it.next()
                .cloned()
                .ok_or_else(|| anyhow!("{name} needs a value"))
        };
        match arg.as_str() {
            "--per-side" => {
                let v = value("--per-side")?;
                a.levels.push(
                    v.parse()
                        .with_context(|| format!("--per-side '{v}' is not a count"))?,
                );
            }
            "--out" => a.out = PathBuf::from(value("--out")?),
            "--set" => a.extra.push(value("--set")?),
            "--doc" => a.doc = true,
            other => bail!("unknown option '{other}' of cargo xtask cylinder"),
        }
    }
    if a.levels.is_empty() {
        a.levels = DEFAULT_LEVELS.to_vec();
    }
    Ok(a)
}

/// One resolution's histories and errors.
struct Level {
    per_side: usize,
    particles: usize,
    steps: usize,
    setup: f64,
    wall: f64,
    /// `(t, p_A, p_B, p_C)` over the run.
    history: Vec<[f64; 4]>,
    /// Per probe: (L2, max) relative errors over the window.
    errors: [(f64, f64); 3],
}

pub fn run(args: &[String]) -> Result<()> {
    let a = parse(args)?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let exact = read_exact(&root.join(EXACT))?;
    let text =
        std::fs::read_to_string(root.join(CONFIG)).with_context(|| format!("reading {CONFIG}"))?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut levels = Vec::new();
    for &n in &a.levels {
        let mut overrides = vec![format!("particles.per_side={n}")];
        overrides.extend(a.extra.iter().cloned());
        let config = RunConfig::from_toml(&text, CONFIG, &overrides)?;
        let dir = a.out.join(format!("n{n}"));
        let options = rsph::run::RunOptions {
            out_dir: Some(dir.clone()),
            overwrite: true,
            ..Default::default()
        };
        let start = Instant::now();
        let r = rsph::run::run(&config, &options).with_context(|| format!("N = {n}"))?;
        let wall = start.elapsed().as_secs_f64();
        let history = read_probes(&dir.join("probes.csv"))?;
        let errors = compare(&history, &exact)?;
        let level = Level {
            per_side: n,
            particles: r.positions.len() / 2,
            steps: r.summary.steps,
            setup: (wall - r.summary.wall_seconds).max(0.0),
            wall,
            history,
            errors,
        };
        println!("{}", row(&level));
        levels.push(level);
    }
    let table = table(&levels, &a.extra);
    print!("{table}");
    std::fs::write(a.out.join("results.md"), &table)?;
    plot(&levels, &exact, &a.out.join("cylinder"))?;
    if a.doc {
        let docs = root.join("docs/convergence");
        std::fs::write(docs.join("cylinder.md"), &table)?;
        plot(&levels, &exact, &docs.join("cylinder"))?;
        println!("written: docs/convergence/cylinder.md, cylinder.png, cylinder.svg");
    }
    Ok(())
}

/// `t, A, B, C` rows of the exact histories (a uniform grid in t).
fn read_exact(path: &Path) -> Result<Vec<[f64; 4]>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut rows = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(str::parse)
            .collect::<Result<_, _>>()
            .with_context(|| format!("{}: line {}", path.display(), k + 1))?;
        if v.len() != 4 {
            bail!(
                "{}: line {} has {} values, not 4",
                path.display(),
                k + 1,
                v.len()
            );
        }
        rows.push([v[0], v[1], v[2], v[3]]);
    }
    if rows.len() < 4 {
        bail!("{}: fewer than 4 rows", path.display());
    }
    Ok(rows)
}

/// `(t, A_pressure, B_pressure, C_pressure)` from a run's `probes.csv`.
fn read_probes(path: &Path) -> Result<Vec<[f64; 4]>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| anyhow!("{}: no column '{name}'", path.display()))
    };
    let cols = [
        col("time")?,
        col("A_pressure")?,
        col("B_pressure")?,
        col("C_pressure")?,
    ];
    lines
        .enumerate()
        .map(|(k, line)| {
            let v: Vec<&str> = line.split(',').collect();
            let get = |c: usize| -> Result<f64> {
                v.get(c)
                    .ok_or_else(|| anyhow!("short row"))?
                    .parse::<f64>()
                    .map_err(Into::into)
            };
            let row: Result<[f64; 4]> =
                (|| Ok([get(cols[0])?, get(cols[1])?, get(cols[2])?, get(cols[3])?]))();
            row.with_context(|| format!("{}: line {}", path.display(), k + 2))
        })
        .collect()
}

/// The exact history of probe `k` at `t`: four-point Lagrange interpolation on the uniform grid
/// (its error is `O(Δt⁴ p⁗)`, below 1e-6 of the peak for Δt = 0.01 and the pulse's frequencies
/// up to 15).
fn exact_at(exact: &[[f64; 4]], k: usize, t: f64) -> f64 {
    let t0 = exact[0][0];
    let dt = exact[1][0] - t0;
    let s = (t - t0) / dt;
    let i = (s.floor() as isize - 1).clamp(0, exact.len() as isize - 4) as usize;
    let x = s - i as f64;
    (0..4)
        .map(|a| {
            let l: f64 = (0..4)
                .filter(|&b| b != a)
                .map(|b| (x - b as f64) / (a as f64 - b as f64))
                .product();
            l * exact[i + a][k + 1]
        })
        .sum()
}

/// Relative (L2, max) errors of the three histories over the window: the L2 error is the root
/// mean square of `p − p_exact` over the run's times in the window (trapezoidal in t).
fn compare(history: &[[f64; 4]], exact: &[[f64; 4]]) -> Result<[(f64, f64); 3]> {
    let inside: Vec<&[f64; 4]> = history
        .iter()
        .filter(|r| r[0] >= WINDOW.0 - 1e-12 && r[0] <= WINDOW.1 + 1e-12)
        .collect();
    if inside.len() < 2 {
        bail!(
            "the run's probes do not cover {} ≤ t ≤ {}",
            WINDOW.0,
            WINDOW.1
        );
    }
    let mut out = [(0.0, 0.0); 3];
    for (k, o) in out.iter_mut().enumerate() {
        let peak = exact
            .iter()
            .filter(|r| r[0] >= WINDOW.0 && r[0] <= WINDOW.1)
            .map(|r| r[k + 1].abs())
            .fold(0.0, f64::max);
        let e: Vec<(f64, f64)> = inside
            .iter()
            .map(|r| (r[0], r[k + 1] - exact_at(exact, k, r[0])))
            .collect();
        let mut sq = 0.0;
        for w in e.windows(2) {
            sq += 0.5 * (w[1].0 - w[0].0) * (w[0].1 * w[0].1 + w[1].1 * w[1].1);
        }
        let span = e.last().unwrap().0 - e[0].0;
        let max = e.iter().map(|v| v.1.abs()).fold(0.0, f64::max);
        *o = ((sq / span).sqrt() / peak, max / peak);
    }
    Ok(out)
}

fn row(l: &Level) -> String {
    let mut s = format!(
        "| {} | {} | {} | {:.1} | {:.1} |",
        l.per_side, l.particles, l.steps, l.setup, l.wall
    );
    for (l2, max) in l.errors {
        let _ = write!(s, " {:.2} | {:.2} |", 100.0 * l2, 100.0 * max);
    }
    s
}

fn table(levels: &[Level], extra: &[String]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Errors of the pressure histories over {} ≤ t ≤ {}, in per cent of each exact history's \
         largest |p| (L2: root mean square over the window); wall times in seconds on {} with {} \
         rayon threads{}.\n",
        WINDOW.0,
        WINDOW.1,
        crate::accuracy::cpu_model().unwrap_or_else(|| "an unknown CPU".into()),
        rayon::current_num_threads(),
        if extra.is_empty() {
            String::new()
        } else {
            format!(", options {}", extra.join(" "))
        }
    );
    s.push_str(
        "| per_side | particles | steps | set-up s | wall s | A: L2 % | A: max % | B: L2 % | \
         B: max % | C: L2 % | C: max % |\n",
    );
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for l in levels {
        s.push_str(&row(l));
        s.push('\n');
    }
    if let Some(l) = levels.last() {
        let worst = l.errors.iter().map(|e| e.1).fold(0.0, f64::max);
        let _ = writeln!(
            s,
            "\nAt per_side = {}: largest error {:.2} % of the peak (target ≤ {} %: {}).",
            l.per_side,
            100.0 * worst,
            100.0 * TARGET,
            if worst <= TARGET { "met" } else { "not met" }
        );
    }
    s
}

/// The histories of every level against the exact ones, one panel per probe.
fn plot(levels: &[Level], exact: &[[f64; 4]], stem: &Path) -> Result<()> {
    font()?;
    let size = (1000u32, 900u32);
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw(
        &BitMapBackend::new(&png, size).into_drawing_area(),
        levels,
        exact,
    )?;
    draw(
        &SVGBackend::new(&svg, size).into_drawing_area(),
        levels,
        exact,
    )?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    levels: &[Level],
    exact: &[[f64; 4]],
) -> Result<()> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    root.fill(&WHITE).map_err(e)?;
    let panels = root.split_evenly((3, 1));
    for (k, area) in panels.iter().enumerate() {
        let window: Vec<&[f64; 4]> = exact
            .iter()
            .filter(|r| r[0] >= WINDOW.0 && r[0] <= WINDOW.1)
            .collect();
        let (lo, hi) = window.iter().fold((0.0f64, 0.0f64), |(a, b), r| {
            (a.min(r[k + 1]), b.max(r[k + 1]))
        });
        let pad = 0.1 * (hi - lo);
        let angle = [90, 135, 180][k];
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("probe {} (r = 5, θ = {angle}°): pressure", PROBES[k]),
                (FAMILY, 18),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d(WINDOW.0..WINDOW.1, (lo - pad)..(hi + pad))
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("t")
            .label_style((FAMILY, 13))
            .draw()
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new(
                window.iter().map(|r| (r[0], r[k + 1])),
                BLACK.stroke_width(3),
            ))
            .map_err(e)?
            .label("exact")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(3)));
        for (c, l) in levels.iter().enumerate() {
            let color = COLORS[c % COLORS.len()];
            chart
                .draw_series(LineSeries::new(
                    l.history
                        .iter()
                        .filter(|r| r[0] >= WINDOW.0 && r[0] <= WINDOW.1)
                        .map(|r| (r[0], r[k + 1])),
                    color.stroke_width(2),
                ))
                .map_err(e)?
                .label(format!("rsph, per_side = {}", l.per_side))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 12))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lagrange_interpolation_of_the_exact_grid_is_exact_for_cubics() {
        let f = |t: f64| 0.3 - t + 0.25 * t * t - 0.01 * t * t * t;
        let grid: Vec<[f64; 4]> = (0..50)
            .map(|i| {
                let t = 0.1 * i as f64;
                [t, f(t), 2.0 * f(t), -f(t)]
            })
            .collect();
        for t in [0.0, 0.05, 0.137, 2.5, 4.83, 4.9] {
            assert!((exact_at(&grid, 0, t) - f(t)).abs() < 1e-12, "t = {t}");
            assert!((exact_at(&grid, 2, t) + f(t)).abs() < 1e-12, "t = {t}");
        }
    }

    #[test]
    fn errors_are_relative_to_each_history_peak() {
        // A history equal to the exact one plus 0.01 at B: L2 and max errors 0.01 / peak(B).
        let exact: Vec<[f64; 4]> = (0..=1000)
            .map(|i| {
                let t = 0.01 * i as f64;
                [t, (t - 7.0).sin(), 2.0 * (t - 8.0).cos(), 0.5]
            })
            .collect();
        let history: Vec<[f64; 4]> = exact
            .iter()
            .step_by(7)
            .map(|r| [r[0], r[1], r[2] + 0.01, r[3]])
            .collect();
        let e = compare(&history, &exact).unwrap();
        assert!(e[0].0 < 1e-12 && e[0].1 < 1e-12 && e[2].1 < 1e-12);
        assert!(
            (e[1].0 - 0.005).abs() < 1e-9 && (e[1].1 - 0.005).abs() < 1e-9,
            "{e:?}"
        );
    }
}
