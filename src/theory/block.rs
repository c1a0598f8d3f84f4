//! The JSON `theory` block (placeholder while the engine is checked).
use super::{Coefficients, TheoryMode};
pub fn block(_mode: TheoryMode, _eps: f64, _beta: f64, _q: f64, _measured: Option<&Coefficients>) -> serde_json::Value { serde_json::Value::Null }
pub fn grid(_mode: TheoryMode, _eps: &[f64], _beta: &[f64], _q: f64) -> Vec<serde_json::Value> { Vec::new() }
