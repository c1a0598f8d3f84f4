//! The crate's top-level modules import one way: no module reaches back into one that depends on
//! it (data flows scene -> state -> stepping -> observers -> report). The circles `scene` <->
//! `accuracy` and `run` <-> `report` were broken by moving `Mode` to `model` and `VERSION` to
//! the crate root; this keeps them, and any new one, from coming back.

use std::collections::{BTreeMap, BTreeSet};

/// Which top-level modules each top-level module names as `crate::<module>` (the modules of
/// `dsmc`'s paths: those of `src/` and of `crates/core`, and `theory`, which is `crates/theory`;
/// a theory file's `crate::` names its own crate's files or the modules it imports from core).
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (src, whole) in crate::common::library_source_dirs() {
        let files = crate::common::rust_sources(&src);
        let stems: BTreeSet<String> = files
            .iter()
            .map(|f| f.file_stem().unwrap().to_string_lossy().to_string())
            .collect();
        for f in files {
            let rel = f.strip_prefix(&src).unwrap().to_string_lossy().to_string();
            let top = match whole {
                Some(m) => m.to_string(),
                None => rel
                    .split('/')
                    .next()
                    .unwrap()
                    .trim_end_matches(".rs")
                    .to_string(),
            };
            if whole.is_none() && (top == "lib" || top == "main") {
                continue;
            }
            let text = std::fs::read_to_string(&f).unwrap();
            let deps = g.entry(top.clone()).or_default();
            for (i, _) in text.match_indices("crate::") {
                let name: String = text[i + 7..]
                    .chars()
                    .take_while(|c| c.is_ascii_lowercase() || *c == '_' || c.is_ascii_digit())
                    .collect();
                let own = whole.is_some() && stems.contains(&name);
                if !name.is_empty() && name != top && !own {
                    deps.insert(name);
                }
            }
        }
    }
    g
}

#[test]
fn top_level_modules_import_one_way() {
    let g = graph();
    assert!(g.contains_key("scene") && g.contains_key("report"), "{g:?}");
    // every module reachable from `a`
    let reach = |a: &str| {
        let mut seen = BTreeSet::new();
        let mut todo = vec![a.to_string()];
        while let Some(m) = todo.pop() {
            for d in g.get(&m).into_iter().flatten() {
                if seen.insert(d.clone()) {
                    todo.push(d.clone());
                }
            }
        }
        seen
    };
    let circles: Vec<String> = g
        .keys()
        .filter(|m| reach(m).contains(*m))
        .cloned()
        .collect();
    assert!(
        circles.is_empty(),
        "modules in an import circle: {circles:?}; graph {g:?}"
    );
    assert!(!g["accuracy"].contains("scene"), "accuracy imports scene");
    assert!(!g["run"].contains("report"), "run imports report");
}
