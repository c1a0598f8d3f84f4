//! The paper's figure by DSMC and MD: runs the `configs/paper-figure-*.json` sweeps, draws D/D_E and the coefficients against eps and beta beside the theory, and writes `checks.md`.
//!
//! `cargo run --release --example paper_figure -- [--quick] [--no-md] [--force] [--out DIR] [--threads T]`
//!
//! Output (default `validation/figure/`): `d_vs_eps.svg`, `d_vs_beta.svg`,
//! `coefficients_vs_eps.svg`, `coefficients_vs_beta.svg`, `data_eps.csv`, `data_beta.csv`
//! (the sweep summaries of DSMC and MD, one row per point), `theory_eps.csv`,
//! `theory_beta.csv` (the theory lines), `checks.md`, and the point results under `runs/`
//! (reused on the next run: only missing points are run again, unless `--force`).
//! `--quick` runs small versions of the same sweeps into a temporary directory (a smoke test
//! of the whole pipeline, not physics).

use clap::Parser;
use dsmc::sweep::{self, Options};
use dsmc::theory::{self, TheoryMode};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use serde_json::{Value, json};
use std::error::Error;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(
    about = "The paper's figure (D/D_E against eps and beta) by DSMC and MD, with the theory and a table of checks"
)]
struct Args {
    /// Small runs into a temporary directory: checks the pipeline, not the physics.
    #[arg(long)]
    quick: bool,
    /// DSMC only (the MD points take most of the time).
    #[arg(long)]
    no_md: bool,
    /// Rerun points whose results exist.
    #[arg(long)]
    force: bool,
    /// Output directory (default validation/figure, or a temporary directory with --quick).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

/// One panel of the figure: the swept variable and its sweeps.
struct Panel {
    /// `eps` or `beta`.
    var: &'static str,
    /// Axis label as in the paper.
    label: &'static str,
    /// The variable held fixed and its value.
    fixed: (&'static str, f64),
    dsmc: &'static str,
    md: &'static str,
    /// Range of the theory lines.
    line: (f64, f64),
}

const PANELS: [Panel; 2] = [
    Panel {
        var: "eps",
        label: "ε",
        fixed: ("beta", 0.9),
        dsmc: "paper-figure-eps",
        md: "paper-figure-eps-md",
        line: (0.1, 1.0),
    },
    Panel {
        var: "beta",
        label: "β",
        fixed: ("eps", 0.9),
        dsmc: "paper-figure-beta",
        md: "paper-figure-beta-md",
        line: (-0.9, 1.0),
    },
];

const Q: f64 = 0.4;

/// The summary of one sweep, with what happened.
struct SweepData {
    rows: Vec<Value>,
    ran: usize,
    skipped: usize,
    note: Option<String>,
}

fn num(row: &Value, key: &str) -> Option<f64> {
    row[key].as_f64().filter(|x| x.is_finite())
}

/// A measured value with its error, from a summary row (complete points only).
fn measured(row: &Value, q: &str) -> Option<(f64, f64)> {
    if row["complete"] != json!(true) {
        return None;
    }
    Some((
        num(row, &format!("{q}_mean"))?,
        num(row, &format!("{q}_stderr"))?,
    ))
}

/// The scene text of a sweep, made small for `--quick` (fewer particles and collisions; the MD
/// box shrinks with the particle number so that the density stays the paper's).
fn scene_text(name: &str, quick: bool) -> Result<String, Box<dyn Error>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    if !quick {
        return Ok(text);
    }
    let mut v: Value = serde_json::from_str(&text)?;
    let md = v["method"] == "md";
    let m = v.as_object_mut().ok_or("scene is not an object")?;
    let transient = m.get("transient").and_then(Value::as_f64).unwrap_or(30.0);
    if md {
        m.insert("particles".into(), json!(1000));
        m.insert("md".into(), json!({ "box_len": 66.0 }));
        m.insert("transient".into(), json!(transient.min(20.0)));
        m.insert("collisions_per_particle".into(), json!(20));
        m.insert("batch".into(), json!(5));
    } else {
        m.insert("particles".into(), json!(10000));
        m.insert("transient".into(), json!(transient.min(100.0)));
        m.insert("collisions_per_particle".into(), json!(30));
    }
    Ok(serde_json::to_string(&v)?)
}

/// Runs one sweep through the sweep machinery into `out/runs/<name>`.
fn run_sweep(
    name: &str,
    args: &Args,
    out: &Path,
    stop: &Arc<AtomicBool>,
) -> Result<SweepData, Box<dyn Error>> {
    let plan = sweep::plan(&scene_text(name, args.quick)?).map_err(|e| format!("{name}: {e}"))?;
    eprintln!("paper_figure: sweep {name}: {} points", plan.points.len());
    let opt = Options {
        out_dir: out.join("runs").join(name),
        shard: None,
        force: args.force,
        quiet: false,
        threads: args.threads,
        command: std::env::args().collect(),
        config: format!("configs/{name}.json"),
    };
    let o = sweep::execute(&plan, &opt, stop).map_err(|e| format!("{name}: {e}"))?;
    let rows = o.summary["rows"].as_array().cloned().unwrap_or_default();
    let note = (!o.incomplete.is_empty()).then(|| {
        format!(
            "{name}: incomplete points (not plotted): {}",
            o.incomplete.join(", ")
        )
    });
    Ok(SweepData {
        rows,
        ran: o.ran,
        skipped: o.skipped,
        note,
    })
}

/// The theory lines of a panel on a fine grid (Sonine-theory coefficients, no measurement).
struct TheoryPoint {
    x: f64,
    block: Value,
}

fn theory_line(p: &Panel) -> Vec<TheoryPoint> {
    let n = 96;
    (0..n)
        .map(|i| {
            let x = p.line.0 + (p.line.1 - p.line.0) * i as f64 / (n - 1) as f64;
            let (eps, beta) = if p.var == "eps" {
                (x, p.fixed.1)
            } else {
                (p.fixed.1, x)
            };
            TheoryPoint {
                x,
                block: theory::block(TheoryMode::Hcs, eps, beta, Q, None),
            }
        })
        .collect()
}

fn theory_value(b: &Value, key: &str) -> Option<f64> {
    key.split('.')
        .fold(b, |v, k| &v[k])
        .as_f64()
        .filter(|x| x.is_finite())
}

// ---------------------------------------------------------------------------------------------
// Drawing

#[derive(Clone, Copy)]
enum Stroke {
    Solid,
    Dashed,
    DashDot,
}

/// A theory curve: its pieces are drawn apart (the theory is undefined in the gaps).
struct Line {
    name: String,
    pieces: Vec<Vec<(f64, f64)>>,
    color: RGBColor,
    stroke: Stroke,
}

/// Measured points with one-standard-error bars.
struct Marks {
    name: String,
    points: Vec<(f64, f64, f64)>,
    color: RGBColor,
    triangle: bool,
}

/// The y range that shows every point and error bar, padded by 8 %.
fn y_range(lines: &[Line], marks: &[Marks]) -> (f64, f64) {
    let ys = lines
        .iter()
        .flat_map(|l| l.pieces.iter().flatten().map(|p| (p.1, p.1)));
    let ys = ys.chain(
        marks
            .iter()
            .flat_map(|m| m.points.iter().map(|p| (p.1 - p.2, p.1 + p.2))),
    );
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (a, b)| {
        (lo.min(a), hi.max(b))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo - pad, hi + pad)
}

fn draw_chart(
    area: &DrawingArea<SVGBackend, Shift>,
    title: &str,
    x: (&str, f64, f64),
    y_label: &str,
    lines: &[Line],
    marks: &[Marks],
) -> Result<(), Box<dyn Error>> {
    let (y0, y1) = y_range(lines, marks);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x.1..x.2, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(x.0)
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .draw()?;
    for l in lines.iter().filter(|l| !l.pieces.is_empty()) {
        let style = l.color.stroke_width(2);
        let mut series = None;
        for piece in &l.pieces {
            let points = piece.clone();
            series = Some(match l.stroke {
                Stroke::Solid => chart.draw_series(LineSeries::new(points, style))?,
                Stroke::Dashed => chart.draw_series(DashedLineSeries::new(points, 9, 6, style))?,
                Stroke::DashDot => chart.draw_series(DashedLineSeries::new(points, 3, 4, style))?,
            });
        }
        let Some(series) = series else { continue };
        let (c, s) = (l.color, l.stroke);
        series.label(l.name.as_str()).legend(move |(x, y)| {
            let style = c.stroke_width(2);
            match s {
                Stroke::Solid => PathElement::new(vec![(x, y), (x + 24, y)], style).into_dyn(),
                Stroke::Dashed => {
                    DashedPathElement::new(vec![(x, y), (x + 24, y)], 6, 4, style).into_dyn()
                }
                Stroke::DashDot => {
                    DashedPathElement::new(vec![(x, y), (x + 24, y)], 2, 3, style).into_dyn()
                }
            }
        });
    }
    for m in marks {
        let c = m.color;
        // error bars drawn as paths (plotters' ErrorBar needs a feature this crate does not enable)
        let cap = (x.2 - x.1) * 0.006;
        chart.draw_series(m.points.iter().flat_map(|&(x, y, e)| {
            [
                PathElement::new(vec![(x, y - e), (x, y + e)], c.stroke_width(1)),
                PathElement::new(vec![(x - cap, y - e), (x + cap, y - e)], c.stroke_width(1)),
                PathElement::new(vec![(x - cap, y + e), (x + cap, y + e)], c.stroke_width(1)),
            ]
        }))?;
        let tri = m.triangle;
        let marker = move |p: (f64, f64)| -> DynElement<'static, SVGBackend, (f64, f64)> {
            if tri {
                TriangleMarker::new(p, 6, c.filled()).into_dyn()
            } else {
                Circle::new(p, 4, c.filled()).into_dyn()
            }
        };
        chart
            .draw_series(m.points.iter().map(|&(x, y, _)| marker((x, y))))?
            .label(m.name.as_str())
            .legend(move |(x, y)| {
                if tri {
                    TriangleMarker::new((x + 12, y), 6, c.filled()).into_dyn()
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
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
}

const DSMC_COLOR: RGBColor = RGBColor(200, 30, 30);
const MD_COLOR: RGBColor = RGBColor(20, 110, 40);
const SONINE_COLOR: RGBColor = RGBColor(0, 0, 0);
const MAXWELL_COLOR: RGBColor = RGBColor(30, 70, 200);
const GALERKIN_COLOR: RGBColor = RGBColor(150, 60, 170);

/// Measured points of a sweep; `log` plots log10 (with the error carried over to it).
fn marks_of(
    name: &str,
    rows: &[Value],
    var: &str,
    q: &str,
    color: RGBColor,
    triangle: bool,
    log: bool,
) -> Marks {
    let points = rows
        .iter()
        .filter_map(|r| Some((num(r, var)?, measured(r, q)?)))
        .filter(|(_, (m, _))| !log || *m > 0.0)
        .map(|(x, (m, e))| {
            if log {
                (x, m.log10(), e / (m * std::f64::consts::LN_10))
            } else {
                (x, m, e)
            }
        })
        .collect();
    Marks {
        name: name.into(),
        points,
        color,
        triangle,
    }
}

/// A theory line on the grid, broken where the theory is not defined; `log` plots log10.
fn line_of(
    name: &str,
    grid: &[TheoryPoint],
    key: &str,
    color: RGBColor,
    stroke: Stroke,
    log: bool,
) -> Line {
    let mut pieces: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for t in grid {
        match theory_value(&t.block, key).filter(|y| !log || *y > 0.0) {
            Some(y) => pieces
                .last_mut()
                .into_iter()
                .for_each(|p| p.push((t.x, if log { y.log10() } else { y }))),
            None => pieces.push(Vec::new()),
        }
    }
    pieces.retain(|p| p.len() > 1);
    Line {
        name: name.into(),
        pieces,
        color,
        stroke,
    }
}

/// Panel of D/D_E: DSMC and MD points, eq:D_rough with the measured coefficients through the
/// DSMC points, and on the fine grid the Maxwell approximation, eq:D_rough with the Sonine-theory
/// coefficients and the Galerkin solution.
fn draw_d(
    path: &Path,
    p: &Panel,
    dsmc: &[Value],
    md: &[Value],
    grid: &[TheoryPoint],
) -> Result<(), Box<dyn Error>> {
    let root = SVGBackend::new(path, (900, 640)).into_drawing_area();
    root.fill(&WHITE)?;
    let through: Vec<(f64, f64)> = dsmc
        .iter()
        .filter_map(|r| Some((num(r, p.var)?, num(r, "D_over_DE_sonine")?)))
        .collect();
    let lines = vec![
        Line {
            name: "eq:D_rough, measured coefficients".into(),
            pieces: vec![through],
            color: SONINE_COLOR,
            stroke: Stroke::Solid,
        },
        line_of(
            "eq:D_rough, Sonine-theory coefficients",
            grid,
            "D_over_DE_sonine",
            RGBColor(120, 120, 120),
            Stroke::DashDot,
            false,
        ),
        line_of(
            "eq:D_roughMax (Maxwell)",
            grid,
            "D_over_DE_maxwell",
            MAXWELL_COLOR,
            Stroke::Dashed,
            false,
        ),
        line_of(
            "Galerkin (dsmc theory)",
            grid,
            "D_over_DE_galerkin",
            GALERKIN_COLOR,
            Stroke::Solid,
            false,
        ),
    ];
    let mut marks = vec![marks_of(
        "DSMC",
        dsmc,
        p.var,
        "D_over_DE",
        DSMC_COLOR,
        false,
        false,
    )];
    if !md.is_empty() {
        marks.push(marks_of(
            "MD (8000 spheres)",
            md,
            p.var,
            "D_over_DE",
            MD_COLOR,
            true,
            false,
        ));
    }
    let title = format!(
        "D/D_E against {} at {} = {}, q = {Q} (HCS)",
        p.label,
        if p.fixed.0 == "eps" { "ε" } else { "β" },
        p.fixed.1
    );
    let x = (p.label, p.line.0 - 0.05, p.line.1 + 0.05);
    draw_chart(&root, &title, x, "D/D_E", &lines, &marks)?;
    root.present()?;
    Ok(())
}

/// Panels of r, a20, a02, a11, bbar and zeta* with the Sonine theory (and the Maxwell r, zeta*).
fn draw_coefficients(
    path: &Path,
    p: &Panel,
    dsmc: &[Value],
    md: &[Value],
    grid: &[TheoryPoint],
) -> Result<(), Box<dyn Error>> {
    let root = SVGBackend::new(path, (1500, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((2, 3));
    // r spans two decades near beta = -1: log10 r there
    let log_r = p.var == "beta";
    let r_label = if log_r { "log10 r" } else { "r = R/T" };
    let panels = [
        ("r", r_label),
        ("a20", "a20"),
        ("a02", "a02"),
        ("a11", "a11"),
        ("bbar", "bbar"),
        ("zeta_star", "ζ*"),
    ];
    for (area, (q, label)) in areas.iter().zip(panels) {
        let log = q == "r" && log_r;
        let mut lines = Vec::new();
        let sonine_key = if q == "zeta_star" {
            "zeta_star_sonine".to_string()
        } else {
            format!("sonine.{q}")
        };
        lines.push(line_of(
            "Sonine theory",
            grid,
            &sonine_key,
            SONINE_COLOR,
            Stroke::Solid,
            log,
        ));
        if q == "r" || q == "zeta_star" {
            let key = if q == "r" {
                "r_maxwell"
            } else {
                "zeta_star_maxwell"
            };
            lines.push(line_of(
                "Maxwell",
                grid,
                key,
                MAXWELL_COLOR,
                Stroke::Dashed,
                log,
            ));
        }
        let mut marks = vec![marks_of("DSMC", dsmc, p.var, q, DSMC_COLOR, false, log)];
        if !md.is_empty() {
            marks.push(marks_of("MD", md, p.var, q, MD_COLOR, true, log));
        }
        let title = format!("{label} against {}", p.label);
        draw_chart(
            area,
            &title,
            (p.label, p.line.0 - 0.05, p.line.1 + 0.05),
            label,
            &lines,
            &marks,
        )?;
    }
    root.present()?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Checks

/// One comparison of a measured value (or of our theory) with a reference.
struct Check {
    quantity: String,
    scene: String,
    value: f64,
    /// Standard error (0 for a theory value).
    stderr: f64,
    reference: f64,
    source: String,
    allowance: f64,
    /// `None`: graded; `Some(why)`: shown but not graded.
    ungraded: Option<String>,
}

impl Check {
    fn dev(&self) -> f64 {
        self.value - self.reference
    }
    fn passes(&self) -> bool {
        self.dev().abs() <= 3.0 * self.stderr + self.allowance
    }
}

fn fmt_err(x: f64, e: f64) -> String {
    if e > 0.0 {
        format!("{x:.5} ± {e:.5}")
    } else {
        format!("{x:.5}")
    }
}

/// The linearised Sonine theory drops products of cumulants: graded only where its largest
/// predicted cumulant is at most 0.1 (pitfall 6 of PHYSICS.md).
fn sonine_validity(row: &Value) -> Option<String> {
    let big = ["sonine_a20", "sonine_a02", "sonine_a11", "sonine_bbar"]
        .iter()
        .filter_map(|k| num(row, k))
        .fold(0.0f64, |m, x| m.max(x.abs()));
    if num(row, "sonine_r").is_none() {
        return Some("Sonine theory not defined here".into());
    }
    (big > 0.1).then(|| format!("linear theory outside its range (a cumulant of {big:.2} > 0.1)"))
}

fn point_checks(rows: &[Value], method: &str, out: &mut Vec<Check>) {
    for r in rows {
        let scene = format!("{method} {}", r["point"].as_str().unwrap_or("?"));
        let mut add = |quantity: &str,
                       m: Option<(f64, f64)>,
                       reference: Option<f64>,
                       source: &str,
                       allowance: f64,
                       ungraded: Option<String>| {
            if let (Some((v, e)), Some(reference)) = (m, reference) {
                out.push(Check {
                    quantity: quantity.into(),
                    scene: scene.clone(),
                    value: v,
                    stderr: e,
                    reference,
                    source: source.into(),
                    allowance,
                    ungraded,
                });
            }
        };
        let d = measured(r, "D_over_DE");
        let by_basis = |k: &str| num(r, k);
        // Galerkin allowances: its own truncation (the change of the last basis function is not
        // in the summary, so the first-order size of what it leaves out is used instead: the
        // cumulant correction of eq:D_rough, |D_sonine(measured) - D_maxwell|) plus 0.3 %.
        let gal = by_basis("D_over_DE_galerkin");
        let cumulant_effect = match (num(r, "D_over_DE_sonine"), num(r, "D_over_DE_maxwell")) {
            (Some(a), Some(b)) => (a - b).abs(),
            _ => 0.0,
        };
        add(
            "D/D_E",
            d,
            gal,
            "Galerkin, Maxwellian gas at r_maxwell (dsmc theory)",
            cumulant_effect + 0.003 * gal.unwrap_or(0.0),
            None,
        );
        let gal_s = by_basis("D_over_DE_galerkin_sonine");
        let coeff_err = match (
            num(r, "D_over_DE_sonine"),
            num(r, "D_over_DE_sonine_theory"),
        ) {
            (Some(a), Some(b)) => (a - b).abs(),
            _ => 0.0,
        };
        add(
            "D/D_E",
            d,
            gal_s,
            "Galerkin, gas with the Sonine-theory cumulants (dsmc theory)",
            coeff_err + 0.003 * gal_s.unwrap_or(0.0),
            sonine_validity(r),
        );
        let ds = num(r, "D_over_DE_sonine");
        add(
            "D/D_E",
            d,
            ds,
            "eq:D_rough with the measured coefficients (paper)",
            0.05 * ds.unwrap_or(0.0),
            None,
        );
        let dm = num(r, "D_over_DE_maxwell");
        add(
            "D/D_E",
            d,
            dm,
            "eq:D_roughMax (paper, Maxwell)",
            0.05 * dm.unwrap_or(0.0),
            None,
        );
        let validity = sonine_validity(r);
        let rs = num(r, "sonine_r");
        add(
            "r",
            measured(r, "r"),
            rs,
            "linearised Sonine theory (dsmc theory)",
            0.02 * rs.unwrap_or(0.0),
            validity.clone(),
        );
        let rm = num(r, "r_maxwell");
        add(
            "r",
            measured(r, "r"),
            rm,
            "eq:r_steady (paper, Maxwell)",
            0.05 * rm.unwrap_or(0.0),
            None,
        );
        for q in ["a20", "a02", "a11", "bbar"] {
            let t = num(r, &format!("sonine_{q}"));
            add(
                q,
                measured(r, q),
                t,
                "linearised Sonine theory (dsmc theory)",
                0.002 + 0.15 * t.unwrap_or(0.0).abs(),
                validity.clone(),
            );
        }
        let z = num(r, "zeta_star_sonine");
        add(
            "zeta*",
            measured(r, "zeta_star"),
            z,
            "eq:psi_tr with the measured coefficients (paper)",
            0.02 * z.unwrap_or(0.0).abs(),
            None,
        );
    }
}

/// MD against DSMC at the points both ran: combined standard errors, and an allowance for what
/// separates the MD of a finite-density gas from the Boltzmann equation (2 % of D/D_E and r,
/// 0.003 for the cumulants).
fn md_checks(dsmc: &[Value], md: &[Value], var: &str, out: &mut Vec<Check>) {
    for m in md {
        let Some(x) = num(m, var) else { continue };
        let Some(d) = dsmc
            .iter()
            .find(|d| num(d, var).is_some_and(|y| (y - x).abs() < 1e-9))
        else {
            continue;
        };
        for (q, rel, abs) in [
            ("D_over_DE", 0.02, 0.0),
            ("r", 0.02, 0.0),
            ("a20", 0.0, 0.003),
            ("a11", 0.0, 0.003),
            ("bbar", 0.0, 0.003),
        ] {
            let (Some((mv, me)), Some((dv, de))) = (measured(m, q), measured(d, q)) else {
                continue;
            };
            out.push(Check {
                quantity: q.replace("D_over_DE", "D/D_E"),
                scene: format!("md {}", m["point"].as_str().unwrap_or("?")),
                value: mv,
                stderr: (me * me + de * de).sqrt(),
                reference: dv,
                source: "DSMC at the same point (error combined)".into(),
                allowance: rel * dv.abs() + abs,
                ungraded: None,
            });
        }
    }
}

/// The literature values of PHYSICS.md at eps = 0.9, beta = 0.5, q = 0.4 (HCS): an independent
/// linearised Sonine derivation and an independent DSMC. The DSMC beta sweep contains the point.
fn literature_checks(beta_rows: &[Value], out: &mut Vec<Check>) {
    let Some(r) = beta_rows
        .iter()
        .find(|r| num(r, "beta").is_some_and(|b| (b - 0.5).abs() < 1e-9))
    else {
        return;
    };
    let scene = format!("dsmc {}", r["point"].as_str().unwrap_or("?"));
    let derivation = [
        ("r", 0.8526),
        ("a20", -0.0060),
        ("a02", 0.0825),
        ("a11", 0.0323),
        ("bbar", -0.0200 * 2.0 / 3.0),
    ];
    let independent_dsmc = [
        ("r", 0.852),
        ("a20", -0.008),
        ("a02", 0.083),
        ("a11", 0.032),
        ("bbar", -0.019 * 2.0 / 3.0),
    ];
    for (q, v) in derivation {
        // our theory engine against the independent derivation: 2 % (0.002 for cumulants), as PHYSICS.md asks
        if let Some(t) = num(r, &format!("sonine_{q}")) {
            let allowance = if q == "r" { 0.02 * v } else { 0.002 };
            out.push(Check {
                quantity: format!("{q} (theory)"),
                scene: "theory eps=0.9_beta=0.5".into(),
                value: t,
                stderr: 0.0,
                reference: v,
                source: "independent linearised Sonine derivation (PHYSICS.md)".into(),
                allowance,
                ungraded: None,
            });
        }
        if let Some((m, e)) = measured(r, q) {
            let allowance = if q == "r" {
                0.02 * v
            } else {
                0.002 + 0.15 * v.abs()
            };
            out.push(Check {
                quantity: q.into(),
                scene: scene.clone(),
                value: m,
                stderr: e,
                reference: v,
                source: "independent linearised Sonine derivation (PHYSICS.md)".into(),
                allowance,
                ungraded: None,
            });
        }
    }
    for (q, v) in independent_dsmc {
        if let Some((m, e)) = measured(r, q) {
            // the independent DSMC is quoted to its last digit, without an error: half a unit of
            // it plus an assumed error of the same size
            let allowance = if q == "r" {
                0.001
            } else {
                0.001 + if q == "bbar" { 0.0007 } else { 0.0 }
            };
            out.push(Check {
                quantity: q.into(),
                scene: scene.clone(),
                value: m,
                stderr: e,
                reference: v,
                source: "independent DSMC (PHYSICS.md, no error quoted)".into(),
                allowance,
                ungraded: None,
            });
        }
    }
}

fn checks_table(checks: &[Check]) -> String {
    let mut s = String::from(
        "| quantity | scene | measured | reference | source | dev / stderr | allowance | result |\n|---|---|---|---|---|---|---|---|\n",
    );
    for c in checks {
        let dev = if c.stderr > 0.0 {
            format!("{:+.2}", c.dev() / c.stderr)
        } else {
            format!("{:+.5} (abs)", c.dev())
        };
        let result = match &c.ungraded {
            Some(why) => format!("not graded: {why}"),
            None if c.passes() => "pass".into(),
            None => "**fail**".into(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.5} | {} | {dev} | {:.5} | {result} |",
            c.quantity,
            c.scene,
            fmt_err(c.value, c.stderr),
            c.reference,
            c.source,
            c.allowance
        );
    }
    s
}

/// Values of one quantity along a panel's sweep, sorted by x: (x, mean, stderr).
fn along(rows: &[Value], var: &str, q: &str) -> Vec<(f64, f64, f64)> {
    let mut v: Vec<_> = rows
        .iter()
        .filter_map(|r| Some((num(r, var)?, measured(r, q)?)))
        .map(|(x, (m, e))| (x, m, e))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

/// How many steps of a series go down (as x grows), and how many of them significantly (3 sigma).
fn falling_steps(v: &[(f64, f64, f64)]) -> (usize, usize, usize) {
    let steps: Vec<_> = v
        .windows(2)
        .map(|w| (w[1].1 - w[0].1, (w[1].2.powi(2) + w[0].2.powi(2)).sqrt()))
        .collect();
    let down = steps.iter().filter(|(d, _)| *d < 0.0).count();
    let significant_up = steps.iter().filter(|(d, e)| *d > 3.0 * e).count();
    (steps.len(), down, significant_up)
}

/// The paragraph on the paper's claims, from the runs.
fn claims(
    eps: &(Vec<Value>, Vec<Value>),
    beta: &(Vec<Value>, Vec<Value>),
    grid_eps: &[TheoryPoint],
) -> String {
    let mut s = String::new();
    // 1. D/D_E rises as eps falls: every step in eps is a fall of D as eps grows
    let de = along(&eps.0, "eps", "D_over_DE");
    let (n, down, up) = falling_steps(&de);
    let rises = n > 0 && down == n;
    let _ = write!(
        s,
        "**D/D_E rises as ε falls**: {}. Over the {} steps of the DSMC ε sweep (β = 0.9) D/D_E falls {} times as ε grows \
         ({} significant rises), from {:.4} at ε = {} to {:.4} at ε = {}",
        if rises {
            "holds"
        } else {
            "does not hold everywhere"
        },
        n,
        down,
        up,
        de.first().map_or(f64::NAN, |p| p.1),
        de.first().map_or(f64::NAN, |p| p.0),
        de.last().map_or(f64::NAN, |p| p.1),
        de.last().map_or(f64::NAN, |p| p.0),
    );
    let dm = along(&eps.1, "eps", "D_over_DE");
    if !dm.is_empty() {
        let (n, down, _) = falling_steps(&dm);
        let _ = write!(s, "; the MD falls in {down} of its {n} steps");
    }
    s += ".\n\n";
    // 2. falls with beta for beta > -0.25
    let db = along(&beta.0, "beta", "D_over_DE");
    let right: Vec<_> = db.iter().copied().filter(|p| p.0 > -0.25).collect();
    let (n, down, up) = falling_steps(&right);
    let peak = db.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1));
    let _ = write!(
        s,
        "**D/D_E falls with β for β > -0.25**: {}. In the DSMC β sweep (ε = 0.9) D/D_E falls in {down} of the {n} steps above β = -0.25 \
         ({up} significant rises); its largest value, {:.4}, is at β = {}",
        if n > 0 && down == n {
            "holds"
        } else {
            "does not hold everywhere"
        },
        peak.map_or(f64::NAN, |p| p.1),
        peak.map_or(f64::NAN, |p| p.0),
    );
    let mb = along(&beta.1, "beta", "D_over_DE");
    if !mb.is_empty() {
        let right: Vec<_> = mb.iter().copied().filter(|p| p.0 > -0.25).collect();
        let (n, down, _) = falling_steps(&right);
        let _ = write!(s, "; the MD falls in {down} of its {n} steps above -0.25");
    }
    s += ".\n\n";
    // 3. Maxwell against the full theory: "visibly" = more than 1 % apart (about a line width
    // on the paper's plot); the full theory with the Sonine-theory coefficients, as the paper's
    let visible: Vec<f64> = grid_eps
        .iter()
        .filter_map(|t| {
            let (a, b) = (
                theory_value(&t.block, "D_over_DE_sonine")?,
                theory_value(&t.block, "D_over_DE_maxwell")?,
            );
            ((a - b).abs() / b > 0.01).then_some(t.x)
        })
        .collect();
    let measured_visible: Vec<f64> = eps
        .0
        .iter()
        .filter_map(|r| {
            let (a, b) = (num(r, "D_over_DE_sonine")?, num(r, "D_over_DE_maxwell")?);
            ((a - b).abs() / b > 0.01).then_some(num(r, "eps")?)
        })
        .collect();
    let max_visible = visible.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let _ = write!(
        s,
        "**Maxwell and full theory differ visibly only for ε < 0.6** (visible: more than 1 % apart): {}. With the Sonine-theory coefficients \
         (the paper's full theory) they differ by more than 1 % {}; with the measured coefficients at the DSMC points {}.\n\n",
        if max_visible < 0.6 {
            "holds"
        } else {
            "does not hold"
        },
        if visible.is_empty() {
            "nowhere on ε in [0.1, 1]".to_string()
        } else {
            format!("for ε up to {max_visible:.2}")
        },
        if measured_visible.is_empty() {
            "nowhere".to_string()
        } else {
            format!(
                "at ε = {}",
                measured_visible
                    .iter()
                    .map(|x| format!("{x}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        },
    );
    // 4. theory overestimates MD; 5. DSMC with theory or with MD
    let all_md: Vec<&Value> = eps.1.iter().chain(&beta.1).collect();
    let all_dsmc: Vec<&Value> = eps.0.iter().chain(&beta.0).collect();
    let over: Vec<f64> = all_md
        .iter()
        .filter_map(|r| {
            Some(100.0 * (num(r, "D_over_DE_sonine")? / measured(r, "D_over_DE")?.0 - 1.0))
        })
        .collect();
    if over.is_empty() {
        s += "**Theory overestimates MD slightly**: not tested (no MD points).\n\n";
    } else {
        let (lo, hi) = over
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let _ = write!(
            s,
            "**Theory overestimates MD slightly**: {}. eq:D_rough with the measured coefficients lies above the MD at {} of {} MD points, \
             by {lo:.1} % to {hi:.1} %.\n\n",
            if lo > 0.0 {
                "holds"
            } else {
                "holds only in part"
            },
            over.iter().filter(|&&x| x > 0.0).count(),
            over.len()
        );
    }
    let over_dsmc: Vec<f64> = all_dsmc
        .iter()
        .filter_map(|r| {
            Some(100.0 * (num(r, "D_over_DE_sonine")? / measured(r, "D_over_DE")?.0 - 1.0))
        })
        .collect();
    let (lo, hi) = over_dsmc
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    // per common point: is the DSMC closer to the MD or to eq:D_rough?
    let (mut md_gap, mut closer_to_md) = (Vec::new(), 0);
    for (rows, var) in [(&eps, "eps"), (&beta, "beta")] {
        for m in &rows.1 {
            let Some(x) = num(m, var) else { continue };
            let Some(d) = rows
                .0
                .iter()
                .find(|d| num(d, var).is_some_and(|y| (y - x).abs() < 1e-9))
            else {
                continue;
            };
            if let (Some(a), Some(b), Some(t)) = (
                measured(m, "D_over_DE"),
                measured(d, "D_over_DE"),
                num(d, "D_over_DE_sonine"),
            ) {
                md_gap.push(100.0 * (a.0 / b.0 - 1.0));
                closer_to_md += usize::from((a.0 - b.0).abs() < (t - b.0).abs());
            }
        }
    }
    let gal: Vec<f64> = all_dsmc
        .iter()
        .filter_map(|r| {
            Some(100.0 * (measured(r, "D_over_DE")?.0 / num(r, "D_over_DE_galerkin")? - 1.0))
        })
        .collect();
    let gal_max = gal.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let _ = write!(
        s,
        "**Does the DSMC (the Boltzmann equation) sit with the theory or with the MD?** eq:D_rough lies {lo:.1} % to {hi:.1} % above the DSMC. "
    );
    if md_gap.is_empty() {
        s += "No MD point was run. ";
    } else {
        let (a, b) = md_gap
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let _ = write!(
            s,
            "The DSMC is closer to the MD than to eq:D_rough at {closer_to_md} of the {} common points; the MD differs from the DSMC by {a:+.1} % to {b:+.1} %. ",
            md_gap.len()
        );
    }
    let _ = write!(
        s,
        "The Galerkin solution of the Boltzmann–Lorentz equation (Maxwellian gas) is within {gal_max:.1} % of every DSMC point"
    );
    s += if gal_max < 1.0 {
        ": the gap between the paper's formula and the simulations comes from its one-term Sonine trial function, as the paper suspected, not from the Boltzmann equation.\n"
    } else {
        ".\n"
    };
    s
}

// ---------------------------------------------------------------------------------------------

fn write_csv(path: &Path, rows: Vec<Value>, what: &str) -> Result<(), Box<dyn Error>> {
    let n = rows.len();
    let summary = json!({ "config": what, "points_total": n, "description": "DSMC and MD points of the paper's figure", "rows": rows });
    std::fs::write(path, sweep::csv_text(&summary))?;
    Ok(())
}

fn write_theory_csv(path: &Path, var: &str, grid: &[TheoryPoint]) -> Result<(), Box<dyn Error>> {
    let keys = [
        "D_over_DE_maxwell",
        "D_over_DE_sonine",
        "D_over_DE_galerkin",
        "D_over_DE_galerkin_sonine",
        "r_maxwell",
        "sonine.r",
        "sonine.a20",
        "sonine.a02",
        "sonine.a11",
        "sonine.bbar",
        "zeta_star_maxwell",
        "zeta_star_sonine",
    ];
    let mut s = format!(
        "# theory lines (q = {Q}, HCS): D_over_DE_sonine is eq:D_rough with the Sonine-theory coefficients; all dimensionless\n{var},{}\n",
        keys.join(",")
    );
    for t in grid {
        let cells: Vec<String> = keys
            .iter()
            .map(|k| theory_value(&t.block, k).map_or(String::new(), |x| format!("{x}")))
            .collect();
        let _ = writeln!(s, "{},{}", t.x, cells.join(","));
    }
    std::fs::write(path, s)?;
    Ok(())
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("paper_figure: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let start = Instant::now();
    let out = match (&args.out, args.quick) {
        (Some(o), _) => o.clone(),
        (None, true) => std::env::temp_dir().join("dsmc-paper-figure-quick"),
        (None, false) => Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("validation")
            .join("figure"),
    };
    std::fs::create_dir_all(&out)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, stop.clone());
    }
    let mut notes = Vec::new();
    let (mut ran, mut skipped) = (0, 0);
    let mut data = Vec::new();
    for p in &PANELS {
        let d = run_sweep(p.dsmc, &args, &out, &stop)?;
        let m = if args.no_md {
            notes.push(format!("{}: MD skipped (--no-md)", p.md));
            SweepData {
                rows: Vec::new(),
                ran: 0,
                skipped: 0,
                note: None,
            }
        } else {
            // an MD engine that cannot run a point shows up as incomplete points, not as an abort
            match run_sweep(p.md, &args, &out, &stop) {
                Ok(m) => m,
                Err(e) => {
                    let note = format!("MD not run: {e}");
                    eprintln!("paper_figure: {note}");
                    SweepData {
                        rows: Vec::new(),
                        ran: 0,
                        skipped: 0,
                        note: Some(note),
                    }
                }
            }
        };
        ran += d.ran + m.ran;
        skipped += d.skipped + m.skipped;
        notes.extend(d.note.clone().into_iter().chain(m.note.clone()));
        data.push((d.rows, m.rows));
    }
    let grids: Vec<Vec<TheoryPoint>> = PANELS.iter().map(theory_line).collect();
    for ((p, (d, m)), grid) in PANELS.iter().zip(&data).zip(&grids) {
        draw_d(&out.join(format!("d_vs_{}.svg", p.var)), p, d, m, grid)?;
        draw_coefficients(
            &out.join(format!("coefficients_vs_{}.svg", p.var)),
            p,
            d,
            m,
            grid,
        )?;
        write_csv(
            &out.join(format!("data_{}.csv", p.var)),
            d.iter().chain(m).cloned().collect(),
            &format!("configs/{}.json + configs/{}.json", p.dsmc, p.md),
        )?;
        write_theory_csv(&out.join(format!("theory_{}.csv", p.var)), p.var, grid)?;
    }
    let mut checks = Vec::new();
    for ((p, (d, m)), _) in PANELS.iter().zip(&data).zip(&grids) {
        point_checks(d, "dsmc", &mut checks);
        point_checks(m, "md", &mut checks);
        md_checks(d, m, p.var, &mut checks);
    }
    literature_checks(&data[1].0, &mut checks);
    let graded: Vec<&Check> = checks.iter().filter(|c| c.ungraded.is_none()).collect();
    let passed = graded.iter().filter(|c| c.passes()).count();
    let wall = start.elapsed().as_secs_f64();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# The paper's figure: checks against theory, literature and MD\n"
    );
    let _ = writeln!(
        md,
        "Generated by `cargo run --release --example paper_figure{}` (validation/paper_figure.rs); do not edit. \
         {} points run and {} reused from earlier runs in {wall:.0} s on {} threads.{}\n",
        if args.quick { " -- --quick" } else { "" },
        ran,
        skipped,
        args.threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        if args.quick {
            " **Quick run: small systems, not physics.**"
        } else {
            ""
        }
    );
    let _ = writeln!(
        md,
        "**Rule**: pass if |measured − reference| <= 3 stderr + allowance. The allowance is stated per row and fixed in advance: \
         0 beyond 0.3 % for the Galerkin solution except the first-order size of what it leaves out (Maxwellian gas: \
         |eq:D_rough(measured) − eq:D_roughMax|; Sonine-theory gas: |eq:D_rough(measured) − eq:D_rough(Sonine theory)|); 5 % for \
         the paper's closed forms eq:D_rough and eq:D_roughMax (first Sonine approximation, known to overestimate by several per cent) \
         and for the Maxwell r; 2 % for the Sonine-theory r and for ζ* of eq:psi_tr; 0.002 + 15 % for the linearised Sonine cumulants \
         (PHYSICS.md); 2 % of D/D_E and r, 0.003 for cumulants between MD (a gas at packing fraction 0.0146) and DSMC (the Boltzmann \
         equation), with the two standard errors combined. Rows marked *not graded* are shown for information: the linearised theory \
         is outside its range there (pitfall 6 of PHYSICS.md).\n"
    );
    let _ = writeln!(
        md,
        "**Result**: {passed} of {} graded checks pass, {} fail; {} not graded.\n",
        graded.len(),
        graded.len() - passed,
        checks.len() - graded.len()
    );
    for n in &notes {
        let _ = writeln!(md, "- note: {n}");
    }
    let _ = writeln!(md, "\n{}", checks_table(&checks));
    let _ = writeln!(md, "## The paper's claims, for the Boltzmann equation\n");
    md += &claims(&data[0], &data[1], &grids[0]);
    std::fs::write(out.join("checks.md"), md)?;
    println!(
        "paper_figure: {passed}/{} graded checks pass; {ran} points run, {skipped} reused; wall time {wall:.1} s; output in {}",
        graded.len(),
        out.display()
    );
    Ok(())
}
