//! A sweep's plan: the swept parameters, their values, the points of the product and their resolved
//! scenes, and the shards.

use super::MAX_POINTS;
use crate::run::{self};
use crate::scene::{Method, Mode, Scene, SceneError, SceneFile};
use serde_json::{Value, json};
use std::collections::BTreeMap;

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
    IntruderMassRatio,
    IntruderSizeRatio,
    IntruderQ,
    IntruderEps,
    IntruderBeta,
    IntruderCount,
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
    pub const ALL: [Param; 16] = [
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
        Param::IntruderMassRatio,
        Param::IntruderSizeRatio,
        Param::IntruderQ,
        Param::IntruderEps,
        Param::IntruderBeta,
        Param::IntruderCount,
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
            Param::IntruderMassRatio => "intruder.mass_ratio",
            Param::IntruderSizeRatio => "intruder.size_ratio",
            Param::IntruderQ => "intruder.q",
            Param::IntruderEps => "intruder.eps",
            Param::IntruderBeta => "intruder.beta",
            Param::IntruderCount => "intruder.count",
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
            | Param::Transient
            | Param::IntruderMassRatio
            | Param::IntruderSizeRatio
            | Param::IntruderQ
            | Param::IntruderEps
            | Param::IntruderBeta => Kind::Real,
            Param::Particles | Param::Replicas | Param::Seed | Param::IntruderCount => Kind::Count,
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

pub(super) fn bad(
    field: &str,
    value: impl std::fmt::Display,
    allowed: impl Into<String>,
) -> SceneError {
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

/// Value `i` of the inclusive range of `steps` evenly spaced numbers from `from` to `to`,
/// rounded to 12 significant digits (the sweep's ranges, and any grid that names its points:
/// `range_value(0.1, 1.0, 46, 18)` is `0.46`, not `0.4600000000000001`).
pub fn range_value(from: f64, to: f64, steps: usize, i: usize) -> f64 {
    if steps <= 1 {
        return from;
    }
    let x = from + (to - from) * i as f64 / (steps - 1) as f64;
    // Round-off at a value that should be 0 is tiny against the range, not against the value:
    // `-0.9 + 1.9 * 9 / 19` is -1.1e-16, whose 12 significant digits keep it.
    if x.abs() <= 1e-12 * from.abs().max(to.abs()) {
        0.0
    } else {
        tidy(x)
    }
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
                .find(|k| !["from", "to", "steps", "scale"].contains(&k.as_str()))
            {
                return Err(bad(
                    &sub(k),
                    &range[k],
                    "a range has only the keys from, to, steps, scale",
                ));
            }
            let log = match range.get("scale") {
                None => false,
                Some(Value::String(x)) if x == "linear" => false,
                Some(Value::String(x)) if x == "log" => true,
                Some(v) => return Err(bad(&sub("scale"), v, "\"linear\" (default) or \"log\"")),
            };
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
            if log && !(from > 0.0 && to > 0.0) {
                return Err(bad(
                    &sub("from"),
                    format!("{from} to {to}"),
                    "a log range needs positive ends",
                ));
            }
            // a log range is evenly spaced in log10, each point rounded like a linear one
            let at = |i: usize| {
                if log {
                    tidy(10f64.powf(range_value(from.log10(), to.log10(), steps, i)))
                } else {
                    range_value(from, to, steps, i)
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

/// The base scene's intruder, created when a sweep gives it its first field.
fn intruder(f: &mut SceneFile) -> &mut crate::scene::IntruderFile {
    f.intruder.get_or_insert_with(Default::default)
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
            (Param::Transient, SweepValue::Real(x)) => {
                f.transient = Some(crate::scene::Transient::Collisions(*x))
            }
            (Param::Particles, SweepValue::Count(n)) => f.particles = Some(*n),
            (Param::Replicas, SweepValue::Count(n)) => f.replicas = Some(*n),
            (Param::Seed, SweepValue::Count(n)) => f.seed = Some(*n),
            (Param::IntruderMassRatio, SweepValue::Real(x)) => {
                intruder(&mut f).mass_ratio = Some(*x)
            }
            (Param::IntruderSizeRatio, SweepValue::Real(x)) => {
                intruder(&mut f).size_ratio = Some(*x)
            }
            (Param::IntruderQ, SweepValue::Real(x)) => intruder(&mut f).q = Some(*x),
            (Param::IntruderEps, SweepValue::Real(x)) => intruder(&mut f).eps = Some(*x),
            (Param::IntruderBeta, SweepValue::Real(x)) => intruder(&mut f).beta = Some(*x),
            (Param::IntruderCount, SweepValue::Count(n)) => intruder(&mut f).count = Some(*n),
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
    pub(super) fn file_stem(&self) -> String {
        format!("summary-shard-{}-of-{}", self.k, self.n)
    }
}
