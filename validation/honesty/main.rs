//! Error bars that hold (issue 17): many short runs of one scene, each compared with a long
//! reference run of the same scene, measure whether the reported standard errors are honest.
//!
//! `cargo run --release --features studies --example honesty -- [--runs N] [--quick] [--out DIR] [--threads T]`
//!
//! For every setting and observable (`D_over_DE`, `r`, `a20`) and every short run `i` it forms
//! `z_i = (value_i - reference) / sqrt(stderr_i^2 + stderr_ref^2)` and reports the root mean
//! square of `z` (1 if the error bars are honest) and the coverage of the 95 % interval
//! `value +- 1.96 stderr`, each with its own sampling uncertainty, and the median batch values
//! and degrees of freedom behind the error bars (`samples`, `dof`). Values and errors are read
//! from the result file's `measured` block (`report::result`), so the study measures exactly
//! what a user gets (since the Student-t margin is in the estimator, `value +- 1.96 stderr` is
//! the t-interval).

use clap::Parser;
use dsmc::dsmc::Control;
use dsmc::run::{self, RunOptions, Target};
use dsmc::scene::{Scene, SceneFile};
use rayon::prelude::*;
use serde_json::Value;
use std::collections::BTreeMap;
use std::error::Error;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(about = "Honesty of the error bars: short runs against a long reference")]
struct Args {
    /// Short runs per setting.
    #[arg(long, default_value_t = 1000)]
    runs: usize,
    /// Tiny study (checks the pipeline, not the numbers).
    #[arg(long)]
    quick: bool,
    /// Output directory (default validation/honesty).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

const OBSERVABLES: [&str; 3] = ["D_over_DE", "r", "a20"];

/// One setting of the study: a scene (JSON fields), optionally run to a target error.
struct Setting {
    name: &'static str,
    what: &'static str,
    scene: &'static str,
    target: Option<f64>,
}

const BASE: &str = r#""eps": 0.9, "beta": 0.9, "q": 0.4, "particles": 2000, "replicas": 2, "transient": 30, "batch": 10, "dtau": 1"#;

fn settings() -> Vec<Setting> {
    vec![
        Setting {
            name: "window100",
            what: "default scene at N = 2000, 2 replicas, transient 30, fixed window of 100 collisions per particle (20 batch values, 18 for D)",
            scene: r#""collisions_per_particle": 100"#,
            target: None,
        },
        Setting {
            name: "window40",
            what: "the same with a fixed window of 40 (8 batch values, 6 for D: few batches)",
            scene: r#""collisions_per_particle": 40"#,
            target: None,
        },
        Setting {
            name: "target1pct",
            what: "the same scene run with --target-stderr 0.01 (D_over_DE; settings as adjust_for_target leaves them)",
            scene: r#""collisions_per_particle": 100"#,
            target: Some(0.01),
        },
    ]
}

fn scene_of(fields: &str, seed: u64, extra: &str) -> Scene {
    let text = format!("{{{BASE}, {fields}, \"seed\": {seed}, \"threads\": 1{extra}}}");
    let f = SceneFile::parse(&text).expect("the study's scenes parse");
    Scene::resolve(&f, &BTreeMap::new()).expect("the study's scenes are valid")
}

/// `{observable: (mean, stderr, samples, dof)}` of one run.
type Meas = BTreeMap<&'static str, (f64, f64, usize, usize)>;

fn run_one(scene: &Scene, target: Option<f64>) -> (Meas, u64, Value) {
    let mut scene = scene.clone();
    let target = target.map(|x| {
        let plan = scene.adjust_for_target("D_over_DE", x);
        Target {
            observable: "D_over_DE".into(),
            rel_stderr: x,
            plan: Some(plan),
        }
    });
    let opts = RunOptions {
        target,
        max_wall_s: Some(600.0),
        ..RunOptions::default()
    };
    let out = run::run_with(
        &scene,
        &SceneFile::default(),
        &Control::default(),
        &opts,
        None,
    )
    .expect("the study's runs start");
    let v = dsmc::report::result(&scene, &out, &[]);
    let mut m = Meas::new();
    for o in OBSERVABLES {
        let e = &v["measured"][o];
        if let (Some(mean), Some(se), Some(n)) = (
            e["mean"].as_f64(),
            e["stderr"].as_f64(),
            e["samples"].as_u64(),
        ) {
            // results written before the estimator had `dof` give 0 here
            let dof = e["dof"].as_u64().unwrap_or(0);
            m.insert(o, (mean, se, n as usize, dof as usize));
        }
    }
    let coll = v["performance"]["collisions"].as_u64().unwrap_or(0);
    (m, coll, v)
}

struct Stats {
    n: usize,
    rms: f64,
    rms_se: f64,
    mean_z: f64,
    cover: f64,
    cover_se: f64,
    median_samples: usize,
    median_dof: usize,
    median_rel: f64,
}

fn stats(rows: &[(f64, f64, usize, usize)], reference: (f64, f64)) -> Stats {
    let n = rows.len();
    let nf = n as f64;
    let z: Vec<f64> = rows
        .iter()
        .map(|(v, se, _, _)| (v - reference.0) / (se * se + reference.1 * reference.1).sqrt())
        .collect();
    let z2: Vec<f64> = z.iter().map(|x| x * x).collect();
    let ms = z2.iter().sum::<f64>() / nf;
    let var_z2 = z2.iter().map(|x| (x - ms).powi(2)).sum::<f64>() / (nf - 1.0).max(1.0);
    let rms = ms.sqrt();
    let cover = z.iter().filter(|x| x.abs() <= 1.959964).count() as f64 / nf;
    let mut ks: Vec<usize> = rows.iter().map(|r| r.2).collect();
    ks.sort();
    let mut dofs: Vec<usize> = rows.iter().map(|r| r.3).collect();
    dofs.sort();
    let mut rel: Vec<f64> = rows.iter().map(|r| r.1 / r.0.abs()).collect();
    rel.sort_by(f64::total_cmp);
    Stats {
        n,
        rms,
        // delta method: sd(mean z^2) / (2 rms)
        rms_se: (var_z2 / nf).sqrt() / (2.0 * rms),
        mean_z: z.iter().sum::<f64>() / nf,
        cover,
        cover_se: (cover * (1.0 - cover) / nf).sqrt().max(0.5 / nf),
        median_samples: ks[n / 2],
        median_dof: dofs[n / 2],
        median_rel: rel[n / 2],
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let out = args.out.clone().unwrap_or_else(|| match args.quick {
        true => std::env::temp_dir().join("dsmc-honesty-quick"),
        false => PathBuf::from("validation/honesty"),
    });
    std::fs::create_dir_all(&out)?;
    let runs = if args.quick { 20 } else { args.runs };
    // reference: the same knobs, 64 replicas, a window of 2000 (quick: 8 x 200)
    let (ref_replicas, ref_window) = if args.quick { (8, 200) } else { (64, 2000) };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()?;
    let t0 = Instant::now();
    let mut csv = String::from("setting,seed,observable,mean,stderr,samples,dof,collisions\n");
    let mut summary = String::from(
        "setting,observable,runs,reference_mean,reference_stderr,median_rel_stderr,median_samples,median_dof,rms_z,rms_z_se,mean_z,coverage95,coverage95_se\n",
    );
    let mut md = String::new();
    let mut refs_done: BTreeMap<String, (Meas, u64, f64)> = BTreeMap::new();
    for (si, s) in settings().iter().enumerate() {
        // the knobs the short runs actually use (a target run tightens them first)
        let probe = {
            let mut sc = scene_of(s.scene, 1, "");
            if let Some(x) = s.target {
                sc.adjust_for_target("D_over_DE", x);
            }
            sc
        };
        let ref_fields = format!(
            r#""eps": {}, "beta": {}, "q": {}, "particles": {}, "transient": {}, "batch": {}, "dtau": {}, "block_size": {}"#,
            probe.eps,
            probe.beta,
            probe.q,
            probe.particles,
            serde_json::to_string(&probe.transient)?,
            probe.batch,
            probe.dtau,
            probe.block_size
        );
        let reference = match refs_done.get(&ref_fields) {
            Some(r) => r.clone(),
            None => {
                let t = Instant::now();
                let text = format!(
                    "{{{ref_fields}, \"replicas\": {ref_replicas}, \"collisions_per_particle\": {ref_window}, \"seed\": 999999}}"
                );
                let f = SceneFile::parse(&text)?;
                let mut sc = Scene::resolve(&f, &BTreeMap::new())?;
                sc.threads = args.threads;
                let r = run_one(&sc, None);
                let r = (r.0, r.1, t.elapsed().as_secs_f64());
                eprintln!(
                    "honesty: reference for {}: {:.3e} collisions, {:.1} s",
                    s.name, r.1 as f64, r.2
                );
                refs_done.insert(ref_fields.clone(), r.clone());
                r
            }
        };
        let t = Instant::now();
        let seeds: Vec<u64> = (0..runs as u64)
            .map(|i| 1 + i + 10_000 * si as u64)
            .collect();
        let results: Vec<(u64, Meas, u64)> = pool.install(|| {
            seeds
                .par_iter()
                .map(|&seed| {
                    let (m, c, _) = run_one(&scene_of(s.scene, seed, ""), s.target);
                    (seed, m, c)
                })
                .collect()
        });
        let wall = t.elapsed().as_secs_f64();
        let coll: u64 = results.iter().map(|r| r.2).sum();
        eprintln!(
            "honesty: {}: {runs} runs, {:.3e} collisions, {wall:.1} s",
            s.name, coll as f64
        );
        for (seed, m, c) in &results {
            for (o, (mean, se, k, dof)) in m {
                writeln!(csv, "{},{seed},{o},{mean:e},{se:e},{k},{dof},{c}", s.name)?;
            }
        }
        writeln!(
            md,
            "\n### `{}`: {}\n\n{runs} runs, median {:.3e} collisions each, {wall:.0} s; reference: {ref_replicas} replicas x {ref_window} collisions per particle of the same knobs ({:.2e} collisions, {:.0} s).\n",
            s.name,
            s.what,
            {
                let mut cs: Vec<u64> = results.iter().map(|r| r.2).collect();
                cs.sort();
                cs[cs.len() / 2] as f64
            },
            reference.1 as f64,
            reference.2
        )?;
        writeln!(
            md,
            "| observable | reference | ref. stderr / median run stderr | median batch values | median dof | RMS z | mean z | coverage 95 % (+-1.96 se) |"
        )?;
        writeln!(md, "| --- | --- | --- | --- | --- | --- | --- | --- |")?;
        for o in OBSERVABLES {
            let Some(&(rm, rse, _, _)) = reference.0.get(o) else {
                continue;
            };
            let rows: Vec<(f64, f64, usize, usize)> =
                results.iter().filter_map(|r| r.1.get(o).copied()).collect();
            if rows.len() < 2 {
                continue;
            }
            let st = stats(&rows, (rm, rse));
            writeln!(
                summary,
                "{},{o},{},{rm:e},{rse:e},{:.4e},{},{},{:.4},{:.4},{:.4},{:.4},{:.4}",
                s.name,
                st.n,
                st.median_rel,
                st.median_samples,
                st.median_dof,
                st.rms,
                st.rms_se,
                st.mean_z,
                st.cover,
                st.cover_se
            )?;
            let flag = |bad: bool| if bad { " **!**" } else { "" };
            writeln!(
                md,
                "| {o} | {rm:.6} +- {rse:.1e} | {:.3} | {} | {} | {:.3} +- {:.3}{} | {:+.3} | {:.3} +- {:.3}{} |",
                rse / (st.median_rel * rm.abs()),
                st.median_samples,
                st.median_dof,
                st.rms,
                st.rms_se,
                flag(st.rms - 1.1 > 2.0 * st.rms_se),
                st.mean_z,
                st.cover,
                st.cover_se,
                flag(0.93 - st.cover > 2.0 * st.cover_se)
            )?;
        }
    }
    std::fs::write(out.join("runs.csv"), csv)?;
    std::fs::write(out.join("summary.csv"), summary)?;
    let head = format!(
        "# Honesty of the error bars (generated by `cargo run --release --features studies --example honesty`)\n\n\
         `z = (value - reference) / sqrt(stderr^2 + stderr_ref^2)` per run and observable; RMS z is 1 and \
         the coverage of `value +- 1.96 stderr` is 0.95 when the error bars are honest. Uncertainties: \
         RMS by the delta method from the scatter of z^2, coverage binomial. **!** marks RMS above 1.1 or \
         coverage below 0.93 by more than 2 of their uncertainties. Total wall time {:.0} s.\n",
        t0.elapsed().as_secs_f64()
    );
    std::fs::write(out.join("honesty.md"), head + &md)?;
    eprintln!(
        "honesty: wrote {} in {:.0} s",
        out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
