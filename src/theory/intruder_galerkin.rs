//! The Galerkin `D0` of an intruder: its Boltzmann–Lorentz equation solved with the machinery of
//! self-diffusion ([`super::super::tracer`]), with the unequal collision map and pair layout.

use super::{Builder, IntruderMaterial, IntruderNoise};
use crate::theory::{Coefficients, TheoryError, TheoryMode};

/// The Galerkin keys of [`super::intruder_block`].
#[allow(clippy::too_many_arguments)]
pub(super) fn block_keys(
    b: &mut Builder,
    _mode: TheoryMode,
    _eps: f64,
    _beta: f64,
    _q: f64,
    _im: &IntruderMaterial,
    _noise: IntruderNoise,
    _given: Option<&Coefficients>,
) {
    let why = || TheoryError::NotDefined {
        quantity: "D0_over_D_galerkin",
        reason: "the intruder's Galerkin solution is not implemented yet".into(),
    };
    b.number(
        "D0_over_D_galerkin",
        "Galerkin D0/D (not implemented)",
        Err(why()),
    );
    b.put::<Vec<f64>>(
        "D0_over_D_galerkin_by_order",
        "the same by order",
        Err(why()),
    );
    b.number(
        "D0_over_D_galerkin_truncation",
        "its truncation estimate",
        Err(why()),
    );
}
