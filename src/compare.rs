//! `dsmc compare`: the same scene by DSMC and by event-driven MD, side by side, so that a user
//! can separate what molecular chaos (the Boltzmann equation) gets right from what the theory's
//! approximations get right.

use crate::dsmc::Control;
use crate::report;
use crate::run;
use crate::scene::{DEFAULT_SCENE, MdSpec, Method, Scene, SceneFile};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// Scene file (its `method` is ignored; an `md.box_len` sets the MD box, else the box
    /// follows from `particles` and `density`). Default: the embedded default scene with the
    /// paper's MD box (8000 spheres, box 132). With an `intruder` object, the MD puts its
    /// `count` (default 80) among its spheres and the DSMC runs its own default number of
    /// tracer-limit intruders; the intruders' rows join the table.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Markdown table (a JSON file with both results is written beside it, `.json`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Collisions per particle of the MD window (MD is slower; the DSMC keeps the scene's).
    #[arg(long)]
    pub md_collisions_per_particle: Option<f64>,
    #[arg(long)]
    pub quiet: bool,
}

const QUANTITIES: [&str; 7] = ["r", "a20", "a02", "a11", "bbar", "zeta_star", "D_over_DE"];

/// The intruders' rows (measured keys of DESIGN.md), each with its theory keys; a row appears
/// when either result measured it.
type TheoryKeys = &'static [(&'static str, &'static str)];
const INTRUDER_QUANTITIES: [(&str, TheoryKeys); 4] = [
    ("T0_over_T", &[("T0_over_T_maxwell", "Maxwell")]),
    ("R0_over_R", &[("R0_over_R_maxwell", "Maxwell")]),
    ("r0", &[("r0_maxwell", "Maxwell")]),
    (
        "D0_over_D",
        &[
            ("D0_over_D_galerkin", "Galerkin"),
            ("D0_over_D_sonine", "Sonine"),
        ],
    ),
];

fn scenes(a: &CompareArgs) -> Result<(SceneFile, SceneFile), String> {
    let text = match &a.config {
        Some(p) => std::fs::read_to_string(p).map_err(|e| {
            format!(
                "cannot read scene file {} (flag --config): {e}",
                p.display()
            )
        })?,
        None => DEFAULT_SCENE.to_string(),
    };
    let base = SceneFile::parse(&text).map_err(|e| e.to_string())?;
    let mut md = base.clone();
    md.method = Some(Method::Md);
    if a.config.is_none() {
        md.particles = Some(8000);
        md.md = Some(MdSpec { box_len: 132.0 });
    }
    if md.md.is_none() {
        let n = md.particles.unwrap_or(8000) as f64;
        let density = md.density.unwrap_or(crate::scene::PAPER_DENSITY);
        md.md = Some(MdSpec {
            box_len: (n / density).cbrt(),
        });
    }
    md.density = None;
    if let Some(c) = a.md_collisions_per_particle {
        md.collisions_per_particle = Some(c);
    }
    let mut dsmc = base;
    dsmc.method = Some(Method::Dsmc);
    if let Some(i) = dsmc.intruder.as_mut() {
        // the MD's count is a concentration; the DSMC's tracers take its own default
        i.count = None;
    }
    if let Some(m) = dsmc.md.take() {
        // the same number density as the MD box
        let n = dsmc.particles.unwrap_or(8000) as f64;
        dsmc.density = Some(n / m.box_len.powi(3));
    }
    Ok((dsmc, md))
}

fn resolve(f: &SceneFile) -> Result<Scene, String> {
    Scene::resolve(f, &BTreeMap::new()).map_err(|e| e.to_string())
}

fn cell(v: &Value) -> String {
    match (v["mean"].as_f64(), v["stderr"].as_f64()) {
        (Some(m), Some(s)) => format!("{m:.5} ± {s:.5}"),
        _ => "—".into(),
    }
}

/// `MD − DSMC` and it in combined standard errors.
fn difference(a: &Value, b: &Value) -> (String, String) {
    match (
        a["mean"].as_f64(),
        b["mean"].as_f64(),
        a["stderr"].as_f64(),
        b["stderr"].as_f64(),
    ) {
        (Some(x), Some(y), Some(sx), Some(sy)) => {
            let se = (sx * sx + sy * sy).sqrt();
            (
                format!("{:+.5}", y - x),
                if se > 0.0 {
                    format!("{:.1}", (y - x) / se)
                } else {
                    "—".into()
                },
            )
        }
        _ => ("—".into(), "—".into()),
    }
}

/// The side-by-side table of two results (the intruders' rows where either measured them).
pub fn table(d: &Value, m: &Value) -> String {
    let mut out = String::new();
    out.push_str("| quantity | DSMC (Boltzmann) | MD | MD − DSMC | in combined stderr | theory (Galerkin / Sonine) |\n");
    out.push_str("| --- | --- | --- | --- | --- | --- |\n");
    for q in QUANTITIES {
        let (a, b) = (&d["measured"][q], &m["measured"][q]);
        let diff = difference(a, b);
        let th = &d["theory"];
        let theory = match q {
            "D_over_DE" => th["D_over_DE_galerkin"]
                .as_f64()
                .map(|x| format!("{x:.5} (Galerkin)")),
            "zeta_star" => th["zeta_star_sonine"]
                .as_f64()
                .map(|x| format!("{x:.5} (eq:psi_tr)")),
            "bbar" => th["sonine"]["bbar"]
                .as_f64()
                .map(|x| format!("{x:.5} (Sonine)")),
            _ => th["sonine"][q].as_f64().map(|x| format!("{x:.5} (Sonine)")),
        };
        out.push_str(&format!(
            "| {q} | {} | {} | {} | {} | {} |\n",
            cell(a),
            cell(b),
            diff.0,
            diff.1,
            theory.unwrap_or_else(|| "—".into())
        ));
    }
    // the Green–Kubo route where either result measured it (the MD does with `vacf` too)
    let gk = "D_over_DE_gk";
    let (a, b) = (&d["measured"][gk], &m["measured"][gk]);
    if !(a.is_null() && b.is_null()) {
        let diff = difference(a, b);
        let theory = d["theory"]["D_over_DE_galerkin"]
            .as_f64()
            .map_or("—".into(), |x| format!("{x:.5} (Galerkin)"));
        out.push_str(&format!(
            "| {gk} | {} | {} | {} | {} | {theory} |\n",
            cell(a),
            cell(b),
            diff.0,
            diff.1,
        ));
    }
    for (q, keys) in INTRUDER_QUANTITIES {
        let (a, b) = (&d["measured"][q], &m["measured"][q]);
        if a.is_null() && b.is_null() {
            continue;
        }
        let diff = difference(a, b);
        // the DSMC's theory (the tracer limit), else the MD result's
        let theory = keys.iter().find_map(|(k, label)| {
            [&d["theory"][*k], &m["theory"][*k]]
                .into_iter()
                .find_map(Value::as_f64)
                .map(|x| format!("{x:.5} ({label})"))
        });
        out.push_str(&format!(
            "| {q} | {} | {} | {} | {} | {} |\n",
            cell(a),
            cell(b),
            diff.0,
            diff.1,
            theory.unwrap_or_else(|| "—".into())
        ));
    }
    out
}

/// The MD result's flow verdict (`md.flow`) as a paragraph: whether flow has begun, the modes
/// at `k = 2 pi/L` against their thermal value 1, and the box against the critical sizes.
pub fn flow_line(m: &Value) -> String {
    let f = &m["md"]["flow"];
    if f.is_null() {
        return String::new();
    }
    let mode = |k: &str| {
        let v = &f["modes"][k];
        match (v["mean"].as_f64(), v["stderr"].as_f64()) {
            (Some(x), Some(e)) => format!("{x:.3} ± {e:.3}"),
            _ => "—".into(),
        }
    };
    let ratio = |k: &str| {
        f["critical_size"][k]
            .as_f64()
            .map_or("—".into(), |x| format!("{x:.2}"))
    };
    let begun = f["flow_begun"].as_bool().unwrap_or(false);
    let mut s = format!(
        "MD flow: {}. Modes at k = 2π/L over their thermal value 1: shear {}, density {}, longitudinal {}; L/L_c: shear {}, clustering {} (smooth-sphere reference).",
        if begun { "**has begun**" } else { "not begun" },
        mode("shear_kmin"),
        mode("structure_kmin"),
        mode("longitudinal_kmin"),
        ratio("L_over_Lc_shear"),
        ratio("L_over_Lc_clustering_smooth_reference"),
    );
    if let Some(r) = f["reasons"].as_array().filter(|r| !r.is_empty()) {
        let r: Vec<&str> = r.iter().filter_map(Value::as_str).collect();
        s += &format!(
            " Why: {}: an MD − DSMC difference here is flow, not molecular chaos.",
            r.join("; ")
        );
    }
    if let Some(e) = f["enhanced_modes"].as_array().filter(|e| !e.is_empty()) {
        let e: Vec<&str> = e.iter().filter_map(Value::as_str).collect();
        s += &format!(
            " Enhanced (over 3 stderr above 1): {} — hydrodynamic correlations that molecular chaos leaves out.",
            e.join(", ")
        );
    }
    s + "\n\n"
}

pub fn compare_command(a: &CompareArgs) -> u8 {
    let (fd, fm) = match scenes(a) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("dsmc compare: bad input: {e}");
            return 2;
        }
    };
    let (sd, sm) = match (resolve(&fd), resolve(&fm)) {
        (Ok(d), Ok(m)) => (d, m),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("dsmc compare: bad input: {e}");
            return 2;
        }
    };
    let mut results = Vec::new();
    for s in [&sd, &sm] {
        if !a.quiet {
            eprintln!(
                "dsmc compare: running {} ({} particles, {} collisions per particle)",
                if s.method == Method::Md { "MD" } else { "DSMC" },
                s.particles,
                s.collisions_per_particle
            );
        }
        match run::run(s, &Control::default()) {
            Ok(o) => results.push(report::result(s, &o, &[])),
            Err(run::RunFailure::BadInput(e)) => {
                eprintln!("dsmc compare: bad input: {e}");
                return 2;
            }
            Err(e) => {
                eprintln!("dsmc compare: failed: {e}");
                return 1;
            }
        }
    }
    let (d, m) = (&results[0], &results[1]);
    let mut md_text = format!(
        "# DSMC against MD: eps = {}, beta = {}, q = {}, HCS\n\nMD: {} spheres, sigma = {}, box {:.1} (packing fraction {:.4}, g2 = {:.4}), {} runs x {} collisions per particle; homogeneous: {}.\nDSMC: {} particles, {} replicas x {} collisions per particle.\nErrors are the results' stderr (grouped batch means with a Student-t margin: value ± 1.96 stderr is the 95 % interval). Produced by `dsmc compare`.\n\n",
        sd.eps,
        sd.beta,
        sd.q,
        sm.particles,
        sm.sigma,
        sm.md.as_ref().map_or(0.0, |x| x.box_len),
        m["md"]["packing_fraction"].as_f64().unwrap_or(f64::NAN),
        m["md"]["g2_carnahan_starling"].as_f64().unwrap_or(f64::NAN),
        sm.replicas,
        sm.collisions_per_particle,
        m["md"]["homogeneous"],
        sd.particles,
        sd.replicas,
        sd.collisions_per_particle,
    );
    if let Some(i) = &sm.intruder {
        md_text.push_str(&format!(
            "Intruders: m0/m = {}, sigma0/sigma = {}, q0 = {}, eps0 = {}, beta0 = {}. MD: {} intruders among its {} spheres (x0 = {:.4}; the gas feels them, and they meet each other); DSMC: {} tracer-limit intruders per replica.\n\n",
            i.mass_ratio,
            i.size_ratio,
            i.q,
            i.eps,
            i.beta,
            i.count,
            sm.particles,
            i.count as f64 / sm.particles as f64,
            sd.intruder.map_or(0, |x| x.count),
        ));
    }
    md_text.push_str(&flow_line(m));
    md_text.push_str(&table(d, m));
    let both = json!({ "dsmc": d, "md": m });
    match &a.out {
        None => println!("{md_text}"),
        Some(p) => {
            let json_path = p.with_extension("json");
            let ok = std::fs::write(p, &md_text).and_then(|_| {
                std::fs::write(
                    &json_path,
                    crate::json::to_string_pretty(&both).unwrap_or_default(),
                )
            });
            if let Err(e) = ok {
                eprintln!("dsmc compare: cannot write {}: {e}", p.display());
                return 1;
            }
        }
    }
    0
}
