//! The window's batches: the accumulator of one batch's steps and the batch values it closes to.

use super::config::DsmcConfig;
use crate::model::IntruderMaterial;
use crate::observe::{Batch, IntruderBatch, MomentSums, Snapshot};

pub(super) fn steps_per_batch(cfg: &DsmcConfig) -> usize {
    ((cfg.batch / cfg.dtau).round() as usize).max(1)
}

pub(super) fn simpson(ys: &[f64], h: f64) -> f64 {
    let n = ys.len() - 1;
    let mut s = ys[0] + ys[n];
    for (i, y) in ys.iter().enumerate().take(n).skip(1) {
        s += if i % 2 == 1 { 4.0 * y } else { 2.0 * y };
    }
    s * h / 3.0
}

/// Batch accumulator.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub(super) struct BatchAcc {
    pub(super) steps: usize,
    pub(super) tau: f64,
    pub(super) t: f64,
    pub(super) a20: f64,
    pub(super) rot: [f64; 4],
    pub(super) ln_t_loss: f64,
    pub(super) x2_by_lag: Vec<(f64, f64)>,
    /// `sum u . v` at each step's end (the VACF's lags), with VACF.
    #[serde(default)]
    pub(super) uv_by_lag: Vec<f64>,
    /// `sum v^2` at each step's end (before the closing half-kick), with VACF.
    #[serde(default)]
    pub(super) v2_by_lag: Vec<f64>,
    /// The intruders' step values (with intruders).
    #[serde(default)]
    pub(super) intruder: IntruderAcc,
}

/// The intruders' part of a batch accumulator: their moment sums and the gas's temperatures
/// over the batch's steps ([`intruder_sample`]), the collisions, and the MSD against lag. The
/// ratios are taken of the pooled sums at the batch's end: a ratio per step over a handful of
/// intruders would carry a bias of order `1/N0` (e.g. `-2/(3 N0)` in `a20`); pooled over the
/// batch, of order `1/(N0 steps)`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub(super) struct IntruderAcc {
    pub(super) steps: usize,
    pub(super) sums: [f64; 8],
    pub(super) collisions: u64,
    pub(super) x2_by_lag: Vec<(f64, f64)>,
}

/// One step's intruder sample: `[n0, sum v0^2, sum v0^4, sum s0^2, sum s0^4, sum v0^2 s0^2]`
/// (not centred: the intruders' temperature is their energy in the gas's frame, whose mean
/// velocity is removed every step; the intruders' own mean is not conserved, and removing it
/// would take a degree of freedom from a handful of intruders) and the gas's `T` and `R`
/// (internal units, 0 without gas spins) at the same instant.
pub(super) fn intruder_sample(m: &MomentSums, gas: &Snapshot) -> [f64; 8] {
    [
        m.n,
        m.v2,
        m.v4,
        m.s2,
        m.s4,
        m.v2s2,
        gas.t,
        gas.rot.map_or(0.0, |r| r.r_temp),
    ]
}

impl IntruderAcc {
    pub(super) fn add_step(&mut self, vals: &[f64; 8], collisions: u64, msd: Option<(f64, f64)>) {
        self.steps += 1;
        for (a, x) in self.sums.iter_mut().zip(vals) {
            *a += x;
        }
        self.collisions += collisions;
        if let Some(m) = msd {
            self.x2_by_lag.push(m);
        }
    }

    /// The batch's intruder values over `tau` of rescaled time (`spin`: the intruders carry
    /// spins; `gas_spin`: so does the gas, for `R0/R`), `d0_over_de` from the closed segment.
    pub(super) fn close(
        &self,
        tau: f64,
        count: usize,
        im: &IntruderMaterial,
        spin: bool,
        gas_spin: bool,
        d0_over_de: Option<f64>,
    ) -> IntruderBatch {
        let k = self.steps.max(1) as f64;
        let [n, v2, v4, s2, s4, v2s2, t, r] = self.sums;
        let (mv2, ms2) = (v2 / n, s2 / n);
        let (t, r) = (t / k, r / k);
        let t0 = im.mass_ratio * mv2 / 3.0;
        let r0 = im.q0 * im.mass_ratio * ms2 / 3.0;
        let t0_over_t = t0 / t;
        let nu = self.collisions as f64 / count as f64 / tau;
        let nu01 = im.cross_section * (0.5 * (1.0 + t0_over_t / im.mass_ratio)).sqrt();
        IntruderBatch {
            t0_over_t,
            r0_over_r: (spin && gas_spin).then(|| r0 / r),
            r0_over_t: spin.then(|| r0 / t),
            r0: spin.then(|| r0 / t0),
            a20: 0.6 * (v4 / n) / (mv2 * mv2) - 1.0,
            a02: spin.then(|| 0.6 * (s4 / n) / (ms2 * ms2) - 1.0),
            a11: spin.then(|| (v2s2 / n) / (mv2 * ms2) - 1.0),
            d0_over_de,
            nu_over_nu01: nu / nu01,
        }
    }
}

impl BatchAcc {
    /// Adds one step of the window: its length in rescaled time, the physical temperature at
    /// its start, its snapshot, `ln` of the energy kept by its collisions, and (with tracers)
    /// the mean-square displacement at its end in reduced units.
    pub(super) fn add_step(
        &mut self,
        dtau: f64,
        t_phys: f64,
        snap: &Snapshot,
        ln_t_loss: f64,
        msd: Option<f64>,
    ) {
        self.steps += 1;
        self.tau += dtau;
        self.t += t_phys;
        self.a20 += snap.a20;
        if let Some(r) = snap.rot {
            for (acc, x) in self.rot.iter_mut().zip([r.r, r.a02, r.a11, r.bbar]) {
                *acc += x;
            }
        }
        self.ln_t_loss += ln_t_loss;
        if let Some(m) = msd {
            self.x2_by_lag.push((self.tau, m));
        }
    }

    /// The batch's values: step averages, the reduced cooling rate from the energy lost, and
    /// `d_over_de` (from the closed MSD segment, when there is one); `spin`: spins are carried.
    pub(super) fn close(&self, spin: bool, d_over_de: Option<f64>) -> Batch {
        let k = self.steps as f64;
        let rot = spin.then(|| self.rot.map(|x| x / k));
        Batch {
            tau_len: self.tau,
            t: self.t / k,
            a20: self.a20 / k,
            r: rot.map(|x| x[0]),
            a02: rot.map(|x| x[1]),
            a11: rot.map(|x| x[2]),
            bbar: rot.map(|x| x[3]),
            zeta_star: -0.75 * self.ln_t_loss / self.tau,
            d_over_de,
            d_over_de_gk: None,
            intruder: None,
        }
    }
}
