//! JSON text to and from `serde_json::Value`, compiled in this optimised crate for the `dsmc` crate's files.
//!
//! serde's code is generic: it is compiled in the crate that calls `serde_json::from_str` or
//! `to_string_pretty`, and the `dsmc` crate, where result files are read and written, is
//! compiled unoptimised. There `dsmc plot` of a 24 MB pooled result took 0.67 and 0.72 s where
//! the optimised build took 0.12 and 0.14 s, and `dsmc pool` of two 3.3 MB results 0.44 and
//! 0.45 s against 0.26 and 0.27 s (validation/README.md, section 8, session 12). These functions
//! are not generic, so their instantiations are this crate's.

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
