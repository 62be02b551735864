//! What a study writes: `results.csv`, `fits.csv`, `results.md`, `meta.json` and the plots.

use super::study::{ErrorKind, RunSpec, Study};
use super::{Level, Series, StudyResult, plot};
use anyhow::{Context, Result, anyhow, bail};
use std::fmt::Write as _;
use std::path::Path;

/// Where and when the studies ran, recorded beside the results.
#[derive(Clone, Debug)]
pub struct RunContext {
    /// `git rev-parse HEAD`, or "unknown".
    pub revision: String,
    /// Whether tracked files differ from the revision (`None`: unknown).
    pub dirty: Option<bool>,
    /// UTC date and time, ISO 8601.
    pub date: String,
    /// Threads of the rayon pool.
    pub threads: usize,
    /// The command line.
    pub command: String,
    /// Studies whose results came from runs at other revisions (`--from-results`):
    /// `(study, revision)`.
    pub others: Vec<(String, String)>,
}

impl RunContext {
    /// Reads the revision with git (in `root`), the clock and the thread count.
    pub fn capture(root: &Path, args: &[String]) -> Self {
        let git = |args: &[&str]| {
            std::process::Command::new("git")
                .arg("-C")
                .arg(root)
                .args(args)
                .output()
                .ok()
                .filter(|o| o.status.success())
                .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        };
        let revision = git(&["rev-parse", "HEAD"])
            .filter(|r| !r.is_empty())
            .unwrap_or_else(|| "unknown".to_owned());
        let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).map(|s| !s.is_empty());
        let mut command = "cargo xtask convergence".to_owned();
        for a in args {
            command.push(' ');
            command.push_str(a);
        }
        Self {
            revision,
            dirty,
            date: utc_now(),
            threads: rayon::current_num_threads(),
            command,
            others: Vec::new(),
        }
    }
}

/// The current UTC time as `YYYY-MM-DDTHH:MM:SSZ`.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    format_utc(secs)
}

/// Seconds since 1970-01-01T00:00:00Z as an ISO 8601 UTC date.
fn format_utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// The proleptic Gregorian date of a day count since 1970-01-01: counts 400-year eras of
/// 146 097 days from 0000-03-01, so that the leap day ends each year.
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468; // days since 0000-03-01
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097); // day of the era, [0, 146096]
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365; // [0, 399]
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100); // day of the March-based year
    let mp = (5 * doy + 2) / 153; // month from March, [0, 11]
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// An order with two decimals, or "–".
pub fn fmt_order(p: Option<f64>) -> String {
    p.map_or_else(|| "–".to_owned(), |p| format!("{p:.2}"))
}

fn csv_opt(p: Option<f64>) -> String {
    p.map_or_else(String::new, |p| format!("{p}"))
}

/// `results.csv`: one row per run.
pub fn results_csv(r: &StudyResult) -> String {
    let mut out = String::from(
        "study,variant,distribution,per_side,h,particles,steps,l2_error,spacetime_l2_error,eoc,\
         spacetime_eoc,wall_seconds,total_seconds,neighbors_per_particle,first_dt,l1_error,l1_eoc\n",
    );
    for s in &r.series {
        let eoc = s.eocs(ErrorKind::Final);
        let st = s.eocs(ErrorKind::SpaceTime);
        let l1 = s.eocs(ErrorKind::L1);
        for (k, l) in s.levels.iter().enumerate() {
            let _ = writeln!(
                out,
                "{},{},{},{},{:e},{},{},{:e},{:e},{},{},{:.4},{:.4},{:.3},{:e},{:e},{}",
                r.study.name,
                s.variant,
                s.distribution,
                l.per_side,
                l.h,
                l.particles,
                l.steps,
                l.l2,
                l.spacetime,
                csv_opt(eoc[k]),
                csv_opt(st[k]),
                l.wall,
                l.total,
                l.neighbors,
                l.first_dt,
                l.l1,
                csv_opt(l1[k])
            );
        }
    }
    out
}

/// `fits.csv`: one row per series.
pub fn fits_csv(r: &StudyResult) -> String {
    let mut out = String::from(
        "study,variant,distribution,levels,l2_order,spacetime_order,last_eoc,band_error,band_low,band_high,band_ok,l1_order\n",
    );
    for s in &r.series {
        let (lo, hi, ok) = match s.band.filter(|_| r.quick) {
            Some(b) => (
                format!("{}", b.lo),
                format!("{}", b.hi),
                b.contains(s.order(r.study.check)).to_string(),
            ),
            None => (String::new(), String::new(), String::new()),
        };
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{lo},{hi},{ok},{}",
            r.study.name,
            s.variant,
            s.distribution,
            s.levels.len(),
            csv_opt(s.order(ErrorKind::Final)),
            csv_opt(s.order(ErrorKind::SpaceTime)),
            csv_opt(s.eocs(ErrorKind::Final).last().copied().flatten()),
            if s.band.is_some() && r.quick {
                r.study.check.label()
            } else {
                ""
            },
            csv_opt(s.order(ErrorKind::L1)),
        );
    }
    out
}

/// The Markdown table of fitted orders of a study.
pub fn md_fits(r: &StudyResult) -> String {
    let mut out = String::from(
        "| variant | distribution | per_side | fitted order, L2(T) | fitted order, space–time | fitted order, L1(T) | last EOC, L2(T) | finest L2(T) error |",
    );
    if r.quick {
        out.push_str(" band (quick) |");
    }
    out.push_str("\n|---|---|---|---:|---:|---:|---:|---:|");
    if r.quick {
        out.push_str("---|");
    }
    out.push('\n');
    for s in &r.series {
        let levels = match (s.levels.first(), s.levels.last()) {
            (Some(a), Some(b)) => format!("{}–{}", a.per_side, b.per_side),
            _ => String::new(),
        };
        let _ = write!(
            out,
            "| {} | {} | {levels} | {} | {} | {} | {} | {:.3e} |",
            s.variant,
            s.distribution,
            fmt_order(s.order(ErrorKind::Final)),
            fmt_order(s.order(ErrorKind::SpaceTime)),
            fmt_order(s.order(ErrorKind::L1)),
            fmt_order(s.eocs(ErrorKind::Final).last().copied().flatten()),
            s.levels.last().map_or(f64::NAN, |l| l.l2),
        );
        if r.quick {
            match s.band {
                Some(b) => {
                    let ok = b.contains(s.order(r.study.check));
                    let _ = write!(out, " {b} {} |", if ok { "ok" } else { "**FAILED**" });
                }
                None => out.push_str(" |"),
            }
        }
        out.push('\n');
    }
    out
}

/// The Markdown table of one series, level by level.
pub fn md_levels(s: &Series) -> String {
    let mut out = String::from(
        "| per_side | h | particles | steps | L2(T) error | EOC | space–time error | EOC | wall s |\n\
         |---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    let e = s.eocs(ErrorKind::Final);
    let st = s.eocs(ErrorKind::SpaceTime);
    for (k, l) in s.levels.iter().enumerate() {
        let _ = writeln!(
            out,
            "| {} | {:.3e} | {} | {} | {:.4e} | {} | {:.4e} | {} | {:.2} |",
            l.per_side,
            l.h,
            l.particles,
            l.steps,
            l.l2,
            fmt_order(e[k]),
            l.spacetime,
            fmt_order(st[k]),
            l.total
        );
    }
    out
}

/// `results.md`.
pub fn results_md(r: &StudyResult, ctx: &RunContext) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Convergence study `{}`\n", r.study.name);
    let _ = writeln!(out, "{}\n", r.study.description);
    let _ = writeln!(
        out,
        "{} run, revision `{}`, {}, {} threads, {:.1} s. Plots: [L2(T)](l2.svg), [space–time](spacetime.svg).\n",
        if r.quick { "Quick" } else { "Full" },
        ctx.revision,
        ctx.date,
        ctx.threads,
        r.seconds
    );
    out.push_str("## Fitted orders (least squares of log e against log h)\n\n");
    out.push_str(&md_fits(r));
    out.push_str("\n## Errors per level\n");
    for s in &r.series {
        let _ = writeln!(out, "\n### {} — {}\n", s.variant, s.distribution);
        out.push_str(&md_levels(s));
    }
    out
}

/// `meta.json`: the study file, every run's configuration, the revision, threads and date.
pub fn meta_json(r: &StudyResult, specs: &[RunSpec], ctx: &RunContext) -> Result<String> {
    let runs: Vec<serde_json::Value> = specs
        .iter()
        .map(|s| {
            serde_json::json!({
                "variant": s.variant,
                "distribution": s.distribution,
                "per_side": s.per_side,
                "overrides": s.overrides,
                "config": s.config.to_toml(),
            })
        })
        .collect();
    let fits: Vec<serde_json::Value> = r
        .series
        .iter()
        .map(|s| {
            serde_json::json!({
                "variant": s.variant,
                "distribution": s.distribution,
                "l2_order": s.order(ErrorKind::Final),
                "spacetime_order": s.order(ErrorKind::SpaceTime),
                "band": s.band.filter(|_| r.quick).map(|b| [b.lo, b.hi]),
            })
        })
        .collect();
    let v = serde_json::json!({
        "study": r.study.name,
        "description": r.study.description,
        "study_file": r.study.origin,
        "study_file_contents": r.study.text,
        "quick": r.quick,
        "resolutions": r.study.levels(r.quick),
        "git_revision": ctx.revision,
        "git_tracked_changes": ctx.dirty,
        "date_utc": ctx.date,
        "threads": ctx.threads,
        "rsph_version": env!("CARGO_PKG_VERSION"),
        "command": ctx.command,
        "seconds": r.seconds,
        "fits": fits,
        "runs": runs,
    });
    serde_json::to_string_pretty(&v).context("serialising meta.json")
}

/// Writes every output file of a study into `r.dir`.
pub fn write_all(r: &StudyResult, specs: &[RunSpec], ctx: &RunContext) -> Result<()> {
    let write = |name: &str, text: String| {
        let path = r.dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
    };
    write("results.csv", results_csv(r))?;
    write("fits.csv", fits_csv(r))?;
    write("results.md", results_md(r, ctx))?;
    write("meta.json", meta_json(r, specs, ctx)? + "\n")?;
    for kind in [ErrorKind::Final, ErrorKind::SpaceTime] {
        plot::plot_study(r, kind, &r.dir.join(kind.label()))?;
    }
    Ok(())
}

/// Reads the results of an earlier run of `study` back from `dir` (`results.csv`, `meta.json`),
/// with the context it ran in. Fails when the study file changed since.
pub fn read_back(study: Study, dir: &Path) -> Result<(StudyResult, RunContext)> {
    let meta_path = dir.join("meta.json");
    let text = std::fs::read_to_string(&meta_path)
        .with_context(|| format!("reading {} (run the study first)", meta_path.display()))?;
    let meta: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", meta_path.display()))?;
    let field = |k: &str| {
        meta.get(k)
            .ok_or_else(|| anyhow!("{}: no field `{k}`", meta_path.display()))
    };
    if field("study_file_contents")?.as_str() != Some(study.text.as_str()) {
        bail!(
            "{} has changed since the results in {} were computed: run the study again",
            study.origin,
            dir.display()
        );
    }
    if field("quick")?.as_bool() != Some(false) {
        bail!("{} holds a --quick run, not a full one", dir.display());
    }
    let ctx = RunContext {
        revision: field("git_revision")?
            .as_str()
            .unwrap_or("unknown")
            .to_owned(),
        dirty: field("git_tracked_changes")?.as_bool(),
        date: field("date_utc")?.as_str().unwrap_or("").to_owned(),
        threads: field("threads")?.as_u64().unwrap_or(0) as usize,
        command: field("command")?.as_str().unwrap_or("").to_owned(),
        others: Vec::new(),
    };
    let seconds = field("seconds")?.as_f64().unwrap_or(0.0);
    let csv_path = dir.join("results.csv");
    let csv = std::fs::read_to_string(&csv_path)
        .with_context(|| format!("reading {}", csv_path.display()))?;
    let mut lines = csv.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| anyhow!("{} is empty", csv_path.display()))?
        .split(',')
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| anyhow!("{}: no column `{name}`", csv_path.display()))
    };
    let idx = [
        "variant",
        "distribution",
        "per_side",
        "h",
        "particles",
        "steps",
        "l2_error",
        "spacetime_l2_error",
        "neighbors_per_particle",
        "first_dt",
        "wall_seconds",
        "total_seconds",
        "l1_error",
    ]
    .map(col);
    let [v, d, n, h, np, st, l2, stl2, nb, dt, wall, total, l1] = {
        let mut out = [0usize; 13];
        for (o, i) in out.iter_mut().zip(idx) {
            *o = i?;
        }
        out
    };
    let mut series: Vec<Series> = Vec::new();
    for (k, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let at = |i: usize| {
            f.get(i)
                .copied()
                .ok_or_else(|| anyhow!("{} line {}: too few columns", csv_path.display(), k + 2))
        };
        let num = |i: usize| -> Result<f64> {
            at(i)?.parse().with_context(|| {
                format!(
                    "{} line {}: column {}",
                    csv_path.display(),
                    k + 2,
                    header[i]
                )
            })
        };
        let int = |i: usize| -> Result<usize> {
            at(i)?.parse().with_context(|| {
                format!(
                    "{} line {}: column {}",
                    csv_path.display(),
                    k + 2,
                    header[i]
                )
            })
        };
        let level = Level {
            per_side: int(n)?,
            h: num(h)?,
            particles: int(np)?,
            steps: int(st)?,
            l2: num(l2)?,
            spacetime: num(stl2)?,
            l1: num(l1)?,
            neighbors: num(nb)?,
            first_dt: num(dt)?,
            wall: num(wall)?,
            total: num(total)?,
        };
        let (variant, distribution) = (at(v)?, at(d)?);
        match series
            .last_mut()
            .filter(|s| s.variant == variant && s.distribution == distribution)
        {
            Some(s) => s.levels.push(level),
            None => series.push(Series {
                variant: variant.to_owned(),
                distribution: distribution.to_owned(),
                levels: vec![level],
                band: None,
            }),
        }
    }
    let r = StudyResult {
        study,
        quick: false,
        series,
        seconds,
        dir: dir.to_path_buf(),
    };
    Ok((r, ctx))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates() {
        assert_eq!(format_utc(0), "1970-01-01T00:00:00Z");
        // 2000-02-29 12:34:56 UTC = 951 827 696 s.
        assert_eq!(format_utc(951_827_696), "2000-02-29T12:34:56Z");
        // 2024-12-31 23:59:59 UTC = 1 735 689 599 s.
        assert_eq!(format_utc(1_735_689_599), "2024-12-31T23:59:59Z");
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
    }
}
