//! Log–log plots of the error against h, one panel per distribution, with the reference slopes
//! h, h^{1/2} and h^{1/8} (Theorem 5.1). PNG (bitmap backend) and SVG; text is drawn with the
//! DejaVu Sans font shipped in `xtask/assets/`.

use super::StudyResult;
use super::study::ErrorKind;
use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
pub(crate) const FAMILY: &str = "sans-serif";

/// Line colours of the variants (colour-blind friendly, then a few more).
pub(crate) const COLORS: [RGBColor; 10] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(120, 60, 20),
    RGBColor(0, 0, 0),
    RGBColor(150, 150, 0),
    RGBColor(100, 100, 220),
];

/// The reference slopes: exponent, label, dash length and gap (pixels).
const REFERENCES: [(f64, &str, u32, u32); 3] = [
    (1.0, "h", 12, 6),
    (0.5, "h^1/2", 6, 5),
    (0.125, "h^1/8 (Theorem 5.1)", 2, 4),
];

pub(crate) fn font() -> Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(anyhow!(
            "the plot font xtask/assets/DejaVuSans.ttf cannot be read"
        ))
    }
}

fn plot_err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> anyhow::Error + '_ {
    move |e| anyhow!("drawing {}: {e:?}", path.display())
}

/// `1e-3`, `2e-3`, … for log axes.
pub(crate) fn sci(v: f64) -> String {
    if !(v > 0.0) {
        return format!("{v}");
    }
    let exp = v.log10().floor();
    let mant = v / 10f64.powf(exp);
    let m = (mant * 10.0).round() / 10.0;
    if (m - m.round()).abs() < 1e-9 {
        format!("{}e{}", m.round(), exp)
    } else {
        format!("{m}e{exp}")
    }
}

/// Tick marks of a log axis on `[lo, hi]`: the 1-2-5 values of each decade, or every integer
/// multiple of the powers of ten when that gives fewer than four.
pub(crate) fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Vec::new();
    }
    let ticks = |mantissas: &[f64]| -> Vec<f64> {
        let mut out = Vec::new();
        let mut k = lo.log10().floor() as i32;
        while 10f64.powi(k) <= hi {
            for m in mantissas {
                // Round to the printed value so that 3 × 10^-2 does not come out as 0.030000000000000002.
                let v: f64 = format!("{m}e{k}").parse().unwrap_or(m * 10f64.powi(k));
                if v >= lo && v <= hi {
                    out.push(v);
                }
            }
            k += 1;
        }
        out
    };
    let coarse = ticks(&[1.0, 2.0, 5.0]);
    if coarse.len() >= 4 {
        return coarse;
    }
    let fine = ticks(&[1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0]);
    if fine.len() > coarse.len() {
        fine
    } else {
        coarse
    }
}

/// Writes `<stem>.png` and `<stem>.svg`.
pub fn plot_study(r: &StudyResult, kind: ErrorKind, stem: &Path) -> Result<()> {
    font()?;
    let labels: Vec<&str> = r
        .study
        .distributions
        .iter()
        .map(|d| d.label.as_str())
        .filter(|l| r.series.iter().any(|s| s.distribution == *l))
        .collect();
    if labels.is_empty() {
        return Ok(());
    }
    let cols = labels.len().min(3);
    let rows = labels.len().div_ceil(cols);
    let size = (500 * cols as u32, 420 * rows as u32 + 50);
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw(&root, r, kind, &labels, rows, cols)
            .map_err(|e| anyhow!("drawing {}: {e:#}", png.display()))?;
        root.present().map_err(plot_err(&png))?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw(&root, r, kind, &labels, rows, cols)
            .map_err(|e| anyhow!("drawing {}: {e:#}", svg.display()))?;
        root.present().map_err(plot_err(&svg))?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    r: &StudyResult,
    kind: ErrorKind,
    labels: &[&str],
    rows: usize,
    cols: usize,
) -> Result<()> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    root.fill(&WHITE).map_err(e)?;
    let what = match kind {
        ErrorKind::Final => "L2 error at the final time",
        ErrorKind::SpaceTime => "space–time L2 error",
        ErrorKind::L1 => "L1 error at the final time",
    };
    let title = format!(
        "{}: {what} against h{}",
        r.study.name,
        if r.quick { " (quick levels)" } else { "" }
    );
    let (top, body) = root.split_vertically(50);
    top.titled(&title, (FAMILY, 24).into_font()).map_err(e)?;
    let panels = body.split_evenly((rows, cols));
    let variants: Vec<&str> = r.study.variants.iter().map(|v| v.name.as_str()).collect();
    for (panel, label) in panels.iter().zip(labels) {
        let series: Vec<_> = r
            .series
            .iter()
            .filter(|s| s.distribution == *label)
            .collect();
        let value = |l: &super::Level| match kind {
            ErrorKind::Final => l.l2,
            ErrorKind::SpaceTime => l.spacetime,
            ErrorKind::L1 => l.l1,
        };
        let points = |s: &super::Series| -> Vec<(f64, f64)> {
            s.levels
                .iter()
                .map(|l| (l.h, value(l)))
                .filter(|(h, e)| *h > 0.0 && *e > 0.0 && e.is_finite())
                .collect()
        };
        let all: Vec<(f64, f64)> = series.iter().flat_map(|s| points(s)).collect();
        if all.is_empty() {
            continue;
        }
        let hmin = all.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
        let hmax = all.iter().map(|p| p.0).fold(0.0, f64::max);
        // The reference lines go through the largest error at the coarsest spacing, raised a
        // little so that they sit just above the data.
        let anchor = 1.25
            * all
                .iter()
                .filter(|p| p.0 >= hmax * (1.0 - 1e-9))
                .map(|p| p.1)
                .fold(0.0, f64::max);
        let refs: Vec<Vec<(f64, f64)>> = REFERENCES
            .iter()
            .map(|(p, ..)| {
                [hmax, hmin]
                    .iter()
                    .map(|&h| (h, anchor * (h / hmax).powf(*p)))
                    .collect()
            })
            .collect();
        let ys = all
            .iter()
            .map(|p| p.1)
            .chain(refs.iter().flatten().map(|p| p.1));
        let (ymin, ymax) = ys.fold((f64::INFINITY, 0.0f64), |(a, b), y| (a.min(y), b.max(y)));
        let (hlo, hhi) = if hmax > hmin {
            (hmin / 1.15, hmax * 1.15)
        } else {
            (hmin / 2.0, hmax * 2.0)
        };
        let mut chart = ChartBuilder::on(panel)
            .caption(*label, (FAMILY, 20).into_font())
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(70)
            .build_cartesian_2d(
                (hlo..hhi).log_scale().with_key_points(log_ticks(hlo, hhi)),
                (ymin / 1.5..ymax * 1.5)
                    .log_scale()
                    .with_key_points(log_ticks(ymin / 1.5, ymax * 1.5)),
            )
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("h")
            .y_desc(what)
            .x_label_formatter(&|v| sci(*v))
            .y_label_formatter(&|v| sci(*v))
            .label_style((FAMILY, 13).into_font())
            .axis_desc_style((FAMILY, 15).into_font())
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()
            .map_err(e)?;
        for (&(_, name, dash, gap), pts) in REFERENCES.iter().zip(&refs) {
            let style = ShapeStyle {
                color: RGBColor(110, 110, 110).to_rgba(),
                filled: false,
                stroke_width: 1,
            };
            chart
                .draw_series(DashedLineSeries::new(pts.clone(), dash, gap, style))
                .map_err(e)?
                .label(name)
                .legend(move |(x, y)| {
                    plotters::element::DashedPathElement::new(
                        vec![(x, y), (x + 20, y)],
                        dash,
                        gap,
                        style,
                    )
                });
        }
        for s in &series {
            let k = variants.iter().position(|v| *v == s.variant).unwrap_or(0);
            let color = COLORS[k % COLORS.len()];
            // The first variant is drawn wider, so that a series equal to it stays visible.
            let width = if k == 0 { 5 } else { 2 };
            let pts = points(s);
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(width)))
                .map_err(e)?
                .label(s.variant.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(width))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(e)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font((FAMILY, 13).into_font())
            .draw()
            .map_err(e)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::sci;

    #[test]
    fn tick_labels() {
        assert_eq!(sci(0.001), "1e-3");
        assert_eq!(sci(0.02), "2e-2");
        assert_eq!(sci(0.25), "2.5e-1");
        assert_eq!(sci(1.0), "1e0");
    }

    #[test]
    fn ticks() {
        use super::log_ticks;
        assert_eq!(log_ticks(0.0009, 0.03), [0.001, 0.002, 0.005, 0.01, 0.02]);
        assert_eq!(log_ticks(0.11, 0.7), [0.15, 0.2, 0.3, 0.4, 0.5, 0.6]);
        assert!(log_ticks(0.0, 1.0).is_empty());
    }
}
