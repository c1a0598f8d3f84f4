//! A sweep's execution: running the points (side by side, skipping finished ones) and writing their
//! result files and the summary.

use super::SweepError;
use super::plan::{Plan, Point, Shard};
use super::summary::{header, reparse, row, write_summary};
use crate::cli::OutputSink;
use crate::dsmc::Control;
use crate::report;
use crate::run::{self, RunFailure};
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// How to run a plan.
#[derive(Clone, Debug)]
pub struct Options {
    pub out_dir: PathBuf,
    pub shard: Option<Shard>,
    pub force: bool,
    pub quiet: bool,
    /// Worker threads for the whole sweep (`None`: all cores).
    pub threads: Option<usize>,
    /// Recorded as `command` in every result file.
    pub command: Vec<String>,
    /// Recorded in the summary (which scene file the sweep came from).
    pub config: String,
}

/// What one invocation did.
#[derive(Clone, Debug)]
pub struct SweepOutcome {
    pub summary: Value,
    pub ran: usize,
    pub skipped: usize,
    /// Names of points that failed, stopped early or did not start (after a signal).
    pub incomplete: Vec<String>,
    pub summary_json: PathBuf,
    pub summary_csv: PathBuf,
}

/// The result file of a point.
pub fn point_path(out_dir: &Path, name: &str) -> PathBuf {
    out_dir.join("points").join(format!("{name}.json"))
}

/// What a point's existing result file is worth.
enum Prior {
    /// Complete, made from the same scene, with the current theory: not run again.
    Reusable(Value),
    /// Complete and from the same scene, but its theory block predates the converged Galerkin
    /// theory (its `D_over_DE_galerkin` is the five-function value): run again.
    OldTheory,
    /// Complete and from the same scene, but its error bars predate the honest estimator (no
    /// `error_estimator`: `sd / sqrt(n)`, smaller than today's): run again, so that a summary
    /// never mixes two kinds of error bar.
    OldErrors,
    /// Missing, unreadable, incomplete or from another scene: run.
    None,
}

/// Whether a result's theory block was written before the theory was solved to convergence:
/// it has the `D_over_DE_galerkin` key (then the five-function value) but not the
/// `D_over_DE_galerkin_by_order` that every later block names in its `formulas`.
fn predates_converged_theory(result: &Value) -> bool {
    let f = &result["theory"]["formulas"];
    f.get("D_over_DE_galerkin").is_some() && f.get("D_over_DE_galerkin_by_order").is_none()
}

/// The existing result of a point, if it is complete and was made from the same scene.
fn existing(path: &Path, p: &Point) -> Prior {
    let Some(v) = std::fs::read_to_string(path)
        .ok()
        .and_then(|t| crate::json::parse(&t).ok())
    else {
        return Prior::None;
    };
    let Some(fresh) = serde_json::to_value(&p.scene).ok().map(|s| reparse(&s)) else {
        return Prior::None;
    };
    let same = fresh
        .as_object()
        .is_some_and(|f| f.iter().all(|(k, x)| v["params"].get(k) == Some(x)));
    match (
        v["complete"] == json!(true) && same,
        predates_converged_theory(&v),
        v.get("error_estimator").is_none(),
    ) {
        (true, false, false) => Prior::Reusable(v),
        (true, true, _) => Prior::OldTheory,
        (true, false, true) => Prior::OldErrors,
        (false, ..) => Prior::None,
    }
}

/// Runs one point and writes its result file; the result as read back, or why there is none.
fn run_point(
    p: &Point,
    opt: &Options,
    inner_threads: usize,
    stop: &Arc<AtomicBool>,
) -> Result<Value, String> {
    if stop.load(Ordering::Relaxed) {
        return Err("not started (stopped by a signal)".into());
    }
    let mut scene = p.scene.clone();
    scene.threads = scene.threads.or(Some(inner_threads));
    let ctl = Control {
        collisions: AtomicU64::new(0),
        stop: stop.clone(),
        ..Control::default()
    };
    let outcome = run::run(&scene, &ctl).map_err(|e| match e {
        RunFailure::BadInput(s) | RunFailure::Runtime(s) => s,
    })?;
    // The point's own scene (threads as the scene gave them) goes into params, so that params
    // do not depend on how the sweep was spread; performance.threads records what ran.
    let mut result = report::result(&p.scene, &outcome, &opt.command);
    if let Value::Object(m) = &mut result {
        let values: Map<String, Value> = p
            .values
            .iter()
            .map(|(k, v)| (k.name().to_string(), v.to_json()))
            .collect();
        m.insert(
            "sweep".into(),
            json!({ "point": p.name, "index": p.index, "values": values, "config": opt.config }),
        );
    }
    let path = point_path(&opt.out_dir, &p.name);
    let sink = OutputSink::open(Some(&path))?;
    sink.write(&result)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(reparse(&result))
}

/// Threads of the whole sweep (`None`: all cores).
fn total_threads(t: Option<usize>) -> usize {
    t.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1)
}

/// One line on standard error per finished point.
fn progress(k: usize, n: usize, p: &Point, r: &Result<Value, String>) {
    match r {
        Ok(v) => eprintln!(
            "dsmc sweep: [{k}/{n}] {}: D/D_E = {:.5} +- {:.5}, {:.1} s{}",
            p.name,
            v["measured"]["D_over_DE"]["mean"]
                .as_f64()
                .unwrap_or(f64::NAN),
            v["measured"]["D_over_DE"]["stderr"]
                .as_f64()
                .unwrap_or(f64::NAN),
            v["performance"]["wall_s"].as_f64().unwrap_or(0.0),
            if v["complete"] == json!(true) {
                ""
            } else {
                " (incomplete)"
            }
        ),
        Err(e) => eprintln!("dsmc sweep: [{k}/{n}] {}: {e}", p.name),
    }
}

/// Runs the points of a plan (its shard of them), skipping finished ones, and writes the
/// summary. `stop` (set by a signal) stops running points at their next step and keeps the
/// remaining ones from starting.
pub fn execute(
    plan: &Plan,
    opt: &Options,
    stop: &Arc<AtomicBool>,
) -> Result<SweepOutcome, SweepError> {
    let start = Instant::now();
    let points_dir = opt.out_dir.join("points");
    std::fs::create_dir_all(&points_dir).map_err(|e| {
        SweepError::BadInput(format!(
            "flag --out-dir = {}: cannot be created ({e})",
            opt.out_dir.display()
        ))
    })?;
    let mine: Vec<&Point> = plan
        .points
        .iter()
        .filter(|p| opt.shard.is_none_or(|s| s.contains(p.index)))
        .collect();
    let mut old_theory = Vec::new();
    let mut old_errors = Vec::new();
    let done: Vec<Option<Value>> = mine
        .iter()
        .map(|p| {
            if opt.force {
                return None;
            }
            match existing(&point_path(&opt.out_dir, &p.name), p) {
                Prior::Reusable(v) => Some(v),
                Prior::OldTheory => {
                    old_theory.push(p.name.as_str());
                    None
                }
                Prior::OldErrors => {
                    old_errors.push(p.name.as_str());
                    None
                }
                Prior::None => None,
            }
        })
        .collect();
    if !opt.quiet && !old_theory.is_empty() {
        eprintln!(
            "dsmc sweep: {} complete point results predate the converged theory (their \
             D_over_DE_galerkin is the five-function value): running them again: {}",
            old_theory.len(),
            old_theory.join(", ")
        );
    }
    if !opt.quiet && !old_errors.is_empty() {
        eprintln!(
            "dsmc sweep: {} complete point results predate the honest error bars (no \
             error_estimator: sd/sqrt(n)): running them again: {}",
            old_errors.len(),
            old_errors.join(", ")
        );
    }
    let todo: Vec<&Point> = mine
        .iter()
        .zip(&done)
        .filter(|(_, d)| d.is_none())
        .map(|(p, _)| *p)
        .collect();
    let skipped = mine.len() - todo.len();
    if !opt.quiet && skipped > 0 {
        eprintln!(
            "dsmc sweep: {skipped} of {} points already done (complete result files); --force reruns them",
            mine.len()
        );
    }
    // Points run side by side, each on an equal share of the threads; how they are spread
    // changes no result (every random stream is a function of the point's seed). Plain threads
    // pull the points: a rayon worker that waits for a point's own pool would steal and start
    // further points, so that all of them would run at once.
    let threads = total_threads(opt.threads);
    let side_by_side = threads.min(todo.len()).max(1);
    let inner = threads.div_ceil(side_by_side);
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let results: Mutex<BTreeMap<usize, Result<Value, String>>> = Mutex::new(BTreeMap::new());
    std::thread::scope(|scope| {
        for _ in 0..side_by_side {
            scope.spawn(|| {
                while let Some(p) = todo.get(next.fetch_add(1, Ordering::Relaxed)) {
                    let r = run_point(p, opt, inner, stop);
                    let k = finished.fetch_add(1, Ordering::Relaxed) + 1;
                    if !opt.quiet {
                        progress(k, todo.len(), p, &r);
                    }
                    if let Ok(mut m) = results.lock() {
                        m.insert(p.index, r);
                    }
                }
            });
        }
    });
    let mut fresh = results.into_inner().unwrap_or_default();
    let mut incomplete = Vec::new();
    let rows: Vec<Value> = mine
        .iter()
        .zip(done)
        .map(|(p, d)| {
            let result = d.or_else(|| fresh.remove(&p.index).and_then(Result::ok));
            let row = row(p, result.as_ref());
            if row["complete"] != json!(true) {
                incomplete.push(p.name.clone());
            }
            row
        })
        .collect();
    let mut summary = header(plan, &opt.config);
    summary.insert(
        "shard".into(),
        opt.shard
            .map_or(Value::Null, |s| json!(format!("{}/{}", s.k, s.n))),
    );
    summary.insert("rows".into(), Value::Array(rows));
    summary.insert(
        "run".into(),
        json!({
            "ran": todo.len(), "skipped": skipped, "incomplete": incomplete,
            "threads": threads, "points_side_by_side": side_by_side, "wall_s": start.elapsed().as_secs_f64(),
        }),
    );
    let summary = Value::Object(summary);
    let stem = opt.shard.map_or("summary".to_string(), |s| s.file_stem());
    let (summary_json, summary_csv) =
        write_summary(&opt.out_dir, &stem, &summary).map_err(SweepError::Failure)?;
    Ok(SweepOutcome {
        summary,
        ran: todo.len(),
        skipped,
        incomplete,
        summary_json,
        summary_csv,
    })
}
