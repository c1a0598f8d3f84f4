//! The library's unit tests stay cheap to compile: none drives a replica's stepping. The test
//! build of the library compiles only what its tests reach, and a replica's step reaches all
//! twelve block-step functions (six switch combinations, baseline and AVX2): one unit test that
//! did took the library's test build from 14 to 26 CPU s (validation/README.md, section 8,
//! session 11). Such tests belong here, in tests/all/, which links the library's stepping as
//! already compiled.

use std::path::Path;

/// What starts a replica's stepping.
const STEPPING: &[&str] = &[
    "Replica::new(",
    "run_replicas(",
    "run_replica(",
    "advance_until(",
    "advance_transient(",
    "run::run(",
];

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn unit_tests_do_not_step_a_replica() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    files.sort();
    let mut found = Vec::new();
    let mut scanned = 0;
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        // a file's unit tests are its `#[cfg(test)]` module, at its end
        let Some(start) = text.find("#[cfg(test)]") else {
            continue;
        };
        scanned += 1;
        let first = text[..start].lines().count();
        for (i, l) in text[start..].lines().enumerate() {
            let code = l.split("//").next().unwrap_or("");
            if STEPPING.iter().any(|p| code.contains(p)) {
                found.push(format!("{}:{}: {}", f.display(), first + i + 1, l.trim()));
            }
        }
    }
    // (the scan reaches the test modules: several files have one)
    assert!(scanned >= 5, "only {scanned} test modules found");
    assert!(
        found.is_empty(),
        "unit tests that step a replica:\n{}",
        found.join("\n")
    );
}
