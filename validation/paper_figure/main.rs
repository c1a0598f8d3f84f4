//! The paper's figure by DSMC and MD: runs the `configs/paper-figure-*.json` sweeps, draws D/D_E
//! and the coefficients against eps and beta beside the theory, and writes `checks.md`.
//!
//! `cargo run --release --features studies --example paper_figure -- [--quick] [--no-md] [--force] [--out DIR] [--threads T]`
//!
//! Output (default `validation/figure/`): `d_vs_eps.svg`, `d_vs_beta.svg`,
//! `coefficients_vs_eps.svg`, `coefficients_vs_beta.svg`, `data_eps.csv`, `data_beta.csv`
//! (the sweep summaries of DSMC and MD, one row per point), `theory_eps.csv`,
//! `theory_beta.csv` (the theory lines), `checks.md`, and the point results under `runs/`
//! (reused on the next run: only missing points are run again, unless `--force`).
//! `--quick` runs small versions of the same sweeps into a temporary directory (a smoke test
//! of the whole pipeline, not physics).

use crate::checks::{
    Check, checks_table, flow_table, literature_checks, mark_flow, md_checks, point_checks,
};
use crate::claims::claims;
use crate::plots::{draw_coefficients, draw_d};
use crate::runs::{PANELS, SweepData, TheoryPoint, run_sweep, theory_line};
use crate::tables::{write_csv, write_theory_csv};
use clap::Parser;
use std::error::Error;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

mod checks;
mod claims;
mod plots;
mod runs;
mod tables;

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

// ---------------------------------------------------------------------------------------------
// Drawing

// ---------------------------------------------------------------------------------------------
// Checks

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
    let md_rows: Vec<serde_json::Value> = data.iter().flat_map(|(_, m)| m.clone()).collect();
    mark_flow(&md_rows, &mut checks);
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
        "Generated by `cargo run --release --features studies --example paper_figure{}` (validation/paper_figure/); do not edit. \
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
         for the Galerkin solution solved to convergence, its own truncation estimate plus 0.3 % for the description of the gas, plus \
         for the Sonine-theory gas the effect of its coefficients' error (|eq:D_rough(measured) − eq:D_rough(Sonine theory)|); \
         the Maxwellian gas's rows are not graded (it is not the run's gas: they show what the cumulants carry); 5 % for \
         the paper's closed forms eq:D_rough and eq:D_roughMax (first Sonine approximation, known to overestimate by several per cent) \
         and for the Maxwell r; 2 % for the Sonine-theory r and for ζ* of eq:psi_tr; 0.002 + 15 % for the Sonine cumulants, linearised \
         (PHYSICS.md) or with the quadratic terms kept; 2 % of D/D_E and r, 0.003 for cumulants between MD (a gas at packing fraction 0.0146) and DSMC (the Boltzmann \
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
    let _ = writeln!(
        md,
        "## Flow in the MD box\n\nThe MD's modes at the box's smallest wavenumbers k = 2π/L (window means over the runs' batches, thermal value 1) and the box against the \
         HCS's critical sizes (crates/core/src/md/stability.rs: shear mode from the first-Sonine viscosity of rough spheres; clustering from the smooth-sphere \
         heat mode at the same ε, a reference, shown but not a verdict). Flow has begun when the shear mode's L/L_c >= 1, the density mode's window mean \
         exceeds 2, or the shear mode's exceeds 2 x its stationary value 1/(1 - (L/L_c)^2) (md.flow's criterion, revised on review after the first \
         regeneration, which had let the smooth-sphere clustering reference exempt eps = 0.1); those points' rows above are marked (flow) and not graded.\n\n{}",
        flow_table(&md_rows)
    );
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
