//! What one replica (a DSMC replica or an MD run) hands to the estimators: its time series,
//! its batch values over the measurement window, and its counters.

use serde::{Deserialize, Serialize};

/// One sample of the state (taken at a step boundary).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SeriesPoint {
    /// Rescaled time (mean collisions per particle of a Maxwellian gas at the same `T`).
    pub tau: f64,
    /// Collisions per particle actually performed so far.
    pub collisions_pp: f64,
    /// `log10 (T / T0)`: logarithms, because `T` falls by hundreds of decades at `eps -> 0`.
    pub log10_t: f64,
    pub log10_r_temp: Option<f64>,
    pub r: Option<f64>,
    pub a20: f64,
    pub a02: Option<f64>,
    pub a11: Option<f64>,
    pub bbar: Option<f64>,
}

/// Averages over one batch of the measurement window (a batch spans about 10 collisions per
/// particle, so that batch means are nearly independent: pitfall 7; what correlation is left
/// between successive ones, the error rule of [`super::estimate::ErrorRule`] absorbs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Batch {
    pub tau_len: f64,
    /// Mean of `T / T0` over the batch (thermostat) — in the HCS it has no steady value.
    pub t: f64,
    pub a20: f64,
    pub r: Option<f64>,
    pub a02: Option<f64>,
    pub a11: Option<f64>,
    pub bbar: Option<f64>,
    /// `-(3/4) d ln T / d tau` over the collision phases of the batch.
    pub zeta_star: f64,
    /// `(2/9) [<dX~^2> + 2 <dX~ . dX~_prev>] / dtau` over this batch's segment (absent for the
    /// first batch, which has no previous segment).
    pub d_over_de: Option<f64>,
    /// Green–Kubo: `(4/9) <c(0) . X~(S)>` over this batch's segment, the origin `c(0)` at its
    /// start and `X~(S)` the displacement over it (`= (4/9) int_0^S <c(0) . c(s)> ds` exactly);
    /// absent for the first batch (no origin yet) and when the VACF is not measured.
    #[serde(default)]
    pub d_over_de_gk: Option<f64>,
    /// The intruders' values over the batch (only with intruders).
    #[serde(default)]
    pub intruder: Option<IntruderBatch>,
}

impl Batch {
    /// The batch values behind `D0_over_D`: the intruder's and the gas's `D/D_E` of the same
    /// segment (the result's ratio and a `--target-observable D0_over_D` run use exactly these).
    pub fn d0_over_d_values(&self) -> Option<[f64; 2]> {
        Some([self.intruder.as_ref()?.d0_over_de?, self.d_over_de?])
    }
}

/// Averages of the intruder species over one batch (DSMC and MD fill it alike). Temperatures
/// are ratios to the gas's at the same instant, averaged over the batch's samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IntruderBatch {
    /// `T0/T`, `T0 = m0 <v0^2>/3`.
    pub t0_over_t: f64,
    /// `R0/R` (rough intruder in a rough gas), `R0 = I0 <w0^2>/3`.
    pub r0_over_r: Option<f64>,
    /// `R0/T` and `r0 = R0/T0` (rough intruder).
    pub r0_over_t: Option<f64>,
    pub r0: Option<f64>,
    /// The intruders' own cumulants, normalised by their own temperatures (the definitions
    /// of `observe::moments` applied to the intruders' `v0`, `s0`).
    pub a20: f64,
    pub a02: Option<f64>,
    pub a11: Option<f64>,
    /// `D0/D_E` (the gas's `D_E`), in the same reduced units and by the same segment rule as
    /// the batch's `d_over_de`, so that `D0/D` is the ratio of the two; absent where
    /// `d_over_de` is.
    pub d0_over_de: Option<f64>,
    /// Collisions per intruder per unit rescaled time over the Maxwellian `nu01 tau_c =
    /// (sigma01/sigma)^2 sqrt((1 + (T0/T)(m/m0))/2)` at the batch's `T0/T`.
    pub nu_over_nu01: f64,
}

/// Counters of one replica.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    pub steps: u64,
    pub candidates: u64,
    pub collisions: u64,
    pub majorant_violations: u64,
    pub transient_collisions_pp: f64,
    pub window_collisions_pp: f64,
    pub transient_tau: f64,
    pub window_tau: f64,
    /// Intruder–gas candidates, collisions and majorant violations (only with intruders).
    #[serde(default)]
    pub intruder_candidates: u64,
    #[serde(default)]
    pub intruder_collisions: u64,
    #[serde(default)]
    pub intruder_violations: u64,
}

/// Wall time by stage (not part of the physics: the determinism tests clear it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Building the initial state.
    pub init_s: f64,
    /// Stepping: mixing, kicks, collisions, observers.
    pub step_s: f64,
    /// DSMC: time inside the blocks' opening passes (mixing between blocks, transform,
    /// moments, kick), their collisions, and their closing passes (tracers, closing kick),
    /// summed over blocks (each measured on its worker's clock: thread time on a machine that
    /// is not oversubscribed).
    #[serde(default)]
    pub open_s: f64,
    #[serde(default)]
    pub collide_s: f64,
    #[serde(default)]
    pub close_s: f64,
    /// Binning the distributions (inside `step_s`; DSMC only). With several replicas on several
    /// threads it can include work a waiting thread stole from another replica's step.
    #[serde(default)]
    pub dist_s: f64,
}

/// Everything one replica measured.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ReplicaRecord {
    pub series: Vec<SeriesPoint>,
    pub batches: Vec<Batch>,
    /// Mean `<X~^2>` against the lag in `tau` inside a segment, averaged over the window.
    pub msd_lag: Vec<(f64, f64)>,
    /// The intruders' `<X0~^2>` against the lag, like `msd_lag` (only with intruders tracked).
    #[serde(default)]
    pub intruder_msd_lag: Vec<(f64, f64)>,
    /// Velocity autocorrelation `<c(0) . c(s)> / <c^2>` against the lag `s` in `tau` inside a
    /// segment (lag 0 first), averaged over the window (when measured).
    #[serde(default)]
    pub vacf_lag: Vec<(f64, f64)>,
    /// Histogram counts of each batch of the window (when the distributions are measured).
    #[serde(default)]
    pub dist: Vec<super::Histograms>,
    pub counters: Counters,
    pub timing: Timing,
    /// Why the replica stopped early, if it did (interrupt, non-finite value, ...).
    pub incomplete: Option<String>,
}
