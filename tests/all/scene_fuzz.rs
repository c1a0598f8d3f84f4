//! Bad input, tried in bulk (a seeded generator of random JSON; proptest before session 8):
//! the scene parser and validator never panic on arbitrary JSON or arbitrary numbers, and every
//! rejection names the offending field. Cases per run: 2000 + 2000 + 2000 + 1000 = 7000
//! (recorded in validation/README.md).

use dsmc::scene::{Scene, SceneFile};
use rand::{Rng as _, RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::{Value, json};
use std::collections::BTreeMap;

const FIELDS: &[&str] = &[
    "description",
    "mode",
    "method",
    "eps",
    "beta",
    "q",
    "particles",
    "collisions_per_particle",
    "transient",
    "replicas",
    "seed",
    "threads",
    "dtau",
    "block_size",
    "batch",
    "r0",
    "temperature0",
    "mass",
    "sigma",
    "density",
    "observables",
    "tracers",
    "thermostat",
    "md",
    "force_spin",
    "series_points",
    "start",
];

/// Random JSON from a seeded generator: the same 7000 documents every run unless
/// `DSMC_FUZZ_SEED` shifts the seeds (`DSMC_FUZZ_SEED=17 cargo test --release --test all
/// scene_fuzz` tries others); a failure prints the case number and the document. Its shapes:
/// numbers of every kind (any bit pattern, random and extreme `i64` and `u64`, the boundary
/// values below), short strings, the scene's own words, and arrays and objects nested up to 3
/// deep, the objects keyed by the scene's field names or by random ones.
struct Gen(Xoshiro256PlusPlus);

impl Gen {
    fn new(seed: u64) -> Gen {
        let shift: u64 = std::env::var("DSMC_FUZZ_SEED").map_or(0, |s| {
            s.parse()
                .unwrap_or_else(|_| panic!("DSMC_FUZZ_SEED = {s:?}: a non-negative integer"))
        });
        Gen(Xoshiro256PlusPlus::seed_from_u64(
            seed.wrapping_add(shift << 8),
        ))
    }
    fn below(&mut self, n: usize) -> usize {
        self.0.random_range(0..n)
    }
    /// Any `f64`: a random bit pattern (so subnormals, huge and tiny exponents, NaN payloads)
    /// or one of the special values that a bit pattern almost never hits.
    fn any_f64(&mut self) -> f64 {
        const SPECIAL: [f64; 10] = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
        ];
        if self.below(4) == 0 {
            SPECIAL[self.below(SPECIAL.len())]
        } else {
            f64::from_bits(self.0.next_u64())
        }
    }
    fn number(&mut self) -> Value {
        const EDGES: [f64; 8] = [0.0, -0.0, 1.0, -1.0, 2.0 / 3.0, 1e308, -1e308, 5e-324];
        match self.below(4) {
            0 => loop {
                let x = f64::from_bits(self.0.next_u64());
                if x.is_finite() {
                    break json!(x);
                }
            },
            1 => match self.below(4) {
                0 => json!([i64::MIN, i64::MAX, -1i64, 0i64][self.below(4)]),
                _ => json!(self.0.next_u64() as i64),
            },
            2 => match self.below(4) {
                0 => json!([u64::MAX, 1u64 << 63, (1u64 << 53) + 1][self.below(3)]),
                _ => json!(self.0.next_u64()),
            },
            _ => json!(EDGES[self.below(EDGES.len())]),
        }
    }
    fn word(&mut self, alphabet: &[u8], lo: usize, hi: usize) -> String {
        let len = lo + self.below(hi - lo + 1);
        (0..len)
            .map(|_| alphabet[self.below(alphabet.len())] as char)
            .collect()
    }
    fn leaf(&mut self) -> Value {
        const WORDS: [&str; 8] = [
            "hcs",
            "thermostat",
            "md",
            "dsmc",
            "spin",
            "gas",
            "none",
            "NaN",
        ];
        match self.below(5) {
            0 => Value::Null,
            1 => Value::Bool(self.below(2) == 1),
            2 => self.number(),
            3 => Value::String(self.word(b"abcdefghijklmnopqrstuvwxyz_ ", 0, 12)),
            _ => Value::String(WORDS[self.below(WORDS.len())].into()),
        }
    }
    fn json(&mut self, depth: usize) -> Value {
        if depth == 0 || self.below(2) == 0 {
            return self.leaf();
        }
        match self.below(3) {
            0 => Value::Array((0..self.below(4)).map(|_| self.json(depth - 1)).collect()),
            1 => Value::Object(
                (0..self.below(6))
                    .map(|_| {
                        (
                            FIELDS[self.below(FIELDS.len())].to_string(),
                            self.json(depth - 1),
                        )
                    })
                    .collect(),
            ),
            _ => Value::Object(
                (0..self.below(3))
                    .map(|_| {
                        (
                            self.word(b"abcdefghijklmnopqrstuvwxyz", 1, 8),
                            self.json(depth - 1),
                        )
                    })
                    .collect(),
            ),
        }
    }
}

/// `cases` documents from the generator of `seed`, with their case numbers.
fn cases(seed: u64, cases: usize) -> impl Iterator<Item = (usize, Value)> {
    let mut g = Gen::new(seed);
    (0..cases).map(move |k| (k, g.json(3)))
}

/// Parses and resolves case `k`; on rejection returns the error's field. A panic, or an error
/// that does not say what and why, fails with the case number and the document.
fn check(k: usize, text: &str) -> Result<(), String> {
    let r = std::panic::catch_unwind(|| {
        SceneFile::parse(text)
            .and_then(|f| Scene::resolve(&f, &BTreeMap::new()))
            .map(|_| ())
    });
    match r {
        Err(_) => panic!("case {k}: the parser panicked on {text}"),
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => {
            assert!(
                !e.field.is_empty() && !e.allowed.is_empty(),
                "case {k}: an error says what and why: {e:?} for {text}"
            );
            Err(e.field)
        }
    }
}

/// The top-level scene fields an error names: the first segment of each path in it
/// (`thermostat` of `thermostat.temperature`, `observables` of `observables[0]`); an error about
/// a combination names several ("scene field `batch` and scene field `dtau`").
fn named_fields(field: &str) -> Vec<&str> {
    let first = |path: &'_ str| -> usize { path.find(['.', '[', '`']).unwrap_or(path.len()) };
    let paths: Vec<&str> = field.split("scene field `").skip(1).collect();
    if paths.is_empty() {
        return vec![&field[..first(field)]];
    }
    paths.into_iter().map(|p| &p[..first(p)]).collect()
}

#[test]
fn arbitrary_json_never_panics() {
    for (k, v) in cases(1, 2000) {
        let _ = check(k, &v.to_string());
    }
}

#[test]
fn arbitrary_objects_are_rejected_naming_a_field_they_hold() {
    let mut rejected = 0;
    for (k, v) in cases(2, 2000) {
        if let Value::Object(o) = &v
            && let Err(field) = check(k, &v.to_string())
        {
            rejected += 1;
            // a path in the error starts at one of the document's own keys (not merely an error
            // whose text contains a short random key)
            let named = named_fields(&field).iter().any(|f| o.contains_key(*f));
            assert!(
                named || field.contains("scene field `.`"),
                "case {k}: {field} names none of {:?} in {v}",
                o.keys().collect::<Vec<_>>()
            );
        }
    }
    // the generator's objects reach the validator (seed 2: 518 of the 2000 documents)
    assert!(rejected > 300, "only {rejected} objects rejected");
}

#[test]
fn arbitrary_values_in_one_field_of_a_valid_scene() {
    let mut g = Gen::new(3);
    let mut rejected = 0;
    for k in 0..2000 {
        let field = FIELDS[g.below(FIELDS.len())];
        let value = g.json(3);
        let mut scene = json!({"eps": 0.9, "beta": 0.9, "q": 0.4, "particles": 1000});
        scene[field] = value;
        if let Err(f) = check(k, &scene.to_string()) {
            rejected += 1;
            // the rejection names the field that was changed (a nested object: its path)
            assert!(f.contains(field), "case {k}: {f} vs {field} in {scene}");
        }
    }
    assert!(
        rejected > 1000,
        "only {rejected} of 2000 changed scenes rejected"
    );
}

#[test]
fn arbitrary_floats_including_nan_and_infinities() {
    let mut g = Gen::new(4);
    let ok = |x: f64, lo: f64, hi: f64| x.is_finite() && x >= lo && x <= hi;
    let (mut accepted, mut rejected) = (0, 0);
    for k in 0..1000 {
        // non-finite values cannot be written in JSON but arrive through the flags; half of
        // the draws are in range, so that accepted scenes are tried too
        let mut draw = |lo: f64, hi: f64| {
            if g.below(2) == 0 {
                lo + (hi - lo) * g.0.random::<f64>()
            } else {
                g.any_f64()
            }
        };
        let (eps, beta, q, r0) = (
            draw(-1.0, 1.0),
            draw(-1.0, 1.0),
            draw(0.0, 2.0 / 3.0),
            draw(0.0, 10.0),
        );
        let f = SceneFile {
            eps: Some(eps),
            beta: Some(beta),
            q: Some(q),
            r0: Some(r0),
            particles: Some(100),
            ..SceneFile::default()
        };
        match Scene::resolve(&f, &BTreeMap::new()) {
            Ok(s) => {
                accepted += 1;
                assert!(
                    ok(s.eps, -1.0, 1.0)
                        && ok(s.beta, -1.0, 1.0)
                        && s.q > 0.0
                        && s.q <= 2.0 / 3.0 + 1e-12
                        && s.r0 >= 0.0,
                    "case {k}: accepted {eps} {beta} {q} {r0}"
                )
            }
            Err(e) => {
                rejected += 1;
                let culprit = if !ok(eps, -1.0, 1.0) {
                    "eps"
                } else if !ok(beta, -1.0, 1.0) {
                    "beta"
                } else if !(q.is_finite() && q > 0.0 && q <= 2.0 / 3.0 + 1e-12) {
                    "q"
                } else {
                    "r0"
                };
                assert!(
                    e.field.contains(culprit),
                    "case {k}: {e} should name {culprit}"
                );
            }
        }
    }
    assert!(
        accepted > 100 && rejected > 300,
        "{accepted} accepted, {rejected} rejected"
    );
}

#[test]
fn an_error_names_its_top_level_fields() {
    assert_eq!(
        named_fields("scene field `thermostat.temperature`"),
        ["thermostat"]
    );
    assert_eq!(
        named_fields("scene field `observables[0]`"),
        ["observables"]
    );
    assert_eq!(
        named_fields("scene field `batch` and scene field `dtau`"),
        ["batch", "dtau"]
    );
    assert_eq!(
        named_fields("scene field `particles`, scene field `md.box_len` and scene field `sigma`"),
        ["particles", "md", "sigma"]
    );
    assert_eq!(named_fields("eps"), ["eps"]);
}

/// Resolver errors about combinations, as the generator can produce them: each names the field
/// the document holds among the fields it names (found by the review: `{"batch": -1}` is
/// rejected naming `batch` and `dtau`).
#[test]
fn combination_errors_name_a_field_the_document_holds() {
    for (k, text) in [r#"{"batch": -1}"#, r#"{"density": 1}"#, r#"{"sigma": 10}"#]
        .into_iter()
        .enumerate()
    {
        let v: Value = serde_json::from_str(text).unwrap();
        let field = check(k, text).expect_err("rejected");
        let o = v.as_object().unwrap();
        assert!(
            named_fields(&field).iter().any(|f| o.contains_key(*f)),
            "{text}: {field}"
        );
    }
}
