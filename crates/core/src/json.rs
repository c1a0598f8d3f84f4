//! JSON text to and from `serde_json::Value`, compiled in this optimised crate for the `dsmc` crate's files.
//!
//! serde's code is generic: it is compiled in the crate that calls `serde_json::from_str` or
//! `to_string_pretty`, and the `dsmc` crate, where result files are read and written, is
//! compiled unoptimised. There `dsmc pool` of two results of 20000 batches (12 MB each) took
//! 2.0 s where the optimised build took 1.1–1.2 s, and `dsmc plot` of one 0.37 s against 0.08 s
//! (validation/README.md, section 8, session 12). These functions are not generic, so their
//! instantiations are this crate's.

use serde_json::Value;

/// Parses JSON text into a value (`serde_json::from_str`, with its errors).
pub fn parse(text: &str) -> serde_json::Result<Value> {
    serde_json::from_str(text)
}

/// A value as compact JSON text (`serde_json::to_string`).
pub fn to_string(v: &Value) -> serde_json::Result<String> {
    serde_json::to_string(v)
}

/// A value as indented JSON text (`serde_json::to_string_pretty`), as result files are written.
pub fn to_string_pretty(v: &Value) -> serde_json::Result<String> {
    serde_json::to_string_pretty(v)
}
