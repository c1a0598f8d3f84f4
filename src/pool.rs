//! `dsmc pool R1.json R2.json ... --out POOLED.json`: one result from runs of the same scene
//! that differ only in their seed (a Slurm array, GNU parallel).
//!
//! What a pooled result is: the result a single run with all the inputs' replicas would have
//! written, as far as the files allow.
//! - `measured`, the state check (`scaling_state` / `steady_state`) and the batch correlation are
//!   recomputed from the pooled batch values by the estimators of a single run
//!   ([`report::measured`], [`report::state_check`]); `theory` is recomputed with the pooled
//!   coefficients ([`report::run_theory`]). Pooling one file gives its own numbers to the bit.
//! - `series` is averaged point by point, weighted by replicas (`T` as `10^log10_T`, as a run
//!   does; a key holding standard errors combines them as those of independent runs);
//!   `distributions` likewise, weighted by batches (each input's density is a mean over its
//!   batches), with the Sonine curves rebuilt from the pooled coefficients.
//! - `performance` is summed (`wall_s` is the compute time of all the runs together;
//!   `collisions_per_s`, `acceptance`, `collisions_per_particle_per_step` are recomputed; `threads`
//!   and `bytes_per_particle` are the largest of the inputs').
//! - `params.seed` is the list of the inputs' seeds, `params.replicas` the total; a `pool` object
//!   names the inputs. Keys the pool does not know are those of the first input.
//!
//! Refused as bad input (exit status 2, nothing written): a file that is not a result, a result
//! without `batches` (written before results carried them), inputs whose `mode`, `method`,
//! `version` or resolved `params` differ in anything but `seed`, `replicas` and `threads` (which do
//! not change what a replica computes), and a seed given twice (its replicas would count twice).

use crate::observe::{ReplicaRecord, columns, estimate};
use crate::report;
use crate::scene::{Scene, SceneFile};
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct PoolArgs {
    /// Result files of the same scene with different seeds.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Pooled result file (written atomically); standard output without it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No warnings on standard error.
    #[arg(long)]
    pub quiet: bool,
}

/// Why pooling failed: bad input (exit status 2) or a failure writing (exit status 1).
#[derive(Clone, Debug, PartialEq)]
pub enum PoolError {
    BadInput(String),
    Failure(String),
}

impl std::fmt::Display for PoolError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PoolError::BadInput(s) => write!(f, "bad input: {s}"),
            PoolError::Failure(s) => write!(f, "failed: {s}"),
        }
    }
}

/// Parameters that may differ between pooled runs.
const FREE_PARAMS: [&str; 3] = ["seed", "replicas", "threads"];

/// `dsmc pool`: exit status 0 on success, 2 on bad input (nothing written), 1 when writing fails.
pub fn pool_command(a: &PoolArgs) -> u8 {
    let argv: Vec<String> = std::env::args().collect();
    match pool_main(a, &argv) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("dsmc pool: {e}");
            match e {
                PoolError::BadInput(_) => 2,
                PoolError::Failure(_) => 1,
            }
        }
    }
}

fn pool_main(a: &PoolArgs, argv: &[String]) -> Result<(), PoolError> {
    let mut inputs = Vec::new();
    for p in &a.inputs {
        let name = p.display().to_string();
        let text = std::fs::read_to_string(p)
            .map_err(|e| PoolError::BadInput(format!("{name}: cannot be read ({e})")))?;
        let v: Value = crate::json::parse(&text).map_err(|e| {
            PoolError::BadInput(format!("{name}: not a dsmc result file (JSON: {e})"))
        })?;
        inputs.push((name, v));
    }
    let pooled = pool(&inputs, argv)?;
    let sink = crate::cli::OutputSink::open(a.out.as_deref()).map_err(PoolError::BadInput)?;
    if !a.quiet {
        for w in pooled["warnings"].as_array().into_iter().flatten() {
            eprintln!("dsmc pool: warning: {}", w.as_str().unwrap_or_default());
        }
        eprintln!(
            "dsmc pool: {} results, {} replicas, seeds {}",
            inputs.len(),
            pooled["params"]["replicas"],
            pooled["params"]["seed"]
        );
    }
    sink.write(&pooled)
        .map_err(|e| PoolError::Failure(format!("cannot write the pooled result: {e}")))
}

fn bad(s: String) -> PoolError {
    PoolError::BadInput(s)
}

/// The seeds of a result: a number, or the list of a pooled result.
fn seeds_of(name: &str, v: &Value) -> Result<Vec<u64>, PoolError> {
    match v {
        Value::Number(n) => n.as_u64().map(|s| vec![s]),
        Value::Array(a) => a.iter().map(Value::as_u64).collect(),
        _ => None,
    }
    .ok_or_else(|| {
        bad(format!(
            "{name}: params.seed = {v}: not a seed or a list of seeds"
        ))
    })
}

/// The first field (as a dotted path) where two values differ, with both values.
fn first_difference(a: &Value, b: &Value, path: &str) -> Option<(String, Value, Value)> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| {
                let null = Value::Null;
                first_difference(
                    x.get(k).unwrap_or(&null),
                    y.get(k).unwrap_or(&null),
                    &format!("{path}.{k}"),
                )
            })
        }
        _ if a == b => None,
        _ => Some((path.to_string(), a.clone(), b.clone())),
    }
}

/// What must be equal between pooled results: the params without the free ones.
fn identity(v: &Value) -> Value {
    let mut p = v["params"].clone();
    if let Value::Object(m) = &mut p {
        for k in FREE_PARAMS {
            m.remove(k);
        }
    }
    json!({ "mode": v["mode"], "method": v["method"], "version": v["version"], "params": p })
}

/// The scene of a result, resolved again from its `params` (the fields a scene file has), with
/// `replicas` replicas.
fn scene_of(name: &str, params: &Value, seed: u64, replicas: usize) -> Result<Scene, PoolError> {
    let known = match serde_json::to_value(SceneFile::default()) {
        Ok(Value::Object(m)) => m,
        _ => Map::new(),
    };
    let mut file = Map::new();
    for (k, v) in params.as_object().into_iter().flatten() {
        if known.contains_key(k) && !v.is_null() {
            file.insert(k.clone(), v.clone());
        }
    }
    if file.get("method") == Some(&json!("md")) {
        // an MD scene's density follows from its box (given, it is refused)
        file.remove("density");
    }
    file.remove("threads");
    file.insert("seed".into(), json!(seed));
    file.insert("replicas".into(), json!(replicas));
    let text = crate::json::to_string(&Value::Object(file)).unwrap_or_default();
    SceneFile::parse(&text)
        .and_then(|f| Scene::resolve(&f, &BTreeMap::new()))
        .map_err(|e| {
            bad(format!(
                "{name}: its params are not a scene this dsmc resolves ({e})"
            ))
        })
}

/// Pools results (`(name, parsed file)`, in the order given) into one result; `command` is
/// recorded as its command line.
pub fn pool(inputs: &[(String, Value)], command: &[String]) -> Result<Value, PoolError> {
    let Some((first_name, first)) = inputs.first() else {
        return Err(bad("no result files given".into()));
    };
    let mut records: Vec<ReplicaRecord> = Vec::new();
    let mut seeds: Vec<(u64, &str)> = Vec::new();
    let mut weights: Vec<f64> = Vec::new();
    let id = identity(first);
    for (name, v) in inputs {
        if v["schema"] != json!("dsmc-result/1") {
            return Err(bad(format!(
                "{name}: not a dsmc result file (schema {}, expected \"dsmc-result/1\")",
                v["schema"]
            )));
        }
        if let Some((field, x, y)) = first_difference(&id, &identity(v), "") {
            let field = field.trim_start_matches('.');
            return Err(bad(format!(
                "{name} is not the same scene as {first_name}: {field} = {y} there, {x} in {first_name} (only the seed, replicas and threads may differ)"
            )));
        }
        let Some(b) = v.get("batches").filter(|b| !b.is_null()) else {
            return Err(bad(format!(
                "{name}: the result carries no batch values (`batches`; written by dsmc {} {}): rerun it with dsmc {}",
                v["version"].as_str().unwrap_or("?"),
                if v["method"] == json!("md") {
                    "for an MD run"
                } else {
                    "for a DSMC run"
                },
                crate::VERSION
            )));
        };
        let recs = columns::from_json(b).map_err(|e| bad(format!("{name}: {e}")))?;
        if recs.is_empty() {
            return Err(bad(format!("{name}: no replicas in `batches`")));
        }
        for s in seeds_of(name, &v["params"]["seed"])? {
            if let Some((_, other)) = seeds.iter().find(|x| x.0 == s) {
                return Err(bad(format!(
                    "seed {s} is in {other} and in {name}: the same replicas would count twice"
                )));
            }
            seeds.push((s, name));
        }
        weights.push(recs.len() as f64);
        records.extend(recs);
    }
    let scene = scene_of(
        first_name,
        &first["params"],
        seeds.first().map_or(1, |s| s.0),
        records.len(),
    )?;
    let mut warnings = scene.warnings.clone();
    let meas = report::measured(&scene, &records);
    let chi = first["params"]["chi"].as_f64();
    let theory = report::run_theory(&scene, meas.coefficients.as_ref(), chi);
    let (state_key, mut state) = report::state_check(&scene, &records, None, &mut warnings);
    // an input whose automatic transient stopped before the state (its cap) did not measure
    // the state: neither does the pool
    let unsettled: Vec<String> = inputs
        .iter()
        .filter_map(|(n, v)| {
            let why = match v["window"]["transient_stop_reason"].as_str()? {
                "reached" => return None,
                "cap" => "stopped at its cap (raise --transient-cap)",
                "wall_time" => "stopped at half of --max-wall-s (raise --max-wall-s)",
                _ => "did not finish",
            };
            Some(format!("{n}: its automatic transient {why}"))
        })
        .collect();
    if !unsettled.is_empty() {
        state["reached"] = json!(false);
        warnings.push(format!(
            "the {state_key} was not reached in {}",
            unsettled.join("; ")
        ));
    }
    for (name, e) in [("D_over_DE", meas.d_over_de), ("T", meas.t)] {
        if let Some(e) = e
            && e.samples < 8
        {
            warnings.push(format!(
                "{name}: only {} batch values behind the error bar; it is rough",
                e.samples
            ));
        }
    }
    let lag1 = estimate::lag1_correlation(&records, |b| Some(b.a20));
    if lag1.is_some_and(|x| x > 0.3) {
        warnings
            .push("batch means of a20 are correlated (lag-1 > 0.3): lengthen the batches".into());
    }
    let mut incomplete = Vec::new();
    for (name, v) in inputs {
        for why in v["incomplete"].as_array().into_iter().flatten() {
            incomplete.push(json!(format!(
                "{name}: {}",
                why.as_str().unwrap_or_default()
            )));
        }
        if v["complete"] != json!(true) && v["incomplete"].as_array().is_none_or(Vec::is_empty) {
            incomplete.push(json!(format!("{name}: not complete")));
        }
        // what an input warned about its own run (the pooled estimates are checked again above)
        for w in v["warnings"].as_array().into_iter().flatten() {
            let w = w.as_str().unwrap_or_default();
            if w.contains("majorant") || w.contains("MD runs") || w.contains("--max-wall-s") {
                warnings.push(format!("{name}: {w}"));
            }
        }
    }
    let mut params = first["params"].clone();
    if let Value::Object(p) = &mut params {
        p.insert(
            "seed".into(),
            json!(seeds.iter().map(|s| s.0).collect::<Vec<_>>()),
        );
        p.insert("replicas".into(), json!(records.len()));
    }
    let docs: Vec<&Value> = inputs.iter().map(|x| &x.1).collect();
    let pool_block: Vec<Value> = inputs
        .iter()
        .zip(&weights)
        .map(|((name, v), w)| {
            json!({
                "file": name,
                "seed": v["params"]["seed"],
                "replicas": w,
                "complete": v["complete"],
                "wall_s": v["performance"]["wall_s"],
                "command": v["command"],
                "target": v["target"],
            })
        })
        .collect();
    let mut out = first.as_object().cloned().unwrap_or_default();
    let mut set = |k: &str, v: Value| {
        out.insert(k.to_string(), v);
    };
    set("complete", json!(incomplete.is_empty()));
    set("incomplete", Value::Array(incomplete));
    set("command", json!(command));
    set("params", params);
    set("measured", Value::Object(meas.map));
    set("error_method", json!(estimate::METHOD));
    let mut estimator = report::error_estimator(&scene, &records);
    estimator["pooled_from_results"] = json!(inputs.len());
    set("error_estimator", estimator);
    set(
        "batch_lag1_correlation_a20",
        lag1.filter(|x| x.is_finite())
            .map_or(Value::Null, |x| json!(x)),
    );
    set(&state_key, state);
    set("window", window(&docs));
    set("theory", theory);
    set("target", Value::Null);
    if first["md"].is_object() {
        set("md", md_block(&docs));
    }
    set("series", average(&docs, &weights, "series"));
    if first.get("distributions").is_some_and(Value::is_object) {
        // each input's density is the mean of its batch densities, so the pooled one weighs
        // the inputs by their batches (and the per-bin error as a mean of means); the Sonine
        // curves are rebuilt from the pooled coefficients, and the tail's ratios from both
        let batch_weights: Vec<f64> = docs
            .iter()
            .map(|d| d["distributions_info"]["batches"].as_f64().unwrap_or(0.0))
            .collect();
        let mut dist = average(&docs, &batch_weights, "distributions");
        if let (Value::Object(o), Some(k)) = (&mut dist, meas.coefficients.as_ref()) {
            for (name, h) in o.iter_mut() {
                let edges: Vec<f64> = h["edges"]
                    .as_array()
                    .map_or(Vec::new(), |a| a.iter().filter_map(Value::as_f64).collect());
                if edges.len() < 2 {
                    continue;
                }
                let (mx, so) = report::distribution_curves(name, &edges, k);
                h["maxwell"] = json!(mx);
                h["sonine"] = json!(so);
                if name == "c2_tail" {
                    report::put_tail_ratios(h);
                }
            }
        }
        set("distributions", dist);
        // what the pooled histograms hold: the inputs' counts summed, the pooled coefficients
        // (a review finding: the first input's were copied)
        let mut info = first["distributions_info"].clone();
        if let Value::Object(o) = &mut info {
            for k in ["batches", "snapshots", "particle_samples"] {
                let total: f64 = docs
                    .iter()
                    .filter_map(|d| d["distributions_info"][k].as_f64())
                    .sum();
                let v = if k == "particle_samples" {
                    json!(total)
                } else {
                    json!(total as u64)
                };
                o.insert(k.into(), v);
            }
            if let Some(c) = meas.coefficients.as_ref() {
                o.insert(
                    "coefficients".into(),
                    json!({ "a20": c.a20, "a02": c.a02, "a11": c.a11, "bbar": c.bbar }),
                );
            }
        }
        set("distributions_info", info);
    }
    if first.get("green_kubo").is_some_and(Value::is_object) {
        set("green_kubo", report::green_kubo(&scene, &records));
    }
    set("batches", columns::to_json(&records));
    set("performance", performance(&docs, &scene));
    set("warnings", json!(warnings));
    set(
        "pool",
        json!({
            "inputs": pool_block,
            "rule": "batch values pooled over all replicas and every estimate recomputed from them; series averaged weighted by replicas, distributions by batches (their Sonine curves rebuilt from the pooled coefficients); performance summed",
        }),
    );
    Ok(Value::Object(out))
}

/// `window`: the transient of the first input, every replica's window.
fn window(docs: &[&Value]) -> Value {
    let mut w = docs[0]["window"].clone();
    let all: Vec<Value> = docs
        .iter()
        .flat_map(|d| {
            d["window"]["window_collisions_per_particle"]
                .as_array()
                .cloned()
                .unwrap_or_default()
        })
        .collect();
    if let Value::Object(m) = &mut w {
        m.insert("window_collisions_per_particle".into(), Value::Array(all));
    }
    w
}

/// `md`: every input's runs, homogeneous when all were.
fn md_block(docs: &[&Value]) -> Value {
    let mut m = docs[0]["md"].clone();
    let runs: Vec<Value> = docs
        .iter()
        .flat_map(|d| d["md"]["runs"].as_array().cloned().unwrap_or_default())
        .collect();
    let homogeneous = docs.iter().all(|d| d["md"]["homogeneous"] == json!(true));
    if let Value::Object(o) = &mut m {
        o.insert("runs".into(), Value::Array(runs));
        o.insert("homogeneous".into(), json!(homogeneous));
    }
    m
}

/// The weighted point-by-point average of the numeric arrays under `key` (recursively through
/// objects; arrays cut to the shortest input's length; a key naming standard errors combined as
/// `sqrt(sum w^2 s^2) / sum w`); other values are the first input's.
fn average(docs: &[&Value], weights: &[f64], key: &str) -> Value {
    let parts: Vec<&Value> = docs.iter().map(|d| &d[key]).collect();
    let mut v = average_values(&parts, weights, key);
    // T is 10^log10_T, as in a run (which averages the logarithm over replicas)
    let t: Option<Vec<Value>> = v["log10_T"].as_array().map(|l| {
        l.iter()
            .map(|x| x.as_f64().map_or(Value::Null, |x| json!(10f64.powf(x))))
            .collect()
    });
    if let (Value::Object(o), Some(t)) = (&mut v, t)
        && key == "series"
        && o.contains_key("T")
    {
        o.insert("T".into(), Value::Array(t));
    }
    v
}

fn average_values(parts: &[&Value], weights: &[f64], key: &str) -> Value {
    match parts[0] {
        Value::Object(m) => {
            let mut out = Map::new();
            for k in m.keys() {
                let sub: Vec<&Value> = parts.iter().map(|p| &p[k.as_str()]).collect();
                out.insert(k.clone(), average_values(&sub, weights, k));
            }
            Value::Object(out)
        }
        Value::Array(first) => {
            let arrays: Option<Vec<&Vec<Value>>> = parts.iter().map(|p| p.as_array()).collect();
            let Some(arrays) = arrays else {
                return parts[0].clone();
            };
            if first.iter().any(|x| !x.is_number() && !x.is_null()) {
                return parts[0].clone();
            }
            let len = arrays.iter().map(|a| a.len()).min().unwrap_or(0);
            let wsum: f64 = weights.iter().sum();
            let is_err = key.contains("stderr") || key.ends_with("err") || key == "error";
            let col = (0..len).map(|i| {
                let xs: Option<Vec<f64>> = arrays.iter().map(|a| a[i].as_f64()).collect();
                let Some(xs) = xs else {
                    return Value::Null;
                };
                let x = if is_err {
                    xs.iter()
                        .zip(weights)
                        .map(|(s, w)| (w * s).powi(2))
                        .sum::<f64>()
                        .sqrt()
                        / wsum
                } else {
                    xs.iter().zip(weights).map(|(x, w)| w * x).sum::<f64>() / wsum
                };
                if x.is_finite() { json!(x) } else { Value::Null }
            });
            Value::Array(col.collect())
        }
        other => other.clone(),
    }
}

/// `performance`: counts and times summed, rates recomputed.
fn performance(docs: &[&Value], scene: &Scene) -> Value {
    let mut p = docs[0]["performance"].clone();
    let Value::Object(m) = &mut p else {
        return p;
    };
    fn sum_into(acc: &mut Value, x: &Value) {
        match (acc, x) {
            (Value::Object(a), Value::Object(b)) => {
                for (k, v) in a.iter_mut() {
                    if let Some(y) = b.get(k) {
                        sum_into(v, y);
                    }
                }
            }
            (a @ Value::Number(_), Value::Number(y)) => {
                *a = match (a.as_u64(), y.as_u64()) {
                    (Some(p), Some(q)) => json!(p.saturating_add(q)),
                    _ => json!(a.as_f64().unwrap_or(0.0) + y.as_f64().unwrap_or(0.0)),
                };
            }
            _ => {}
        }
    }
    let largest = |k: &str| {
        docs.iter()
            .filter_map(|d| d["performance"][k].as_f64())
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let (threads, bytes) = (largest("threads"), largest("bytes_per_particle"));
    for d in &docs[1..] {
        let mut acc = Value::Object(std::mem::take(m));
        sum_into(&mut acc, &d["performance"]);
        if let Value::Object(a) = acc {
            *m = a;
        }
    }
    let num = |m: &Map<String, Value>, k: &str| m.get(k).and_then(Value::as_f64);
    let (wall, coll) = (
        num(m, "wall_s").unwrap_or(0.0),
        num(m, "collisions").unwrap_or(0.0),
    );
    m.insert(
        "collisions_per_s".into(),
        json!(if wall > 0.0 { coll / wall } else { 0.0 }),
    );
    if threads.is_finite() {
        m.insert("threads".into(), json!(threads as u64));
    }
    if m.contains_key("bytes_per_particle") && bytes.is_finite() {
        m.insert("bytes_per_particle".into(), json!(bytes));
    }
    if let Some(c) = num(m, "candidates") {
        m.insert(
            "acceptance".into(),
            json!(if c > 0.0 { coll / c } else { 0.0 }),
        );
    }
    if let Some(s) = num(m, "steps") {
        let per = if s > 0.0 {
            2.0 * coll / (scene.particles as f64 * s)
        } else {
            0.0
        };
        m.insert("collisions_per_particle_per_step".into(), json!(per));
    }
    p
}
