//! `--doc`: `docs/convergence.md` and `docs/convergence/*.png|svg` from a full run.
//!
//! The page is `xtask/doc/convergence.md.in` with its placeholders filled from the results:
//!
//! - `{{run}}`: revision, date, threads and run time;
//! - `{{summary}}`: a table of the fitted orders of every series of every study;
//! - `{{headline}}`: per study and distribution, the fitted order and the last EOC of the first
//!   variant;
//! - `{{ratios}}`: per study and distribution, the finest-level error of every variant divided
//!   by that of the first variant;
//! - `{{studies}}`: one section per study (description, fitted orders, plot, tables per level);
//! - `{{order:STUDY/VARIANT/DISTRIBUTION}}`, `{{storder:…}}`: fitted order of the L2(T) or the
//!   space–time error; `{{l1order:…}}`: of the L1(T) error; `{{eoc:…}}`: the last EOC of the L2(T) error; `{{error:…}}`: the
//!   L2(T) error at the finest level; `{{ratio:STUDY/VARIANT/DISTRIBUTION/BASE}}`: that error
//!   divided by the one of variant BASE on the same distribution.
//!
//! A placeholder naming a series that did not run is an error, so the text cannot quote numbers
//! that no longer exist.

use super::output::{RunContext, fmt_order, md_fits, md_levels};
use super::study::ErrorKind;
use super::{Series, StudyResult};
use anyhow::{Context, Result, anyhow, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The template, relative to the xtask crate.
const TEMPLATE: &str = "doc/convergence.md.in";

/// Writes the page and copies the plots; returns the page's path.
pub fn write(
    root: &Path,
    results: &[StudyResult],
    ctx: &RunContext,
    seconds: f64,
) -> Result<PathBuf> {
    let template_path = Path::new(env!("CARGO_MANIFEST_DIR")).join(TEMPLATE);
    let template = std::fs::read_to_string(&template_path)
        .with_context(|| format!("reading {}", template_path.display()))?;
    let docs = root.join("docs");
    let assets = docs.join("convergence");
    std::fs::create_dir_all(&assets).with_context(|| format!("creating {}", assets.display()))?;
    for r in results {
        for (from, to) in [
            ("l2.png", format!("{}-l2.png", r.study.name)),
            ("l2.svg", format!("{}-l2.svg", r.study.name)),
        ] {
            let src = r.dir.join(from);
            let dst = assets.join(&to);
            std::fs::copy(&src, &dst)
                .with_context(|| format!("copying {} to {}", src.display(), dst.display()))?;
        }
    }
    let page = render(&template, results, ctx, seconds)
        .with_context(|| format!("filling {}", template_path.display()))?;
    let path = docs.join("convergence.md");
    std::fs::write(&path, page).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

fn find<'a>(results: &'a [StudyResult], key: &str) -> Result<&'a Series> {
    let parts: Vec<&str> = key.split('/').collect();
    let [study, variant, distribution] = parts[..] else {
        bail!("placeholder key '{key}' is not STUDY/VARIANT/DISTRIBUTION");
    };
    let r = results
        .iter()
        .find(|r| r.study.name == study)
        .ok_or_else(|| anyhow!("placeholder '{key}': no study '{study}' in this run"))?;
    r.series
        .iter()
        .find(|s| s.variant == variant && s.distribution == distribution)
        .ok_or_else(|| {
            anyhow!(
                "placeholder '{key}': study '{study}' has no series '{variant}' on '{distribution}'"
            )
        })
}

/// Fills the template.
pub fn render(
    template: &str,
    results: &[StudyResult],
    ctx: &RunContext,
    seconds: f64,
) -> Result<String> {
    let mut out = String::with_capacity(template.len() * 4);
    let mut rest = template;
    while let Some(start) = rest.find("{{") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let end = after.find("}}").ok_or_else(|| {
            let context: String = rest[start..].chars().take(40).collect();
            anyhow!("unclosed placeholder at '{context}'")
        })?;
        let token = after[..end].trim();
        let (name, key) = token.split_once(':').unwrap_or((token, ""));
        let text = match name {
            "run" => run_line(results, ctx, seconds),
            "summary" => summary(results),
            "headline" => headline(results),
            "ratios" => ratios(results),
            "studies" => studies(results),
            "order" => fmt_order(find(results, key)?.order(ErrorKind::Final)),
            "storder" => fmt_order(find(results, key)?.order(ErrorKind::SpaceTime)),
            "l1order" => fmt_order(find(results, key)?.order(ErrorKind::L1)),
            "eoc" => fmt_order(
                find(results, key)?
                    .eocs(ErrorKind::Final)
                    .last()
                    .copied()
                    .flatten(),
            ),
            "error" => {
                let s = find(results, key)?;
                format!("{:.2e}", s.levels.last().map_or(f64::NAN, |l| l.l2))
            }
            "ratio" => {
                let (series, base) = key.rsplit_once('/').ok_or_else(|| {
                    anyhow!("placeholder 'ratio:{key}' needs STUDY/VARIANT/DISTRIBUTION/BASE")
                })?;
                let a = find(results, series)?;
                let (study, rest) = series.split_once('/').unwrap_or((series, ""));
                let dist = rest.split_once('/').map_or("", |(_, d)| d);
                let b = find(results, &format!("{study}/{base}/{dist}"))?;
                format!("{:.2}", finest(a) / finest(b))
            }
            // A file of docs/ written by another task (`cargo xtask cylinder --doc`).
            "include" => {
                let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("../docs")
                    .join(key);
                std::fs::read_to_string(&path)
                    .with_context(|| {
                        format!("placeholder 'include:{key}': reading {}", path.display())
                    })?
                    .trim_end()
                    .to_owned()
            }
            other => bail!("unknown placeholder '{{{{{other}}}}}'"),
        };
        out.push_str(&text);
        rest = &after[end + 2..];
    }
    out.push_str(rest);
    Ok(out)
}

fn finest(s: &Series) -> f64 {
    s.levels.last().map_or(f64::NAN, |l| l.l2)
}

/// The distribution labels of all studies, in order of first appearance.
fn all_distributions(results: &[StudyResult]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in results {
        for d in &r.study.distributions {
            if !out.contains(&d.label) {
                out.push(d.label.clone());
            }
        }
    }
    out
}

fn headline(results: &[StudyResult]) -> String {
    let dists = all_distributions(results);
    let mut out = String::from("| study | first variant |");
    for d in &dists {
        let _ = write!(out, " {d} |");
    }
    out.push_str("\n|---|---|");
    out.push_str(&"---:|".repeat(dists.len()));
    out.push('\n');
    for r in results {
        let Some(first) = r.study.variants.first() else {
            continue;
        };
        let _ = write!(out, "| [{0}](#{0}) | {1} |", r.study.name, first.name);
        for d in &dists {
            match r
                .series
                .iter()
                .find(|s| s.variant == first.name && &s.distribution == d)
            {
                Some(s) => {
                    let _ = write!(
                        out,
                        " {} / {} |",
                        fmt_order(s.order(ErrorKind::Final)),
                        fmt_order(s.eocs(ErrorKind::Final).last().copied().flatten())
                    );
                }
                None => out.push_str(" |"),
            }
        }
        out.push('\n');
    }
    out
}

fn ratios(results: &[StudyResult]) -> String {
    let mut out = String::from(
        "| study | distribution | finest L2(T) error of the first variant | the other variants (error ratio to the first) |\n\
         |---|---|---:|---|\n",
    );
    for r in results {
        let Some(first) = r.study.variants.first() else {
            continue;
        };
        for d in &r.study.distributions {
            let base = r
                .series
                .iter()
                .find(|s| s.variant == first.name && s.distribution == d.label);
            let others: Vec<String> = r
                .series
                .iter()
                .filter(|s| s.distribution == d.label && s.variant != first.name)
                .map(|s| match base {
                    Some(b) => format!("{} {:.2}", s.variant, finest(s) / finest(b)),
                    None => format!("{} (error {:.2e})", s.variant, finest(s)),
                })
                .collect();
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} |",
                r.study.name,
                d.label,
                base.map_or_else(
                    || format!("({} does not run here)", first.name),
                    |b| format!("{:.3e} ({})", finest(b), first.name)
                ),
                others.join(", ")
            );
        }
    }
    out
}

fn run_line(results: &[StudyResult], ctx: &RunContext, seconds: f64) -> String {
    let runs: usize = results
        .iter()
        .map(|r| r.series.iter().map(|s| s.levels.len()).sum::<usize>())
        .sum();
    format!(
        "Generated by `cargo xtask convergence --doc` at revision `{}`{} on {}: {} studies, {runs} runs, \
         {} threads, {:.0} s in all (release build).{}",
        ctx.revision,
        if ctx.dirty == Some(true) {
            " (with uncommitted changes)"
        } else {
            ""
        },
        ctx.date,
        results.len(),
        ctx.threads,
        seconds,
        if ctx.others.is_empty() {
            String::new()
        } else {
            let list: Vec<String> = ctx
                .others
                .iter()
                .map(|(s, r)| format!("`{s}` at `{}`", &r[..r.len().min(7)]))
                .collect();
            format!(" Studies run at other revisions: {}.", list.join(", "))
        }
    )
}

fn summary(results: &[StudyResult]) -> String {
    let mut out = String::from(
        "| study | variant | distribution | per_side | order L2(T) | order space–time | last EOC |\n\
         |---|---|---|---|---:|---:|---:|\n",
    );
    for r in results {
        for s in &r.series {
            let levels = match (s.levels.first(), s.levels.last()) {
                (Some(a), Some(b)) => format!("{}–{}", a.per_side, b.per_side),
                _ => String::new(),
            };
            let _ = writeln!(
                out,
                "| [{0}](#{0}) | {1} | {2} | {levels} | {3} | {4} | {5} |",
                r.study.name,
                s.variant,
                s.distribution,
                fmt_order(s.order(ErrorKind::Final)),
                fmt_order(s.order(ErrorKind::SpaceTime)),
                fmt_order(s.eocs(ErrorKind::Final).last().copied().flatten()),
            );
        }
    }
    out
}

fn studies(results: &[StudyResult]) -> String {
    let mut out = String::new();
    for r in results {
        let n = &r.study.name;
        let _ = writeln!(out, "### {n}\n");
        let _ = writeln!(
            out,
            "{} Study file: [`xtask/studies/{n}.toml`](../xtask/studies/{n}.toml); {:.1} s.\n",
            r.study.description, r.seconds
        );
        let _ = writeln!(
            out,
            "![{n}: L2 error at the final time against h](convergence/{n}-l2.png)\n\n\
             The plot as [SVG](convergence/{n}-l2.svg); the space–time error is plotted in \
             `target/convergence/{n}/spacetime.svg` by a run.\n"
        );
        out.push_str(&md_fits(r));
        out.push_str("\n<details><summary>Errors per level</summary>\n");
        for s in &r.series {
            let _ = writeln!(out, "\n**{} — {}**\n", s.variant, s.distribution);
            out.push_str(&md_levels(s));
        }
        out.push_str("\n</details>\n\n");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convergence::{Level, study};

    #[test]
    fn placeholders() {
        let st = study::parse(study::tests::TINY, "tiny.toml").unwrap();
        let level = |n: usize, e: f64| Level {
            per_side: n,
            h: 1.0 / n as f64,
            particles: n,
            steps: n,
            l2: e,
            spacetime: e / 2.0,
            l1: e / 3.0,
            neighbors: 4.0,
            first_dt: 0.5 / n as f64,
            wall: 0.0,
            total: 0.0,
        };
        let r = StudyResult {
            study: st,
            quick: false,
            series: vec![Series {
                variant: "renormalized".into(),
                distribution: "lattice".into(),
                levels: vec![level(10, 0.1), level(20, 0.05), level(40, 0.025)],
                band: None,
            }],
            seconds: 1.0,
            dir: PathBuf::new(),
        };
        let ctx = RunContext {
            revision: "abc".into(),
            dirty: Some(false),
            date: "2000-01-01T00:00:00Z".into(),
            threads: 2,
            command: String::new(),
            others: Vec::new(),
        };
        let results = [r];
        let t = "p = {{order:tiny/renormalized/lattice}}, e = {{error:tiny/renormalized/lattice}}, {{run}}";
        let page = render("{{headline}}{{ratios}}{{summary}}", &results, &ctx, 0.0).unwrap();
        assert!(page.contains("| 1.00 / 1.00 |"), "{page}");
        assert!(
            render(
                "{{ratio:tiny/renormalized/lattice/plain}}",
                &results,
                &ctx,
                0.0
            )
            .is_err()
        );
        assert_eq!(
            render(
                "{{ratio:tiny/renormalized/lattice/renormalized}}",
                &results,
                &ctx,
                0.0
            )
            .unwrap(),
            "1.00"
        );
        let page = render(t, &results, &ctx, 3.0).unwrap();
        assert!(
            page.starts_with("p = 1.00, e = 2.50e-2, Generated"),
            "{page}"
        );
        assert!(page.contains("`abc`"), "{page}");
        assert!(render("{{order:tiny/plain/mapped}}", &results, &ctx, 0.0).is_err());
        assert!(render("{{colour}}", &results, &ctx, 0.0).is_err());
        assert!(render("{{order:tiny", &results, &ctx, 0.0).is_err());
        assert!(
            render(
                "x {{ééééééééééééééééééééééééééééééééééééééééé",
                &results,
                &ctx,
                0.0
            )
            .is_err()
        );
        let page = render("{{studies}}", &results, &ctx, 0.0).unwrap();
        assert!(
            page.contains("convergence/tiny-l2.png") && page.contains("| 40 |"),
            "{page}"
        );
    }
}
