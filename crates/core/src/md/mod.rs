//! Event-driven molecular dynamics of the same inelastic rough spheres in a periodic cube (the paper's MD cross-check).
//!
//! One run is one independent MD system from its own random initial state; it fills the same
//! [`ReplicaRecord`] as a DSMC replica (series, batches, MSD lags, counters), with the paper's
//! rescaled time `dtau = dt / tau_c`, `1/tau_c = 4 sqrt(pi) g2 sigma^2 n sqrt(T/m)` (`g2` of
//! Carnahan–Starling at the packing fraction), and the reduced displacement
//! `X~ = X 4 sqrt(pi) g2 sigma^2 n / sqrt(2)` measured relative to the centre of mass.
//!
//! The homogeneity of the gas (which the Boltzmann/Enskog comparison presumes) comes back in
//! [`MdExtras`] from [`run_md_with_extras`]; [`run_md`] drops it: the density and momentum
//! modes at the box's smallest wavenumbers ([`modes`]), to be set against the critical box
//! sizes of the HCS's instabilities ([`stability`]).

mod engine;
mod init;
mod mem;
pub mod modes;
mod run;
pub mod stability;
mod tree;

pub use engine::{Engine, EngineStats, Event, Intruders, MdState, cells_per_side};
pub use init::{MAX_RANDOM_PACKING, random_state};
pub use run::{
    CELL_SPACINGS, DEFAULT_TC, Homogeneity, IntruderExtras, MAX_CELL_GROWTH, MdExtras, SAMPLE_DTAU,
    run_md_from_state, run_md_with_extras,
};

use crate::dsmc::Control;
use crate::model::Material;
use crate::observe::ReplicaRecord;
use rayon::prelude::*;

/// One MD scene (physical units: lengths in the unit of `sigma` and `box_len`, `T` in energy).
#[derive(Clone, Debug, PartialEq)]
pub struct MdConfig {
    pub material: Material,
    pub particles: usize,
    pub sigma: f64,
    pub mass: f64,
    pub box_len: f64,
    /// Initial translational temperature `T(0)`.
    pub t0: f64,
    /// Initial `R(0)/T(0)`.
    pub r0: f64,
    /// Discarded transient and measurement window, in collisions per particle.
    pub transient: f64,
    pub window: f64,
    /// Batch length in rescaled time `tau` (also the MSD segment and the rescaling period).
    pub batch: f64,
    pub seed: u64,
    /// Keep one series point every this many samples (a sample every about [`SAMPLE_DTAU`]).
    pub series_every: usize,
    /// TC-model duration in units of the current mean free time `tau_c` (a collision within it
    /// of an earlier one of either sphere is elastic); `None`: [`DEFAULT_TC`]; `Some(0.0)`: off.
    pub tc_time: Option<f64>,
    /// Histogram the reduced velocities and spins at every sample of the window (as the DSMC).
    pub distributions: bool,
    /// Measure the gas spheres' velocity autocorrelation within each batch and the Green–Kubo
    /// `D` from it (as the DSMC; `series.vacf`, `measured.D_over_DE_gk`).
    pub vacf: bool,
    /// Intruders among the `particles` spheres (the last `count`; `N0` intruders and
    /// `particles - N0` gas spheres). The clock, `T`, `R`, the cumulants and `D/D_E` stay the
    /// gas spheres'.
    pub intruder: Option<Intruders>,
}

/// Why an MD run could not start or go on.
#[derive(Debug, Clone, PartialEq)]
pub enum MdError {
    BadInput {
        field: &'static str,
        value: String,
        allowed: String,
    },
    /// Inelastic collapse (or any runaway of collisions): `step` is the collisions done so far.
    Collapse { step: u64, detail: String },
    NonFinite {
        run: u64,
        step: u64,
        quantity: &'static str,
    },
}

impl std::fmt::Display for MdError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MdError::BadInput {
                field,
                value,
                allowed,
            } => {
                write!(
                    f,
                    "md: {field} = {value} is not allowed (allowed: {allowed})"
                )
            }
            MdError::Collapse { step, detail } => {
                write!(
                    f,
                    "md: inelastic collapse after {step} collisions: {detail}"
                )
            }
            MdError::NonFinite {
                run,
                step,
                quantity,
            } => {
                write!(
                    f,
                    "md: non-finite {quantity} in run {run} after {step} collisions"
                )
            }
        }
    }
}

impl std::error::Error for MdError {}

fn bad(field: &'static str, value: impl ToString, allowed: impl ToString) -> MdError {
    MdError::BadInput {
        field,
        value: value.to_string(),
        allowed: allowed.to_string(),
    }
}

impl MdConfig {
    /// The paper's scene (8000 spheres, `sigma = 2`, `m = 1`, box 132, `T(0) = R(0) = 1`).
    pub fn paper(material: Material, seed: u64) -> Self {
        MdConfig {
            material,
            particles: 8000,
            sigma: 2.0,
            mass: 1.0,
            box_len: 132.0,
            t0: 1.0,
            r0: 1.0,
            transient: 50.0,
            window: 200.0,
            batch: 10.0,
            seed,
            series_every: 10,
            tc_time: None,
            distributions: false,
            vacf: false,
            intruder: None,
        }
    }

    pub fn validate(&self) -> Result<(), MdError> {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if self.particles < 2 || self.particles >= u32::MAX as usize {
            return Err(bad("particles", self.particles, ">= 2"));
        }
        if !pos(self.sigma) {
            return Err(bad("sigma", self.sigma, "> 0"));
        }
        if !pos(self.mass) {
            return Err(bad("mass", self.mass, "> 0"));
        }
        if !(self.box_len.is_finite() && self.box_len >= 2.0 * self.sigma) {
            return Err(bad(
                "box_len",
                self.box_len,
                format!(">= 2 sigma = {}", 2.0 * self.sigma),
            ));
        }
        if !pos(self.t0) {
            return Err(bad("t0", self.t0, "> 0"));
        }
        if !(self.r0.is_finite() && self.r0 >= 0.0) {
            return Err(bad("r0", self.r0, ">= 0"));
        }
        if !(self.transient.is_finite() && self.transient >= 0.0) {
            return Err(bad("transient", self.transient, ">= 0"));
        }
        if !pos(self.window) {
            return Err(bad("window", self.window, "> 0"));
        }
        if !pos(self.batch) {
            return Err(bad("batch", self.batch, "> 0"));
        }
        // eps <= 0 leaves approaching spheres approaching: no event-driven dynamics exists
        if self.material.eps <= 0.0 {
            return Err(bad("eps", self.material.eps, "(0, 1] for MD"));
        }
        if let Some(tc) = self.tc_time
            && !(tc.is_finite() && tc >= 0.0)
        {
            return Err(bad("tc_time", tc, ">= 0 (0: TC model off)"));
        }
        if let Some(it) = &self.intruder {
            self.validate_intruders(it)?;
        }
        let phi = match self.intruder {
            None => self.packing_fraction(),
            Some(_) => self.total_packing_fraction(),
        };
        if phi > MAX_RANDOM_PACKING {
            return Err(bad(
                "particles",
                format!("{} (packing fraction {phi:.4})", self.particles),
                format!("packing fraction <= {MAX_RANDOM_PACKING} for a random start"),
            ));
        }
        Ok(())
    }

    fn validate_intruders(&self, it: &Intruders) -> Result<(), MdError> {
        let n = self.particles;
        if it.count == 0 || it.count + 2 > n {
            return Err(bad(
                "intruder.count",
                it.count,
                format!(
                    "1 ..= {} (the intruders are among the {n} spheres; at least two gas spheres stay)",
                    n.max(2) - 2
                ),
            ));
        }
        let im = &it.material;
        if im.q != self.material.q {
            return Err(bad(
                "intruder.q",
                im.q0,
                "an intruder material made against this gas (its q differs)",
            ));
        }
        if self.material.is_smooth() && !im.is_smooth() {
            return Err(bad(
                "intruder.beta",
                im.beta0,
                "-1 in a smooth gas (a smooth gas carries no spins for its contacts)",
            ));
        }
        if im.eps0 <= 0.0 {
            return Err(bad("intruder.eps", im.eps0, "(0, 1] for MD"));
        }
        // one cell list for all: cells at least the largest contact distance wide. Beyond
        // MAX_CELL_GROWTH times the gas's own cell width a neighbour scan costs over
        // MAX_CELL_GROWTH^3 times a gas sphere's: refused (the DSMC takes any size ratio).
        let max_reach = MAX_CELL_GROWTH * self.cell_target();
        let max_ratio = if it.count >= 2 {
            max_reach / self.sigma
        } else {
            2.0 * max_reach / self.sigma - 1.0
        }
        .min(if it.count >= 2 {
            self.box_len / (3.0 * self.sigma)
        } else {
            2.0 * self.box_len / (3.0 * self.sigma) - 1.0
        });
        let s = im.size_ratio;
        if !(s.is_finite() && s > 0.0 && s <= max_ratio) {
            return Err(bad(
                "intruder.size_ratio",
                s,
                format!(
                    "(0, {max_ratio:.4}] for the MD at this density and box: its cells must be as wide as the \
                     largest contact distance, and beyond {MAX_CELL_GROWTH} x the gas's cell width ({:.4}) or a \
                     third of the box a neighbour scan costs over {} x a gas sphere's; use the DSMC for larger intruders",
                    self.cell_target(),
                    MAX_CELL_GROWTH.powi(3)
                ),
            ));
        }
        Ok(())
    }

    /// The gas's engine cell width: about [`CELL_SPACINGS`] mean interparticle spacings,
    /// never less than `sigma`.
    pub fn cell_target(&self) -> f64 {
        (CELL_SPACINGS * self.density().powf(-1.0 / 3.0)).max(self.sigma)
    }

    /// Intruders `N0` and gas spheres `N - N0`.
    pub fn intruder_count(&self) -> usize {
        self.intruder.map_or(0, |i| i.count)
    }

    /// Packing fraction of all spheres, intruders with their own diameter (equals
    /// [`MdConfig::packing_fraction`] without intruders).
    pub fn total_packing_fraction(&self) -> f64 {
        let n0 = self.intruder_count() as f64;
        let s0 = self.intruder.map_or(1.0, |i| i.material.size_ratio);
        let ng = self.particles as f64 - n0;
        std::f64::consts::PI / 6.0 * self.sigma.powi(3) * (ng + n0 * s0.powi(3))
            / self.box_len.powi(3)
    }

    /// Number density `N / L^3`.
    pub fn density(&self) -> f64 {
        self.particles as f64 / self.box_len.powi(3)
    }

    /// `phi = n pi sigma^3 / 6` with every sphere counted as a gas sphere (the clock's: `g2`
    /// and `D_E` of the gas at the number density of all spheres).
    pub fn packing_fraction(&self) -> f64 {
        self.density() * std::f64::consts::PI * self.sigma.powi(3) / 6.0
    }

    /// Carnahan–Starling contact value `g2 = (1 - phi/2) / (1 - phi)^3`.
    pub fn g2(&self) -> f64 {
        let phi = self.packing_fraction();
        (1.0 - 0.5 * phi) / (1.0 - phi).powi(3)
    }

    /// Enskog collision frequency per particle `4 sqrt(pi) g2 sigma^2 n sqrt(T/m)`.
    pub fn enskog_frequency(&self, t: f64) -> f64 {
        4.0 * std::f64::consts::PI.sqrt()
            * self.g2()
            * self.sigma.powi(2)
            * self.density()
            * (t / self.mass).sqrt()
    }
}

/// One independent run (its own random initial state from `run`).
pub fn run_md(cfg: &MdConfig, run: u64, ctl: &Control) -> Result<ReplicaRecord, MdError> {
    run_md_with_extras(cfg, run, ctl).map(|(r, _)| r)
}

/// Runs `0..runs` in parallel (each run's result does not depend on the thread count).
pub fn run_md_runs(
    cfg: &MdConfig,
    runs: usize,
    ctl: &Control,
) -> Result<Vec<ReplicaRecord>, MdError> {
    (0..runs as u64)
        .into_par_iter()
        .map(|k| run_md(cfg, k, ctl))
        .collect()
}

/// As [`run_md_runs`], with each run's [`MdExtras`] (homogeneity, event counts).
pub fn run_md_runs_with_extras(
    cfg: &MdConfig,
    runs: usize,
    ctl: &Control,
) -> Result<Vec<(ReplicaRecord, MdExtras)>, MdError> {
    (0..runs as u64)
        .into_par_iter()
        .map(|k| run_md_with_extras(cfg, k, ctl))
        .collect()
}
