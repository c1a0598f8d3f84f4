//! The batch values of a run in column form: the result's `batches` object, from which
//! `dsmc pool` recomputes the error bars of several runs together.
//!
//! Per replica, one array per field of [`Batch`] (its serde names: `tau_len`, `t` = `T/T0`,
//! `a20`, `r`, `a02`, `a11`, `bbar`, `zeta_star`, `d_over_de`, and whatever fields the record
//! gains), the values of the window's batches in order; `null` where the field is not defined
//! for that batch (`d_over_de` of the first batch); a field defined for no batch is left out.
//! A nested object's fields (the intruder's, [`crate::observe::IntruderBatch`]) are columns
//! named `intruder.t0_over_t`, ...
//! Numbers are written with `float_roundtrip`, so the records read back are those of the run to
//! the bit, and estimates made from them equal the run's own.

use super::record::{Batch, ReplicaRecord};
use serde_json::{Map, Value, json};

/// What the `batches` object holds (written beside the columns).
pub const FORMAT: &str = "per replica, per field of the batch record (t = T/T0, d_over_de = D/D_E, tau_len = batch length in tau): the window's batch values in order; null = not defined for that batch";

/// The `batches` object of a run: `{ "format": .., "replicas": [ {field: [values]} ] }`.
pub fn to_json(recs: &[ReplicaRecord]) -> Value {
    let replicas: Vec<Value> = recs.iter().map(replica_columns).collect();
    json!({ "format": FORMAT, "replicas": replicas })
}

/// A batch's fields, a nested object's (the intruder's) as `object.field`.
fn flat_row(b: &Batch) -> Option<Map<String, Value>> {
    let Ok(Value::Object(m)) = serde_json::to_value(b) else {
        return None;
    };
    let mut out = Map::new();
    for (k, v) in m {
        match v {
            Value::Object(inner) => {
                for (k2, v2) in inner {
                    out.insert(format!("{k}.{k2}"), v2);
                }
            }
            v => {
                out.insert(k, v);
            }
        }
    }
    Some(out)
}

fn replica_columns(rec: &ReplicaRecord) -> Value {
    let rows: Vec<Map<String, Value>> = rec.batches.iter().filter_map(flat_row).collect();
    let mut cols: Map<String, Value> = Map::new();
    if let Some(first) = rows.first() {
        for key in first.keys() {
            let col: Vec<Value> = rows
                .iter()
                .map(|r| match r.get(key) {
                    Some(Value::Number(n)) => Value::Number(n.clone()),
                    _ => Value::Null,
                })
                .collect();
            if col.iter().any(|v| !v.is_null()) {
                cols.insert(key.clone(), Value::Array(col));
            }
        }
    }
    Value::Object(cols)
}

/// Replica records (their batches only) from a `batches` object; the message says what is
/// wrong with it.
pub fn from_json(v: &Value) -> Result<Vec<ReplicaRecord>, String> {
    let reps = v["replicas"]
        .as_array()
        .ok_or("`batches.replicas` is not a list")?;
    reps.iter()
        .enumerate()
        .map(|(k, rep)| {
            let cols = rep
                .as_object()
                .ok_or_else(|| format!("`batches.replicas[{k}]` is not an object"))?;
            let mut len = None;
            for (name, col) in cols {
                let n = col
                    .as_array()
                    .ok_or_else(|| format!("`batches.replicas[{k}].{name}` is not a list"))?
                    .len();
                if *len.get_or_insert(n) != n {
                    return Err(format!(
                        "`batches.replicas[{k}]`: its fields hold different numbers of batches"
                    ));
                }
            }
            let batches = (0..len.unwrap_or(0))
                .map(|i| {
                    let mut row: Map<String, Value> = Map::new();
                    for (name, col) in cols {
                        match name.split_once('.') {
                            // a nested object's field; an all-null object is left absent
                            Some((obj, field)) => {
                                let o = row.entry(obj).or_insert_with(|| json!({}));
                                if let Value::Object(o) = o {
                                    o.insert(field.to_string(), col[i].clone());
                                }
                            }
                            None => {
                                row.insert(name.clone(), col[i].clone());
                            }
                        }
                    }
                    serde_json::from_value::<Batch>(Value::Object(row))
                        .map_err(|e| format!("`batches.replicas[{k}]`, batch {i}: {e}"))
                })
                .collect::<Result<Vec<Batch>, String>>()?;
            Ok(ReplicaRecord {
                batches,
                ..ReplicaRecord::default()
            })
        })
        .collect()
}
