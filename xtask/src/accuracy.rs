//! `cargo xtask bench --accuracy`: wall time to accuracy on the 2D acoustic plane wave of
//! `examples/acoustics-2d.toml` (wave vector 2π(1, 2), T = 0.5, periodic unit square).
//!
//! Every variant (kernel, η, CFL, integrator, reconstruction, limiter; on the lattice or on the
//! jittered ±0.2h set with the consistent pair coefficients) runs the example through the
//! command line's own path (`rsph::run::run`, set-up included in the time) on a ladder of
//! resolutions: `N` grows by about 25 % until the L2 error at the final time reaches the target
//! (1.58e-3 by default, Clawpack's error at 128² in rsph's normalisation), then the bracket is
//! bisected to a multiple of 8. The variant's time to the target is the wall time of the
//! smallest `N` that reaches it. All points form the error–time Pareto front.
//!
//! When `python3` imports `clawpack`, the peer script `xtask/peer/clawpack_acoustics.py` runs
//! PyClaw on the same problem in the same process tree, before and after rsph's runs, and the
//! ratio rsph / Clawpack of the times to the target is printed.

use crate::convergence::plot::{COLORS, FAMILY, font, log_ticks, sci};
use anyhow::{Context, Result, anyhow, bail};
use plotters::prelude::*;
use rsph::config::RunConfig;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const BASE: &str = include_str!("../../examples/acoustics-2d.toml");
const PEER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/peer/clawpack_acoustics.py");

/// One set of scheme options.
struct Variant {
    name: &'static str,
    /// `lattice` or `jittered` (±0.2h, consistent pair coefficients).
    set: &'static str,
    overrides: &'static [&'static str],
}

/// The options the benchmark compares: each row changes one or two options from its neighbours.
const VARIANTS: &[Variant] = &[
    Variant {
        name: "paper: first order, euler, eta 1.5, cfl 0.5 (the example)",
        set: "lattice",
        overrides: &[],
    },
    Variant {
        name: "muscl mc unbounded, rk3, eta 1.5, cfl 0.5",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
        ],
    },
    Variant {
        name: "muscl mc unbounded, rk3, eta 1.0, cfl 1.0",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "time.cfl=1.0",
        ],
    },
    Variant {
        name: "muscl mc unbounded, rk3, eta 1.0, cfl 1.5",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "time.cfl=1.5",
        ],
    },
    Variant {
        name: "muscl mc unbounded, rk3, eta 1.0, cfl 2.0",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "muscl mc unbounded, rk2, eta 1.0, cfl 1.5",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk2",
            "kernel.eta=1.0",
            "time.cfl=1.5",
        ],
    },
    Variant {
        name: "muscl mc bounded, rk3, eta 1.0, cfl 2.0",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=true",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "muscl unlimited, rk3, eta 1.0, cfl 2.0",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=unlimited",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "muscl van-leer unbounded, rk3, eta 1.0, cfl 2.0",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=van-leer",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "muscl minmod unbounded, rk3, eta 1.0, cfl 2.0",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=minmod",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "muscl mc unbounded, rk3, eta 0.75, cfl 2.0",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=0.75",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "muscl mc unbounded, rk3, eta 0.75, cfl 1.5",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=0.75",
            "time.cfl=1.5",
        ],
    },
    Variant {
        name: "muscl mc unbounded, rk3, eta 0.75, cfl 2.0, wendland-c4",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=0.75",
            "kernel.name=wendland-c4",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "muscl mc unbounded, rk3, eta 1.2, cfl 2.0",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.2",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "muscl mc unbounded, rk3, eta 1.0, cfl 2.0, wendland-c4",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "kernel.name=wendland-c4",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "muscl mc unbounded, rk3, eta 1.0, cfl 2.0, cubic-spline",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "kernel.name=cubic-spline",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "muscl koren unbounded, rk3, eta 0.75, cfl 1.8",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=koren",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=0.75",
            "time.cfl=1.8",
        ],
    },
    Variant {
        name: "muscl third-order, rk3, eta 1.0, cfl 1.8",
        set: "lattice",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=third-order",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "time.cfl=1.8",
        ],
    },
    Variant {
        name: "preset fast",
        set: "lattice",
        overrides: &["scheme.preset=fast"],
    },
    Variant {
        name: "jittered, consistent: muscl mc unbounded, rk3, eta 1.5, cfl 1.5",
        set: "jittered",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.5",
            "time.cfl=1.5",
        ],
    },
    Variant {
        name: "jittered, consistent: muscl mc unbounded, rk3, eta 1.2, cfl 2.0",
        set: "jittered",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.2",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "jittered, consistent: muscl mc unbounded, rk3, eta 1.0, cfl 2.0",
        set: "jittered",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=mc",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "time.cfl=2.0",
        ],
    },
    Variant {
        name: "jittered, consistent: muscl third-order, rk3, eta 1.0, cfl 1.8",
        set: "jittered",
        overrides: &[
            "scheme.reconstruction=muscl",
            "scheme.limiter=third-order",
            "scheme.bounded=false",
            "time.integrator=ssp-rk3",
            "kernel.eta=1.0",
            "time.cfl=1.8",
        ],
    },
    Variant {
        name: "jittered, consistent: preset fast",
        set: "jittered",
        overrides: &["scheme.preset=fast"],
    },
];

/// One run: resolution, error, wall time (set-up included), steps, neighbours per particle.
#[derive(Clone, Copy, Debug)]
struct Point {
    n: usize,
    l2: f64,
    wall: f64,
    /// The part of `wall` before the time loop (particle set, neighbours, `B_i`, consistent
    /// pairs, stored pair geometry).
    setup: f64,
    steps: usize,
    neighbors: f64,
}

/// A variant's ladder and its time to the target.
struct Ladder {
    variant: usize,
    points: Vec<Point>,
    /// The smallest `N` that reached the target.
    hit: Option<Point>,
}

struct Args {
    target: f64,
    /// Wall-time cap of one run: a ladder stops once a run took longer without reaching the
    /// target.
    cap: f64,
    max_n: usize,
    repeat: usize,
    only: Vec<String>,
    peer: bool,
    out: PathBuf,
    /// Run only this resolution, interleaving the values of `compare`.
    at: Option<usize>,
    /// `KEY=V1,V2,…`: the values to interleave at `at`.
    compare: Option<(String, Vec<String>)>,
}

pub fn run(args: &[String]) -> Result<()> {
    let mut a = Args {
        target: 1.58e-3,
        cap: 30.0,
        max_n: 512,
        repeat: 1,
        only: Vec::new(),
        peer: true,
        out: PathBuf::from("target/accuracy"),
        at: None,
        compare: None,
    };
    let mut it = args.iter();
    while let Some(arg) = it.next() {
        let mut value = || it.next().with_context(|| format!("{arg} needs a value"));
        match arg.as_str() {
            "--accuracy" => {}
            "--target" => a.target = value()?.parse().context("--target")?,
            "--cap" => a.cap = value()?.parse().context("--cap")?,
            "--max-n" => a.max_n = value()?.parse().context("--max-n")?,
            "--repeat" => a.repeat = value()?.parse().context("--repeat")?,
            "--only" => a.only.push(value()?.clone()),
            "--no-peer" => a.peer = false,
            "--out" => a.out = PathBuf::from(value()?),
            "--at" => a.at = Some(value()?.parse().context("--at")?),
            "--compare" => {
                let v = value()?;
                let (key, values) = v
                    .split_once('=')
                    .with_context(|| format!("--compare {v}: expected KEY=V1,V2"))?;
                a.compare = Some((
                    key.to_owned(),
                    values.split(',').map(str::to_owned).collect(),
                ));
            }
            other => bail!("unknown option {other} of bench --accuracy"),
        }
    }
    if !(a.target > 0.0) || a.repeat == 0 {
        bail!("--target must be > 0 and --repeat ≥ 1");
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    if let Some(n) = a.at {
        return compare(n, &a);
    }
    println!(
        "time to L2 ≤ {:.3e}: 2D acoustic plane wave, k = 2π(1, 2), T = 0.5; {} rayon threads",
        a.target,
        rayon::current_num_threads()
    );
    if let Some(cpu) = cpu_model() {
        println!("CPU: {cpu}");
    }
    let peer_ok = a.peer && peer_available();
    if a.peer && !peer_ok {
        println!(
            "Clawpack: skipped (python3 cannot import clawpack.pyclaw; `pip install clawpack` \
             needs gfortran)"
        );
    }
    let mut peer_runs = Vec::new();
    if peer_ok {
        peer_runs.push(run_peer(&[64, 96, 112, 128, 144], a.repeat.max(2), &a.out)?);
    }
    let mut ladders = Vec::new();
    for (k, v) in VARIANTS.iter().enumerate() {
        if !a.only.is_empty() && !a.only.iter().any(|o| v.name.contains(o.as_str())) {
            continue;
        }
        ladders.push(ladder(k, &a)?);
    }
    if peer_ok {
        peer_runs.push(run_peer(&[64, 96, 112, 128, 144], a.repeat.max(2), &a.out)?);
    }
    // Clawpack: per N the faster of the runs before and after rsph's.
    let peer: Vec<Point> = peer_runs.first().map_or_else(Vec::new, |first| {
        first
            .iter()
            .map(|p| {
                let mut best = *p;
                for other in &peer_runs[1..] {
                    if let Some(q) = other.iter().find(|q| q.n == p.n) {
                        best.wall = best.wall.min(q.wall);
                    }
                }
                best
            })
            .collect()
    });
    report(&ladders, &peer, &a)
}

/// `--at N`: every selected variant at one resolution, the values of `--compare` interleaved
/// round by round (`--repeat` rounds), so that the drifts of a shared machine affect them alike.
fn compare(n: usize, a: &Args) -> Result<()> {
    let (key, values) = a
        .compare
        .clone()
        .unwrap_or_else(|| ("scheme.store_pairs".to_owned(), vec!["true".to_owned()]));
    if let Some(cpu) = cpu_model() {
        println!("CPU: {cpu}");
    }
    for v in VARIANTS
        .iter()
        .filter(|v| a.only.is_empty() || a.only.iter().any(|o| v.name.contains(o.as_str())))
    {
        println!("\n{} [{}], N = {n}, {} rounds", v.name, v.set, a.repeat);
        let mut times: Vec<Vec<(f64, f64)>> = vec![Vec::new(); values.len()];
        let mut last = vec![None; values.len()];
        for _ in 0..a.repeat {
            for (k, val) in values.iter().enumerate() {
                let p = run_level(v, n, &[format!("{key}={val}")])?;
                times[k].push((p.wall, p.wall - p.setup));
                last[k] = Some(p);
            }
        }
        for (k, val) in values.iter().enumerate() {
            let mut t: Vec<f64> = times[k].iter().map(|x| x.0).collect();
            let mut l: Vec<f64> = times[k].iter().map(|x| x.1).collect();
            t.sort_by(f64::total_cmp);
            l.sort_by(f64::total_cmp);
            let p = last[k].context("no run")?;
            println!(
                "  {key}={val}: total median {:.4} s (min {:.4}), time loop median {:.4} s (min {:.4}); L2 {:.6e}, {} steps",
                t[t.len() / 2],
                t[0],
                l[l.len() / 2],
                l[0],
                p.l2,
                p.steps
            );
        }
    }
    Ok(())
}

/// The ladder of one variant.
fn ladder(k: usize, a: &Args) -> Result<Ladder> {
    let v = &VARIANTS[k];
    println!("\n{} [{}]", v.name, v.set);
    let mut points: Vec<Point> = Vec::new();
    let run_at = |n: usize, points: &mut Vec<Point>| -> Result<Point> {
        if let Some(p) = points.iter().find(|p| p.n == n) {
            return Ok(*p);
        }
        let mut p = run_level(v, n, &[])?;
        for _ in 1..a.repeat {
            let q = run_level(v, n, &[])?;
            if q.wall < p.wall {
                p = q;
            }
        }
        println!(
            "  N = {n:4}: L2 {:.3e}, {:6.3} s ({:.3} s set-up), {} steps, {:.1} neighbours",
            p.l2, p.wall, p.setup, p.steps, p.neighbors
        );
        points.push(p);
        Ok(p)
    };
    let mut n = 48;
    let mut last_fail = None;
    let mut hit = None;
    while n <= a.max_n {
        let p = match run_at(n, &mut points) {
            Ok(p) => p,
            Err(e) => {
                println!("  N = {n:4}: failed: {e:#}");
                break;
            }
        };
        if p.l2 <= a.target {
            hit = Some(p);
            break;
        }
        last_fail = Some(n);
        if p.wall > a.cap {
            println!("  stopped: {:.1} s over the cap of {} s", p.wall, a.cap);
            break;
        }
        n = (n * 5 / 4).div_ceil(8) * 8;
    }
    // Bisect the bracket to a multiple of 8.
    if let (Some(mut lo), Some(mut h)) = (last_fail, hit) {
        while h.n - lo > 8 {
            let mid = (lo + h.n) / 2 / 8 * 8;
            if mid <= lo || mid >= h.n {
                break;
            }
            let p = match run_at(mid, &mut points) {
                Ok(p) => p,
                Err(e) => {
                    println!("  N = {mid:4}: failed: {e:#}");
                    break;
                }
            };
            if p.l2 <= a.target {
                h = p;
            } else {
                lo = mid;
            }
        }
        hit = Some(h);
    }
    points.sort_by_key(|p| p.n);
    match hit {
        Some(h) => println!(
            "  time to target: {:.3} s at N = {} (L2 {:.3e})",
            h.wall, h.n, h.l2
        ),
        None => println!("  target not reached"),
    }
    Ok(Ladder {
        variant: k,
        points,
        hit,
    })
}

fn run_level(v: &Variant, n: usize, extra: &[String]) -> Result<Point> {
    let mut overrides: Vec<String> = vec![format!("particles.per_side={n}")];
    if v.set == "jittered" {
        overrides.extend(
            [
                "particles.distribution=jittered",
                "particles.jitter=0.2",
                "particles.seed=1",
                "scheme.pair_correction=consistent",
            ]
            .map(String::from),
        );
    }
    overrides.extend(v.overrides.iter().map(|s| s.to_string()));
    overrides.extend(extra.iter().cloned());
    // A preset fills in only the keys the file does not give: leave out the example's own
    // time step, integrator and kernel width.
    let base: String = if v.overrides.iter().any(|o| o.starts_with("scheme.preset")) {
        BASE.lines()
            .filter(|l| {
                !["cfl", "integrator", "eta"]
                    .iter()
                    .any(|k| l.starts_with(k))
            })
            .map(|l| format!("{l}\n"))
            .collect()
    } else {
        BASE.to_owned()
    };
    let config = RunConfig::from_toml(&base, "examples/acoustics-2d.toml", &overrides)
        .with_context(|| format!("variant '{}'", v.name))?;
    let start = Instant::now();
    let r = rsph::run::run(&config, &rsph::run::RunOptions::default())
        .with_context(|| format!("variant '{}', N = {n}", v.name))?;
    let wall = start.elapsed().as_secs_f64();
    let s = r.summary;
    Ok(Point {
        n,
        l2: s.l2_error.context("no exact solution")?,
        wall,
        setup: (wall - s.wall_seconds).max(0.0),
        steps: s.steps,
        neighbors: s.neighbors_per_particle,
    })
}

fn peer_available() -> bool {
    Command::new("python3")
        .args(["-c", "import clawpack.pyclaw, clawpack.riemann"])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// PyClaw on one thread (`OMP_NUM_THREADS=1`) at the given resolutions.
fn run_peer(sizes: &[usize], repeat: usize, out: &Path) -> Result<Vec<Point>> {
    println!("\nClawpack (PyClaw, order 2, MC, unsplit, transverse 2, Courant 8/9), 1 thread:");
    let mut cmd = Command::new("python3");
    // PyClaw writes its log file into the working directory.
    cmd.arg(PEER).env("OMP_NUM_THREADS", "1").current_dir(out);
    cmd.args(sizes.iter().map(|n| n.to_string()));
    cmd.args(["--repeat", &repeat.to_string()]);
    let out = cmd.output().context("running the Clawpack peer")?;
    if !out.status.success() {
        bail!(
            "the Clawpack peer failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let mut points = Vec::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let v: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("the Clawpack peer printed '{line}'"))?;
        let num = |k: &str| {
            v[k].as_f64()
                .ok_or_else(|| anyhow!("the Clawpack peer's line '{line}' has no {k}"))
        };
        let p = Point {
            n: num("n")? as usize,
            l2: num("l2")?,
            wall: num("wall")?,
            setup: 0.0,
            steps: num("steps")? as usize,
            neighbors: 4.0,
        };
        println!(
            "  N = {:4}: L2 {:.3e}, {:6.3} s, {} steps",
            p.n, p.l2, p.wall, p.steps
        );
        points.push(p);
    }
    Ok(points)
}

/// The points of `all` that no other point beats in both error and time.
fn pareto(all: &[(usize, Point)]) -> Vec<(usize, Point)> {
    let mut v: Vec<(usize, Point)> = all.to_vec();
    v.sort_by(|a, b| a.1.wall.total_cmp(&b.1.wall));
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for (k, p) in v {
        if p.l2 < best {
            best = p.l2;
            front.push((k, p));
        }
    }
    front
}

fn report(ladders: &[Ladder], peer: &[Point], a: &Args) -> Result<()> {
    let peer_128 = peer.iter().find(|p| p.n == 128).copied();
    let peer_hit = peer.iter().find(|p| p.l2 <= a.target).copied();
    let lattice_best = ladders
        .iter()
        .filter(|l| VARIANTS[l.variant].set == "lattice")
        .filter_map(|l| l.hit)
        .map(|p| p.wall)
        .fold(f64::INFINITY, f64::min);
    let mut md = String::new();
    md.push_str(&format!(
        "| variant | set | N at L2 ≤ {:.3e} | L2 | steps | neighbours | time to target | / Clawpack 128² |\n|---|---|---|---|---|---|---|---|\n",
        a.target
    ));
    for l in ladders {
        let v = &VARIANTS[l.variant];
        match l.hit {
            Some(p) => md.push_str(&format!(
                "| {} | {} | {}² | {:.3e} | {} | {:.1} | {:.3} s | {} |\n",
                v.name,
                v.set,
                p.n,
                p.l2,
                p.steps,
                p.neighbors,
                p.wall,
                peer_128.map_or("—".to_owned(), |c| format!("{:.2}", p.wall / c.wall)),
            )),
            None => {
                let last = l.points.last();
                md.push_str(&format!(
                    "| {} | {} | not reached (best {}) | | | | | |\n",
                    v.name,
                    v.set,
                    last.map_or("—".to_owned(), |p| format!("{:.3e} at {}²", p.l2, p.n))
                ));
            }
        }
    }
    if let Some(c) = peer_128 {
        md.push_str(&format!(
            "| Clawpack 5 (PyClaw), order 2, MC, unsplit | grid | 128² | {:.3e} | {} | 4 faces | {:.3} s | 1 |\n",
            c.l2, c.steps, c.wall
        ));
    }
    println!("\n{md}");
    if let Some(c) = peer_128 {
        let best = ladders
            .iter()
            .filter(|l| VARIANTS[l.variant].set == "lattice")
            .filter_map(|l| l.hit.map(|p| (l.variant, p)))
            .min_by(|x, y| x.1.wall.total_cmp(&y.1.wall));
        if let Some((k, p)) = best {
            println!(
                "rsph / Clawpack, time to L2 ≤ {:.3e}: {:.2} ({}: {:.3} s at {}²; Clawpack {:.3} s at 128², L2 {:.3e}{})",
                a.target,
                p.wall / c.wall,
                VARIANTS[k].name,
                p.wall,
                p.n,
                c.wall,
                c.l2,
                match peer_hit {
                    Some(h) if h.n != 128 => format!("; its first N at the target: {}²", h.n),
                    _ => String::new(),
                }
            );
        }
    }
    for l in ladders
        .iter()
        .filter(|l| VARIANTS[l.variant].set == "jittered")
    {
        if let Some(p) = l.hit
            && lattice_best.is_finite()
        {
            println!(
                "jittered / best lattice time: {:.2} ({})",
                p.wall / lattice_best,
                VARIANTS[l.variant].name
            );
        }
    }
    let all: Vec<(usize, Point)> = ladders
        .iter()
        .flat_map(|l| l.points.iter().map(move |p| (l.variant, *p)))
        .collect();
    println!("\nerror–time Pareto front (all rsph runs):");
    for (k, p) in pareto(&all) {
        println!(
            "  {:7.3} s  L2 {:.3e}  N = {:4}  {}",
            p.wall, p.l2, p.n, VARIANTS[k].name
        );
    }
    // Results and plot.
    let mut csv = String::from("variant,set,n,l2,wall_s,steps,neighbors\n");
    for (k, p) in &all {
        csv.push_str(&format!(
            "\"{}\",{},{},{:.6e},{:.4},{},{:.3}\n",
            VARIANTS[*k].name, VARIANTS[*k].set, p.n, p.l2, p.wall, p.steps, p.neighbors
        ));
    }
    for p in peer {
        csv.push_str(&format!(
            "\"clawpack\",grid,{},{:.6e},{:.4},{},4\n",
            p.n, p.l2, p.wall, p.steps
        ));
    }
    std::fs::write(a.out.join("results.csv"), csv)?;
    std::fs::write(a.out.join("results.md"), &md)?;
    plot(ladders, peer, a.target, &a.out.join("accuracy"))?;
    println!(
        "\nwritten: {}/results.csv, results.md, accuracy.png, accuracy.svg",
        a.out.display()
    );
    Ok(())
}

/// A plotted line: label, points, colour.
type Line = (String, Vec<(f64, f64)>, RGBColor);

/// Log–log error against wall time, one line per variant (and Clawpack), the target dashed.
fn plot(ladders: &[Ladder], peer: &[Point], target: f64, stem: &Path) -> Result<()> {
    font()?;
    let size = (1000u32, 700u32);
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw_plot(
        &BitMapBackend::new(&png, size).into_drawing_area(),
        ladders,
        peer,
        target,
    )?;
    draw_plot(
        &SVGBackend::new(&svg, size).into_drawing_area(),
        ladders,
        peer,
        target,
    )?;
    Ok(())
}

fn draw_plot<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    ladders: &[Ladder],
    peer: &[Point],
    target: f64,
) -> Result<()> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    root.fill(&WHITE).map_err(e)?;
    // Errors above 1 are unstable runs: they would only stretch the axis.
    let shown = |p: &Point| p.wall > 0.0 && p.l2 > 0.0 && p.l2 <= 1.0;
    let mut all: Vec<(f64, f64)> = ladders
        .iter()
        .flat_map(|l| l.points.iter().filter(|p| shown(p)).map(|p| (p.wall, p.l2)))
        .chain(peer.iter().map(|p| (p.wall, p.l2)))
        .collect();
    all.push((f64::NAN, target));
    let (t0, t1) = all
        .iter()
        .filter(|p| p.0.is_finite())
        .fold((f64::INFINITY, 0.0f64), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let (e0, e1) = all.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.1), b.max(p.1))
    });
    if !(t0.is_finite() && t1 > 0.0) {
        return Ok(());
    }
    let (t0, t1, e0, e1) = (t0 / 1.3, t1 * 1.3, e0 / 1.3, e1 * 1.3);
    let mut chart = ChartBuilder::on(root)
        .caption(
            "2D acoustic plane wave: L2 error at T = 0.5 against wall time",
            (FAMILY, 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((t0..t1).log_scale(), (e0..e1).log_scale())
        .map_err(e)?;
    let (xt, yt) = (log_ticks(t0, t1), log_ticks(e0, e1));
    chart
        .configure_mesh()
        .x_desc("wall time (s), set-up included")
        .y_desc("L2 error")
        .x_labels(xt.len().max(2))
        .y_labels(yt.len().max(2))
        .x_label_formatter(&|v| sci(*v))
        .y_label_formatter(&|v| sci(*v))
        .label_style((FAMILY, 14))
        .draw()
        .map_err(e)?;
    chart
        .draw_series(DashedLineSeries::new(
            [(t0, target), (t1, target)],
            8,
            6,
            BLACK.stroke_width(1),
        ))
        .map_err(e)?
        .label(format!("target {}", sci(target)))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
    let mut series: Vec<Line> = Vec::new();
    for (c, l) in ladders.iter().enumerate() {
        let v = &VARIANTS[l.variant];
        series.push((
            format!("{} [{}]", v.name, v.set),
            l.points
                .iter()
                .filter(|p| shown(p))
                .map(|p| (p.wall, p.l2))
                .collect(),
            COLORS[c % COLORS.len()],
        ));
    }
    if !peer.is_empty() {
        series.push((
            "Clawpack, order 2, MC".to_owned(),
            peer.iter().map(|p| (p.wall, p.l2)).collect(),
            RGBColor(255, 0, 0),
        ));
    }
    for (c, (label, pts, color)) in series.into_iter().enumerate() {
        let style = if c >= COLORS.len() {
            color.stroke_width(1)
        } else {
            color.stroke_width(2)
        };
        chart
            .draw_series(LineSeries::new(pts.clone(), style))
            .map_err(e)?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(e)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, 11))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// The `model name` of `/proc/cpuinfo`.
pub(crate) fn cpu_model() -> Option<String> {
    let s = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("model name"))?;
    Some(line.split_once(':')?.1.trim().to_owned())
}
