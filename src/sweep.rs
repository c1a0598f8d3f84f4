//! Parameter sweeps: the Cartesian product of a scene's `"sweep"` lists and ranges, run in parallel with one result file per point, a summary (JSON and CSV), shards for clusters and their merge.
//!
//! A sweep scene is an ordinary scene with a `"sweep"` object, e.g.
//! `"sweep": {"eps": [0.5, 0.9], "beta": {"from": -0.5, "to": 1.0, "steps": 4}}`.
//! Each key is one of [`Param::ALL`]; its value is a non-empty list, or an inclusive range of
//! `steps` evenly spaced numbers (range values are rounded to 12 significant digits, so that
//! `0.1 + 2 * 0.1` is the point `0.3`). The points are the Cartesian product taken in the
//! order of [`Param::ALL`], the first parameter varying slowest; a point's index is its
//! position in that product and its name joins `param=value` in the same order
//! (`eps=0.5_beta=-0.5`). Every point is the base scene with its values substituted, resolved
//! by [`Scene::resolve`]; the whole sweep is validated before anything is run or written.
//!
//! Output of `dsmc sweep --out-dir DIR`: `DIR/points/<name>.json` (the result file of each
//! point, `dsmc-result/1` with an added `sweep` key) and `DIR/summary.json`, `DIR/summary.csv`
//! (one row per point, in index order). A point whose result file exists, is complete and was
//! made from the same resolved scene is not run again (unless forced): an interrupted sweep
//! resumes. With `--shard K/N` only the points with `index % N == K - 1` run and the summary is
//! `summary-shard-K-of-N.{json,csv}`; `dsmc merge` joins shard summaries into the summary of
//! the whole sweep.
//!
//! Reproducibility: a point's result depends only on its resolved scene (its seed included),
//! never on which points run beside it or on thread counts. Summaries are pure functions of the
//! result files, so a merged summary equals the unsharded one except for what [`comparable`]
//! removes: the `run` object (counts and wall time of one invocation) and each row's `wall_s`.

use crate::cli::OutputSink;
use crate::dsmc::Control;
use crate::report;
use crate::run::{self, RunFailure};
use crate::scene::{Method, Mode, Scene, SceneError, SceneFile};
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Schema name of a sweep summary.
pub const SUMMARY_SCHEMA: &str = "dsmc-sweep/1";

/// At most this many points in one sweep (a guard against a typo in `steps`).
pub const MAX_POINTS: usize = 100_000;

#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Scene file with a "sweep" object (lists or ranges of parameters).
    #[arg(long)]
    pub config: PathBuf,
    /// Output directory: points/<name>.json and the summary.
    #[arg(long, default_value = "sweep-out")]
    pub out_dir: PathBuf,
    /// K/N: run only the K-th (1-based) of N slices of the points (index % N == K - 1).
    #[arg(long)]
    pub shard: Option<String>,
    /// Rerun points whose result exists.
    #[arg(long)]
    pub force: bool,
    /// No progress lines and no warnings on standard error.
    #[arg(long)]
    pub quiet: bool,
    /// Worker threads for the whole sweep (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// Summary files (JSON) of shards, or sweep output directories.
    pub inputs: Vec<PathBuf>,
    /// Output: a directory (gets summary.json and summary.csv) or a file X.json (gets X.json and X.csv).
    #[arg(long)]
    pub out: PathBuf,
}

/// A sweepable scene parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Param {
    Mode,
    Method,
    Eps,
    Beta,
    Q,
    Particles,
    CollisionsPerParticle,
    Transient,
    Replicas,
    Seed,
}

/// What kind of values a parameter takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Real,
    Count,
    Text(&'static [&'static str]),
}

impl Param {
    /// Every sweepable parameter, in the order of the product (first varies slowest).
    pub const ALL: [Param; 10] = [
        Param::Mode,
        Param::Method,
        Param::Eps,
        Param::Beta,
        Param::Q,
        Param::Particles,
        Param::CollisionsPerParticle,
        Param::Transient,
        Param::Replicas,
        Param::Seed,
    ];

    /// The scene field (and sweep key) of the parameter.
    pub fn name(self) -> &'static str {
        match self {
            Param::Mode => "mode",
            Param::Method => "method",
            Param::Eps => "eps",
            Param::Beta => "beta",
            Param::Q => "q",
            Param::Particles => "particles",
            Param::CollisionsPerParticle => "collisions_per_particle",
            Param::Transient => "transient",
            Param::Replicas => "replicas",
            Param::Seed => "seed",
        }
    }

    fn kind(self) -> Kind {
        match self {
            Param::Mode => Kind::Text(&["hcs", "thermostat"]),
            Param::Method => Kind::Text(&["dsmc", "md"]),
            Param::Eps
            | Param::Beta
            | Param::Q
            | Param::CollisionsPerParticle
            | Param::Transient => Kind::Real,
            Param::Particles | Param::Replicas | Param::Seed => Kind::Count,
        }
    }

    fn from_name(s: &str) -> Option<Param> {
        Param::ALL.into_iter().find(|p| p.name() == s)
    }
}

/// One value of a swept parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum SweepValue {
    Real(f64),
    Count(u64),
    Text(String),
}

impl SweepValue {
    pub fn to_json(&self) -> Value {
        match self {
            SweepValue::Real(x) => json!(x),
            SweepValue::Count(n) => json!(n),
            SweepValue::Text(s) => json!(s),
        }
    }
}

impl std::fmt::Display for SweepValue {
    /// The shortest text that reads back as the same value (`0.3`, `1`, `-0.9`, `hcs`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SweepValue::Real(x) => write!(f, "{x}"),
            SweepValue::Count(n) => write!(f, "{n}"),
            SweepValue::Text(s) => f.write_str(s),
        }
    }
}

/// One swept parameter and its values, in sweep order.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub param: Param,
    pub values: Vec<SweepValue>,
}

/// One point of the product: its index, stable name, values and resolved scene.
#[derive(Clone, Debug)]
pub struct Point {
    pub index: usize,
    pub name: String,
    pub values: Vec<(Param, SweepValue)>,
    pub scene: Scene,
}

/// A validated sweep: the base scene (without its `sweep`), the axes and every point.
#[derive(Clone, Debug)]
pub struct Plan {
    pub base: SceneFile,
    pub axes: Vec<Axis>,
    pub points: Vec<Point>,
}

/// Why a sweep or merge could not be done: bad input (exit status 2, nothing written) or a
/// failure while running or writing (exit status 1).
#[derive(Clone, Debug, PartialEq)]
pub enum SweepError {
    BadInput(String),
    Failure(String),
}

impl std::fmt::Display for SweepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SweepError::BadInput(s) => write!(f, "bad input: {s}"),
            SweepError::Failure(s) => write!(f, "failed: {s}"),
        }
    }
}

impl SweepError {
    pub fn exit_status(&self) -> u8 {
        match self {
            SweepError::BadInput(_) => 2,
            SweepError::Failure(_) => 1,
        }
    }
}

fn bad(field: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> SceneError {
    SceneError {
        field: field.to_string(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

/// Rounds a range value to 12 significant digits: `from + i * step` carries round-off that
/// would otherwise show up in names (`0.30000000000000004`) and in the scenes.
fn tidy(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

/// One list element or range value of `param`, checked for its kind.
fn value_of(param: Param, v: &Value) -> Result<SweepValue, SceneError> {
    let field = format!("scene field `sweep.{}`", param.name());
    match param.kind() {
        Kind::Text(allowed) => match v.as_str() {
            Some(s) if allowed.contains(&s) => Ok(SweepValue::Text(s.to_string())),
            _ => Err(bad(&field, v, format!("one of {}", allowed.join(", ")))),
        },
        Kind::Real => match v.as_f64() {
            Some(x) if x.is_finite() => Ok(SweepValue::Real(x)),
            _ => Err(bad(&field, v, "a finite number")),
        },
        Kind::Count => count_of(&field, v.as_f64(), v),
    }
}

/// A whole non-negative number (written `2000` or `2000.0`).
fn count_of(
    field: &str,
    x: Option<f64>,
    shown: impl std::fmt::Display,
) -> Result<SweepValue, SceneError> {
    match x {
        Some(x) if x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x < 2f64.powi(63) => {
            Ok(SweepValue::Count(x as u64))
        }
        _ => Err(bad(field, shown, "a whole non-negative number")),
    }
}

/// The values of one sweep entry: a list, or `{"from": a, "to": b, "steps": n}`.
fn axis_values(param: Param, spec: &Value) -> Result<Vec<SweepValue>, SceneError> {
    let key = format!("sweep.{}", param.name());
    let field = format!("scene field `{key}`");
    let sub = |k: &str| format!("scene field `{key}.{k}`");
    let values = match spec {
        Value::Array(list) => {
            if list.is_empty() {
                return Err(bad(&field, "[]", "a non-empty list"));
            }
            list.iter()
                .map(|v| value_of(param, v))
                .collect::<Result<Vec<_>, _>>()?
        }
        Value::Object(range) => {
            if let Kind::Text(_) = param.kind() {
                return Err(bad(
                    &field,
                    spec,
                    "a list of strings (a range needs numbers)",
                ));
            }
            if let Some(k) = range
                .keys()
                .find(|k| !["from", "to", "steps"].contains(&k.as_str()))
            {
                return Err(bad(
                    &sub(k),
                    &range[k],
                    "a range has only the keys from, to, steps",
                ));
            }
            let num = |k: &str| -> Result<f64, SceneError> {
                range
                    .get(k)
                    .and_then(Value::as_f64)
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        bad(
                            &sub(k),
                            range.get(k).unwrap_or(&Value::Null),
                            "a finite number (required)",
                        )
                    })
            };
            let (from, to) = (num("from")?, num("to")?);
            let steps = match range.get("steps").and_then(Value::as_u64) {
                Some(n) if (1..=MAX_POINTS as u64).contains(&n) => n as usize,
                _ => {
                    return Err(bad(
                        &sub("steps"),
                        range.get("steps").unwrap_or(&Value::Null),
                        format!(
                            "a whole number in [1, {MAX_POINTS}] (the number of points, ends included)"
                        ),
                    ));
                }
            };
            if steps == 1 && from != to {
                return Err(bad(
                    &sub("steps"),
                    1,
                    "at least 2 when from != to (both ends are points)",
                ));
            }
            let at = |i: usize| {
                if steps == 1 {
                    from
                } else {
                    tidy(from + (to - from) * i as f64 / (steps - 1) as f64)
                }
            };
            (0..steps)
                .map(|i| match param.kind() {
                    Kind::Count => count_of(
                        &field,
                        Some(at(i)),
                        format!(
                            "{} (point {} of the range; choose steps so that every point is whole)",
                            at(i),
                            i + 1
                        ),
                    ),
                    _ => Ok(SweepValue::Real(at(i))),
                })
                .collect::<Result<Vec<_>, _>>()?
        }
        _ => {
            return Err(bad(
                &field,
                spec,
                "a list [..] or a range {\"from\": a, \"to\": b, \"steps\": n}",
            ));
        }
    };
    for (i, v) in values.iter().enumerate() {
        if values[..i].iter().any(|w| w.to_string() == v.to_string()) {
            return Err(bad(
                &field,
                v,
                "each value once (two points would share one name and one result file)",
            ));
        }
    }
    Ok(values)
}

/// The axes of a `"sweep"` object, in the order of [`Param::ALL`].
fn axes_of(sweep: &Value) -> Result<Vec<Axis>, SceneError> {
    let Value::Object(map) = sweep else {
        return Err(bad(
            "scene field `sweep`",
            sweep,
            "an object of parameter lists or ranges",
        ));
    };
    if map.is_empty() {
        return Err(bad("scene field `sweep`", "{}", "at least one parameter"));
    }
    let names: Vec<&str> = Param::ALL.iter().map(|p| p.name()).collect();
    if let Some(k) = map.keys().find(|k| Param::from_name(k).is_none()) {
        return Err(bad(
            &format!("scene field `sweep.{k}`"),
            "(present)",
            format!("a sweepable parameter: {}", names.join(", ")),
        ));
    }
    Param::ALL
        .iter()
        .filter_map(|&p| {
            map.get(p.name()).map(|spec| {
                Ok(Axis {
                    param: p,
                    values: axis_values(p, spec)?,
                })
            })
        })
        .collect()
}

/// Every combination of the axes' values, in product order (last axis fastest).
fn combinations(axes: &[Axis]) -> Vec<Vec<(Param, SweepValue)>> {
    let mut out: Vec<Vec<(Param, SweepValue)>> = vec![Vec::new()];
    for a in axes {
        out = out
            .into_iter()
            .flat_map(|head| {
                a.values.iter().map(move |v| {
                    let mut p = head.clone();
                    p.push((a.param, v.clone()));
                    p
                })
            })
            .collect();
    }
    out
}

/// The stable name of a point: `param=value` joined by `_` in sweep order.
pub fn point_name(values: &[(Param, SweepValue)]) -> String {
    values
        .iter()
        .map(|(p, v)| format!("{}={v}", p.name()))
        .collect::<Vec<_>>()
        .join("_")
}

/// Substitutes a point's values into the base scene.
fn substitute(base: &SceneFile, values: &[(Param, SweepValue)]) -> SceneFile {
    let mut f = base.clone();
    for (p, v) in values {
        match (p, v) {
            (Param::Mode, SweepValue::Text(s)) => {
                f.mode = Some(if s == "hcs" {
                    Mode::Hcs
                } else {
                    Mode::Thermostat
                })
            }
            (Param::Method, SweepValue::Text(s)) => {
                // A sweep over the method shares one base scene: its `md` block belongs to the
                // MD points and its `density` to the DSMC points.
                if s == "md" {
                    f.method = Some(Method::Md);
                    f.density = None;
                } else {
                    f.method = Some(Method::Dsmc);
                    f.md = None;
                }
            }
            (Param::Eps, SweepValue::Real(x)) => f.eps = Some(*x),
            (Param::Beta, SweepValue::Real(x)) => f.beta = Some(*x),
            (Param::Q, SweepValue::Real(x)) => f.q = Some(*x),
            (Param::CollisionsPerParticle, SweepValue::Real(x)) => {
                f.collisions_per_particle = Some(*x)
            }
            (Param::Transient, SweepValue::Real(x)) => f.transient = Some(*x),
            (Param::Particles, SweepValue::Count(n)) => f.particles = Some(*n),
            (Param::Replicas, SweepValue::Count(n)) => f.replicas = Some(*n),
            (Param::Seed, SweepValue::Count(n)) => f.seed = Some(*n),
            // axis_values gives every parameter values of its own kind
            _ => unreachable!("value of the wrong kind for {}", p.name()),
        }
    }
    f
}

/// Resolves one point, with errors naming `sweep.<param>` and the point, and the checks that
/// `run::run` would otherwise only make once the point starts (so that nothing runs at all).
fn resolve_point(
    base: &SceneFile,
    index: usize,
    values: Vec<(Param, SweepValue)>,
) -> Result<Point, SceneError> {
    let name = point_name(&values);
    let f = substitute(base, &values);
    let flags: BTreeMap<String, String> = values
        .iter()
        .map(|(p, _)| (p.name().to_string(), format!("sweep.{}", p.name())))
        .collect();
    let in_point = |mut e: SceneError| {
        if let Some(param) = e.field.strip_prefix("flag sweep.") {
            e.field = format!("scene field `sweep.{param}`");
        }
        e.allowed = format!("{} (sweep point {name})", e.allowed);
        e
    };
    let scene = Scene::resolve(&f, &flags).map_err(in_point)?;
    let late = |what: &str, msg: String| {
        in_point(bad(&format!("scene field `{what}`"), "(as resolved)", msg))
    };
    run::noise_setting(&scene).map_err(|e| late("thermostat", e.to_string()))?;
    if scene.method == Method::Md {
        run::md_config(&scene)
            .validate()
            .map_err(|e| late("method", e.to_string()))?;
    }
    Ok(Point {
        index,
        name,
        values,
        scene,
    })
}

/// Parses and validates a sweep scene: every point is resolved before anything runs.
pub fn plan(text: &str) -> Result<Plan, SceneError> {
    let mut base = SceneFile::parse(text)?;
    let sweep = base.sweep.take().ok_or_else(|| {
        bad(
            "scene field `sweep`",
            "(missing)",
            "a sweep scene needs a \"sweep\" object of parameter lists or ranges",
        )
    })?;
    let axes = axes_of(&sweep)?;
    let total: usize = axes
        .iter()
        .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
        .unwrap_or(usize::MAX);
    if total > MAX_POINTS {
        return Err(bad(
            "scene field `sweep`",
            format!("{total} points"),
            format!("at most {MAX_POINTS} points"),
        ));
    }
    let points = combinations(&axes)
        .into_iter()
        .enumerate()
        .map(|(i, values)| resolve_point(&base, i, values))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Plan { base, axes, points })
}

/// The slice `K/N` of a sweep: points with `index % N == K - 1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

impl Shard {
    pub fn parse(s: &str) -> Result<Shard, SceneError> {
        let allowed = "K/N with whole numbers 1 <= K <= N (e.g. 3/8)";
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| bad("flag --shard", s, allowed))?;
        match (k.trim().parse::<usize>(), n.trim().parse::<usize>()) {
            (Ok(k), Ok(n)) if k >= 1 && k <= n => Ok(Shard { k, n }),
            _ => Err(bad("flag --shard", s, allowed)),
        }
    }
    pub fn contains(&self, index: usize) -> bool {
        index % self.n == self.k - 1
    }
    fn file_stem(&self) -> String {
        format!("summary-shard-{}-of-{}", self.k, self.n)
    }
}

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

/// JSON as written and read back: rows are always built from parsed text, so that a row made
/// right after a run and one made from the file later are the same to the last bit.
fn reparse(v: &Value) -> Value {
    serde_json::to_string(v)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null)
}

/// The existing result of a point, if it is complete and was made from the same scene.
fn existing(path: &Path, p: &Point) -> Option<Value> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: Value = serde_json::from_str(&text).ok()?;
    let fresh = reparse(&serde_json::to_value(&p.scene).ok()?);
    let same = fresh
        .as_object()?
        .iter()
        .all(|(k, x)| v["params"].get(k) == Some(x));
    (v["complete"] == json!(true) && same).then_some(v)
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

/// Measured quantities of a summary row (each as `<q>_mean`, `<q>_stderr`).
const MEASURED: [(&str, &str); 9] = [
    ("r", "1"),
    ("a20", "1"),
    ("a02", "1"),
    ("a11", "1"),
    ("bbar", "1"),
    ("D_over_DE", "D_E"),
    ("zeta_star", "1"),
    ("T", "scene energy"),
    ("R", "scene energy"),
];

/// Theory values of a summary row: (column, key in the result's theory block, unit, meaning).
const THEORY: [(&str, &str, &str, &str); 16] = [
    (
        "D_over_DE_maxwell",
        "D_over_DE_maxwell",
        "D_E",
        "eq:D_roughMax (HCS) / eq:D_termo with a20 = 0 (thermostat)",
    ),
    (
        "D_over_DE_sonine",
        "D_over_DE_sonine",
        "D_E",
        "eq:D_rough / eq:D_termo with the measured coefficients",
    ),
    (
        "D_over_DE_sonine_theory",
        "D_over_DE_sonine_theory",
        "D_E",
        "eq:D_rough / eq:D_termo with the Sonine-theory coefficients",
    ),
    (
        "D_over_DE_galerkin",
        "D_over_DE_galerkin",
        "D_E",
        "Galerkin Boltzmann-Lorentz, Maxwellian gas at r_maxwell",
    ),
    (
        "D_over_DE_galerkin_sonine",
        "D_over_DE_galerkin_sonine",
        "D_E",
        "Galerkin Boltzmann-Lorentz, gas with the Sonine-theory cumulants",
    ),
    (
        "r_maxwell",
        "r_maxwell",
        "1",
        "Maxwell r (eq:r_steady in the HCS)",
    ),
    (
        "zeta_star_maxwell",
        "zeta_star_maxwell",
        "1",
        "eq:psi_tr, Maxwell",
    ),
    (
        "zeta_star_sonine",
        "zeta_star_sonine",
        "1",
        "eq:psi_tr with the measured coefficients",
    ),
    (
        "zeta_star_sonine_theory",
        "zeta_star_sonine_theory",
        "1",
        "eq:psi_tr with the Sonine-theory coefficients",
    ),
    ("sonine_r", "sonine.r", "1", "linearised Sonine theory"),
    ("sonine_a20", "sonine.a20", "1", "linearised Sonine theory"),
    ("sonine_a02", "sonine.a02", "1", "linearised Sonine theory"),
    ("sonine_a11", "sonine.a11", "1", "linearised Sonine theory"),
    (
        "sonine_bbar",
        "sonine.bbar",
        "1",
        "linearised Sonine theory",
    ),
    (
        "a2_vne",
        "a2_vne",
        "1",
        "van Noije-Ernst a2 (smooth spheres only)",
    ),
    (
        "T_energy_balance",
        "T_energy_balance",
        "scene energy",
        "thermostat: eq:psi_tr energy balance with the measured coefficients",
    ),
];

/// Scene parameters of every row (whether swept or not), so that summaries of different sweeps
/// have the same columns and can be joined.
const SCENE_COLUMNS: [(&str, &str); 10] = [
    ("mode", "hcs | thermostat"),
    ("method", "dsmc | md"),
    ("eps", "1"),
    ("beta", "1"),
    ("q", "1"),
    ("particles", "count"),
    ("collisions_per_particle", "collisions per particle"),
    ("transient", "collisions per particle"),
    ("replicas", "count"),
    ("seed", "1"),
];

/// The columns of a summary: name, unit, meaning.
pub fn columns() -> Vec<(String, String, String)> {
    let mut c = vec![
        (
            "index".into(),
            "1".into(),
            "position of the point in the sweep's product (0-based)".into(),
        ),
        (
            "point".into(),
            "-".into(),
            "name of the point (its result file is points/<point>.json)".into(),
        ),
    ];
    c.extend(SCENE_COLUMNS.iter().map(|(n, u)| {
        (
            n.to_string(),
            u.to_string(),
            "resolved scene value".to_string(),
        )
    }));
    for (q, u) in MEASURED {
        c.push((format!("{q}_mean"), u.into(), format!("measured {q}, mean")));
        c.push((
            format!("{q}_stderr"),
            u.into(),
            format!("measured {q}, one standard error"),
        ));
    }
    c.extend(
        THEORY
            .iter()
            .map(|(n, _, u, m)| (n.to_string(), u.to_string(), m.to_string())),
    );
    c.push((
        "complete".into(),
        "bool".into(),
        "the point ran to the end (false: failed, stopped or not started)".into(),
    ));
    c.push((
        "state_reached".into(),
        "bool".into(),
        "scaling (HCS) or steady (thermostat) state reached in the window".into(),
    ));
    c.push((
        "wall_s".into(),
        "s".into(),
        "wall time of the point's run".into(),
    ));
    c
}

/// The summary row of a point, from its result (as read back) or without one.
fn row(p: &Point, result: Option<&Value>) -> Value {
    let mut m = Map::new();
    m.insert("index".into(), json!(p.index));
    m.insert("point".into(), json!(p.name));
    let scene = reparse(&serde_json::to_value(&p.scene).unwrap_or(Value::Null));
    for (c, _) in SCENE_COLUMNS {
        m.insert(c.into(), scene[c].clone());
    }
    let null = Value::Null;
    let r = result.unwrap_or(&null);
    let num = |v: &Value| v.as_f64().map_or(Value::Null, |x| json!(x));
    for (q, _) in MEASURED {
        m.insert(format!("{q}_mean"), num(&r["measured"][q]["mean"]));
        m.insert(format!("{q}_stderr"), num(&r["measured"][q]["stderr"]));
    }
    for (c, key, _, _) in THEORY {
        let v = key.split('.').fold(&r["theory"], |v, k| &v[k]);
        m.insert(c.into(), num(v));
    }
    let reached = r["scaling_state"]["reached"]
        .as_bool()
        .or(r["steady_state"]["reached"].as_bool());
    m.insert(
        "complete".into(),
        json!(r["complete"].as_bool().unwrap_or(false)),
    );
    m.insert(
        "state_reached".into(),
        reached.map_or(Value::Null, |b| json!(b)),
    );
    m.insert("wall_s".into(), num(&r["performance"]["wall_s"]));
    Value::Object(m)
}

/// The header of a summary: what identifies the sweep (equal across its shards).
fn header(plan: &Plan, config: &str) -> Map<String, Value> {
    let mut base = serde_json::to_value(&plan.base).unwrap_or(Value::Null);
    if let Value::Object(b) = &mut base {
        b.retain(|_, v| !v.is_null());
    }
    let axes: Vec<Value> = plan
        .axes
        .iter()
        .map(|a| json!({ "name": a.param.name(), "values": a.values.iter().map(SweepValue::to_json).collect::<Vec<_>>() }))
        .collect();
    let cols: Vec<Value> = columns()
        .into_iter()
        .map(|(n, u, m)| json!({ "name": n, "unit": u, "meaning": m }))
        .collect();
    let mut h = Map::new();
    h.insert("schema".into(), json!(SUMMARY_SCHEMA));
    h.insert(
        "description".into(),
        json!(plan.base.description.clone().unwrap_or_default()),
    );
    h.insert("config".into(), json!(config));
    h.insert(
        "order".into(),
        json!("Cartesian product of the axes, first axis slowest; index = position in it"),
    );
    h.insert("axes".into(), Value::Array(axes));
    h.insert("points_total".into(), json!(plan.points.len()));
    h.insert("base_scene".into(), base);
    h.insert("columns".into(), Value::Array(cols));
    h
}

/// The summary with what differs between equivalent runs removed: the `run` object and each
/// row's `wall_s`. A merged summary and the unsharded sweep's summary have equal
/// `comparable` values (and [`csv_text`] of them is then byte-identical too).
pub fn comparable(summary: &Value) -> Value {
    let mut s = summary.clone();
    if let Value::Object(m) = &mut s {
        m.remove("run");
        if let Some(Value::Array(rows)) = m.get_mut("rows") {
            for r in rows {
                if let Value::Object(r) = r {
                    r.insert("wall_s".into(), Value::Null);
                }
            }
        }
    }
    s
}

fn cell(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::String(s) => s.clone(),
        Value::Number(n) => n
            .as_f64()
            .filter(|_| !n.is_u64() && !n.is_i64())
            .map_or(n.to_string(), |x| format!("{x}")),
        other => other.to_string(),
    }
}

/// The CSV form of a summary: `#` comment lines (what it is, the units), the column names, and
/// one line per row. Empty cells: not measured or not defined.
pub fn csv_text(summary: &Value) -> String {
    let cols = columns();
    let mut out = format!(
        "# {SUMMARY_SCHEMA} summary of {} ({} points): {}\n",
        cell(&summary["config"]),
        cell(&summary["points_total"]),
        cell(&summary["description"])
    );
    if let Some(s) = summary["shard"].as_str() {
        out += &format!("# shard {s}: rows with index % N == K - 1 only\n");
    }
    let units: Vec<String> = cols
        .iter()
        .filter(|c| c.1 != "1" && c.1 != "-")
        .map(|c| format!("{} [{}]", c.0, c.1))
        .collect();
    out += &format!(
        "# units: dimensionless unless listed: {}\n",
        units.join(", ")
    );
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    let _ = w.write_record(cols.iter().map(|c| c.0.as_str()));
    for r in summary["rows"].as_array().into_iter().flatten() {
        let _ = w.write_record(cols.iter().map(|c| cell(&r[c.0.as_str()])));
    }
    out + &String::from_utf8_lossy(&w.into_inner().unwrap_or_default())
}

/// Writes text atomically (temporary file beside the target, then rename).
fn write_atomic(path: &Path, text: &str) -> Result<(), String> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Writes a summary as `<stem>.json` and `<stem>.csv` in `dir`.
fn write_summary(dir: &Path, stem: &str, summary: &Value) -> Result<(PathBuf, PathBuf), String> {
    let json_path = dir.join(format!("{stem}.json"));
    let csv_path = dir.join(format!("{stem}.csv"));
    let text = serde_json::to_string_pretty(summary).map_err(|e| e.to_string())? + "\n";
    write_atomic(&json_path, &text)?;
    write_atomic(&csv_path, &csv_text(summary))?;
    Ok((json_path, csv_path))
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
    let done: Vec<Option<Value>> = mine
        .iter()
        .map(|p| {
            if opt.force {
                None
            } else {
                existing(&point_path(&opt.out_dir, &p.name), p)
            }
        })
        .collect();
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

/// Reads one merge input: a summary file, or a sweep directory (its shard summaries, else its
/// `summary.json`).
fn merge_inputs(path: &Path) -> Result<Vec<PathBuf>, SweepError> {
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let entries = std::fs::read_dir(path).map_err(|e| {
        SweepError::BadInput(format!(
            "merge input {}: cannot be read ({e})",
            path.display()
        ))
    })?;
    let mut shards: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("summary-shard-") && n.ends_with(".json"))
        })
        .collect();
    shards.sort();
    if shards.is_empty() {
        let whole = path.join("summary.json");
        if !whole.is_file() {
            return Err(SweepError::BadInput(format!(
                "merge input {}: a directory without summary-shard-*.json or summary.json",
                path.display()
            )));
        }
        shards.push(whole);
    }
    Ok(shards)
}

/// Joins summaries of one sweep (shards, in any order, possibly overlapping) into the summary of
/// the whole sweep. Every point must be covered; a point in two inputs must have the same row.
pub fn merge(summaries: &[(String, Value)]) -> Result<Value, SweepError> {
    let bad_in =
        |name: &str, what: String| SweepError::BadInput(format!("merge input {name}: {what}"));
    let Some((first_name, first)) = summaries.first() else {
        return Err(SweepError::BadInput(
            "no merge inputs given (summary files or sweep directories)".into(),
        ));
    };
    // What identifies the sweep: everything but the rows, the shard, the run and the path by
    // which the scene file was named (shards on a cluster may name it differently).
    let identity = |s: &Value| -> Value {
        let mut s = s.clone();
        if let Value::Object(m) = &mut s {
            for k in ["rows", "shard", "run", "config"] {
                m.remove(k);
            }
        }
        s
    };
    let id = identity(first);
    let mut rows: BTreeMap<u64, Value> = BTreeMap::new();
    let mut ran = 0;
    for (name, s) in summaries {
        if s["schema"] != json!(SUMMARY_SCHEMA) {
            return Err(bad_in(
                name,
                format!("schema {} (expected {SUMMARY_SCHEMA})", s["schema"]),
            ));
        }
        if identity(s) != id {
            return Err(bad_in(
                name,
                format!(
                    "a different sweep than {first_name} (its header, axes or base scene differ)"
                ),
            ));
        }
        ran += s["run"]["ran"].as_u64().unwrap_or(0);
        for r in s["rows"].as_array().into_iter().flatten() {
            let i = r["index"]
                .as_u64()
                .ok_or_else(|| bad_in(name, "a row without an index".into()))?;
            match rows.get(&i) {
                Some(old) if comparable_row(old) != comparable_row(r) => {
                    return Err(bad_in(
                        name,
                        format!(
                            "point {} differs from the same point in another input",
                            r["point"]
                        ),
                    ));
                }
                Some(_) => {}
                None => {
                    rows.insert(i, r.clone());
                }
            }
        }
    }
    let total = first["points_total"].as_u64().unwrap_or(0);
    let missing: Vec<u64> = (0..total).filter(|i| !rows.contains_key(i)).collect();
    if !missing.is_empty() {
        let shown: Vec<String> = missing.iter().take(10).map(|i| i.to_string()).collect();
        return Err(SweepError::BadInput(format!(
            "the inputs cover {} of {total} points; missing indices {}{} (is a shard missing?)",
            rows.len(),
            shown.join(", "),
            if missing.len() > 10 { ", ..." } else { "" }
        )));
    }
    let incomplete: Vec<Value> = rows
        .values()
        .filter(|r| r["complete"] != json!(true))
        .map(|r| r["point"].clone())
        .collect();
    let mut out = id.as_object().cloned().unwrap_or_default();
    out.insert("config".into(), first["config"].clone());
    out.insert("shard".into(), Value::Null);
    out.insert("rows".into(), Value::Array(rows.into_values().collect()));
    let inputs: Vec<&String> = summaries.iter().map(|(n, _)| n).collect();
    out.insert(
        "run".into(),
        json!({ "merged_from": inputs, "ran": ran, "incomplete": incomplete }),
    );
    Ok(Value::Object(out))
}

fn comparable_row(r: &Value) -> Value {
    let mut r = r.clone();
    if let Value::Object(m) = &mut r {
        m.insert("wall_s".into(), Value::Null);
    }
    r
}

/// `dsmc sweep`: exit status 0 when every point of the slice is complete, 2 on bad input
/// (nothing written), 1 when a point failed or the sweep was stopped.
pub fn sweep_command(a: &SweepArgs) -> u8 {
    match sweep_main(a) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("dsmc sweep: {e}");
            e.exit_status()
        }
    }
}

fn sweep_main(a: &SweepArgs) -> Result<u8, SweepError> {
    let bad_input = |e: SceneError| SweepError::BadInput(e.to_string());
    let text = std::fs::read_to_string(&a.config).map_err(|e| {
        SweepError::BadInput(format!(
            "flag --config = {}: cannot be read ({e})",
            a.config.display()
        ))
    })?;
    let shard = a
        .shard
        .as_deref()
        .map(Shard::parse)
        .transpose()
        .map_err(bad_input)?;
    if a.threads == Some(0) {
        return Err(bad_input(bad("flag --threads", 0, "at least 1")));
    }
    let plan = plan(&text).map_err(bad_input)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        if let Err(e) = signal_hook::flag::register(sig, stop.clone()) {
            eprintln!("dsmc sweep: warning: cannot watch signal {sig}: {e}");
        }
    }
    let opt = Options {
        out_dir: a.out_dir.clone(),
        shard,
        force: a.force,
        quiet: a.quiet,
        threads: a.threads,
        command: std::env::args().collect(),
        config: a.config.display().to_string(),
    };
    let out = execute(&plan, &opt, &stop)?;
    if !a.quiet {
        eprintln!(
            "dsmc sweep: {} points: {} run, {} skipped, {} incomplete; summary {} and {}",
            out.ran + out.skipped,
            out.ran,
            out.skipped,
            out.incomplete.len(),
            out.summary_json.display(),
            out.summary_csv.display()
        );
    }
    if !out.incomplete.is_empty() {
        eprintln!(
            "dsmc sweep: incomplete points (rerun the same command to resume): {}",
            out.incomplete.join(", ")
        );
        return Ok(1);
    }
    Ok(0)
}

/// `dsmc merge`: exit status 0 on success, 2 on bad input (unreadable or mismatched inputs,
/// points missing; nothing written), 1 when writing fails.
pub fn merge_command(a: &MergeArgs) -> u8 {
    match merge_main(a) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("dsmc merge: {e}");
            e.exit_status()
        }
    }
}

fn merge_main(a: &MergeArgs) -> Result<(), SweepError> {
    let mut summaries = Vec::new();
    for input in &a.inputs {
        for path in merge_inputs(input)? {
            let name = path.display().to_string();
            let text = std::fs::read_to_string(&path).map_err(|e| {
                SweepError::BadInput(format!("merge input {name}: cannot be read ({e})"))
            })?;
            let v: Value = serde_json::from_str(&text).map_err(|e| {
                SweepError::BadInput(format!("merge input {name}: not a summary (JSON: {e})"))
            })?;
            summaries.push((name, v));
        }
    }
    let merged = merge(&summaries)?;
    let (dir, stem) = match a.out.extension().and_then(|e| e.to_str()) {
        Some("json") => (
            a.out
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(Path::new("."))
                .to_path_buf(),
            a.out
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_else(|| "summary".into()),
        ),
        _ => (a.out.clone(), "summary".to_string()),
    };
    std::fs::create_dir_all(&dir).map_err(|e| {
        SweepError::BadInput(format!(
            "flag --out = {}: cannot be created ({e})",
            a.out.display()
        ))
    })?;
    let (j, c) = write_summary(&dir, &stem, &merged).map_err(SweepError::Failure)?;
    eprintln!(
        "dsmc merge: {} points from {} summaries -> {} and {}",
        merged["rows"].as_array().map_or(0, Vec::len),
        summaries.len(),
        j.display(),
        c.display()
    );
    Ok(())
}
