//! The library's unit tests stay cheap to compile: none drives a replica's stepping. The test
//! build of a library crate (`crates/core` holds the stepping) compiles only what its tests
//! reach, and a replica's step reaches all twelve block-step functions (six switch
//! combinations, baseline and AVX2): one unit test that did took the library's test build from
//! 14 to 26 CPU s (validation/README.md, section 8, session 11). Such tests belong here, in tests/all/, which links the library's stepping as
//! already compiled.

/// What starts a replica's stepping: a replica itself (built, deserialised or named: there is
/// no use for one in a unit test but to step it), or a driver of replicas.
const STEPPING: &[&str] = &[
    "Replica",
    "run_replicas(",
    "run_replica(",
    "advance_until(",
    "advance_transient(",
    "run::run(",
];

/// Whether `code` names one of [`STEPPING`]: the calls as written, `Replica` as a whole word
/// (not `ReplicaRecord`).
fn steps(code: &str) -> bool {
    let word_end = |rest: &str| !rest.starts_with(|c: char| c.is_alphanumeric() || c == '_');
    STEPPING.iter().any(|p| {
        code.match_indices(p)
            .any(|(i, _)| p.ends_with('(') || word_end(&code[i + p.len()..]))
    })
}

#[test]
fn unit_tests_do_not_step_a_replica() {
    let files = crate::common::library_sources();
    let mut found = Vec::new();
    let mut scanned = 0;
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        // a file's unit tests are its `#[cfg(test)] mod`, at its end (other items may carry
        // the attribute before it); a test module in a file of its own is not used here
        assert!(
            !text.contains("mod tests;"),
            "{}: a test module in its own file",
            f.display()
        );
        let lines: Vec<&str> = text.lines().collect();
        let Some(start) = (0..lines.len()).find(|&i| {
            lines[i].trim_start().starts_with("#[cfg(test)]")
                && lines[i + 1..]
                    .iter()
                    .find(|l| !l.trim().is_empty())
                    .is_some_and(|l| l.trim_start().starts_with("mod "))
        }) else {
            continue;
        };
        scanned += 1;
        for (i, l) in lines.iter().enumerate().skip(start) {
            let code = l.split("//").next().unwrap_or("");
            if steps(code) {
                found.push(format!("{}:{}: {}", f.display(), i + 1, l.trim()));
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
