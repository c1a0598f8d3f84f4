//! Same seed, same bytes: small runs of the default scene (HCS), the thermostat, the MD, a scene
//! with intruders and a sweep, compared value by value (floats to the bit) with the outputs in `tests/golden/`, made
//! by the code before it was refactored. Only what legitimately varies from run to run is left
//! out: the command line (it names the binary's path) and the timings (`performance.wall_s`,
//! `collisions_per_s`, `stage_thread_s`; a sweep's `run.wall_s` and each row's `wall_s`).
//!
//! A change of physics output fails this test. When a change of output is intended, regenerate
//! the files with `DSMC_BLESS=1 cargo test --release --test all golden` and say why in the commit.

use crate::common;

use common::run_in;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// A tiny sweep: 2 x 2 points, the beta axis a range.
const SWEEP: &str = r#"{
  "description": "Golden sweep: 2 x 2 points, small",
  "mode": "hcs",
  "particles": 2000,
  "transient": 5,
  "collisions_per_particle": 20,
  "replicas": 2,
  "seed": 3,
  "sweep": { "eps": [0.5, 0.9], "beta": { "from": -0.5, "to": 0.5, "steps": 2 } }
}"#;

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// Removes what varies between two runs of the same command.
fn strip(mut v: Value) -> Value {
    if let Value::Object(m) = &mut v {
        m.remove("command");
        if let Some(Value::Object(p)) = m.get_mut("performance") {
            for k in ["wall_s", "collisions_per_s", "stage_thread_s"] {
                p.remove(k);
            }
        }
        if let Some(Value::Object(r)) = m.get_mut("run") {
            r.remove("wall_s");
        }
        if let Some(Value::Array(rows)) = m.get_mut("rows") {
            for r in rows {
                if let Value::Object(r) = r {
                    r.remove("wall_s");
                }
            }
        }
    }
    v
}

/// The first place where `a` and `b` differ (floats compared by their bits), if any.
fn first_difference(a: &Value, b: &Value, path: &str) -> Option<String> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                (Some(p), Some(q)) => first_difference(p, q, &format!("{path}.{k}")),
                (p, q) => Some(format!("{path}.{k}: {p:?} vs {q:?}")),
            })
        }
        (Value::Array(x), Value::Array(y)) => {
            if x.len() != y.len() {
                return Some(format!("{path}: length {} vs {}", x.len(), y.len()));
            }
            x.iter()
                .zip(y)
                .enumerate()
                .find_map(|(i, (p, q))| first_difference(p, q, &format!("{path}[{i}]")))
        }
        (Value::Number(x), Value::Number(y)) => {
            let same = match (x.as_u64(), y.as_u64(), x.as_i64(), y.as_i64()) {
                (Some(p), Some(q), _, _) => p == q,
                (_, _, Some(p), Some(q)) => p == q,
                _ => {
                    x.is_f64() == y.is_f64()
                        && x.as_f64().map(f64::to_bits) == y.as_f64().map(f64::to_bits)
                }
            };
            (!same).then(|| format!("{path}: {x} vs {y}"))
        }
        _ => (a != b).then(|| format!("{path}: {a} vs {b}")),
    }
}

/// Compares a fresh output with its golden file (or writes the file with `DSMC_BLESS=1`).
fn check(name: &str, fresh_text: &str) {
    let fresh = strip(serde_json::from_str(fresh_text).expect("output is JSON"));
    let path = golden_dir().join(format!("{name}.json"));
    if std::env::var_os("DSMC_BLESS").is_some() {
        std::fs::create_dir_all(golden_dir()).unwrap();
        std::fs::write(&path, serde_json::to_string_pretty(&fresh).unwrap() + "\n").unwrap();
        return;
    }
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (DSMC_BLESS=1 writes it)", path.display()));
    let golden: Value = serde_json::from_str(&text).unwrap();
    if let Some(d) = first_difference(&fresh, &golden, name) {
        panic!("{name}: output differs from {} at {d}", path.display());
    }
}

fn run_case(name: &str, args: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let mut all = args.to_vec();
    all.extend_from_slice(&["--threads", "2", "--quiet", "--out", "out.json"]);
    let o = run_in(dir.path(), &all);
    assert_eq!(o.status.code(), Some(0), "{name}: {o:?}");
    check(
        name,
        &std::fs::read_to_string(dir.path().join("out.json")).unwrap(),
    );
}

#[test]
fn golden_hcs_default_scene() {
    // two blocks, one of them long (10001 = 5000 + 5001): the exchange and the odd particle
    run_case(
        "hcs",
        &[
            "--mode",
            "hcs",
            "--particles",
            "10001",
            "--transient",
            "5",
            "--collisions-per-particle",
            "20",
        ],
    );
}

#[test]
fn golden_thermostat() {
    run_case(
        "thermostat",
        &[
            "--mode",
            "thermostat",
            "--particles",
            "4000",
            "--block-size",
            "1000",
            "--transient",
            "5",
            "--collisions-per-particle",
            "20",
        ],
    );
}

#[test]
fn golden_intruders() {
    // rough intruders, m0/m = 3 and sigma0/sigma = 0.7, among the gas: the intruder's stepping,
    // its observers and its theory, Galerkin D0/D included (the file was checked equal to the
    // output of c73d262, before session 8's build change: validation/README.md, section 8)
    run_case(
        "intruders",
        &[
            "--mode",
            "hcs",
            "--particles",
            "10001",
            "--intruders",
            "1000",
            "--intruder-mass-ratio",
            "3",
            "--intruder-size-ratio",
            "0.7",
            "--transient",
            "5",
            "--collisions-per-particle",
            "20",
        ],
    );
}

#[test]
fn golden_md() {
    run_case(
        "md",
        &[
            "--method",
            "md",
            "--particles",
            "1000",
            "--transient",
            "5",
            "--collisions-per-particle",
            "20",
        ],
    );
}

#[test]
fn golden_sweep() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("sweep.json"), SWEEP).unwrap();
    let o = run_in(
        dir.path(),
        &[
            "sweep",
            "--config",
            "sweep.json",
            "--out-dir",
            "out",
            "--threads",
            "2",
            "--quiet",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "sweep: {o:?}");
    let out = dir.path().join("out");
    check(
        "sweep_summary",
        &std::fs::read_to_string(out.join("summary.json")).unwrap(),
    );
    let mut points: Vec<PathBuf> = std::fs::read_dir(out.join("points"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    points.sort();
    assert_eq!(points.len(), 4);
    for (i, p) in points.iter().enumerate() {
        check(
            &format!("sweep_point_{i}"),
            &std::fs::read_to_string(p).unwrap(),
        );
    }
}
