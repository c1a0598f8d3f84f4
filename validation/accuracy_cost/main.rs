//! Accuracy–cost study (issue 8): statistical error against work, systematic error of each knob
//! against a long reference, and the cheapest settings for 1 %, 0.3 %, 0.1 % in D/D_E.

use crate::plots::{Panel, lines_for, plot};
use crate::points::{A11, A20, D, HARD, LEVELS_REL, Obs, PAPER, Point, R, THERMO};
use crate::recommend::{Candidate, cli_target_settings, recommend, run_recommendation};
use crate::report::{Findings, Provenance, report};
use crate::runs::{Budget, Study};
use crate::statistics::{prefactor, stat_study};
use crate::systematics::systematics;
use crate::tables::{date, load, rec_csv, stat_csv, sys_csv, timing_csv};
use crate::timing::timing;
use clap::Parser;
use std::collections::BTreeMap;
use std::error::Error;
use std::path::PathBuf;
use std::time::Instant;

mod plots;
mod points;
mod recommend;
mod report;
mod runs;
mod statistics;
mod systematics;
mod tables;
mod timing;

#[derive(Parser, Debug)]
#[command(
    about = "Accuracy-cost study: `cargo run --release --features studies --example accuracy_cost -- [--quick] [--out DIR] [--scale S]`"
)]
struct Args {
    /// Tiny runs (under a minute): checks the pipeline, not the numbers.
    #[arg(long)]
    quick: bool,
    /// Output directory (default validation/accuracy, or a temporary directory with --quick).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Multiplies every run length (the full study at 1 takes about 20 minutes on 2 cores).
    #[arg(long, default_value_t = 1.0)]
    scale: f64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<u64>,
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    // the quick smoke test writes to a temporary directory, not over the study's outputs
    let out = args.out.clone().unwrap_or_else(|| match args.quick {
        true => std::env::temp_dir().join("dsmc-accuracy-quick"),
        false => PathBuf::from("validation/accuracy"),
    });
    std::fs::create_dir_all(&out)?;
    let given: Vec<String> = std::env::args().skip(1).collect();
    let cmd = match given.is_empty() {
        true => "cargo run --release --features studies --example accuracy_cost".to_string(),
        false => format!(
            "cargo run --release --features studies --example accuracy_cost -- {}",
            given.join(" ")
        ),
    };
    let (started, load0, t0) = (date(), load(), Instant::now());
    let mut st = Study {
        threads: args.threads,
        next_seed: 1,
        runs: 0,
        collisions: 0,
        cache: BTreeMap::new(),
    };
    let full = Budget::new(args.quick, args.scale);
    let half = full.halved();

    let times = timing(&mut st, &PAPER, &full);
    let mut stats = Vec::new();
    let mut knobs = Vec::new();
    for (p, b) in [(PAPER, full), (HARD, half)] {
        stats.push((p, stat_study(&mut st, &p, &b)));
        knobs.extend(systematics(&mut st, &p, &b));
    }
    knobs.extend(systematics(&mut st, &THERMO, &half));

    let prefactors: Vec<(Point, Vec<(Obs, f64)>)> = stats
        .iter()
        .map(|(p, rows)| {
            (
                *p,
                [D, R, A20, A11]
                    .iter()
                    .map(|o| (*o, prefactor(rows, o)))
                    .collect(),
            )
        })
        .collect();
    let mut recs = Vec::new();
    for (p, pf) in &prefactors {
        let levels: &[f64] = if args.quick {
            &LEVELS_REL[..1]
        } else {
            &LEVELS_REL
        };
        for &level in levels {
            let (s, predicted) = recommend(p, level, &knobs, pf[0].1, &times, &full);
            let best = Candidate {
                level,
                kind: "recommended",
                s,
                predicted_collisions: predicted,
            };
            recs.push(run_recommendation(&mut st, p, best, &knobs, full.repeats));
            let cli = Candidate {
                level,
                kind: "cli default",
                s: cli_target_settings(&st, p, level),
                predicted_collisions: f64::NAN,
            };
            recs.push(run_recommendation(&mut st, p, cli, &knobs, full.repeats));
        }
    }

    let wall = t0.elapsed().as_secs_f64();
    std::fs::write(out.join("stat.csv"), stat_csv(&stats))?;
    std::fs::write(out.join("systematic.csv"), sys_csv(&knobs))?;
    std::fs::write(out.join("timing.csv"), timing_csv(&times))?;
    std::fs::write(out.join("recommendation.csv"), rec_csv(&recs))?;
    let panels: Vec<Panel> = stats
        .iter()
        .map(|(p, rows)| {
            let targets = |kind: &str| {
                recs.iter()
                    .filter(|r| r.point == p.name && r.kind == kind)
                    .flat_map(|r| r.runs.iter().map(|x| (x.wall_s, x.err(&D))))
                    .collect::<Vec<_>>()
            };
            (
                p.label.to_string(),
                lines_for(p, rows, &knobs),
                [targets("recommended"), targets("cli default")],
            )
        })
        .collect();
    plot(&out.join("error_vs_wall.svg"), &panels)?;
    let pv = Provenance {
        cmd,
        started,
        load0,
        wall,
        big: full.big,
    };
    let findings = Findings {
        stats,
        knobs,
        times,
        recs,
        prefactors,
    };
    let md = report(&pv, &st, &findings);
    std::fs::write(out.join("accuracy.md"), md)?;
    eprintln!(
        "accuracy_cost: {} runs, {:.3e} collisions, {wall:.0} s; wrote {}",
        st.runs,
        st.collisions as f64,
        out.display()
    );
    Ok(())
}
