//! Theory of the granular gas of rough spheres: closed forms, the Sonine theory of the cumulants, Galerkin self-diffusion, and the JSON `theory` block.
//!
//! All theory is dimensionless: `eps` and `beta` in `[-1, 1]`, `q` in `(0, 2/3]`.
//! The distribution is eq. `eq:disfunc` with the corrected `S2(x) = (15 - 20x + 4x^2)/8`; the
//! spin–velocity correlation is reported both as `b`, the coefficient of `(c.w)^2 - c^2 w^2/3`,
//! and as the paper's `bbar = 2b/3`.

// Component loops `for k in 0..3` over several 3-vectors at once read better indexed.
#![allow(clippy::needless_range_loop)]

// the gas's material (and, in the tests, the random streams) under the paths the theory has
// always used
use dsmc_core::model;
#[cfg(test)]
use dsmc_core::rng;

pub mod basis;
pub mod closed;
pub mod intruder;
mod linalg;
pub mod moments;
pub mod poly;
pub mod sonine;
pub mod sonine_quadratic;
pub mod tracer;
mod tracer_tables;

mod block;

pub use block::{block, grid};

/// The state the theory describes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TheoryMode {
    /// Homogeneous cooling state (scaling state).
    Hcs,
    /// White-noise thermostat acting on translation (steady state).
    Thermostat,
}

impl TheoryMode {
    pub fn name(self) -> &'static str {
        match self {
            TheoryMode::Hcs => "hcs",
            TheoryMode::Thermostat => "thermostat",
        }
    }
}

impl std::fmt::Display for TheoryMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TheoryMode {
    type Err = TheoryError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "hcs" => Ok(TheoryMode::Hcs),
            "thermostat" => Ok(TheoryMode::Thermostat),
            _ => Err(TheoryError::NotDefined {
                quantity: "mode",
                reason: format!("unknown mode {s:?} (allowed: hcs, thermostat)"),
            }),
        }
    }
}

/// Temperature ratio and distribution coefficients of eq. `eq:disfunc` (`bbar = 2b/3`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Coefficients {
    pub r: f64,
    pub a20: f64,
    pub a02: f64,
    pub a11: f64,
    pub bbar: f64,
}

/// Why a theory value is not available.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum TheoryError {
    /// The quantity does not exist at this point (e.g. the HCS `r` of smooth spheres).
    NotDefined {
        quantity: &'static str,
        reason: String,
    },
    /// A linear system (or a denominator) of the theory is singular.
    Singular { what: String },
    /// An expansion or root search ran away (cumulant too large, no root near the Maxwell `r`).
    RunAway { what: String },
    /// An input outside its allowed range.
    InvalidInput {
        name: &'static str,
        value: f64,
        allowed: &'static str,
    },
}

impl std::fmt::Display for TheoryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TheoryError::NotDefined { quantity, reason } => {
                write!(f, "{quantity} is not defined: {reason}")
            }
            TheoryError::Singular { what } => write!(f, "singular: {what}"),
            TheoryError::RunAway { what } => write!(f, "run-away: {what}"),
            TheoryError::InvalidInput {
                name,
                value,
                allowed,
            } => {
                write!(f, "{name} = {value} is outside the allowed range {allowed}")
            }
        }
    }
}

impl std::error::Error for TheoryError {}
