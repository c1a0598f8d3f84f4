//! The figures: `D0/D`, `T0/T` and `R0/R` against `m0/m` (log axes), DSMC and MD points with
//! one-standard-error bars beside the theory lines, one colour per size ratio (SVG).

use crate::{PointResult, SIZES, TheoryLine, fmt_g};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::error::Error;
use std::path::Path;

const COLORS: [RGBColor; 3] = [
    RGBColor(30, 70, 200),
    RGBColor(200, 30, 30),
    RGBColor(20, 130, 40),
];
const MD_COLOR: RGBColor = RGBColor(0, 0, 0);

fn color_of(size_ratio: f64) -> RGBColor {
    SIZES
        .iter()
        .position(|&s| (s - size_ratio).abs() < 1e-9)
        .map_or(MD_COLOR, |i| COLORS[i])
}

/// A theory line: (m0/m, value) pieces, broken where the theory is undefined or near critical.
struct Line {
    name: String,
    pieces: Vec<Vec<(f64, f64)>>,
    color: RGBColor,
    dashed: bool,
}

/// Points with error bars.
struct Marks {
    name: String,
    points: Vec<(f64, f64, f64)>,
    color: RGBColor,
    triangle: bool,
    /// Drawn hollow: points not graded (near critical or not steady).
    hollow: bool,
}

fn line(l: &TheoryLine, key: &str, name: &str, dashed: bool) -> Line {
    let mut pieces: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for (m, b) in &l.points {
        match b[key].as_f64().filter(|y| y.is_finite() && *y > 0.0) {
            Some(y) => pieces.last_mut().into_iter().for_each(|p| p.push((*m, y))),
            None => pieces.push(Vec::new()),
        }
    }
    pieces.retain(|p| p.len() > 1);
    Line {
        name: format!("{name}, σ0/σ = {}", fmt_g(l.size_ratio)),
        pieces,
        color: color_of(l.size_ratio),
        dashed,
    }
}

fn marks(
    points: &[&PointResult],
    size: Option<f64>,
    key: &str,
    name: &str,
    tri: bool,
    hollow: bool,
) -> Marks {
    let pts = points
        .iter()
        .filter(|p| size.is_none_or(|s| (p.size_ratio - s).abs() < 1e-9))
        .filter(|p| (p.near_critical() || p.not_reached().is_some()) == hollow)
        .filter_map(|p| {
            let (v, e) = p.measured(key)?;
            (v > 0.0).then_some((p.mass_ratio, v, e))
        })
        .collect();
    Marks {
        name: match size {
            Some(s) => format!("{name}, σ0/σ = {}", fmt_g(s)),
            None => name.into(),
        },
        points: pts,
        color: size.map_or(MD_COLOR, color_of),
        triangle: tri,
        hollow,
    }
}

fn draw(
    area: &DrawingArea<SVGBackend, Shift>,
    title: &str,
    y_label: &str,
    lines: &[Line],
    marks: &[Marks],
) -> Result<(), Box<dyn Error>> {
    let ys = lines
        .iter()
        .flat_map(|l| l.pieces.iter().flatten().map(|p| (p.1, p.1)))
        .chain(marks.iter().flat_map(|m| {
            m.points
                .iter()
                .map(|p| ((p.1 - p.2).max(p.1 * 0.5), p.1 + p.2))
        }));
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (a, b)| {
        (lo.min(a), hi.max(b))
    });
    let (lo, hi) = if lo.is_finite() && lo > 0.0 {
        (lo / 1.15, hi * 1.15)
    } else {
        (0.1, 10.0)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((0.007f64..140.0).log_scale(), (lo..hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("m0/m")
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .draw()?;
    for l in lines.iter().filter(|l| !l.pieces.is_empty()) {
        let style = l.color.stroke_width(2);
        let mut series = None;
        for p in &l.pieces {
            series = Some(if l.dashed {
                chart.draw_series(DashedLineSeries::new(p.clone(), 8, 5, style))?
            } else {
                chart.draw_series(LineSeries::new(p.clone(), style))?
            });
        }
        let (Some(series), c, d) = (series, l.color, l.dashed) else {
            continue;
        };
        series.label(l.name.as_str()).legend(move |(x, y)| {
            let style = c.stroke_width(2);
            if d {
                DashedPathElement::new(vec![(x, y), (x + 24, y)], 6, 4, style).into_dyn()
            } else {
                PathElement::new(vec![(x, y), (x + 24, y)], style).into_dyn()
            }
        });
    }
    for m in marks.iter().filter(|m| !m.points.is_empty()) {
        let c = m.color;
        chart.draw_series(m.points.iter().flat_map(|&(x, y, e)| {
            let (a, b) = (x / 1.06, x * 1.06);
            let (y0, y1) = ((y - e).max(y * 0.5), y + e);
            [
                PathElement::new(vec![(x, y0), (x, y1)], c.stroke_width(1)),
                PathElement::new(vec![(a, y0), (b, y0)], c.stroke_width(1)),
                PathElement::new(vec![(a, y1), (b, y1)], c.stroke_width(1)),
            ]
        }))?;
        let (tri, hollow) = (m.triangle, m.hollow);
        let marker = move |p: (f64, f64)| -> DynElement<'static, SVGBackend, (f64, f64)> {
            if tri {
                TriangleMarker::new(p, 7, c.stroke_width(2)).into_dyn()
            } else if hollow {
                Circle::new(p, 5, c.stroke_width(2)).into_dyn()
            } else {
                Circle::new(p, 4, c.filled()).into_dyn()
            }
        };
        chart
            .draw_series(m.points.iter().map(|&(x, y, _)| marker((x, y))))?
            .label(m.name.as_str())
            .legend(move |(x, y)| {
                if tri {
                    TriangleMarker::new((x + 12, y), 6, c.stroke_width(2)).into_dyn()
                } else if hollow {
                    Circle::new((x + 12, y), 5, c.stroke_width(2)).into_dyn()
                } else {
                    Circle::new((x + 12, y), 4, c.filled()).into_dyn()
                }
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()?;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
/// One panel: DSMC marks per size ratio, MD triangles, and the two theory lines per size.
fn panel(
    area: &DrawingArea<SVGBackend, Shift>,
    title: &str,
    y_label: &str,
    key: &str,
    (maxwell, maxwell_name): (&str, &str),
    galerkin: Option<&str>,
    fig: &[&PointResult],
    md: &[&PointResult],
    lines: &[TheoryLine],
) -> Result<(), Box<dyn Error>> {
    let mut ls = Vec::new();
    for l in lines {
        ls.push(line(l, maxwell, maxwell_name, true));
        if let Some(g) = galerkin {
            ls.push(line(l, g, "Galerkin", false));
        }
    }
    let mut ms: Vec<Marks> = SIZES
        .iter()
        .flat_map(|&s| {
            [
                marks(fig, Some(s), key, "DSMC", false, false),
                marks(
                    fig,
                    Some(s),
                    key,
                    "DSMC, not graded (near critical or not steady)",
                    false,
                    true,
                ),
            ]
        })
        .collect();
    ms.push(marks(md, None, key, "MD, x0 = 1 %, σ0/σ = 1", true, false));
    draw(area, title, y_label, &ls, &ms)
}

pub(crate) fn draw_d0(
    path: &Path,
    fig: &[&PointResult],
    md: &[&PointResult],
    lines: &[TheoryLine],
) -> Result<(), Box<dyn Error>> {
    let root = SVGBackend::new(path, (900, 650)).into_drawing_area();
    root.fill(&WHITE)?;
    panel(
        &root,
        "Intruder D0/D, HCS, ε = β = 0.9, q = 0.4 (ε0 = ε, β0 = β, q0 = q)",
        "D0/D",
        "D0_over_D",
        ("D0_over_D_sonine", "first Sonine"),
        Some("D0_over_D_galerkin"),
        fig,
        md,
        lines,
    )?;
    root.present()?;
    Ok(())
}

pub(crate) fn draw_temperatures(
    path: &Path,
    fig: &[&PointResult],
    md: &[&PointResult],
    lines: &[TheoryLine],
) -> Result<(), Box<dyn Error>> {
    let root = SVGBackend::new(path, (900, 1200)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(600);
    panel(
        &top,
        "Intruder T0/T, HCS, ε = β = 0.9, q = 0.4",
        "T0/T",
        "T0_over_T",
        ("T0_over_T_maxwell", "Maxwellian"),
        None,
        fig,
        md,
        lines,
    )?;
    panel(
        &bottom,
        "Intruder R0/R, HCS, ε = β = 0.9, q = 0.4",
        "R0/R",
        "R0_over_R",
        ("R0_over_R_maxwell", "Maxwellian"),
        None,
        fig,
        md,
        lines,
    )?;
    root.present()?;
    Ok(())
}
