//! A sweep's summary: its columns, one row per point, the header, and the JSON and CSV forms.

use super::SUMMARY_SCHEMA;
use super::plan::{Plan, Point, SweepValue};
use serde_json::{Map, Value, json};
use std::path::{Path, PathBuf};

/// JSON as written and read back: rows are always built from parsed text, so that a row made
/// right after a run and one made from the file later are the same to the last bit.
pub(super) fn reparse(v: &Value) -> Value {
    crate::json::to_string(v)
        .ok()
        .and_then(|t| crate::json::parse(&t).ok())
        .unwrap_or(Value::Null)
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
const THEORY: [(&str, &str, &str, &str); 25] = [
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
        "Galerkin Boltzmann-Lorentz solved to convergence, Maxwellian gas at r_maxwell",
    ),
    (
        "D_over_DE_galerkin_truncation",
        "D_over_DE_galerkin_truncation",
        "1",
        "relative truncation estimate of D_over_DE_galerkin",
    ),
    (
        "D_over_DE_galerkin_sonine",
        "D_over_DE_galerkin_sonine",
        "D_E",
        "Galerkin Boltzmann-Lorentz solved to convergence, gas with the Sonine-theory cumulants",
    ),
    (
        "D_over_DE_galerkin_sonine_truncation",
        "D_over_DE_galerkin_sonine_truncation",
        "1",
        "relative truncation estimate of D_over_DE_galerkin_sonine",
    ),
    (
        "D_over_DE_galerkin_measured_gas",
        "D_over_DE_galerkin_measured_gas",
        "D_E",
        "Galerkin Boltzmann-Lorentz solved to convergence, gas with the run's measured coefficients",
    ),
    (
        "D_over_DE_galerkin_measured_gas_truncation",
        "D_over_DE_galerkin_measured_gas_truncation",
        "1",
        "relative truncation estimate of D_over_DE_galerkin_measured_gas",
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
        "sonine2_r",
        "sonine_quadratic.r",
        "1",
        "Sonine theory, quadratic terms kept",
    ),
    (
        "sonine2_a20",
        "sonine_quadratic.a20",
        "1",
        "Sonine theory, quadratic terms kept",
    ),
    (
        "sonine2_a02",
        "sonine_quadratic.a02",
        "1",
        "Sonine theory, quadratic terms kept",
    ),
    (
        "sonine2_a11",
        "sonine_quadratic.a11",
        "1",
        "Sonine theory, quadratic terms kept",
    ),
    (
        "sonine2_bbar",
        "sonine_quadratic.bbar",
        "1",
        "Sonine theory, quadratic terms kept",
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
            format!("measured {q}, its stderr (value +- 1.96 stderr: the 95 % Student-t interval)"),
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
pub(super) fn row(p: &Point, result: Option<&Value>) -> Value {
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
pub(super) fn header(plan: &Plan, config: &str) -> Map<String, Value> {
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
pub(super) fn write_summary(
    dir: &Path,
    stem: &str,
    summary: &Value,
) -> Result<(PathBuf, PathBuf), String> {
    let json_path = dir.join(format!("{stem}.json"));
    let csv_path = dir.join(format!("{stem}.csv"));
    let text = crate::json::to_string_pretty(summary).map_err(|e| e.to_string())? + "\n";
    write_atomic(&json_path, &text)?;
    write_atomic(&csv_path, &csv_text(summary))?;
    Ok((json_path, csv_path))
}
