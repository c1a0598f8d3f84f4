//! What a DSMC run is given and what it reports back: the configuration resolved from the scene,
//! the drive, the initial distribution, the shared stop flag and progress counter, the failure.

use crate::model::Material;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64};

/// What drives the gas besides collisions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// Homogeneous cooling: no forcing; velocities and spins are rescaled every step.
    Cooling,
    /// White noise on translational velocities, `chi2 = chi^2` in internal units.
    WhiteNoise { chi2: f64 },
}

/// Everything the propagator needs, resolved from the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct DsmcConfig {
    pub material: Material,
    pub particles: usize,
    pub drive: Drive,
    /// Carry spin arrays (off only for smooth spheres, where spins cannot act back).
    pub spin: bool,
    /// Track displacements (only when diffusion is measured).
    pub track: bool,
    /// Also carry each tagged particle's velocity at the start of its MSD segment, for the
    /// velocity autocorrelation and the Green–Kubo `D` (only with `track`).
    pub vacf: bool,
    /// Histogram the reduced velocities and spins in the window ([`crate::observe::Histograms`]).
    pub distributions: bool,
    /// Step length in rescaled time (about collisions per particle per step).
    pub dtau: f64,
    /// Target particles per cache block (the whole gas is one block if it is smaller).
    pub block_size: usize,
    /// Chunks each block is cut into when particles move between blocks.
    pub chunks: usize,
    /// Discarded transient and measurement window, in collisions per particle.
    pub transient: f64,
    pub window: f64,
    /// The transient is automatic: `transient` is ignored, the replica collects half-stretch
    /// values (`Replica::advance_transient`) and opens its window when the driver says so
    /// (`Replica::open_window`).
    pub auto_transient: bool,
    /// Batch length in rescaled time (also the MSD segment length).
    pub batch: f64,
    /// Initial `R/T`.
    pub r0: f64,
    pub seed: u64,
    /// Keep one series point every this many steps.
    pub series_every: usize,
    /// The initial velocity distribution.
    pub start: Start,
    /// Fault injection for the tests of the non-finite guard: a NaN velocity at this step.
    pub fault_nan_step: Option<u64>,
    /// An intruder species in the tracer limit (`super::intruder`).
    pub intruder: Option<super::intruder::IntruderConfig>,
}

/// Initial velocity distributions (all centred exactly and scaled to `T = 1`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Start {
    /// Maxwellian velocities.
    #[default]
    Maxwellian,
    /// All the energy in one particle (far from equilibrium: a test of the majorant).
    OneHot,
    /// Two speeds: half the particles at 1/4 of the other half's (random directions).
    Bimodal,
}

impl DsmcConfig {
    /// The defaults of a plain HCS run of `particles` spheres of `material` (tests, benchmarks).
    pub fn defaults(material: Material, particles: usize) -> DsmcConfig {
        DsmcConfig {
            material,
            particles,
            drive: Drive::Cooling,
            spin: !material.is_smooth(),
            track: true,
            vacf: false,
            distributions: false,
            dtau: 1.0,
            block_size: 4096,
            chunks: 16,
            transient: 30.0,
            window: 200.0,
            auto_transient: false,
            batch: 10.0,
            r0: 1.0,
            seed: 1,
            series_every: 1,
            start: Start::Maxwellian,
            fault_nan_step: None,
            intruder: None,
        }
    }
}

/// Why a replica could not go on (recorded in its `incomplete` field).
#[derive(Clone, Debug, PartialEq)]
pub enum RunError {
    /// A non-finite value appeared in the state.
    NonFinite {
        replica: u64,
        step: u64,
        quantity: &'static str,
    },
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::NonFinite {
                replica,
                step,
                quantity,
            } => {
                write!(
                    f,
                    "non-finite {quantity} in replica {replica} at step {step}"
                )
            }
        }
    }
}

/// Shared progress counter (collisions done, all replicas) and stop flag (set by a signal
/// handler or a wall-time bound; replicas stop at their next step boundary).
#[derive(Debug, Default)]
pub struct Control {
    pub collisions: AtomicU64,
    pub stop: Arc<AtomicBool>,
    /// `1 +` the collisions done when an automatic transient ended (0 while it runs, and for a
    /// fixed transient): how much is left is known only from then on (the progress bar).
    pub window_opened_at: AtomicU64,
}
