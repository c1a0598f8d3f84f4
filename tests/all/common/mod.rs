//! Shared helpers of the integration tests: build a scene from JSON, run it, estimate.
#![allow(dead_code)]

use dsmc::dsmc::Control;
use dsmc::observe::estimate::{ErrorRule, Estimate, estimate};
use dsmc::observe::{Batch, ReplicaRecord};
use dsmc::scene::{Scene, SceneFile};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output};

pub fn scene(json: &str) -> Scene {
    let f = SceneFile::parse(json).expect("test scene parses");
    Scene::resolve(&f, &BTreeMap::new()).expect("test scene is valid")
}

pub fn run(s: &Scene) -> Vec<ReplicaRecord> {
    let out = dsmc::run::run(s, &Control::default()).expect("run starts");
    assert!(
        out.records.iter().all(|r| r.incomplete.is_none()),
        "run completed"
    );
    out.records
}

/// The error rule of the default batches (10 collisions per particle), which the tests' runs
/// use or shorten; the reported estimator of `dsmc` (`observe::estimate::ErrorRule`).
pub const RULE: ErrorRule = ErrorRule { group: 2 };

pub fn est(recs: &[ReplicaRecord], f: impl Fn(&Batch) -> Option<f64>) -> Estimate {
    estimate(recs, RULE, f).expect("quantity measured")
}

/// Asserts `|measured - reference| <= k stderr + allowance`, printing everything so that a
/// failure (or a pass) can be read in the log.
pub fn assert_close(what: &str, m: Estimate, reference: f64, k: f64, allowance: f64) {
    let dev = (m.mean - reference).abs();
    let tol = k * m.stderr + allowance;
    println!(
        "{what}: measured {:.6} +- {:.6} ({} samples), reference {reference:.6}, |dev| = {dev:.6} = {:.2} stderr, tolerance {tol:.6}",
        m.mean,
        m.stderr,
        m.samples,
        dev / m.stderr
    );
    assert!(
        dev <= tol,
        "{what}: |{} - {reference}| = {dev} > {tol}",
        m.mean
    );
}

/// Asserts that two independent estimates agree within `k` combined standard errors.
pub fn assert_agree(what: &str, a: Estimate, b: Estimate, k: f64) {
    let se = (a.stderr.powi(2) + b.stderr.powi(2)).sqrt();
    let dev = (a.mean - b.mean).abs();
    println!(
        "{what}: {:.6} +- {:.6} vs {:.6} +- {:.6}: |diff| = {dev:.6} = {:.2} combined stderr (limit {k})",
        a.mean,
        a.stderr,
        b.mean,
        b.stderr,
        dev / se
    );
    assert!(
        dev <= k * se,
        "{what}: {} vs {} differ by {:.2} combined stderr",
        a.mean,
        b.mean,
        dev / se
    );
}

/// Runs the `dsmc` binary in `dir`.
pub fn run_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dsmc"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("dsmc runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The result file at `path` meets the contract (`check-result.py`, where the shared tools are).
pub fn assert_contract(path: &Path) {
    let check = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/tools/check-result.py");
    if check.exists() {
        let c = Command::new("python3")
            .arg(&check)
            .arg(path)
            .output()
            .unwrap();
        assert!(
            c.status.success(),
            "check-result.py: {}",
            String::from_utf8_lossy(&c.stdout)
        );
    }
}

/// Every `.rs` file under `dir`, recursively, sorted (for the tests that read the sources).
pub fn rust_sources(dir: &Path) -> Vec<std::path::PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, &mut out);
    out.sort();
    out
}

/// The library's source directories: the `dsmc` crate's and those of the two crates it
/// re-exports (`crates/core`: the state, the stepping and the observers; `crates/theory`), each
/// with the module its files belong to at the top of `dsmc`'s paths (`None`: a file's first path
/// component names it, as in `src/`; `Some`: every file of the crate is that module).
pub fn library_source_dirs() -> [(std::path::PathBuf, Option<&'static str>); 3] {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    [
        (root.join("src"), None),
        (root.join("crates/core/src"), None),
        (root.join("crates/theory/src"), Some("theory")),
    ]
}

/// Every `.rs` file of the library (all three crates), in path order.
pub fn library_sources() -> Vec<std::path::PathBuf> {
    let mut out: Vec<_> = library_source_dirs()
        .iter()
        .flat_map(|(d, _)| rust_sources(d))
        .collect();
    out.sort();
    out
}
