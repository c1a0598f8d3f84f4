//! The hot loops stay inlined in the `release` build, which has no LTO (Cargo.toml): their files
//! build small arrays with `vec3::each` (or the files' own lane builders), not with
//! `array::from_fn` or `each_ref()/each_mut()/[0, 1, 2]` followed by `map`, and draw normals
//! with `Distribution::sample`, not `RngExt::sample`. The standard ones call through adapters
//! that a build without LTO left as calls: the first such build ran the default scene at 304
//! instead of 183 ns per collision (a short run: 2.45e9 against 1.37e9 instructions;
//! validation/README.md, "Build time"). Benchmarks show the speed; this guard catches the
//! spellings that caused it, not every array `map` (those left run per block or at setup). Test
//! modules are scanned too, to keep one way of writing it in these files.

use std::path::Path;

/// The files whose code runs per collision, per candidate or per event.
const HOT: &[&str] = &[
    "crates/core/src/dsmc/block.rs",
    "crates/core/src/dsmc/open.rs",
    "crates/core/src/dsmc/step.rs",
    "crates/core/src/dsmc/intruder.rs",
    "crates/core/src/dsmc/exchange.rs",
    "crates/core/src/model/collision.rs",
    "crates/core/src/model/kernel.rs",
    "crates/core/src/model/intruder.rs",
    "crates/core/src/rng/exponential.rs",
    "crates/core/src/md/engine.rs",
    "crates/core/src/md/tree.rs",
];

/// Code lines of `text` (comments dropped) that contain `pat`, with their line numbers.
fn code_lines_with(text: &str, pat: &str) -> Vec<(usize, String)> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| {
            let code = l.split("//").next().unwrap_or("");
            code.contains(pat)
        })
        .map(|(i, l)| (i + 1, l.trim().to_string()))
        .collect()
}

#[test]
fn hot_loop_files_avoid_the_adapters_that_stay_calls_without_lto() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut found = Vec::new();
    for f in HOT {
        let text = std::fs::read_to_string(root.join(f)).unwrap();
        for pat in [
            "array::from_fn(",
            "each_ref().map(",
            "each_mut().map(",
            "[0, 1, 2].map(",
            ".sample(StandardNormal)",
            ".sample::<f64, _>(StandardNormal)",
            "rng.sample(",
            "rng.sample::<",
        ] {
            for (n, l) in code_lines_with(&text, pat) {
                found.push(format!("{f}:{n}: {l}"));
            }
        }
    }
    assert!(
        found.is_empty(),
        "use vec3::each / Distribution::sample in the hot loop:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_guard_sees_what_it_forbids() {
    let text = "let a = std::array::from_fn(|k| k); // std::array::from_fn(\n// [0, 1, 2].map(\n";
    assert_eq!(code_lines_with(text, "std::array::from_fn(").len(), 1);
    assert!(code_lines_with(text, "[0, 1, 2].map(").is_empty());
}

/// The per-collision and per-particle functions of the core that are generic or marked for
/// inlining, so that a caller compiles its own copy of them at its own optimisation level, and
/// the entry points that would lead `src/` to run such code itself (a block's collisions, the
/// binning of a snapshot, an MD engine driven step by step).
const PER_COLLISION: &[&str] = &[
    "collide_rough(",
    "collide_smooth(",
    "collide_intruder(",
    "collide_intruder_smooth(",
    "collide_both(",
    ".impulse(",
    "sample_contact_direction(",
    "collide_block(",
    "collide_block::<",
    "collide_block_with",
    "prepare_block",
    "add_v(",
    "add_vs(",
    "add_columns(",
    "exp1(",
    "Engine::new(",
    "Engine::with_intruders(",
];

/// The `dsmc` crate (`src/`) is compiled unoptimised in `release` (Cargo.toml): it drives the
/// core's stepping through its non-generic entry points and never runs per-collision code
/// itself, which would be an unoptimised copy there (validation/README.md, section 8,
/// session 12).
#[test]
fn the_unoptimised_crate_runs_no_per_collision_code() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut found = Vec::new();
    let files = crate::common::rust_sources(&root.join("src"));
    assert!(files.len() > 20, "{} files under src/", files.len());
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for pat in PER_COLLISION {
            for (n, l) in code_lines_with(&text, pat) {
                found.push(format!("{}:{n}: {l}", f.display()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "per-collision code called from the unoptimised crate (move the loop into crates/core):\n{}",
        found.join("\n")
    );
}
