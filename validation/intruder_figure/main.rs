//! The intruder validation study (issue 15): runs the `configs/intruder-figure*.json` sweeps
//! (DSMC in the tracer limit, the mimicry test, MD at a finite concentration and the DSMC
//! partners of the MD points), draws `D0/D`, `T0/T` and `R0/R` against `m0/m` beside the
//! Maxwellian, first-Sonine and Galerkin theory, and writes `checks.md`.
//!
//! `cargo run --release --features studies --example intruder_figure -- [--no-md] [--force] [--out DIR] [--threads T]`
//!
//! Output (default `validation/intruder/`): `d0_vs_mass.svg`, `temperatures_vs_mass.svg`,
//! `data.csv` (one row per point, every sweep), `theory.csv` (the lines), `checks.md`, and the
//! point results under `runs/<scene>/points/` (reused on the next run unless `--force`).

use crate::checks::{Check, all_checks, checks_table};
use crate::plots::{draw_d0, draw_temperatures};
use clap::Parser;
use dsmc::model::{IntruderMaterial, IntruderNoise, Material};
use dsmc::sweep::{self, Options};
use dsmc::theory::TheoryMode;
use dsmc::theory::intruder::intruder_block;
use serde_json::Value;
use std::error::Error;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

mod checks;
mod plots;

/// The paper's gas point.
pub(crate) const EPS: f64 = 0.9;
pub(crate) const BETA: f64 = 0.9;
pub(crate) const Q: f64 = 0.4;
/// The figure's size ratios.
pub(crate) const SIZES: [f64; 3] = [0.5, 1.0, 2.0];

/// The sweeps, in the order they run.
pub(crate) const FIGURE: &str = "intruder-figure";
pub(crate) const MIMICRY: &str = "intruder-figure-mimicry";
pub(crate) const MD: &str = "intruder-figure-md";
pub(crate) const MD_DSMC: &str = "intruder-figure-md-dsmc";

#[derive(Parser, Debug)]
#[command(
    about = "The intruder study: D0/D, T0/T and R0/R against m0/m by DSMC and MD, with the theory and a table of checks"
)]
pub(crate) struct Args {
    /// DSMC only.
    #[arg(long)]
    no_md: bool,
    /// Rerun points whose results exist.
    #[arg(long)]
    force: bool,
    /// Output directory (default validation/intruder).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

/// One point's result, with the point's intruder parameters.
pub(crate) struct PointResult {
    pub(crate) sweep: &'static str,
    pub(crate) mass_ratio: f64,
    pub(crate) size_ratio: f64,
    pub(crate) result: Value,
}

impl PointResult {
    /// `measured.<key>` as (mean, stderr).
    pub(crate) fn measured(&self, key: &str) -> Option<(f64, f64)> {
        let m = &self.result["measured"][key];
        Some((
            m["mean"].as_f64().filter(|x| x.is_finite())?,
            m["stderr"].as_f64().filter(|x| x.is_finite())?,
        ))
    }
    pub(crate) fn theory(&self, key: &str) -> Option<f64> {
        self.result["theory"][key]
            .as_f64()
            .filter(|x| x.is_finite())
    }
    pub(crate) fn method(&self) -> &str {
        self.result["method"].as_str().unwrap_or("?")
    }
    pub(crate) fn label(&self) -> String {
        format!(
            "{} m0/m={} σ0/σ={}",
            self.method(),
            fmt_g(self.mass_ratio),
            fmt_g(self.size_ratio)
        )
    }
    pub(crate) fn near_critical(&self) -> bool {
        self.result["theory"]["intruder_near_critical"] == Value::Bool(true)
    }
    /// Why the point's steady values are not steady, if they are not.
    pub(crate) fn not_reached(&self) -> Option<String> {
        let mut why = Vec::new();
        if self.result["intruder"]["state"]["reached"] != Value::Bool(true) {
            why.push("intruder state not reached");
        }
        if self.result["scaling_state"]["reached"] == Value::Bool(false) {
            why.push("gas scaling state not reached");
        }
        if self.result["complete"] == Value::Bool(false) {
            why.push("run incomplete");
        }
        (!why.is_empty()).then(|| why.join(", "))
    }
}

pub(crate) fn fmt_g(x: f64) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// The Maxwellian theory block of an intruder at the paper's gas point (Galerkin included).
pub(crate) fn theory_at(mass_ratio: f64, size_ratio: f64) -> Result<Value, Box<dyn Error>> {
    let gas = Material::new(EPS, BETA, Q)?;
    let im = IntruderMaterial::new(&gas, mass_ratio, size_ratio, Q, EPS, BETA)?;
    Ok(intruder_block(
        TheoryMode::Hcs,
        EPS,
        BETA,
        Q,
        &im,
        IntruderNoise::EqualPower,
        None,
    ))
}

/// A theory line: m0/m and the block there.
pub(crate) struct TheoryLine {
    pub(crate) size_ratio: f64,
    pub(crate) points: Vec<(f64, Value)>,
}

fn theory_lines() -> Result<Vec<TheoryLine>, Box<dyn Error>> {
    let n = 33; // 8 per decade over 4 decades: every sweep mass of the log grid is on the line
    SIZES
        .iter()
        .map(|&s| {
            let points = (0..n)
                .map(|i| {
                    let m = 10f64.powf(-2.0 + 4.0 * i as f64 / (n - 1) as f64);
                    Ok((m, theory_at(m, s)?))
                })
                .collect::<Result<Vec<_>, Box<dyn Error>>>()?;
            Ok(TheoryLine {
                size_ratio: s,
                points,
            })
        })
        .collect()
}

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(format!("{name}.json"))
}

/// Runs (or reuses) one sweep and reads its point results.
fn run_sweep(
    name: &'static str,
    args: &Args,
    out: &Path,
    stop: &Arc<AtomicBool>,
    notes: &mut Vec<String>,
) -> Result<(Vec<PointResult>, usize, usize), Box<dyn Error>> {
    let path = scene_path(name);
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let plan = sweep::plan(&text).map_err(|e| format!("{name}: {e}"))?;
    eprintln!(
        "intruder_figure: sweep {name}: {} points",
        plan.points.len()
    );
    let out_dir = out.join("runs").join(name);
    let opt = Options {
        out_dir: out_dir.clone(),
        shard: None,
        force: args.force,
        quiet: false,
        threads: args.threads,
        command: std::env::args().collect(),
        config: format!("configs/{name}.json"),
    };
    let o = sweep::execute(&plan, &opt, stop).map_err(|e| format!("{name}: {e}"))?;
    if !o.incomplete.is_empty() {
        notes.push(format!(
            "{name}: incomplete points (not used): {}",
            o.incomplete.join(", ")
        ));
    }
    let mut points = Vec::new();
    for p in &plan.points {
        let f = sweep::point_path(&out_dir, &p.name);
        let Ok(t) = std::fs::read_to_string(&f) else {
            continue;
        };
        let result: Value = serde_json::from_str(&t)?;
        let par = &result["params"]["intruder"];
        let (Some(m), Some(s)) = (par["mass_ratio"].as_f64(), par["size_ratio"].as_f64()) else {
            notes.push(format!("{}: no intruder parameters", f.display()));
            continue;
        };
        points.push(PointResult {
            sweep: name,
            mass_ratio: m,
            size_ratio: s,
            result,
        });
    }
    Ok((points, o.ran, o.skipped))
}

fn write_data_csv(path: &Path, points: &[PointResult]) -> Result<(), Box<dyn Error>> {
    let meas = [
        "T0_over_T",
        "R0_over_R",
        "R0_over_T",
        "r0",
        "D0_over_D",
        "D0_over_DE",
        "D_over_DE",
        "nu0_over_nu01",
        "intruder_a20",
        "intruder_a02",
        "intruder_a11",
    ];
    let theo = [
        "T0_over_T_maxwell",
        "R0_over_R_maxwell",
        "R0_over_T_maxwell",
        "D0_over_D_sonine",
        "D0_over_D_galerkin",
        "D0_over_D_galerkin_truncation",
        "intruder_mimicry_mass_ratio",
    ];
    let mut s = String::from("sweep,method,mass_ratio,size_ratio,intruders,reached,near_critical");
    for k in meas {
        let _ = write!(s, ",{k}_mean,{k}_stderr");
    }
    for k in theo {
        let _ = write!(s, ",{k}");
    }
    s.push('\n');
    for p in points {
        let _ = write!(
            s,
            "{},{},{},{},{},{},{}",
            p.sweep,
            p.method(),
            p.mass_ratio,
            p.size_ratio,
            p.result["params"]["intruder"]["count"],
            p.not_reached().is_none(),
            p.near_critical()
        );
        for k in meas {
            match p.measured(k) {
                Some((v, e)) => {
                    let _ = write!(s, ",{v},{e}");
                }
                None => s.push_str(",,"),
            }
        }
        for k in theo {
            let _ = write!(
                s,
                ",{}",
                p.theory(k).map_or(String::new(), |x| x.to_string())
            );
        }
        s.push('\n');
    }
    std::fs::write(path, s)?;
    Ok(())
}

fn write_theory_csv(path: &Path, lines: &[TheoryLine]) -> Result<(), Box<dyn Error>> {
    let keys = [
        "T0_over_T_maxwell",
        "R0_over_R_maxwell",
        "R0_over_T_maxwell",
        "D0_over_D_sonine",
        "D0_over_D_galerkin",
        "D0_over_D_galerkin_truncation",
        "intruder_near_critical",
    ];
    let mut s = format!(
        "# Maxwellian intruder theory, HCS, eps = beta = {EPS}, q = q0 = {Q}, eps0 = eps, beta0 = beta\nsize_ratio,mass_ratio,{}\n",
        keys.join(",")
    );
    for l in lines {
        for (m, b) in &l.points {
            let cells: Vec<String> = keys
                .iter()
                .map(|k| match &b[*k] {
                    Value::Null => String::new(),
                    v => v.to_string(),
                })
                .collect();
            let _ = writeln!(s, "{},{m},{}", l.size_ratio, cells.join(","));
        }
    }
    std::fs::write(path, s)?;
    Ok(())
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("intruder_figure: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let start = Instant::now();
    let out = args.out.clone().unwrap_or_else(|| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("validation")
            .join("intruder")
    });
    std::fs::create_dir_all(&out)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, stop.clone());
    }
    let mut notes = Vec::new();
    let (mut ran, mut skipped) = (0, 0);
    let mut all = Vec::new();
    let mut sweeps = vec![FIGURE, MIMICRY, MD_DSMC];
    if args.no_md {
        notes.push(format!("{MD}: MD skipped (--no-md)"));
    } else {
        sweeps.push(MD);
    }
    for name in sweeps {
        match run_sweep(name, &args, &out, &stop, &mut notes) {
            Ok((p, r, s)) => {
                ran += r;
                skipped += s;
                all.extend(p);
            }
            Err(e) if name == MD => notes.push(format!("MD not run: {e}")),
            Err(e) => return Err(e),
        }
    }
    let t_theory = Instant::now();
    let lines = theory_lines()?;
    eprintln!(
        "intruder_figure: theory lines in {:.1} s",
        t_theory.elapsed().as_secs_f64()
    );
    let of = |s: &str| all.iter().filter(|p| p.sweep == s).collect::<Vec<_>>();
    let (fig, mim, md, md_dsmc) = (of(FIGURE), of(MIMICRY), of(MD), of(MD_DSMC));
    draw_d0(&out.join("d0_vs_mass.svg"), &fig, &md, &lines)?;
    draw_temperatures(&out.join("temperatures_vs_mass.svg"), &fig, &md, &lines)?;
    write_data_csv(&out.join("data.csv"), &all)?;
    write_theory_csv(&out.join("theory.csv"), &lines)?;
    let checks = all_checks(&fig, &mim, &md, &md_dsmc);
    let graded: Vec<&Check> = checks.iter().filter(|c| c.ungraded.is_none()).collect();
    let passed = graded.iter().filter(|c| c.passes()).count();
    let wall = start.elapsed().as_secs_f64();
    let mut text = String::new();
    let _ = writeln!(
        text,
        "# Intruders: checks against the Maxwellian tracer theory, Galerkin and MD\n"
    );
    let _ = writeln!(
        text,
        "Generated by `cargo run --release --features studies --example intruder_figure` (validation/intruder_figure/); do not edit. \
         {ran} points run and {skipped} reused from earlier runs; this invocation took {wall:.0} s on {} threads. \
         Gas: HCS, eps = beta = {EPS}, q = {Q}; intruder q0 = q, eps0 = eps, beta0 = beta.\n",
        args.threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
    );
    text += checks::RULE;
    let _ = writeln!(
        text,
        "\n**Result**: {passed} of {} graded checks pass, {} fail; {} not graded.\n",
        graded.len(),
        graded.len() - passed,
        checks.len() - graded.len()
    );
    for n in &notes {
        let _ = writeln!(text, "- note: {n}");
    }
    let _ = writeln!(text, "\n{}", checks_table(&checks));
    std::fs::write(out.join("checks.md"), text)?;
    println!(
        "intruder_figure: {passed}/{} graded checks pass; {ran} points run, {skipped} reused; wall time {wall:.1} s; output in {}",
        graded.len(),
        out.display()
    );
    Ok(())
}
